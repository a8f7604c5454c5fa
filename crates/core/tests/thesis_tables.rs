//! The thesis's own evaluation (3-1-1, 4-2-1 … 5-2) reproduced on the `thesis` realism
//! preset, by the thesis's method (METHODS §10).
//!
//! Sixteen sessions (eight random subjects, both hands) at 60 Hz, to keep CI short; the
//! full study (`phalanx evaluate --subjects 20 --realism thesis`, or the example
//! `thesis_study`) runs 40 sessions at 240 Hz and gives the same picture.
//!
//! The tolerance, and why. The thesis reports each figure as the mean and SD over its
//! five subjects (pooled over their repetitions). Its mean is itself uncertain: with
//! five subjects its standard error is `SD/√5 ≈ 0.45 SD`, so the band in which another
//! five subjects' mean would fall 95 % of the time is `± 2 SD/√5 ≈ ± 0.9 SD`. Our
//! simulated population matches the thesis's where its mean lies within one thesis SD
//! of the thesis's mean, allowing for our own sample's standard error (twice the SD of
//! our per-session means over `√n`):
//! `|ours − thesis| ≤ SD_thesis + 2 SD_sessions / √n`.
//! Table 5.2 is per subject (PIP 2.4-5.6 mm, MP 0.6-1.5 mm): its mean and SD are taken
//! over the five subjects' values (PIP 3.42 (1.18), MP 1.06 (0.35)). Table 4.1's length
//! SDs are all under 0.2 mm: every session's must be too. Table 5.1's Pearson r: the
//! thesis's lowest X and Z are 0.96 and its Y 0.65 (subject B; the others ≥ 0.86); our
//! means must clear those, in the calibrated dorsum frame the thesis uses.
//!
//! What does not come out, and why (measured on the 40-session study): the PIP's
//! centre-to-axis distance is at the low edge (0.18 mm against 0.3 (0.1)) while the
//! DIP's is above the thesis's (0.25 against 0.2): the simulator's non-repeatable
//! artefact moves the DIP's centres more than the PIP's (the middle receiver that
//! carries it slides with PIP and DIP together, and the DIP turns through a shorter arc),
//! the thesis found the opposite order; raising the grasp-to-grasp variation to 10 %
//! lifts the PIP to 0.33 but the DIP to 0.46 mm. What is missing is an artefact that
//! varies more on the proximal phalanx's receiver than on the middle one's; no published
//! figure says by how much, so it is not invented here. The test holds both inside the
//! tolerance above.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use phalanx_synth::study::{StudyOptions, THESIS_VALUES, run_study};

#[test]
fn the_thesis_figures_come_out_inside_the_thesis_spread() {
    let options = StudyOptions {
        subjects: 8,
        rate_hz: 60.0,
        ..StudyOptions::default()
    };
    let study = run_study(&options, |_| {}).unwrap();
    let n = study.sessions.len() as f64;
    let figures = study.thesis_figures();
    let mut lines = Vec::new();
    let mut misses = Vec::new();
    for (value, (ours, sd_of_means)) in THESIS_VALUES.iter().zip(figures) {
        let tolerance = value.sd + 2.0 * sd_of_means / n.sqrt();
        let d = (ours.mean - value.mean).abs();
        let line = format!(
            "{:<50} ours {:.2} ({:.2})  thesis {:.2} ({:.2})  |d| {d:.2} ≤ {tolerance:.2}",
            value.name, ours.mean, ours.sd, value.mean, value.sd
        );
        if d > tolerance {
            misses.push(line.clone());
        }
        lines.push(line);
    }
    println!("{}", lines.join("\n"));
    assert!(
        misses.is_empty(),
        "outside the thesis's spread:\n{}",
        misses.join("\n")
    );

    for s in &study.sessions {
        for sd in [s.thesis.length_sd_middle_mm, s.thesis.length_sd_proximal_mm] {
            assert!(
                sd < 0.2,
                "{} ({}): Table 4.1 length SD {sd:.3} mm",
                s.subject,
                s.hand
            );
        }
    }
    let mean_r = |k: usize| {
        let v: Vec<f64> = study
            .sessions
            .iter()
            .filter_map(|s| s.thesis.pearson_pip[k])
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (x, y, z) = (mean_r(0), mean_r(1), mean_r(2));
    println!("Table 5.1 mean r: X {x:.3} Y {y:.3} Z {z:.3}");
    assert!(
        x >= 0.96 && z >= 0.96 && y >= 0.65,
        "Pearson r X {x:.3} Y {y:.3} Z {z:.3}"
    );
}

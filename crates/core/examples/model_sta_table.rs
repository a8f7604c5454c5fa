//! The per-subject table of the model's errors against the truth, for the thesis's
//! estimator (plain SCoRE centres, a hinge MP) and the default one (drifting-offset
//! centres, the MP's flexion axis at the reference posture), with the default noise and
//! soft-tissue artefact and with noise only. A report, not a check (`model_synth` holds
//! the checks): `cargo run -p phalanx-core --release --example model_sta_table`.

// A report on the presets and fixed seeds: a failed unwrap is a bug in the simulator.
#![allow(clippy::unwrap_used)]

use phalanx_core::metrics::{evaluate, truth_errors};
use phalanx_core::model::{BuildOptions, build_model_report};
use phalanx_synth::{SimConfig, Subject, simulate_session};

fn main() {
    let mut subjects: Vec<(String, Subject, u64)> = ["A", "B", "C", "D", "E"]
        .iter()
        .map(|id| ((*id).to_owned(), Subject::preset(id).unwrap(), 0))
        .collect();
    for seed in 100..120u64 {
        subjects.push((format!("seed{seed}"), Subject::random(seed), seed));
    }
    let plain = BuildOptions {
        artefact_drift: false,
        mp_reference_axis: false,
        ..BuildOptions::default()
    };
    let variants = [("plain", plain), ("default", BuildOptions::default())];
    let configs = [
        ("noise + STA", SimConfig::default()),
        (
            "noise only",
            SimConfig {
                soft_tissue: 0.0,
                ..SimConfig::default()
            },
        ),
        (
            "noise + STA, left hand, hyperextension, 120 Hz",
            SimConfig {
                hand: phalanx_core::sample::Hand::Left,
                hyperextension: true,
                rate_hz: 120.0,
                ..SimConfig::default()
            },
        ),
    ];
    for (config_name, base) in &configs {
        for (label, options) in &variants {
            println!("== {config_name}, {label}");
            println!(
                "subject   centre mp   pip   dip | axis mp  pip  dip | length prox   mid  dist | tip user / ortho [mm] (drift out)"
            );
            let mut worst = [0.0f64; 7];
            for (name, subject, seed) in &subjects {
                let config = SimConfig {
                    seed: *seed,
                    ..base.clone()
                };
                let s = simulate_session(subject, &config);
                let (model, q) = build_model_report(&s.capture, options).unwrap();
                let e = truth_errors(&model, &q, &s.truth, &s.truth_joints, &s.capture.grasp);
                let ev = evaluate(&s.capture, None, options).unwrap();
                let longest = e.length_mm.iter().fold(0.0f64, |m, l| m.max(l.abs()));
                let row = [
                    e.centre_mm.mp,
                    e.centre_mm.pip,
                    e.centre_mm.dip,
                    e.axis_deg.mp,
                    e.axis_deg.pip,
                    e.axis_deg.dip,
                    longest,
                ];
                for (w, x) in worst.iter_mut().zip(row) {
                    *w = w.max(x);
                }
                println!(
                    "{name:<8}  {:>9.2} {:>5.2} {:>5.2} | {:>7.2} {:>4.2} {:>4.2} | {:>+11.2} {:>+5.2} {:>+5.2} | {:.2} / {:.2}{}",
                    e.centre_mm.mp,
                    e.centre_mm.pip,
                    e.centre_mm.dip,
                    e.axis_deg.mp,
                    e.axis_deg.pip,
                    e.axis_deg.dip,
                    e.length_mm[0],
                    e.length_mm[1],
                    e.length_mm[2],
                    ev.fingertip_user_mm.mean,
                    ev.fingertip_orthogonal_mm.mean,
                    ev.fingertip_user_drift_mm
                        .zip(ev.fingertip_orthogonal_drift_mm)
                        .map_or_else(String::new, |(u, o)| format!(
                            " ({:.2} / {:.2})",
                            u.mean, o.mean
                        ))
                );
            }
            println!(
                "worst     {:>9.2} {:>5.2} {:>5.2} | {:>7.2} {:>4.2} {:>4.2} | {:>11.2} (any length)",
                worst[0], worst[1], worst[2], worst[3], worst[4], worst[5], worst[6]
            );
        }
    }
}

//! Thesis 4-2-4 (`metrics::targets`) on simulated sessions, against the truth.
//!
//! What the simulator does (`synth::live`, `reach_targets`): the hand rests at its
//! reference placement (no drift), the finger moves to each notch's posture in a
//! one-second raised cosine and holds it for 1.5 s, and the notch *is* the true
//! fingertip in that posture; the fingertip (distal) receiver carries no soft-tissue
//! artefact, the middle one does. Where the tolerances come from:
//! - noise-free: during a hold the true tip is exactly on the notch; the segmentation can
//!   take in a frame at most ~0.013 s before the move ends or after the next starts (its
//!   displacement over the 0.1 s window is then under the 0.5 mm that 5 mm/s allows), where
//!   the 16-20 mm raised cosine is < 0.01 mm from its end, so the true tip's mean distance
//!   stays under 1e-3 mm; the distal receiver's fingertip *is* the true tip (1e-9) and the
//!   user model's is the true one to the model's exactness (centres and hinge axes 1e-6,
//!   `model_synth.rs`), so their distances differ from the truth's by less than 1e-5 mm;
//! - hold length: 1.5 s per notch, plus at most 0.013 s at each end (above); the
//!   stillness test loses the frames within 0.1 s of a move only where the move shows,
//!   so at least 80 % of it is found;
//! - noise 0.05 mm / 0.05° per reading: the distal fingertip's per-frame error is a 3-D
//!   Gaussian of 0.05 mm per axis (the 0.05° turn adds 0.05° × ~15 mm = 0.013 mm), mean
//!   norm 0.05·√(8/π) ≈ 0.08 mm; on top, the notch and the `tip` landmark are each one
//!   stylus digitisation, off by at most the stylus calibration's error `e_q` plus its
//!   averaged noise (a few hundredths over ≥ 60 frames): distal ≤ 0.1 + 2|e_q| + 0.05;
//!   the true tip ≤ |e_q| + 0.05 (only the notch is off);
//! - soft-tissue artefact: the middle receiver slides ≤ 1 mm and turns ≤ 1° at full
//!   flexion; the model fingertip hangs ≤ 50 mm (middle + distal bone) from it, so it
//!   is off by ≤ 1 + 50 · 1° = 1.9 mm, plus the DIP axis's ≤ 1.2° artefact tilt over the
//!   ~21 mm distal bone and < 1 rad of DIP (0.45 mm): 2.5 mm.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use phalanx_core::capture::Capture;
use phalanx_core::math::Vector3;
use phalanx_core::metrics::targets::{
    TargetError, TargetEvaluation, TargetOptions, evaluate_targets,
};
use phalanx_core::model::{AxesKind, BuildOptions, FingerModel, build_model};
use phalanx_core::sample::{Hand, Segment, StationMap};
use phalanx_synth::{REACH_S, SimConfig, SimulatedSession, Subject, simulate_session};

fn session(id: &str, config: SimConfig) -> SimulatedSession {
    simulate_session(
        &Subject::preset(id).unwrap(),
        &SimConfig {
            targets: true,
            two_receiver_s: 1.0,
            ..config
        },
    )
}

fn models(capture: &Capture) -> (FingerModel, FingerModel) {
    let build = |axes| {
        build_model(
            capture,
            &BuildOptions {
                axes,
                ..BuildOptions::default()
            },
        )
        .unwrap()
    };
    (build(AxesKind::User), build(AxesKind::Orthogonal))
}

fn evaluate(s: &SimulatedSession) -> (TargetEvaluation, FingerModel) {
    let (user, orthogonal) = models(&s.capture);
    let e = evaluate_targets(
        &s.capture,
        &user,
        &orthogonal,
        Some(&s.truth_joints),
        &TargetOptions::default(),
    )
    .unwrap()
    .unwrap();
    println!("{}\n{}", s.capture.meta.subject, e.to_table());
    (e, user)
}

/// Every notch of the simulator found, each with 80 % to 100 % (+ 0.013 s a side) of
/// its 1.5 s hold (module docs).
fn check_segmentation(e: &TargetEvaluation, rate_hz: f64, name: &str) {
    let labels: Vec<&str> = e.notches.iter().map(|n| n.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "target_20",
            "target_40",
            "target_60",
            "target_80",
            "target_100",
            "target_120"
        ],
        "{name}"
    );
    let hold_s = REACH_S - 1.0;
    for n in &e.notches {
        let frames = n.frames_held as f64;
        assert!(
            frames >= 0.8 * hold_s * rate_hz && frames <= (hold_s + 2.0 * 0.013) * rate_hz + 1.0,
            "{name} {}: {} frames held at {rate_hz} Hz",
            n.label,
            n.frames_held
        );
        let [start, end] = n.hold_s.unwrap();
        assert!(
            end - start <= hold_s + 0.03,
            "{name} {}: {start}-{end}",
            n.label
        );
    }
}

fn stylus_error_mm(s: &SimulatedSession, user: &FingerModel) -> f64 {
    (user.quality.pivot.tip_in_sensor_mm - s.truth.stylus_tip_in_sensor_mm).norm()
}

#[test]
fn noise_free_fingertips_sit_on_the_notches() {
    for id in ["A", "B"] {
        let keep_every = 2;
        let s = session(
            id,
            SimConfig {
                keep_every,
                ..SimConfig::noiseless()
            },
        );
        let (e, _) = evaluate(&s);
        check_segmentation(&e, 240.0 / keep_every as f64, id);
        for n in &e.notches {
            let d = &n.distance_mm;
            let truth = n.truth_mm.unwrap();
            let line = format!("{id} {}: {d:?}, truth {truth:?}", n.label);
            assert_eq!(n.frames_used, n.frames_held, "{line}");
            assert!(truth.mean < 1e-3, "{line}");
            assert!(
                (d.distal_receiver.unwrap().mean - truth.mean).abs() < 1e-9,
                "{line}"
            );
            assert!(
                (d.user_model.unwrap().mean - truth.mean).abs() < 1e-5,
                "{line}"
            );
            // The two-receiver IK takes the fingertip from the distal receiver.
            for ik in [d.ik_user_axis, d.ik_thesis] {
                assert!((ik.unwrap().mean - truth.mean).abs() < 1e-9, "{line}");
            }
            // The orthogonal axes are off the true ones: the fingertip turns about the
            // wrong axis (A's 2° DIP tilt and B's 10° both show, by tenths of a mm).
            assert!(d.orthogonal_model.unwrap().mean > 0.05, "{line}");
        }
        let all = &e.all;
        assert!(
            all.orthogonal_model.of_notch_means.mean > 1e4 * all.user_model.of_notch_means.mean,
            "{id}: {all:?}"
        );
    }
}

#[test]
fn default_noise_and_artefact_stay_within_their_bounds() {
    let keep_every = 4;
    for (k, id) in ["A", "B", "C", "D", "E"].into_iter().enumerate() {
        let s = session(
            id,
            SimConfig {
                keep_every,
                seed: 10 + k as u64,
                ..SimConfig::default()
            },
        );
        let (e, user) = evaluate(&s);
        check_segmentation(&e, 240.0 / keep_every as f64, id);
        let eq = stylus_error_mm(&s, &user);
        for n in &e.notches {
            let d = &n.distance_mm;
            let line = format!("{id} {}: {d:?}, |e_q| {eq:.3}", n.label);
            assert_eq!(n.frames_used, n.frames_held, "{line}");
            assert!(n.truth_mm.unwrap().mean <= eq + 0.05, "{line}");
            let distal = d.distal_receiver.unwrap().mean;
            assert!(distal <= 0.1 + 2.0 * eq + 0.05, "{line}");
            assert!(d.user_model.unwrap().mean <= 2.5, "{line}");
            for ik in [d.ik_user_axis, d.ik_thesis] {
                assert!((ik.unwrap().mean - distal).abs() < 1e-9, "{line}");
            }
        }
        let (u, o) = (
            e.all.user_model.of_notch_means,
            e.all.orthogonal_model.of_notch_means,
        );
        // The model fingertip turns the distal bone about the DIP axis from the middle
        // receiver, so it carries that receiver's artefact (0.1-0.75 mm here) whichever
        // the axes, and the two models differ by the DIP axis alone. Where the
        // orthogonal DIP axis moves the fingertip by more than the artefact (D, E:
        // 0.2-1.4 and 0.2-1.65 mm at the notches noise-free) the user axes win; B's
        // moves it by only 0.07-0.22 mm (0.44 mm even at maximal flexion, noise-free),
        // less than the artefact it adds to, and the orthogonal model can come out
        // ahead (it does on data/B and on these seeds): no claim there.
        if ["D", "E"].contains(&id) {
            assert!(u.mean < o.mean, "{id}: user {u} vs orthogonal {o}");
        }
        // The orthogonal axis's error is systematic (Figure 4.17's shifted cloud): on
        // E, where it dominates, the mean error vector is nearly the mean distance.
        if id == "E" {
            for n in &e.notches {
                let bias = n.bias_mm.orthogonal_model.unwrap().norm();
                let dist = n.distance_mm.orthogonal_model.unwrap().mean;
                assert!(
                    bias >= 0.9 * dist,
                    "{id} {}: bias {bias} of {dist}",
                    n.label
                );
            }
        }
    }
}

#[test]
fn dropouts_a_left_hand_and_other_stations() {
    let keep_every = 4;
    let stations = StationMap::new([
        (Segment::Dorsum, 7),
        (Segment::Proximal, 3),
        (Segment::Middle, 9),
        (Segment::Distal, 2),
        (Segment::Stylus, 12),
    ])
    .unwrap();
    let s = session(
        "E",
        SimConfig {
            keep_every,
            hand: Hand::Left,
            stations,
            dropout_prob: 0.02,
            seed: 31,
            ..SimConfig::default()
        },
    );
    let (e, user) = evaluate(&s);
    assert_eq!(user.hand, Hand::Left);
    // About 2 % of the frames lose the distal receiver and 6 % another one the models
    // need: fewer frames, none invented.
    assert!(e.frames_without_distal > 0, "{e:?}");
    let used: usize = e.notches.iter().map(|n| n.frames_used).sum();
    let held: usize = e.notches.iter().map(|n| n.frames_held).sum();
    assert!(used < held, "used {used} of {held}");
    let rate = 240.0 / keep_every as f64;
    let eq = stylus_error_mm(&s, &user);
    for n in &e.notches {
        let d = &n.distance_mm;
        let line = format!("{}: {d:?}", n.label);
        assert!(n.frames_held as f64 >= 0.7 * 1.5 * rate, "{line}");
        assert!(n.truth_mm.unwrap().mean <= eq + 0.05, "{line}");
        assert!(
            d.distal_receiver.unwrap().mean <= 0.1 + 2.0 * eq + 0.05,
            "{line}"
        );
        assert!(d.user_model.unwrap().mean <= 2.5, "{line}");
    }
    let (u, o) = (
        e.all.user_model.of_notch_means,
        e.all.orthogonal_model.of_notch_means,
    );
    assert!(u.mean < o.mean, "user {u} vs orthogonal {o}");
}

#[test]
fn absent_task_unheld_notch_and_bad_options() {
    let cfg = SimConfig {
        keep_every: 8,
        ..SimConfig::default()
    };
    // Without the task the evaluation is simply absent.
    let plain = simulate_session(
        &Subject::preset("C").unwrap(),
        &SimConfig {
            two_receiver_s: 1.0,
            ..cfg.clone()
        },
    );
    let (user, orthogonal) = models(&plain.capture);
    let o = TargetOptions::default();
    assert_eq!(
        evaluate_targets(&plain.capture, &user, &orthogonal, None, &o),
        Ok(None)
    );

    let s = session("C", cfg);
    let (user, orthogonal) = models(&s.capture);
    let mut no_labels = s.capture.clone();
    no_labels
        .landmarks
        .retain(|l| !l.label.starts_with("target_"));
    assert_eq!(
        evaluate_targets(&no_labels, &user, &orthogonal, None, &o),
        Ok(None)
    );

    // A notch 40 mm off the fingertip's path is never held: reported with no frames.
    let mut extra = s.capture.clone();
    let mut far = extra.landmark("target_120").unwrap().clone();
    far.label = "target_140".to_owned();
    let stylus = extra.meta.stations.station(Segment::Stylus).unwrap();
    for f in &mut far.frames {
        for sample in f.samples.iter_mut().filter(|x| x.station == stylus) {
            sample.pose.translation += Vector3::new(0.0, 0.0, 40.0);
        }
    }
    extra.landmarks.push(far);
    let e = evaluate_targets(&extra, &user, &orthogonal, None, &o)
        .unwrap()
        .unwrap();
    print!("{}", e.to_table());
    assert_eq!(e.notches.len(), 7);
    let last = e.notches.last().unwrap();
    assert_eq!(
        (last.label.as_str(), last.frames_held, last.frames_used),
        ("target_140", 0, 0)
    );
    assert!(last.distance_mm.user_model.is_none() && last.truth_mm.is_none());
    assert!(e.truth.is_none());
    assert_eq!(e.all.user_model.of_notch_means.n, 6);
    assert!(e.to_table().contains("no holding frames on: target_140"));

    let bad = TargetOptions {
        radius_mm: f64::NAN,
        ..o
    };
    assert!(matches!(
        evaluate_targets(&s.capture, &user, &orthogonal, None, &bad),
        Err(TargetError::BadOption {
            name: "radius_mm",
            ..
        })
    ));
}

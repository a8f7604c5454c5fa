//! What "CI replays simulated receiver streams through the same code paths as real
//! hardware" means: a simulated subject is served by the simulated Liberty over a
//! pseudo-terminal, recorded through the real serial driver into a session folder
//! (streamed to disk as it arrives), read back by the session readers, turned into a
//! model, and its two-receiver trial tracked; every estimate is scored against the
//! simulator's truth with the model and IK issues' tolerances.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use phalanx_core::capture::{DeviceSettings, JointSample, TruthRecording};
use phalanx_core::kinematics::evaluation::error_against_truth;
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::metrics::truth_errors;
use phalanx_core::model::{BuildOptions, build_model_report};
use phalanx_core::sample::{Frame, Hand, Sample, Segment, StationMap};
use phalanx_liberty::driver::{Driver, DriverConfig, DriverEvent};
use phalanx_liberty::protocol::Rate;
use phalanx_liberty::settings::Settings;
use phalanx_liberty::sim::{self, Pacing};
use phalanx_liberty::source::ReplaySource;
use phalanx_session::{LandmarksWriter, RecordingWriter, read_capture, write_session_meta};
use phalanx_synth::{SimConfig, SimulatedSession, Subject, simulate_session};
use phalanx_testkit::sim_on_pty;
use std::path::Path;
use std::time::{Duration, Instant};

/// Serves `frames` from a simulated Liberty on a pty and hands every sample the real
/// driver decodes to `sink`, in arrival order. Returns how many arrived, and the
/// settings the driver read back from the unit (`session.json`'s `device_settings`).
fn serve_and_record(
    frames: &[Frame],
    detected: &[u8],
    rate: Rate,
    plausibility: bool,
    mut sink: impl FnMut(&Sample),
) -> (usize, DeviceSettings) {
    let config =
        sim::SimConfig::new(detected.iter().copied()).with_pacing(Pacing::AsFastAsLinkAllows);
    let (handle, device) = sim_on_pty(config, ReplaySource::new(frames.to_vec()));
    let driver_config = DriverConfig {
        settings: Settings {
            rate,
            ..Settings::default()
        },
        plausibility: if plausibility {
            DriverConfig::default().plausibility
        } else {
            None
        },
        ..DriverConfig::default()
    };
    let mut driver = Driver::start(Box::new(device), driver_config).unwrap();
    let expected: usize = frames.iter().map(|f| f.samples.len()).sum();
    let mut received = 0;
    let t0 = Instant::now();
    while received < expected && t0.elapsed() < Duration::from_secs(30) {
        match driver.events().recv_timeout(Duration::from_millis(500)) {
            Ok(DriverEvent::Sample(s)) => {
                sink(&s);
                received += 1;
            }
            Ok(DriverEvent::Disconnected { reason, .. }) => panic!("device went away: {reason}"),
            Ok(_) | Err(_) => {}
        }
    }
    let stats = driver.stats();
    let settings = driver.info().device_settings();
    driver.stop();
    drop(handle);
    assert_eq!(stats.dropped_frames, 0, "frames lost on the link");
    assert_eq!(
        received, expected,
        "samples lost between device and disk: {stats:?}"
    );
    (received, settings)
}

/// Records one recording of the session through the device into `path`; the
/// settings the unit was left at.
fn record(path: &Path, frames: &[Frame], detected: &[u8], rate: Rate) -> DeviceSettings {
    let mut writer = RecordingWriter::create(path).unwrap();
    let (n, settings) = serve_and_record(frames, detected, rate, true, |s| {
        writer.write_sample(s).unwrap();
    });
    assert_eq!(n, frames.iter().map(|f| f.samples.len()).sum::<usize>());
    writer.finish().unwrap();
    settings
}

/// The device renumbers frames from its own counter; the k-th recorded frame is the
/// k-th simulated one (no frame is lost, as `serve_and_record` checks).
fn renumber_truth(
    truth: &TruthRecording,
    simulated: &[Frame],
    recorded: &[Frame],
) -> Vec<JointSample> {
    let index: std::collections::HashMap<u64, usize> = simulated
        .iter()
        .enumerate()
        .map(|(i, f)| (f.frame, i))
        .collect();
    truth
        .joints
        .iter()
        .filter_map(|j| {
            let k = *index.get(&j.frame)?;
            let f = recorded.get(k)?;
            Some(JointSample {
                frame: f.frame,
                t_s: f.t_s,
                ..*j
            })
        })
        .collect()
}

fn run_session(subject_id: &str, config: &SimConfig) {
    let subject = Subject::from_id(subject_id, config.seed);
    let SimulatedSession {
        capture,
        truth,
        truth_joints,
    } = simulate_session(&subject, config);
    let detected: Vec<u8> = capture.meta.stations.stations().collect();
    let rate = if config.rate_hz < 180.0 {
        Rate::Hz120
    } else {
        Rate::Hz240
    };
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();

    let mut meta = capture.meta.clone();
    "simulated Liberty over a pseudo-terminal".clone_into(&mut meta.device);
    write_session_meta(&root.join("session.json"), &meta).unwrap();
    let settings = record(
        &root.join("stylus_pivot.csv"),
        &capture.stylus_pivot,
        &detected,
        rate,
    );
    // What the unit was left at goes into session.json (FORMATS.md device_settings).
    assert_eq!(settings.link, "pty");
    assert_eq!(settings.units.as_deref(), Some("cm"));
    assert_eq!(settings.rate_hz, Some(config.rate_hz));
    meta.device_settings = Some(Box::new(settings));
    write_session_meta(&root.join("session.json"), &meta).unwrap();
    record(
        &root.join("reference.csv"),
        &capture.reference,
        &detected,
        rate,
    );
    record(&root.join("grasp.csv"), &capture.grasp, &detected, rate);

    // One continuous landmarks recording, labelled by frame as the experimenter
    // moves the stylus from one landmark to the next.
    let mut labels = Vec::new();
    let mut all = Vec::new();
    for l in &capture.landmarks {
        labels.extend(std::iter::repeat_n(l.label.clone(), l.frames.len()));
        all.extend(l.frames.iter().cloned());
    }
    let mut writer = LandmarksWriter::create(&root.join("landmarks.csv")).unwrap();
    let (mut k, mut last_frame) = (0usize, None);
    // The replay jumps the stylus from one landmark to the next within a frame,
    // faster than any hand: the driver's motion-plausibility check would rightly
    // refuse those samples, so it is off for this recording alone.
    let _ = serve_and_record(&all, &detected, rate, false, |s| {
        if last_frame.is_some_and(|f| f != s.frame) {
            k += 1;
        }
        last_frame = Some(s.frame);
        writer.write_sample(&labels[k], s).unwrap();
    });
    writer.finish().unwrap();

    let trial = capture
        .trial("two_receiver")
        .expect("the simulator records a two-receiver trial");
    std::fs::create_dir_all(root.join("trials")).unwrap();
    record(
        &root.join("trials/two_receiver.csv"),
        &trial.frames,
        &detected,
        rate,
    );

    let (recorded, _warnings) = read_capture(root).unwrap();
    assert_eq!(recorded.meta.device_settings, meta.device_settings);
    assert_eq!(recorded.grasp.len(), capture.grasp.len());
    assert_eq!(recorded.landmarks.len(), capture.landmarks.len());

    // The model, against the truth. The bounds are the soft-tissue artefact's
    // (see crates/core/tests/model_synth.rs for their derivation): a flexion-correlated
    // ~1 mm / 1° motion of the proximal and middle receivers on the bone biases each
    // centre by up to ~1.4 mm and a length, the difference of two centres, by up to
    // ~2.5 mm; the stylus carries no artefact, so its tip keeps the 0.2 mm of `metrics::tolerances`.
    let (model, quality) = build_model_report(&recorded, &BuildOptions::default()).unwrap();
    let grasp_truth = truth_joints.iter().find(|t| t.name == "grasp").unwrap();
    let renumbered_grasp = TruthRecording {
        name: "grasp".to_owned(),
        joints: renumber_truth(grasp_truth, &capture.grasp, &recorded.grasp),
    };
    let errors = truth_errors(
        &model,
        &quality,
        &truth,
        &[renumbered_grasp],
        &recorded.grasp,
    );
    eprintln!("{subject_id} model errors: {errors:?}");
    assert!(
        errors.centre_mm.mp <= 1.5,
        "MP centre {}",
        errors.centre_mm.mp
    );
    assert!(
        errors.centre_mm.pip <= 1.5,
        "PIP centre {}",
        errors.centre_mm.pip
    );
    assert!(
        errors.centre_mm.dip <= 1.5,
        "DIP centre {}",
        errors.centre_mm.dip
    );
    assert!(
        errors.stylus_tip_mm <= 0.2,
        "stylus tip {}",
        errors.stylus_tip_mm
    );
    for l in errors.length_mm {
        assert!(l.abs() <= 2.5, "length error {l}");
    }
    assert!(errors.axis_sign_right.mp && errors.axis_sign_right.pip && errors.axis_sign_right.dip);

    // The two-receiver trial, tracked, against the truth (the IK's targets, METHODS §9).
    let recorded_trial = recorded.trial("two_receiver").unwrap();
    let trial_truth = truth_joints
        .iter()
        .find(|t| t.name == "two_receiver")
        .unwrap();
    let truth_rows = renumber_truth(trial_truth, &trial.frames, &recorded_trial.frames);
    for method in [IkMethod::UserAxis, IkMethod::Thesis] {
        let e = error_against_truth(&model, method, &recorded_trial.frames, &truth_rows).unwrap();
        eprintln!("{subject_id} {method:?}: {e:?}");
        let pip_limit = if method == IkMethod::UserAxis {
            1.0
        } else {
            3.0
        };
        assert!(
            e.pip.mean_mm <= pip_limit,
            "{method:?} PIP {}",
            e.pip.mean_mm
        );
        assert!(e.mp.mean_mm <= 1.5, "{method:?} MP {}", e.mp.mean_mm);
        assert!(e.dip.mean_mm <= 1.5, "{method:?} DIP {}", e.dip.mean_mm);
        assert!(e.tip.mean_mm <= 1.5, "{method:?} tip {}", e.tip.mean_mm);
        assert_eq!(e.tracker.tracked, recorded_trial.frames.len());
    }
}

#[test]
fn a_right_hand_through_the_device_into_a_model_and_tracked() {
    run_session(
        "D",
        &SimConfig {
            seed: 11,
            ..SimConfig::default()
        },
    );
}

#[test]
fn a_left_hand_on_other_stations_through_the_device() {
    let stations = StationMap::new([
        (Segment::Stylus, 1),
        (Segment::Dorsum, 3),
        (Segment::Proximal, 7),
        (Segment::Middle, 9),
        (Segment::Distal, 12),
    ])
    .unwrap();
    run_session(
        "left-random",
        &SimConfig {
            hand: Hand::Left,
            stations,
            seed: 23,
            rate_hz: 120.0,
            ..SimConfig::default()
        },
    );
}

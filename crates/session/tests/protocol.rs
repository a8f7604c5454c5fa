//! State-machine tests of the guided protocol, without any GUI: every gate blocks
//! with its reason and lets the step be recorded again.
//!
//! The frames are made by hand from a known geometry (a pivot point, a stylus
//! tip offset, a hinge-like grasp), with a small deterministic noise, so that
//! each figure has a known value to compare with.

// The bench's helpers are test code outside `#[test]` functions: a failed step
// should stop the test where it happened; the frame counts are small and positive;
// the exact comparisons are of values the protocol copies, not computes.
#![allow(
    clippy::unwrap_used,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::float_cmp
)]

use phalanx_core::capture::SessionMeta;
use phalanx_core::math::{Point3, Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Hand, Joint, Segment, StationMap};
use phalanx_session::protocol::{
    Blocked, Gates, LANDMARKS, ModelFailure, Phase, Protocol, Record, RecordingFile, Step,
    StepStatus,
};
use phalanx_testkit::Noise;

const RATE_HZ: f64 = 240.0;

fn meta() -> SessionMeta {
    SessionMeta {
        subject: "T".into(),
        hand: Hand::Right,
        finger: "index".into(),
        rate_hz: RATE_HZ,
        stations: StationMap::standard(),
        created: "2026-12-13T10:00:00Z".into(),
        device: "test".into(),
        device_settings: None,
    }
}

/// The hand at rest: dorsum, proximal, middle and distal receivers along +x,
/// with `sway_mm` of noise on every position; the distal receiver rotated by
/// `flex_rad` about y relative to the dorsum.
struct Hand4 {
    noise: Noise,
    sway_mm: f64,
}

const STYLUS_TIP: Vector3 = Vector3::new(0.0, 0.0, -140.0);
const PIVOT: Point3 = Point3::new(100.0, 200.0, 50.0);

impl Hand4 {
    fn new(sway_mm: f64) -> Self {
        Self {
            noise: Noise::new(0x9e37_79b9_7f4a_7c15),
            sway_mm,
        }
    }

    fn hand_pose(&mut self, seg: Segment, flex_rad: f64) -> Pose {
        let base = match seg {
            Segment::Dorsum => Vector3::new(200.0, 0.0, 30.0),
            Segment::Proximal => Vector3::new(250.0, 0.0, 30.0),
            Segment::Middle => Vector3::new(285.0, 0.0, 28.0),
            Segment::Distal | Segment::Stylus => Vector3::new(310.0, 0.0, 25.0),
        };
        let rot = if seg == Segment::Distal {
            Rotation3::from_scaled_axis(Vector3::y() * flex_rad)
        } else {
            Rotation3::identity()
        };
        let sway = self.noise.vec(self.sway_mm);
        Pose::new(rot, base + sway)
    }

    /// A frame with the hand at `flex_rad` and the stylus at `stylus`.
    fn frame(&mut self, i: u64, flex_rad: f64, stylus: Pose) -> Frame {
        let mut f = Frame::new(i, i as f64 / RATE_HZ);
        for (seg, st) in StationMap::standard().iter() {
            let pose = if seg == Segment::Stylus {
                stylus
            } else {
                self.hand_pose(seg, flex_rad)
            };
            f.insert(st, pose, None);
        }
        f
    }
}

/// A stylus pose whose tip (STYLUS_TIP in its frame) is at `point` plus noise,
/// tilted by `tilt_rad` about a horizontal axis turning with `phase`.
fn stylus_at(
    point: Point3,
    tilt_rad: f64,
    phase: f64,
    noise: &mut Noise,
    tip_noise_mm: f64,
) -> Pose {
    let axis = Vector3::new(phase.cos(), phase.sin(), 0.0);
    let r = Rotation3::from_scaled_axis(axis * tilt_rad);
    let tip_world = point.coords + noise.vec(tip_noise_mm);
    Pose::new(r, tip_world - r * STYLUS_TIP)
}

fn parked() -> Pose {
    Pose::new(Rotation3::identity(), Vector3::new(0.0, 300.0, 0.0))
}

struct Bench {
    protocol: Protocol,
    hand: Hand4,
    stylus_noise: Noise,
    frame: u64,
    records: Vec<Record>,
}

impl Bench {
    fn new(gates: Gates) -> Self {
        Self {
            protocol: Protocol::new(meta(), gates),
            hand: Hand4::new(0.05),
            stylus_noise: Noise::new(12345),
            frame: 1000,
            records: Vec::new(),
        }
    }

    /// A bench around a protocol already under way (a reopened session),
    /// its device counter starting at `frame`.
    fn from_protocol(protocol: Protocol, frame: u64) -> Self {
        Self {
            protocol,
            hand: Hand4::new(0.05),
            stylus_noise: Noise::new(6789),
            frame,
            records: Vec::new(),
        }
    }

    fn feed(&mut self, n: usize, mut make: impl FnMut(&mut Hand4, &mut Noise, u64) -> Frame) {
        for _ in 0..n {
            let f = make(&mut self.hand, &mut self.stylus_noise, self.frame);
            self.frame += 1;
            let out = self.protocol.push(&f);
            self.records.extend(out);
        }
    }

    fn rest(&mut self, n: usize) {
        self.feed(n, |h, _, i| h.frame(i, 0.0, parked()));
    }

    fn pivot(&mut self, n: usize, tip_noise_mm: f64) {
        self.feed(n, |h, noise, i| {
            let phase = i as f64 * 0.02;
            let s = stylus_at(PIVOT, 0.5, phase, noise, tip_noise_mm);
            h.frame(i, 0.0, s)
        });
    }

    fn accept(&mut self) -> Result<(), Blocked> {
        let out = self.protocol.accept()?;
        self.records.extend(out);
        Ok(())
    }

    fn start(&mut self) {
        let out = self.protocol.start().unwrap();
        self.records.extend(out);
    }

    /// The landmark point of a label, in the world (on the hand at rest).
    fn landmark_point(label: &str) -> Point3 {
        match label {
            "tip" => Point3::new(320.0, 0.0, 35.0),
            "dip" => Point3::new(298.0, 0.0, 36.0),
            "pip" => Point3::new(268.0, 0.0, 38.0),
            _ => Point3::new(230.0, 0.0, 40.0),
        }
    }

    fn touch(&mut self, label: &str, tip_noise_mm: f64) {
        let out = self.protocol.capture_landmark(label).unwrap();
        self.records.extend(out);
        let point = Self::landmark_point(label);
        let n = (self.protocol.gates().landmark_duration_s * RATE_HZ).round() as usize;
        self.feed(n, |h, noise, i| {
            let s = stylus_at(point, 0.3, 1.0, noise, tip_noise_mm);
            h.frame(i, 0.0, s)
        });
    }

    /// Grasp cycles: flexion 0 → 70° → 0 over `period_s`.
    fn grasp(&mut self, seconds: f64, period_s: f64) {
        let n = (seconds * RATE_HZ) as usize;
        let mut k = 0u64;
        self.feed(n, |h, _, i| {
            let t = k as f64 / RATE_HZ;
            k += 1;
            let flex =
                70f64.to_radians() * 0.5 * (1.0 - (std::f64::consts::TAU * t / period_s).cos());
            h.frame(i, flex, parked())
        });
    }

    fn through_setup(&mut self) {
        self.rest(240);
        self.accept().unwrap();
    }

    fn through_pivot(&mut self) {
        self.start();
        self.pivot(720, 0.2);
        self.accept().unwrap();
    }

    fn through_reference(&mut self) {
        self.rest(240);
        self.start();
        self.rest(600);
        self.accept().unwrap();
    }

    fn through_landmarks(&mut self) {
        for l in LANDMARKS {
            self.touch(l, 0.1);
        }
        self.accept().unwrap();
    }

    fn frames_of(&self, file: &RecordingFile) -> usize {
        self.records
            .iter()
            .filter(|r| matches!(r, Record::Frame { file: f, .. } if f == file))
            .count()
    }
}

#[test]
fn setup_blocks_until_every_station_is_seen() {
    let mut b = Bench::new(Gates::default());
    assert_eq!(b.accept().unwrap_err(), Blocked::NoFrames);
    // Frames without the stylus: the stylus is named as missing.
    b.feed(240, |h, _, i| {
        let mut f = h.frame(i, 0.0, Pose::identity());
        f.samples.retain(|s| s.station != 5);
        f
    });
    match b.accept().unwrap_err() {
        Blocked::StationsNotSeen { missing, .. } => {
            assert_eq!(missing, vec![(Segment::Stylus, 5)]);
        }
        other => panic!("unexpected {other:?}"),
    }
    assert_eq!(b.protocol.current(), Step::Setup);
    b.rest(10);
    b.accept().unwrap();
    assert_eq!(b.protocol.current(), Step::StylusPivot);
    assert!(matches!(b.records.first(), Some(Record::Meta(_))));
    assert_eq!(b.protocol.status(Step::Setup), StepStatus::Done);
    assert_eq!(
        b.protocol.status(Step::Grasp),
        StepStatus::Waiting("waits for Stylus pivot".into())
    );
}

#[test]
fn setup_blocks_on_an_unmapped_role() {
    let mut b = Bench::new(Gates::default());
    let mut m = meta();
    m.stations = StationMap::standard().without(Segment::Stylus);
    b.protocol.set_meta(m).unwrap();
    b.rest(10);
    assert_eq!(
        b.accept().unwrap_err(),
        Blocked::RoleUnmapped {
            segment: Segment::Stylus
        }
    );
}

#[test]
fn pivot_recovers_the_tip_and_blocks_on_high_rms_until_redone() {
    let mut b = Bench::new(Gates::default());
    b.through_setup();
    assert_eq!(
        b.accept().unwrap_err(),
        Blocked::NothingRecorded {
            step: Step::StylusPivot
        }
    );
    // A wobbly tip: uniform noise of ±3 mm per axis has σ = √3 mm per axis, so
    // |r| RMS ≈ 3 mm before the fit absorbs a little of it: far above the 1 mm gate.
    b.start();
    b.pivot(720, 3.0);
    let q = b.protocol.quality().unwrap();
    assert!(!q.passes(), "{q:?}");
    match b.accept().unwrap_err() {
        Blocked::PivotRms { rms_mm, limit_mm } => {
            assert!(rms_mm > 2.5 && rms_mm < 3.1, "rms {rms_mm}");
            assert_eq!(limit_mm, 1.0);
        }
        other => panic!("unexpected {other:?}"),
    }
    assert_eq!(b.protocol.current(), Step::StylusPivot);
    // Record again with a steady tip (±0.2 mm per axis: 0.2 mm RMS).
    b.start();
    b.pivot(720, 0.2);
    let sol = b.protocol.pivot().unwrap();
    assert!(sol.rms_mm < 0.25, "rms {}", sol.rms_mm);
    // The tip offset and the pivot are known to well within the noise.
    assert!((sol.tip_in_sensor_mm - STYLUS_TIP).norm() < 0.2);
    assert!((sol.pivot_mm - PIVOT).norm() < 0.2);
    b.accept().unwrap();
    assert_eq!(b.protocol.current(), Step::Reference);
    // The file was restarted for the second recording: Begin twice, Finish once,
    // and the finished file holds only the second recording.
    let begins = b
        .records
        .iter()
        .filter(|r| **r == Record::Begin(RecordingFile::StylusPivot))
        .count();
    assert_eq!(begins, 2);
    let last_begin = b
        .records
        .iter()
        .rposition(|r| *r == Record::Begin(RecordingFile::StylusPivot))
        .unwrap();
    let after: Vec<_> = b.records[last_begin..]
        .iter()
        .filter_map(|r| match r {
            Record::Frame {
                file: RecordingFile::StylusPivot,
                frame,
                ..
            } => Some(frame.t_s),
            _ => None,
        })
        .collect();
    assert_eq!(after.len(), 720);
    assert_eq!(after[0], 0.0, "t_s restarts at the file's first frame");
    assert_eq!(
        b.records.last(),
        Some(&Record::Finish(RecordingFile::StylusPivot))
    );
}

#[test]
fn pivot_blocks_without_swing_and_with_too_few_frames() {
    let mut b = Bench::new(Gates::default());
    b.through_setup();
    b.start();
    b.pivot(100, 0.1);
    assert!(matches!(
        b.accept().unwrap_err(),
        Blocked::TooFewFrames {
            got: 100,
            needed: 480
        }
    ));
    // The stylus held at one orientation: no swing, no pivot.
    b.start();
    b.feed(600, |h, noise, i| {
        let s = stylus_at(PIVOT, 0.3, 0.0, noise, 0.05);
        h.frame(i, 0.0, s)
    });
    assert!(matches!(
        b.accept().unwrap_err(),
        Blocked::TooLittleSwing { .. }
    ));
    assert_eq!(b.protocol.current(), Step::StylusPivot);
}

#[test]
fn reference_blocks_while_the_hand_moves_and_passes_when_still() {
    let mut b = Bench::new(Gates::default());
    b.through_setup();
    b.through_pivot();
    assert_eq!(b.protocol.current(), Step::Reference);
    // The hand drifts 10 mm along x over the two seconds: RMS 10/√12 ≈ 2.9 mm.
    b.start();
    let mut k = 0.0;
    b.feed(480, |h, _, i| {
        let mut f = h.frame(i, 0.0, parked());
        for s in &mut f.samples {
            if s.station != 5 {
                s.pose.translation.x += k;
            }
        }
        k += 10.0 / 480.0;
        f
    });
    assert_eq!(
        b.protocol.phase(),
        Phase::Recorded,
        "stops itself after 2 s"
    );
    match b.accept().unwrap_err() {
        Blocked::HandMoving {
            stillness_mm,
            limit_mm,
        } => {
            assert!(
                (stillness_mm - 10.0 / 12f64.sqrt()).abs() < 0.2,
                "{stillness_mm}"
            );
            assert_eq!(limit_mm, 1.0);
        }
        other => panic!("unexpected {other:?}"),
    }
    // Still: ±0.05 mm uniform noise per axis is 0.05 mm RMS.
    b.start();
    b.rest(600);
    assert_eq!(b.frames_of(&RecordingFile::Reference), 480 + 480);
    let q = b.protocol.quality().unwrap();
    assert!(q.value < 0.1 && q.passes(), "{q:?}");
    b.accept().unwrap();
    assert_eq!(b.protocol.current(), Step::Landmarks);
}

#[test]
fn landmarks_block_until_all_four_are_captured_and_repeatable() {
    let mut b = Bench::new(Gates::default());
    b.through_setup();
    b.through_pivot();
    b.through_reference();
    b.touch("tip", 0.1);
    b.touch("dip", 0.1);
    assert_eq!(
        b.accept().unwrap_err(),
        Blocked::LandmarkMissing {
            labels: vec![Joint::Pip, Joint::Mp]
        }
    );
    assert_eq!(b.protocol.next_landmark(), Some("pip"));
    b.touch("pip", 0.1);
    // The stylus slides around on mp: ±4 mm uniform per axis.
    b.touch("mp", 4.0);
    match b.accept().unwrap_err() {
        Blocked::LandmarkRepeatability { label, .. } => assert_eq!(label, Joint::Mp),
        other => panic!("unexpected {other:?}"),
    }
    // Capture mp again, steadily: the file restarts with the other labels replayed.
    let before = b.records.len();
    b.touch("mp", 0.1);
    assert_eq!(b.records[before], Record::Begin(RecordingFile::Landmarks));
    let statuses = b.protocol.landmark_statuses();
    for s in &statuses {
        assert_eq!(s.frames, 120, "{s:?}");
        assert!(s.repeatability_mm.unwrap() < 0.3, "{s:?}");
        let err = (s.world_mm.unwrap() - Bench::landmark_point(s.label)).norm();
        assert!(err < 0.3, "{} off by {err}", s.label);
    }
    b.accept().unwrap();
    assert_eq!(b.protocol.current(), Step::Grasp);
    // The finished file holds each label once: 4 × 120 rows after the last Begin.
    let last_begin = b
        .records
        .iter()
        .rposition(|r| *r == Record::Begin(RecordingFile::Landmarks))
        .unwrap();
    let mut labels: Vec<String> = b.records[last_begin..]
        .iter()
        .filter_map(|r| match r {
            Record::Frame {
                file: RecordingFile::Landmarks,
                label,
                ..
            } => label.clone(),
            _ => None,
        })
        .collect();
    assert_eq!(labels.len(), 480);
    labels.dedup();
    assert_eq!(labels, vec!["tip", "dip", "pip", "mp"]);
}

#[test]
fn grasp_counts_ten_cycles_stops_itself_and_blocks_below_ten() {
    let mut b = Bench::new(Gates::default());
    b.through_setup();
    b.through_pivot();
    b.through_reference();
    b.through_landmarks();
    // Six cycles, then Stop.
    b.start();
    b.grasp(12.2, 2.0);
    assert_eq!(b.protocol.cycles(), 6);
    assert!(b.protocol.metronome().is_some());
    b.protocol.stop();
    assert_eq!(
        b.accept().unwrap_err(),
        Blocked::TooFewCycles {
            cycles: 6,
            needed: 10
        }
    );
    // Again: the recording stops by itself at the tenth cycle.
    b.start();
    b.grasp(30.0, 2.0);
    assert_eq!(b.protocol.cycles(), 10);
    assert_eq!(b.protocol.phase(), Phase::Recorded);
    let frames = b.protocol.capture().grasp.len();
    // A cycle completes when the flexion falls back below 30 % of its range
    // (cos φ > 0.4, 0.18 of a period before its end): the tenth at 19.6 s, and
    // the recording runs on for the 1-s tail while the finger opens fully.
    assert!(frames > 20 * 240 && frames < 21 * 240, "{frames}");
    b.accept().unwrap();
    assert_eq!(b.protocol.current(), Step::Model);
}

#[test]
fn model_gate_and_redo() {
    let mut b = Bench::new(Gates::default());
    b.through_setup();
    b.through_pivot();
    b.through_reference();
    b.through_landmarks();
    b.start();
    b.grasp(22.0, 2.0);
    b.accept().unwrap();
    assert_eq!(b.accept().unwrap_err(), Blocked::NoModel);
    let capture = b.protocol.capture();
    assert_eq!(capture.landmarks.len(), 4);
    assert_eq!(capture.reference.len(), 480);
    b.protocol
        .set_model(Err(ModelFailure::Worker("too little motion".into())))
        .unwrap();
    assert!(matches!(
        b.accept().unwrap_err(),
        Blocked::ModelFailed { .. }
    ));
    // Redo the grasp: the model is dropped and the grasp becomes current.
    b.protocol.redo(Step::Grasp).unwrap();
    assert_eq!(b.protocol.current(), Step::Grasp);
    assert!(b.protocol.model().is_none());
    assert_eq!(
        b.protocol.status(Step::Model),
        StepStatus::Waiting("waits for Grasp".into())
    );
    // A step whose predecessors are not done cannot be redone.
    assert_eq!(
        b.protocol.redo(Step::Trials).unwrap_err(),
        Blocked::Waiting {
            step: Step::Trials,
            waits_for: Step::Grasp
        }
    );
}

#[test]
fn redo_of_an_earlier_step_returns_to_the_first_undone_step() {
    let mut b = Bench::new(Gates::default());
    b.through_setup();
    b.through_pivot();
    b.through_reference();
    b.protocol.redo(Step::StylusPivot).unwrap();
    assert_eq!(b.protocol.current(), Step::StylusPivot);
    assert_eq!(b.protocol.status(Step::Reference), StepStatus::Done);
    b.through_pivot();
    // The reference posture is still done: the landmarks come next.
    assert_eq!(b.protocol.current(), Step::Landmarks);
}

#[test]
fn actions_of_other_steps_are_refused() {
    let mut b = Bench::new(Gates::default());
    assert!(matches!(
        b.protocol.capture_landmark("tip").unwrap_err(),
        Blocked::NotCurrent { .. }
    ));
    assert!(b.protocol.start().is_err());
    b.through_setup();
    b.through_pivot();
    b.through_reference();
    assert_eq!(
        b.protocol.capture_landmark("nail").unwrap_err(),
        Blocked::UnknownLandmark {
            label: "nail".into()
        }
    );
    // The typed entry point and the label one capture the same landmark.
    assert!(
        b.protocol.capture_joint(Joint::Tip).unwrap()[0] == Record::Begin(RecordingFile::Landmarks)
    );
    assert_eq!(b.protocol.capturing_landmark(), Some("tip"));
    assert_eq!(
        b.protocol.capture_landmark("dip").unwrap_err(),
        Blocked::StillRecording {
            step: Step::Landmarks
        }
    );
}

#[test]
fn every_landmark_has_its_own_description() {
    use phalanx_session::protocol::{LANDMARK_JOINTS, describe_landmark, landmark_description};
    let texts: Vec<&str> = LANDMARK_JOINTS.into_iter().map(describe_landmark).collect();
    for (i, (joint, label)) in LANDMARK_JOINTS.into_iter().zip(LANDMARKS).enumerate() {
        assert_eq!(landmark_description(label), describe_landmark(joint));
        assert!(!texts[..i].contains(&texts[i]), "{joint}: {}", texts[i]);
    }
    // A label that is not a joint's is not given one of theirs.
    assert!(!texts.contains(&landmark_description("nail")));
}

// ---------------------------------------------------------------------------
// Reopening a session folder (FORMATS.md, the `.partial` rule: it resumes
// where it stopped): the records written to a real folder, read back with the
// session readers, the protocol resumed from them.

mod resume {
    use super::*;
    use phalanx_session::protocol::resume::{Source, reopen};
    use phalanx_session::protocol::{FolderWriter, Quality};
    use phalanx_session::{RecordingWriter, partial_path};
    use std::path::Path;

    /// Applies records to a session folder; the writer is returned so that a
    /// test decides whether it ends cleanly or is dropped like a crash.
    fn write(dir: &Path, records: &[Record]) -> FolderWriter {
        let mut w = FolderWriter::new(dir);
        for r in records {
            w.apply(r).unwrap();
        }
        w
    }

    fn close(a: Option<Quality>, b: Option<Quality>, tol: f64) {
        let (a, b) = (a.unwrap(), b.unwrap());
        assert_eq!(a.name, b.name);
        assert!((a.value - b.value).abs() <= tol, "{a:?} vs {b:?}");
    }

    fn grasp_bench() -> Bench {
        let mut b = Bench::new(Gates::default());
        b.through_setup();
        b.through_pivot();
        b.through_reference();
        b.through_landmarks();
        b
    }

    #[test]
    fn no_session_json_is_a_new_session() {
        let dir = tempfile::tempdir().unwrap();
        assert!(reopen(dir.path(), Gates::default()).unwrap().is_none());
    }

    /// After each accepted step, the folder on disk resumes at the next step,
    /// with every step before it done and its figure recomputed from the files
    /// equal to the live one (the files carry 6 decimals: 1e-3 mm covers it).
    #[test]
    fn resumes_after_each_step_with_its_figures_recomputed() {
        let mut b = Bench::new(Gates::default());
        let mut cuts = Vec::new();
        b.through_setup();
        cuts.push((b.records.len(), Step::StylusPivot, b.protocol.clone()));
        b.through_pivot();
        cuts.push((b.records.len(), Step::Reference, b.protocol.clone()));
        b.through_reference();
        cuts.push((b.records.len(), Step::Landmarks, b.protocol.clone()));
        b.through_landmarks();
        cuts.push((b.records.len(), Step::Grasp, b.protocol.clone()));
        b.start();
        b.grasp(22.0, 2.0);
        b.accept().unwrap();
        cuts.push((b.records.len(), Step::Model, b.protocol.clone()));

        for (n, expected, live) in cuts {
            let dir = tempfile::tempdir().unwrap();
            drop(write(dir.path(), &b.records[..n]));
            let r = reopen(dir.path(), Gates::default()).unwrap().unwrap();
            assert!(r.records.is_empty(), "nothing partial to rewrite");
            let p = &r.protocol;
            assert_eq!(p.current(), expected, "{}", r.summary());
            assert_eq!(p.phase(), Phase::Idle);
            for step in Step::ALL {
                let before = step < expected;
                assert_eq!(p.is_done(step), before, "{step} after {expected}");
                assert_eq!(r.step(step).unwrap().done, before);
                assert!(r.step(step).unwrap().blocked.is_none());
            }
            assert!(r.summary().contains(&format!("resumes at {expected}")));
            for step in [
                Step::StylusPivot,
                Step::Reference,
                Step::Landmarks,
                Step::Grasp,
            ] {
                if step < expected {
                    close(r.step(step).unwrap().quality, live.step_quality(step), 1e-3);
                    assert_eq!(r.step(step).unwrap().source, Source::Finished);
                }
            }
            if expected > Step::StylusPivot {
                let (a, b) = (p.pivot().unwrap(), live.pivot().unwrap());
                assert!((a.tip_in_sensor_mm - b.tip_in_sensor_mm).norm() < 1e-3);
            }
            if expected == Step::Model {
                assert_eq!(p.cycles(), 10);
                assert_eq!(p.capture().grasp.len(), live.capture().grasp.len());
                // The model step waits for a build, as before the interruption.
                assert_eq!(p.clone().accept().unwrap_err(), Blocked::NoModel);
            }
        }
    }

    /// Killed mid-grasp: the partial grasp comes back as a recording waiting to
    /// be accepted, every frame written; a line the kill cut is dropped and the
    /// file is rewritten cleanly; the gate refuses it (too few cycles) and the
    /// grasp can be redone and finished into place.
    #[test]
    fn a_partial_grasp_is_recovered_and_can_be_redone() {
        let mut b = grasp_bench();
        b.start();
        b.grasp(7.0, 2.0);
        let live_cycles = b.protocol.cycles();
        let dir = tempfile::tempdir().unwrap();
        drop(write(dir.path(), &b.records));
        let partial = partial_path(&dir.path().join("grasp.csv"));
        // The kill cut the last row in the middle.
        let mut bytes = std::fs::read(&partial).unwrap();
        bytes.extend_from_slice(b"1681,7.0041,3,251.3");
        std::fs::write(&partial, bytes).unwrap();

        let r = reopen(dir.path(), Gates::default()).unwrap().unwrap();
        let mut p = r.protocol.clone();
        assert_eq!(p.current(), Step::Grasp, "{}", r.summary());
        assert_eq!(p.phase(), Phase::Recorded);
        let g = r.step(Step::Grasp).unwrap();
        assert_eq!(g.source, Source::Partial { frames: 7 * 240 });
        assert!(!g.done);
        assert_eq!(
            g.blocked,
            Some(Blocked::TooFewCycles {
                cycles: live_cycles,
                needed: 10
            })
        );
        assert!(
            r.warnings
                .iter()
                .any(|w| matches!(w, phalanx_session::Warning::DroppedCutLine { .. }))
        );
        assert_eq!(p.cycles(), live_cycles);
        // The records rewrite the partial without the cut line.
        assert_eq!(r.records[0], Record::Begin(RecordingFile::Grasp));
        assert_eq!(r.records.len(), 1 + 7 * 240);
        let mut w = write(dir.path(), &r.records);
        let (frames, warnings) = phalanx_session::read_partial_recording(&partial, None).unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        let numbers = |fs: &[Frame]| fs.iter().map(|f| f.frame).collect::<Vec<_>>();
        assert_eq!(numbers(&frames), numbers(&b.protocol.capture().grasp));
        // Next refuses; Start records again, ten cycles finish it into place.
        assert!(matches!(
            p.accept().unwrap_err(),
            Blocked::TooFewCycles { .. }
        ));
        let mut b2 = Bench::from_protocol(p, 50_000);
        b2.start();
        b2.grasp(22.0, 2.0);
        b2.accept().unwrap();
        for rec in &b2.records {
            w.apply(rec).unwrap();
        }
        assert_eq!(b2.protocol.current(), Step::Model);
        let (capture, warnings) = phalanx_session::read_capture(dir.path()).unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(capture.grasp.len(), b2.protocol.capture().grasp.len());
        assert!(!partial.exists());
    }

    /// A pivot recorded but not accepted when the session stopped: its data is
    /// back, its gate passes on Next and the file is finished into place.
    #[test]
    fn a_partial_pivot_passes_its_gate_on_next() {
        let mut b = Bench::new(Gates::default());
        b.through_setup();
        b.start();
        b.pivot(720, 0.2);
        let live_rms = b.protocol.pivot().unwrap().rms_mm;
        let dir = tempfile::tempdir().unwrap();
        drop(write(dir.path(), &b.records));
        let r = reopen(dir.path(), Gates::default()).unwrap().unwrap();
        let mut p = r.protocol;
        assert_eq!(p.current(), Step::StylusPivot);
        assert_eq!(p.phase(), Phase::Recorded);
        assert!((p.quality().unwrap().value - live_rms).abs() < 1e-3);
        let mut w = write(dir.path(), &r.records);
        for rec in p.accept().unwrap() {
            w.apply(&rec).unwrap();
        }
        assert_eq!(p.current(), Step::Reference);
        assert!(dir.path().join("stylus_pivot.csv").is_file());
        assert!(!partial_path(&dir.path().join("stylus_pivot.csv")).exists());
    }

    /// Gates tightened since the recording: the step is not done on reopening,
    /// with the gate's reason, and can be redone.
    #[test]
    fn a_file_that_no_longer_passes_its_gate_blocks_with_the_reason() {
        let mut b = Bench::new(Gates::default());
        b.through_setup();
        b.through_pivot();
        b.through_reference();
        let dir = tempfile::tempdir().unwrap();
        drop(write(dir.path(), &b.records));
        let strict = Gates {
            still_rms_mm: 0.01,
            ..Gates::default()
        };
        let r = reopen(dir.path(), strict).unwrap().unwrap();
        let mut p = r.protocol.clone();
        assert_eq!(p.current(), Step::Reference);
        assert!(p.is_done(Step::StylusPivot));
        assert_eq!(p.phase(), Phase::Recorded);
        let reason = r.step(Step::Reference).unwrap().blocked.clone().unwrap();
        assert!(matches!(reason, Blocked::HandMoving { limit_mm, .. } if limit_mm == 0.01));
        assert!(matches!(
            p.accept().unwrap_err(),
            Blocked::HandMoving { .. }
        ));
        assert_eq!(
            p.start().unwrap(),
            vec![Record::Begin(RecordingFile::Reference)]
        );
    }

    /// Stopped after two landmarks: they are back with their spread; the next
    /// landmarks come from a device whose counter restarted at 0, and the file
    /// still runs on (frame numbers and time never go back) and reads back.
    #[test]
    fn partial_landmarks_resume_at_the_next_label_and_the_file_runs_on() {
        let mut b = Bench::new(Gates::default());
        b.through_setup();
        b.through_pivot();
        b.through_reference();
        b.touch("tip", 0.1);
        b.touch("dip", 0.1);
        let dir = tempfile::tempdir().unwrap();
        drop(write(dir.path(), &b.records));
        let r = reopen(dir.path(), Gates::default()).unwrap().unwrap();
        assert_eq!(r.protocol.current(), Step::Landmarks);
        assert_eq!(r.protocol.next_landmark(), Some("pip"));
        let statuses = r.protocol.landmark_statuses();
        assert!(statuses[0].repeatability_mm.unwrap() < 0.3);
        assert!(statuses[1].repeatability_mm.unwrap() < 0.3);
        let mut w = write(dir.path(), &r.records);
        let mut b2 = Bench::from_protocol(r.protocol, 0);
        b2.touch("pip", 0.1);
        b2.touch("mp", 0.1);
        b2.accept().unwrap();
        assert_eq!(b2.protocol.current(), Step::Grasp);
        for rec in &b2.records {
            w.apply(rec).unwrap();
        }
        let (landmarks, _) =
            phalanx_session::read_landmarks(&dir.path().join("landmarks.csv"), None).unwrap();
        let labels: Vec<&str> = landmarks.iter().map(|l| l.label.as_str()).collect();
        assert_eq!(labels, ["tip", "dip", "pip", "mp"]);
        assert!(landmarks.iter().all(|l| l.frames.len() == 120));
        // Resumed again from the finished file, every label is as captured.
        let r2 = reopen(dir.path(), Gates::default()).unwrap().unwrap();
        assert_eq!(r2.protocol.current(), Step::Grasp);
        for s in r2.protocol.landmark_statuses() {
            let err = (s.world_mm.unwrap() - Bench::landmark_point(s.label)).norm();
            assert!(err < 0.3, "{} off by {err}", s.label);
        }
    }

    /// An unfinished trial is complete up to where it stopped: it is recovered
    /// into place, and the next trial takes a free name.
    #[test]
    fn an_unfinished_trial_is_recovered_and_the_next_name_is_free() {
        let mut b = grasp_bench();
        b.start();
        b.grasp(22.0, 2.0);
        b.accept().unwrap();
        let dir = tempfile::tempdir().unwrap();
        drop(write(dir.path(), &b.records));
        std::fs::create_dir_all(dir.path().join("trials")).unwrap();
        let mut trial =
            RecordingWriter::create(&dir.path().join("trials/two_receiver.csv")).unwrap();
        for f in b.protocol.capture().grasp.iter().take(100) {
            trial.write_frame(f).unwrap();
        }
        drop(trial);
        let r = reopen(dir.path(), Gates::default()).unwrap().unwrap();
        assert_eq!(r.protocol.trials(), ["two_receiver"]);
        assert_eq!(r.protocol.next_trial_name(), "two_receiver_2");
        assert!(
            r.notes
                .iter()
                .any(|n| n.contains("trial two_receiver recovered: 100 frames"))
        );
        let (capture, warnings) = phalanx_session::read_capture(dir.path()).unwrap();
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(capture.trials[0].frames.len(), 100);
    }

    /// A reopened session's done steps can be redone, as in a live one.
    #[test]
    fn a_resumed_step_can_be_redone() {
        let mut b = grasp_bench();
        b.start();
        b.grasp(22.0, 2.0);
        b.accept().unwrap();
        let dir = tempfile::tempdir().unwrap();
        drop(write(dir.path(), &b.records));
        let mut p = reopen(dir.path(), Gates::default())
            .unwrap()
            .unwrap()
            .protocol;
        assert_eq!(p.current(), Step::Model);
        p.redo(Step::Reference).unwrap();
        assert_eq!(p.current(), Step::Reference);
        assert!(p.is_done(Step::Landmarks) && p.is_done(Step::Grasp));
        assert_eq!(p.phase(), Phase::Idle);
    }
}

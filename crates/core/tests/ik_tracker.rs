//! The tracker: frames without the dorsum or distal receiver are skipped and
//! counted; a fingertip receiver slipping on the nail shows as a residual jump.
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

#[path = "ik_support/chain.rs"]
mod chain;

use chain::{Chain, grasp, two_receiver_frames};
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::tracker::{FrameOutcome, Tracker};
use phalanx_core::math::{Rotation3, Vector3};
use phalanx_core::model::AxesKind;
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Hand, Segment};

#[test]
fn frames_missing_a_receiver_are_skipped_and_counted_never_guessed() {
    let chain = Chain::new(Hand::Right, 6.0, 6.0);
    let model = chain.model(AxesKind::User);
    let mut frames = two_receiver_frames(&chain, &grasp(120, 1.0, 0.0, 3.0), 0.0, 0.0, 1);
    for (i, f) in frames.iter_mut().enumerate() {
        if i % 10 == 3 {
            f.samples.retain(|s| s.station != 4);
        } else if i % 10 == 7 {
            f.samples.retain(|s| s.station != 1);
        } else if i == 55 {
            f.samples.clear();
        }
    }
    for method in IkMethod::ALL {
        let mut tracker = Tracker::new(&model, method).unwrap();
        let mut written = Vec::new();
        for f in &frames {
            match tracker.feed(f) {
                FrameOutcome::Tracked(t) => written.push(t.frame),
                FrameOutcome::Skipped { frame, missing } => {
                    let expected = if frame % 10 == 3 {
                        Segment::Distal
                    } else {
                        Segment::Dorsum
                    };
                    assert_eq!(missing, expected, "frame {frame}");
                }
                FrameOutcome::Failed { frame, error } => panic!("frame {frame}: {error}"),
            }
        }
        let stats = tracker.stats();
        assert_eq!(stats.frames, 120);
        assert_eq!(stats.missing_distal, 12);
        assert_eq!(stats.missing_dorsum, 13);
        assert_eq!(stats.tracked, 95);
        assert_eq!(written.len(), 95);
        assert!(
            written
                .iter()
                .all(|f| f % 10 != 3 && f % 10 != 7 && *f != 55)
        );
    }
}

#[test]
fn a_fingertip_receiver_slipping_on_the_nail_shows_as_a_residual_jump() {
    let chain = Chain::new(Hand::Right, 8.0, 8.0);
    let model = chain.model(AxesKind::User);
    let n = 960;
    let slip_at = 480;
    // Liberty-like noise: 0.1 mm and 0.1° per receiver.
    let mut frames = two_receiver_frames(&chain, &grasp(n, 2.0, 0.5, 4.0), 0.1, 0.1, 7);
    // The receiver slides 2 mm along the nail towards the tip and turns 5° on it.
    let distal_ref = chain.receivers[3];
    let along_nail = distal_ref
        .inverse_transform_vector(&(chain.reference.tip - chain.reference.dip))
        .normalize();
    let normal = distal_ref.inverse_transform_vector(&Vector3::z());
    let slip = Pose::new(Rotation3::new(normal * 5f64.to_radians()), along_nail * 2.0);
    for f in &mut frames[slip_at..] {
        let pose = *f.pose(4).unwrap();
        f.insert(4, pose * slip, None);
    }
    let mut tracker = Tracker::new(&model, IkMethod::UserAxis).unwrap();
    let tracked = tracker.track(&frames);
    assert_eq!(tracked.len(), n);
    let (before, after) = tracked.split_at(slip_at);
    let suspect = |t: &[phalanx_core::kinematics::tracker::TrackedFrame]| {
        t.iter().filter(|t| t.quality.suspect).count() as f64 / t.len() as f64
    };
    let median = |t: &[phalanx_core::kinematics::tracker::TrackedFrame]| {
        let mut r: Vec<f64> = t.iter().map(|t| t.quality.residual_mm).collect();
        r.sort_by(f64::total_cmp);
        r[r.len() / 2]
    };
    println!(
        "residual median before {:.3} mm, after {:.3} mm; suspect before {:.3}, after {:.3}",
        median(before),
        median(after),
        suspect(before),
        suspect(after)
    );
    assert!(
        before.iter().all(|t| t.quality.alarm_since_frame.is_none()),
        "false alarm"
    );
    assert!(
        suspect(before) < 0.01,
        "false alarms before the slip: {}",
        suspect(before)
    );
    // The slip happens with the finger open, where the chain cannot absorb it.
    let raised = after
        .iter()
        .position(|t| t.quality.alarm_since_frame.is_some())
        .unwrap();
    assert!(raised < 24, "alarm raised {raised} frames after the slip");
    assert!(
        after[raised..]
            .iter()
            .all(|t| t.quality.alarm_since_frame.is_some())
    );
    assert!(median(after) > 3.0 * median(before));
    assert_eq!(tracker.stats().under_alarm, n - slip_at - raised);
}

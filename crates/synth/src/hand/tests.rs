// Frame phases to small whole indices.
#![allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]

use super::*;
use crate::Realism;
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::Hand;

/// A short session at 30 Hz: enough frames to test, quick to make.
fn quick(config: SimConfig) -> SimConfig {
    SimConfig {
        rate_hz: 30.0,
        grasp_cycles: 3,
        pivot_s: 2.0,
        reference_s: 1.0,
        landmark_s: 0.5,
        two_receiver_s: 4.0,
        created: "2026-12-20T10:00:00Z".to_owned(),
        ..config
    }
}

fn pose_of(frame: &Frame, station: Station) -> Option<Pose> {
    frame
        .samples
        .iter()
        .find(|s| s.station == station)
        .map(|s| s.pose)
}

fn point(r: &HandTruthRecording, frame: u64, digit: Digit, joint: Joint) -> Point3 {
    r.joints
        .iter()
        .find(|j| j.frame == frame && j.digit == digit && j.joint == joint)
        .map(|j| j.position)
        .unwrap()
}

#[test]
fn nine_stations_for_the_whole_hand_and_passes_share_the_staying_ones() {
    let layout = HandLayout::for_digits(&Digit::ALL);
    assert_eq!(layout.all(), (1..=9).collect::<Vec<_>>());
    let s = simulate_hand(
        &HandSubject::random("G", 3),
        &quick(SimConfig::noiseless()),
        &Digit::ALL,
    );
    let c = &s.capture;
    assert_eq!(c.meta.digits, Digit::ALL.to_vec());
    for pass in &c.passes {
        let m = &pass.capture.meta;
        assert_eq!(m.finger, pass.digit.name());
        assert_eq!(
            m.stations.station(Segment::Dorsum),
            Some(c.meta.stations.dorsum)
        );
        assert_eq!(
            m.stations.station(Segment::Distal),
            c.meta.stations.distal_of(pass.digit)
        );
        assert_eq!(pass.capture.landmarks.len(), 4);
        assert_eq!(pass.capture.landmarks[3].label, pass.digit.joint_names()[0]);
    }
    // The dorsum receiver never moves on the hand: at every pass's reference
    // posture it reads the same pose (noiseless, no drift).
    let dorsum = |k: usize| pose_of(&c.passes[k].capture.reference[0], 1).unwrap();
    for k in 1..5 {
        assert!((dorsum(k).translation - dorsum(0).translation).norm() < 1e-9);
    }
    let six = c.trial(SIX_RECEIVER_TRIAL).unwrap();
    assert!(six.frames.iter().all(|f| f.samples.len() == 6));
    assert!(c.trial(PINCH_TRIAL).is_some());
}

#[test]
fn bones_keep_their_lengths_in_every_recording() {
    let s = simulate_hand(
        &HandSubject::random("G", 4).realistic(),
        &quick(Realism::Thesis.config(SimConfig::default())),
        &Digit::ALL,
    );
    for r in &s.truth_joints {
        for d in &s.truth.digits {
            let l = d.lengths_mm;
            let frames: Vec<u64> = r
                .joints
                .iter()
                .filter(|j| j.digit == d.digit)
                .map(|j| j.frame)
                .collect();
            for &f in frames.iter().step_by(37) {
                let p = |j| point(r, f, d.digit, j);
                // Rigid bones turning about fixed centres: exact to rounding. The
                // thumb's `cmc` is the common perpendicular's midpoint, which the
                // abduction turn carries by at most the perpendicular's length.
                let slack = if d.digit.is_thumb() {
                    d.cmc.unwrap().separation_mm()
                } else {
                    1e-9
                };
                assert!(((p(Joint::Mp) - p(Joint::Pip)).norm() - l.proximal).abs() <= slack);
                assert!(((p(Joint::Pip) - p(Joint::Dip)).norm() - l.middle).abs() < 1e-9);
                assert!(((p(Joint::Dip) - p(Joint::Tip)).norm() - l.distal).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn the_thumb_tip_reaches_every_fingertip() {
    for seed in 0..12 {
        let live = HandLive::new(
            HandSubject::random("t", seed),
            &SimConfig::noiseless(),
            &[1],
        );
        for (d, gap) in live.opposition_gaps_mm() {
            assert!(gap < 0.1, "seed {seed} {d}: {gap} mm");
        }
    }
    // In the pinch trial, at the end of each hold the two tips touch.
    let s = simulate_hand(
        &HandSubject::random("G", 5),
        &quick(SimConfig::noiseless()),
        &[Digit::Thumb, Digit::Index, Digit::Middle],
    );
    let pinch = s
        .truth_joints
        .iter()
        .find(|r| r.name == PINCH_TRIAL)
        .unwrap();
    let t_of = |frame: u64| pinch.joints.iter().find(|j| j.frame == frame).unwrap().t_s;
    let first = pinch.joints[0].frame;
    let mut touched = 0;
    for j in pinch
        .joints
        .iter()
        .filter(|j| j.digit == Digit::Thumb && j.joint == Joint::Tip)
    {
        // Each hold ends REACH_S after its move began; the file starts TRANSITION_S in.
        let since = t_of(j.frame) + TRANSITION_S;
        let within = since - (since / REACH_S).floor() * REACH_S;
        if within > 2.0 && within < 2.4 {
            let k = (since / REACH_S).floor() as usize % 2;
            let finger = [Digit::Index, Digit::Middle][k];
            let gap = (j.position - point(pinch, j.frame, finger, Joint::Tip)).norm();
            assert!(gap < 0.1, "{finger} at {since}: {gap}");
            touched += 1;
        }
    }
    assert!(touched > 10 && first > 0);
}

#[test]
fn the_thumb_circles_five_times_each_way_about_its_cmc() {
    let s = simulate_hand(
        &HandSubject::random("G", 6),
        &quick(SimConfig::noiseless()),
        &[Digit::Thumb],
    );
    let circles = s
        .truth_joints
        .iter()
        .find(|r| r.name == CIRCUMDUCTION)
        .unwrap();
    // The metacarpal's direction (cmc → mp) winds about its mean: its turning
    // angle, accumulated.
    let mut frames: Vec<u64> = circles.joints.iter().map(|j| j.frame).collect();
    frames.dedup();
    let dirs: Vec<Vector3> = frames
        .iter()
        .map(|&f| {
            (point(circles, f, Digit::Thumb, Joint::Pip)
                - point(circles, f, Digit::Thumb, Joint::Mp))
            .normalize()
        })
        .collect();
    let mean = (dirs.iter().sum::<Vector3>() / dirs.len() as f64).normalize();
    let e1 = mean.cross(&Vector3::x()).normalize();
    let e2 = mean.cross(&e1);
    let angle = |v: &Vector3| v.dot(&e2).atan2(v.dot(&e1));
    let (mut total, mut peak) = (0.0f64, 0.0f64);
    for w in dirs.windows(2) {
        let mut da = angle(&w[1]) - angle(&w[0]);
        da = (da + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        total += da;
        peak = peak.max(total.abs());
    }
    let turns = peak / std::f64::consts::TAU;
    // Five circles one way (the first half second is the settling transition, not
    // recorded), then five back to where it started.
    assert!((4.6..=5.2).contains(&turns), "{turns}");
    assert!(total.abs() / std::f64::consts::TAU < 0.4, "{total}");
}

#[test]
fn a_left_hand_is_the_mirror_image_of_the_right() {
    let hand = HandSubject::random("G", 7);
    let right = simulate_hand(&hand, &quick(SimConfig::noiseless()), &Digit::ALL);
    let left = simulate_hand(
        &hand,
        &quick(SimConfig {
            hand: Hand::Left,
            ..SimConfig::noiseless()
        }),
        &Digit::ALL,
    );
    // Handedness: with the digits pointing away and the dorsum up, a right hand's
    // thumb lies on one side of the index, a left hand's on the other.
    let side = |t: &HandTruth| {
        let r = &t.digits;
        let along = (r[1].reference.tip - r[1].reference.mp).normalize();
        let across = r[1].reference.mp - r[4].reference.mp;
        let across = across - along * along.dot(&across);
        (r[0].reference.mp - r[1].reference.mp).dot(&across)
    };
    // The thumb's CMC lies radial of the index in either hand.
    assert!(side(&right.truth) > 0.0 && side(&left.truth) > 0.0);
    let handed = |t: &HandTruth| {
        let r = &t.digits;
        let across = r[1].reference.mp - r[4].reference.mp;
        let along = r[1].reference.tip - r[1].reference.mp;
        along.cross(&across).z
    };
    assert!(handed(&right.truth) * handed(&left.truth) < 0.0);
    // Every digit's flexion axis is still positive into flexion: flexing the index
    // moves its tip palmar, i.e. along −(dorsal) in either hand.
    for t in [&right.truth, &left.truth] {
        let d = &t.digits[1];
        let along = (d.reference.tip - d.reference.mp).normalize();
        let palmar = d.axes[0].cross(&along);
        let dorsal_up = -Vector3::z();
        assert!(palmar.dot(&dorsal_up) < 0.0);
    }
    assert_eq!(right.capture.passes.len(), left.capture.passes.len());
}

#[test]
fn every_digit_carries_the_thesis_error_sources() {
    let hand = HandSubject::random("G", 8).realistic();
    let base = quick(SimConfig {
        noise_pos_mm: 0.0,
        noise_rot_deg: 0.0,
        ..SimConfig::default()
    });
    let clean = simulate_hand(&hand, &base, &Digit::ALL);
    let thesis = simulate_hand(&hand, &Realism::Thesis.config(base), &Digit::ALL);
    let (a, b) = (
        clean.capture.trial(SIX_RECEIVER_TRIAL).unwrap(),
        thesis.capture.trial(SIX_RECEIVER_TRIAL).unwrap(),
    );
    for (digit, station) in &clean.capture.meta.stations.distal {
        let mut sum = 0.0;
        let mut n = 0.0;
        for (fa, fb) in a.frames.iter().zip(&b.frames) {
            let d = pose_of(fb, *station).unwrap().translation
                - pose_of(fa, *station).unwrap().translation;
            sum += d.norm_squared() / 3.0;
            n += 1.0;
        }
        // The tracker's systematic error is 0.762 mm RMS per axis over all attitudes
        // and the volume; one trial visits a few attitudes only, so its RMS lies
        // within a factor of three of that, and is never zero.
        let rms = (sum / n).sqrt();
        assert!((0.25..2.3).contains(&rms), "{digit}: {rms}");
    }
    // The thumb's roaming receivers slide with its motion (the artefact is on).
    let t = hand.thumb.soft_tissue[0].shift_mm.norm();
    assert!(t > 1.0, "{t}");
}

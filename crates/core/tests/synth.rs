//! The simulator's truth is self-consistent (METHODS §15), and its recordings
//! follow the protocol with the stated ranges.

// Test helpers outside `#[test]` functions unwrap what the tests assert exists, and count
// frames in whole numbers.
#![allow(
    clippy::unwrap_used,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion};
use phalanx_core::capture::{JointPositions, JointSample, TruthRecording};
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::pose::{Pose, angle_between, rotation_angle};
use phalanx_core::sample::{Frame, Hand, Joint, Segment, StationMap};
use phalanx_synth::{
    Activity, LiveSubject, PRESET_IDS, SimConfig, SimulatedSession, Subject, simulate_session,
};

fn short(config: SimConfig) -> SimConfig {
    SimConfig {
        rate_hz: 120.0,
        pivot_s: 4.0,
        two_receiver_s: 8.0,
        ..config
    }
}

fn truth_at(rec: &TruthRecording, frame: u64) -> JointPositions {
    let get = |j: Joint| {
        rec.joints
            .iter()
            .find(|s: &&JointSample| s.frame == frame && s.joint == j)
            .map(|s| s.position)
            .unwrap()
    };
    JointPositions {
        mp: get(Joint::Mp),
        pip: get(Joint::Pip),
        dip: get(Joint::Dip),
        tip: get(Joint::Tip),
    }
}

fn recordings(s: &SimulatedSession) -> Vec<(&str, Vec<&Frame>)> {
    let c = &s.capture;
    let mut out = vec![
        ("stylus_pivot", c.stylus_pivot.iter().collect()),
        ("reference", c.reference.iter().collect()),
        (
            "landmarks",
            c.landmarks.iter().flat_map(|l| l.frames.iter()).collect(),
        ),
        ("grasp", c.grasp.iter().collect()),
    ];
    for t in &c.trials {
        out.push((t.name.as_str(), t.frames.iter().collect()));
    }
    out
}

/// With noise and artefact off, each joint centre is fixed in both adjacent receivers'
/// frames, in every recording, to 1e-9 mm.
#[test]
fn joint_centres_are_fixed_in_both_adjacent_receivers() {
    for id in ["A", "B", "random"] {
        let s = simulate_session(&Subject::from_id(id, 11), &short(SimConfig::noiseless()));
        let map = &s.capture.meta.stations;
        let pairs = [
            (Joint::Mp, Segment::Dorsum, Segment::Proximal),
            (Joint::Pip, Segment::Proximal, Segment::Middle),
            (Joint::Dip, Segment::Middle, Segment::Distal),
            (Joint::Tip, Segment::Distal, Segment::Distal),
        ];
        let mut fixed: Vec<Option<(Point3, Point3)>> = vec![None; 4];
        let mut checked = 0;
        for (name, frames) in recordings(&s) {
            let truth = s.truth_joints.iter().find(|t| t.name == name).unwrap();
            assert_eq!(truth.joints.len(), 4 * frames.len(), "{name}");
            for frame in frames {
                let joints = truth_at(truth, frame.frame);
                for (k, &(joint, parent, child)) in pairs.iter().enumerate() {
                    let p = joints.get(joint);
                    let (Some(pp), Some(pc)) = (
                        frame.pose(map.station(parent).unwrap()),
                        frame.pose(map.station(child).unwrap()),
                    ) else {
                        continue;
                    };
                    let here = (
                        pp.inverse_transform_point(&p),
                        pc.inverse_transform_point(&p),
                    );
                    let first = *fixed[k].get_or_insert(here);
                    assert!(
                        (here.0 - first.0).norm() < 1e-9,
                        "{id} {name} {joint} in parent"
                    );
                    assert!(
                        (here.1 - first.1).norm() < 1e-9,
                        "{id} {name} {joint} in child"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 10_000, "{checked}");
    }
}

#[test]
fn bone_lengths_are_constant_and_match_the_truth() {
    let s = simulate_session(&Subject::preset("E").unwrap(), &short(SimConfig::default()));
    let l = s.truth.lengths_mm;
    for rec in &s.truth_joints {
        for chunk in rec.joints.chunks(4) {
            let p = |k: usize| chunk[k].position;
            assert!(
                ((p(0) - p(1)).norm() - l.proximal).abs() < 1e-9,
                "{}",
                rec.name
            );
            assert!(((p(1) - p(2)).norm() - l.middle).abs() < 1e-9);
            assert!(((p(2) - p(3)).norm() - l.distal).abs() < 1e-9);
        }
    }
    let r = s.truth.reference;
    assert!(((r.mp - r.pip).norm() - l.proximal).abs() < 1e-9);
}

/// An independent forward kinematics: local joint frames chained by translations and
/// axis-angle quaternions, against the simulator's rotations about fixed centres.
fn independent_fk(subject: &Subject, hand: &Pose, angles: [f64; 3]) -> JointPositions {
    let g = subject.geometry();
    let c = g.centres;
    let iso = |p: &Pose| {
        Isometry3::from_parts(
            Translation3::from(p.translation),
            UnitQuaternion::from_rotation_matrix(&p.rotation),
        )
    };
    let rot = |axis: &Vector3, angle: f64| {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Unit::new_normalize(*axis), angle),
        )
    };
    let shift =
        |v: Vector3| Isometry3::from_parts(Translation3::from(v), UnitQuaternion::identity());
    let f_mp = iso(hand)
        * shift(c.mp.coords)
        * rot(&g.abduction_axis, subject.mp_abduction_rad(angles[0]))
        * rot(&g.axes.mp, angles[0]);
    let f_pip = f_mp * shift(c.pip - c.mp) * rot(&g.axes.pip, angles[1]);
    let f_dip = f_pip * shift(c.dip - c.pip) * rot(&g.axes.dip, angles[2]);
    JointPositions {
        mp: f_mp * Point3::origin(),
        pip: f_pip * Point3::origin(),
        dip: f_dip * Point3::origin(),
        tip: f_dip * Point3::from(c.tip - c.dip),
    }
}

#[test]
fn truth_joints_are_the_forward_kinematics_of_the_true_chain() {
    let subject = Subject::preset("B").unwrap();
    let config = short(SimConfig::default());
    let mut live = LiveSubject::new(subject.clone(), config.clone());
    for activity in [Activity::Grasp, Activity::TwoReceiverTrial] {
        let mut worst: f64 = 0.0;
        live.set_activity(activity.clone());
        for _ in 0..1500 {
            live.next_frame();
            let state = live.true_state();
            let a = state.angles;
            let fk = independent_fk(
                &subject,
                &state.hand_in_world,
                [a.mp_rad, a.pip_rad, a.dip_rad],
            );
            let truth = live.true_joints();
            for j in Joint::ALL {
                worst = worst.max((fk.get(j) - truth.get(j)).norm());
            }
        }
        assert!(worst < 1e-9, "{activity:?} {worst}");
    }
    // The session's truth is the same chain: its reference posture is the chain at rest,
    // and its grasp truth agrees with the chain's own placement of the joints.
    let s = simulate_session(&subject, &config);
    let r = s.truth.reference;
    let fk = independent_fk(&subject, &subject.hand_in_world(), [0.0; 3]);
    for j in Joint::ALL {
        assert!((fk.get(j) - r.get(j)).norm() < 1e-9);
    }
}

#[test]
fn a_left_hand_is_the_mirror_of_a_right_hand() {
    let subject = Subject::preset("D").unwrap();
    let right = simulate_session(&subject, &short(SimConfig::default()));
    let left = simulate_session(
        &subject,
        &short(SimConfig {
            hand: Hand::Left,
            ..SimConfig::default()
        }),
    );
    assert_eq!(left.capture.meta.hand, Hand::Left);
    // The sagittal plane: vertical, through the reference joint centres.
    let r = right.truth.reference;
    let n = (r.tip - r.mp).cross(&Vector3::z()).normalize();
    let m = nalgebra::Matrix3::identity() - 2.0 * n * n.transpose();
    let mirror = |p: &Point3| r.mp + m * (p - r.mp);
    for (a, b) in right.truth_joints.iter().zip(&left.truth_joints) {
        assert_eq!(a.joints.len(), b.joints.len());
        for (x, y) in a.joints.iter().zip(&b.joints) {
            assert!((mirror(&x.position) - y.position).norm() < 1e-9);
        }
    }
    for ((name, fr), (_, fl)) in recordings(&right).into_iter().zip(recordings(&left)) {
        assert_eq!(fr.len(), fl.len(), "{name}");
        for (a, b) in fr.iter().zip(&fl) {
            for (sa, sb) in a.samples.iter().zip(&b.samples) {
                assert_eq!(sa.station, sb.station);
                let t = Point3::from(sa.pose.translation);
                assert!((mirror(&t).coords - sb.pose.translation).norm() < 1e-9);
                let rm = m * sa.pose.rotation.matrix() * m;
                assert!((rm - sb.pose.rotation.matrix()).norm() < 1e-12);
            }
        }
    }
    // Axes stay flexion-positive: a mirrored axial vector flips sign.
    let a = right.truth.axes;
    let b = left.truth.axes;
    assert!((-(m * a.pip) - b.pip).norm() < 1e-12);
    assert!(
        (m * right.truth.stylus_tip_in_sensor_mm - left.truth.stylus_tip_in_sensor_mm).norm()
            < 1e-9
    );
}

/// Positive rotation about the truth's axes is flexion: rotating the distal bone about the
/// DIP axis by a positive angle moves the fingertip palmar (down, world +Z), either hand.
#[test]
fn truth_axes_are_flexion_positive() {
    for hand in [Hand::Right, Hand::Left] {
        let s = simulate_session(
            &Subject::preset("C").unwrap(),
            &short(SimConfig {
                hand,
                ..SimConfig::noiseless()
            }),
        );
        let r = s.truth.reference;
        for (centre, axis, point) in [
            (r.dip, s.truth.axes.dip, r.tip),
            (r.pip, s.truth.axes.pip, r.dip),
            (r.mp, s.truth.axes.mp, r.pip),
        ] {
            let turned = centre + nalgebra::Rotation3::new(axis * 0.3) * (point - centre);
            assert!(turned.z > point.z + 1.0, "{hand:?}");
        }
    }
}

#[test]
fn sessions_are_deterministic_from_the_seed() {
    let subject = Subject::from_id("pilot", 5);
    assert_eq!(subject, Subject::from_id("pilot", 5));
    let config = short(SimConfig {
        seed: 3,
        dropout_prob: 0.01,
        ..SimConfig::default()
    });
    let a = simulate_session(&subject, &config);
    let b = simulate_session(&subject, &config);
    assert_eq!(a, b);
    let c = simulate_session(&subject, &SimConfig { seed: 4, ..config });
    assert_ne!(a.capture.grasp, c.capture.grasp);
    assert_ne!(Subject::random(1), Subject::random(2));
}

#[test]
fn dropouts_only_remove_single_station_rows() {
    let subject = Subject::preset("A").unwrap();
    let clean = simulate_session(&subject, &short(SimConfig::default()));
    let lossy = simulate_session(
        &subject,
        &short(SimConfig {
            dropout_prob: 0.05,
            ..SimConfig::default()
        }),
    );
    let mut dropped = 0;
    for ((name, fc), (_, fl)) in recordings(&clean).into_iter().zip(recordings(&lossy)) {
        assert_eq!(fc.len(), fl.len(), "{name}: no frame is lost whole");
        for (a, b) in fc.iter().zip(&fl) {
            assert_eq!(a.frame, b.frame);
            let missing = a.samples.len() - b.samples.len();
            assert!(missing <= 1, "{name}");
            dropped += missing;
            for s in &b.samples {
                assert_eq!(a.sample(s.station), Some(s), "a kept row is untouched");
            }
        }
    }
    assert!(dropped > 100, "{dropped}");
    assert_eq!(clean.truth_joints, lossy.truth_joints);
}

/// The joint angle of a hinge seen by its two receivers: the angle of the child's rotation
/// relative to the parent, against the reference posture.
fn relative_angles(frames: &[Frame], parent: u8, child: u8, at_ref: &Pose) -> Vec<f64> {
    frames
        .iter()
        .map(|f| {
            let rel = f.pose(child).unwrap().relative_to(f.pose(parent).unwrap());
            angle_between(&at_ref.rotation, &rel.rotation).to_degrees()
        })
        .collect()
}

#[test]
fn ten_grasps_on_a_two_second_beat_with_holds_and_the_stated_ranges() {
    for id in PRESET_IDS {
        let s = simulate_session(&Subject::preset(id).unwrap(), &SimConfig::noiseless());
        let rate = s.capture.meta.rate_hz;
        let f0 = &s.capture.reference[0];
        let rel0 = |p: u8, c: u8| f0.pose(c).unwrap().relative_to(f0.pose(p).unwrap());
        let g = &s.capture.grasp;
        let mp = relative_angles(g, 1, 2, &rel0(1, 2));
        let pip = relative_angles(g, 2, 3, &rel0(2, 3));
        let dip = relative_angles(g, 3, 4, &rel0(3, 4));
        let max = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max);
        assert!((55.0..=78.0).contains(&max(&mp)), "{id} mp {}", max(&mp));
        assert!(
            (80.0..=105.0).contains(&max(&pip)),
            "{id} pip {}",
            max(&pip)
        );
        let ratio = max(&dip) / max(&pip);
        assert!((0.5..=0.85).contains(&ratio), "{id} dip/pip {ratio}");
        // Ten upward crossings of half the PIP range, two seconds apart.
        let half = 0.5 * max(&pip);
        let ups: Vec<usize> = (1..pip.len())
            .filter(|&i| pip[i - 1] < half && pip[i] >= half)
            .collect();
        assert_eq!(ups.len(), 10, "{id}");
        for w in ups.windows(2) {
            let period = (w[1] - w[0]) as f64 / rate;
            assert!((period - 2.0).abs() < 0.1, "{id} {period}");
        }
        // Holds at both ends: the first and last 0.4 s barely move.
        let n = (0.4 * rate) as usize;
        for end in [&pip[..n], &pip[pip.len() - n..]] {
            let spread = max(end) - end.iter().copied().fold(f64::MAX, f64::min);
            assert!(spread < 0.5, "{id} hold moves {spread}°");
        }
        let t = g.last().unwrap().t_s;
        assert!((20.5..22.0).contains(&t), "{id} grasp lasts {t}s");
    }
}

#[test]
fn hyperextension_opens_the_grasp_past_straight() {
    let subject = Subject::preset("B").unwrap();
    let mut live = LiveSubject::new(
        subject.clone(),
        SimConfig {
            hyperextension: true,
            ..SimConfig::noiseless()
        },
    );
    live.set_activity(Activity::Grasp);
    let mut min_pip: f64 = 0.0;
    let mut min_mp: f64 = 0.0;
    for _ in 0..240 * 8 {
        live.next_frame();
        let a = live.true_state().angles.to_deg();
        min_mp = min_mp.min(a[0]);
        min_pip = min_pip.min(a[1]);
    }
    assert!(min_mp < -5.0 && min_pip < -1.0, "{min_mp} {min_pip}");
}

#[test]
fn the_stylus_pivots_about_a_fixed_point_in_a_cone() {
    let s = simulate_session(
        &Subject::preset("C").unwrap(),
        &short(SimConfig::noiseless()),
    );
    let q = s.truth.stylus_tip_in_sensor_mm;
    assert!((100.0..=140.0).contains(&q.norm()));
    let stylus = s.capture.meta.stations.station(Segment::Stylus).unwrap();
    let tips: Vec<Point3> = s
        .capture
        .stylus_pivot
        .iter()
        .map(|f| f.pose(stylus).unwrap().transform_point(&Point3::from(q)))
        .collect();
    for p in &tips {
        assert!((p - tips[0]).norm() < 1e-9);
    }
    let cone: Vec<f64> = s
        .capture
        .stylus_pivot
        .iter()
        .map(|f| {
            let shaft = f.pose(stylus).unwrap().rotation * q;
            shaft.angle(&Vector3::z()).to_degrees()
        })
        .collect();
    let widest = cone.iter().copied().fold(0.0, f64::max);
    assert!((30.0..=42.0).contains(&widest), "{widest}");
    // The receiver swings over every side of the pivot, so the system is well posed.
    let rotations: Vec<_> = s
        .capture
        .stylus_pivot
        .iter()
        .map(|f| f.pose(stylus).unwrap().rotation)
        .collect();
    let spread = rotations
        .iter()
        .map(|r| angle_between(r, &rotations[0]))
        .fold(0.0, f64::max);
    assert!(spread.to_degrees() > 40.0);
}

#[test]
fn landmarks_have_every_station_and_sit_dorsal_of_the_centres_in_the_sagittal_plane() {
    let config = short(SimConfig {
        drift: true,
        ..SimConfig::noiseless()
    });
    let s = simulate_session(&Subject::preset("E").unwrap(), &config);
    let map = &s.capture.meta.stations;
    let r = s.truth.reference;
    let n = (r.tip - r.mp).cross(&Vector3::z()).normalize();
    for p in [r.pip, r.dip] {
        assert!(
            (p - r.mp).dot(&n).abs() < 1e-9,
            "centres lie in a vertical plane"
        );
    }
    let q = Point3::from(s.truth.stylus_tip_in_sensor_mm);
    let stylus = map.station(Segment::Stylus).unwrap();
    let labels: Vec<&str> = s
        .capture
        .landmarks
        .iter()
        .map(|l| l.label.as_str())
        .collect();
    assert_eq!(labels, ["tip", "dip", "pip", "mp"]);
    for lm in &s.capture.landmarks {
        let (joint, carrier) = match lm.label.as_str() {
            "tip" => (Joint::Tip, Segment::Distal),
            "dip" => (Joint::Dip, Segment::Middle),
            "pip" => (Joint::Pip, Segment::Proximal),
            _ => (Joint::Mp, Segment::Dorsum),
        };
        let carrier = map.station(carrier).unwrap();
        let mut in_carrier = Vec::new();
        let mut world = Vec::new();
        for f in &lm.frames {
            assert_eq!(f.samples.len(), 5, "every station in every landmark frame");
            let tip = f.pose(stylus).unwrap().transform_point(&q);
            in_carrier.push(f.pose(carrier).unwrap().inverse_transform_point(&tip));
            world.push(tip);
        }
        // The hand sways, yet the stylus tip stays on the skin of its segment.
        let moved = world
            .iter()
            .map(|p| (p - world[0]).norm())
            .fold(0.0, f64::max);
        assert!(moved > 0.05, "{} sway {moved}", lm.label);
        for p in &in_carrier {
            assert!((p - in_carrier[0]).norm() < 0.05, "{}", lm.label);
        }
        // At the reference pose, the landmark relative to its joint centre.
        let first = &lm.frames[0];
        let hand_now = first.pose(map.station(Segment::Dorsum).unwrap()).unwrap();
        let ref_frame = &s.capture.reference[0];
        let hand_ref = ref_frame
            .pose(map.station(Segment::Dorsum).unwrap())
            .unwrap();
        let back = hand_ref.transform_point(&hand_now.inverse_transform_point(&world[0]));
        // (Mapped through the dorsum receiver: the finger's 0.2° wobble moves it ≤ 0.3 mm.)
        let centre = r.get(joint);
        let offset = back - centre;
        assert!(offset.dot(&n).abs() < 0.3, "{} off the plane", lm.label);
        if joint == Joint::Tip {
            assert!(offset.norm() < 0.3, "{}", offset.norm());
        } else {
            assert!(
                (2.5..10.0).contains(&-offset.z),
                "{} depth {}",
                lm.label,
                -offset.z
            );
        }
    }
}

#[test]
fn axes_of_b_d_e_are_clearly_tilted_and_of_a_c_nearly_orthogonal() {
    for id in PRESET_IDS {
        let s = simulate_session(
            &Subject::preset(id).unwrap(),
            &short(SimConfig::noiseless()),
        );
        let r = s.truth.reference;
        let n = (r.tip - r.mp).cross(&Vector3::z()).normalize();
        for (name, axis) in [("pip", s.truth.axes.pip), ("dip", s.truth.axes.dip)] {
            let tilt = axis.angle(&n).min(axis.angle(&-n)).to_degrees();
            if matches!(id, "B" | "D" | "E") {
                assert!(tilt >= 5.0, "{id} {name} {tilt}");
            } else {
                assert!((1.5..=3.5).contains(&tilt), "{id} {name} {tilt}");
            }
        }
    }
}

#[test]
fn the_two_receiver_trial_has_dorsum_and_distal_only_and_some_hyperextension() {
    let config = SimConfig {
        stations: StationMap::new([
            (Segment::Dorsum, 7),
            (Segment::Proximal, 2),
            (Segment::Middle, 12),
            (Segment::Distal, 3),
            (Segment::Stylus, 16),
        ])
        .unwrap(),
        ..SimConfig::default()
    };
    let s = simulate_session(&Subject::preset("A").unwrap(), &config);
    let trial = s.capture.trial("two_receiver").unwrap();
    for f in &trial.frames {
        assert_eq!(f.stations().collect::<Vec<_>>(), vec![3, 7]);
    }
    for f in &s.capture.grasp {
        assert_eq!(f.stations().collect::<Vec<_>>(), vec![2, 3, 7, 12, 16]);
    }
    let mut live = LiveSubject::new(Subject::preset("A").unwrap(), config);
    live.set_activity(Activity::TwoReceiverTrial);
    let mut hyper = 0;
    let mut flexed = 0;
    let mut hand_turn: f64 = 0.0;
    let mut first = None;
    for _ in 0..240 * 20 {
        live.next_frame();
        let st = live.true_state();
        let a = st.angles.to_deg();
        if a[1] < 0.0 || a[2] < 0.0 {
            hyper += 1;
        }
        if a[1] > 40.0 {
            flexed += 1;
        }
        let r0 = *first.get_or_insert(st.hand_in_world.rotation);
        hand_turn = hand_turn.max(rotation_angle(&r0.rotation_to(&st.hand_in_world.rotation)));
    }
    assert!(hyper > 20 && flexed > 500, "{hyper} {flexed}");
    assert!(
        hand_turn.to_degrees() > 10.0,
        "the hand moves as in surgery"
    );
}

#[test]
fn noise_has_the_configured_spread() {
    let subject = Subject::preset("A").unwrap();
    let clean = simulate_session(&subject, &short(SimConfig::noiseless()));
    let noisy = simulate_session(
        &subject,
        &short(SimConfig {
            noise_pos_mm: 0.05,
            noise_rot_deg: 0.05,
            ..SimConfig::noiseless()
        }),
    );
    let mut d2 = 0.0;
    let mut a2 = 0.0;
    let mut n = 0.0;
    for (a, b) in clean.capture.reference.iter().zip(&noisy.capture.reference) {
        for (sa, sb) in a.samples.iter().zip(&b.samples) {
            d2 += (sa.pose.translation - sb.pose.translation).norm_squared();
            a2 += angle_between(&sa.pose.rotation, &sb.pose.rotation).powi(2);
            n += 1.0;
        }
    }
    // Three axes of 0.05 each: RMS of the 3-D error is 0.05·√3.
    let rms_mm = (d2 / n).sqrt();
    let rms_deg = (a2 / n).sqrt().to_degrees();
    let expected = 0.05 * 3f64.sqrt();
    assert!((rms_mm / expected - 1.0).abs() < 0.1, "{rms_mm}");
    assert!((rms_deg / expected - 1.0).abs() < 0.1, "{rms_deg}");
}

#[test]
fn soft_tissue_artefact_stays_within_a_millimetre_and_a_degree() {
    let subject = Subject::preset("D").unwrap();
    let config = SimConfig {
        soft_tissue: 1.0,
        ..SimConfig::noiseless()
    };
    let s = simulate_session(&subject, &config);
    let clean = simulate_session(&subject, &SimConfig::noiseless());
    let mut worst_mm: f64 = 0.0;
    let mut worst_deg: f64 = 0.0;
    for (a, b) in clean.capture.grasp.iter().zip(&s.capture.grasp) {
        for st in [2, 3] {
            let (pa, pb) = (a.pose(st).unwrap(), b.pose(st).unwrap());
            worst_mm = worst_mm.max((pa.translation - pb.translation).norm());
            worst_deg = worst_deg.max(angle_between(&pa.rotation, &pb.rotation).to_degrees());
        }
        assert_eq!(a.pose(1), b.pose(1), "the dorsum has none");
        assert_eq!(a.pose(4), b.pose(4), "the nail has none");
    }
    // Drawn 0.3-1 mm and 0.3-1° at full flexion; the grasp nearly reaches it.
    assert!((0.25..=1.05).contains(&worst_mm), "{worst_mm}");
    assert!((0.25..=1.05).contains(&worst_deg), "{worst_deg}");
    let r0 = (
        clean.capture.reference[0].pose(2),
        s.capture.reference[0].pose(2),
    );
    assert_eq!(r0.0, r0.1, "none at the reference posture");
}

#[test]
fn rate_and_thinning_set_the_frame_count() {
    let subject = Subject::preset("A").unwrap();
    let s240 = simulate_session(&subject, &SimConfig::noiseless());
    let s120 = simulate_session(
        &subject,
        &SimConfig {
            rate_hz: 120.0,
            ..SimConfig::noiseless()
        },
    );
    let thin = simulate_session(
        &subject,
        &SimConfig {
            keep_every: 4,
            ..SimConfig::noiseless()
        },
    );
    let n = s240.capture.grasp.len();
    assert!((s120.capture.grasp.len() as f64 / n as f64 - 0.5).abs() < 0.01);
    assert_eq!(thin.capture.grasp.len(), n.div_ceil(4));
    let f = &thin.capture.grasp;
    assert_eq!(f[1].frame - f[0].frame, 4);
    assert!((f[1].t_s - 4.0 / 240.0).abs() < 1e-12);
    assert!(f[0].t_s.abs() < 1e-15);
    assert!(
        SimConfig {
            rate_hz: -1.0,
            ..SimConfig::default()
        }
        .validate()
        .is_err()
    );
    assert!(
        SimConfig {
            dropout_prob: 2.0,
            ..SimConfig::default()
        }
        .validate()
        .is_err()
    );
    assert!(SimConfig::default().validate().is_ok());
}

#[test]
fn the_fingertip_touches_each_digitised_notch_in_the_targets_trial() {
    let config = SimConfig {
        targets: true,
        ..short(SimConfig::noiseless())
    };
    for hand in [Hand::Right, Hand::Left] {
        let s = simulate_session(
            &Subject::preset("D").unwrap(),
            &SimConfig {
                hand,
                ..config.clone()
            },
        );
        let q = Point3::from(s.truth.stylus_tip_in_sensor_mm);
        let stylus = s.capture.meta.stations.station(Segment::Stylus).unwrap();
        let trial = s.capture.trial("targets").unwrap();
        let truth = s.truth_joints.iter().find(|t| t.name == "targets").unwrap();
        assert_eq!(trial.frames.len() * 4, truth.joints.len());
        for (k, n) in phalanx_synth::TARGET_NOTCHES.iter().enumerate() {
            let lm = s.capture.landmark(&format!("target_{n}")).unwrap();
            let notch = lm.frames[0].pose(stylus).unwrap().transform_point(&q);
            // Holding on notch k: from 1 s after its move began to the next move.
            let hold = trial.frames.iter().filter(|f| {
                let tau = f.t_s + phalanx_synth::TRANSITION_S - k as f64 * phalanx_synth::REACH_S;
                (1.05..2.45).contains(&tau)
            });
            let mut held = 0;
            for f in hold {
                let tip = truth_at(truth, f.frame).tip;
                assert!((tip - notch).norm() < 1e-9, "{hand:?} notch {n}");
                held += 1;
            }
            assert!(held > 100, "{held}");
        }
    }
}

#[test]
fn a_live_subject_can_grasp_on_for_ever() {
    let config = SimConfig {
        grasp_cycles: usize::MAX,
        rate_hz: 120.0,
        ..SimConfig::noiseless()
    };
    let mut live = LiveSubject::new(Subject::preset("E").unwrap(), config);
    live.set_activity(Activity::Grasp);
    let mut late_peak: f64 = 0.0;
    for i in 0..120 * 40 {
        live.next_frame();
        if i > 120 * 30 {
            late_peak = late_peak.max(live.true_state().angles.to_deg()[1]);
        }
    }
    assert!(late_peak > 70.0, "still grasping after 30 s: {late_peak}");
}

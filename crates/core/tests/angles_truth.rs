//! Joint angles (ISB JCS for the hand) against the simulator's truth: the true angles
//! are the same JCS on the true chain (true axes, true bones, the true segments'
//! motions from `synth`'s `TrueState`), for right and left hands, with hyperextension.
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

use phalanx_core::kinematics::angles::{
    AngleMethod, FingerAngles, JcsAngles, JointCoordinateSystems, cardan_e1_e2_e3, fk_angles,
    ik_angles,
};
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::kinematics::segments::SegmentFrames;
use phalanx_core::kinematics::tracker::{FrameOutcome, Tracker};
use phalanx_core::math::{Matrix3, Rotation3, Vector3};
use phalanx_core::model::{BuildOptions, FingerModel, PerReceiver, build_model};
use phalanx_core::pose::{Pose, angle_between};
use phalanx_core::sample::{Hand, Joint};
use phalanx_synth::{Activity, LiveSubject, SimConfig, Subject, simulate_session};

/// The simulator's segment frame of a bone (in the hand frame `H`): `x` along the bone
/// towards its proximal end, `y` the sagittal normal, `z = x × y` (METHODS §2).
fn segment_frame(bone: &Vector3) -> Rotation3 {
    let x = -bone;
    let y = Vector3::y();
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, x.cross(&y)]))
}

/// The JCS of the true (right-hand) chain: true axes, true bones at the reference.
fn true_jcs(live: &LiveSubject) -> JointCoordinateSystems {
    let g = live.geometry();
    let d = g.bone_directions;
    JointCoordinateSystems::from_reference(
        Hand::Right,
        &g.axes,
        &PerReceiver {
            dorsum: segment_frame(&Vector3::x()),
            proximal: segment_frame(&d[0]),
            middle: segment_frame(&d[1]),
            distal: segment_frame(&d[2]),
        },
    )
    .unwrap()
}

/// The true angles at the live subject's last frame: the true chain's segment frames
/// (in `H`; the hand's own motion turns all of them alike and leaves the angles be).
/// For a left hand the simulator's state is the right hand it mirrors, whose angles the
/// left hand's must equal.
fn true_angles(live: &LiveSubject, jcs: &JointCoordinateSystems) -> FingerAngles {
    let g = live.geometry();
    let d = g.bone_directions;
    let m = live.subject().segment_motions(g, &live.true_state().angles);
    let at = |motion: &Pose, bone: &Vector3| {
        Some(Pose::new(
            motion.rotation * segment_frame(bone),
            Vector3::zeros(),
        ))
    };
    jcs.angles(&SegmentFrames {
        dorsum: Some(Pose::new(segment_frame(&Vector3::x()), Vector3::zeros())),
        proximal: at(&m.proximal, &d[0]),
        middle: at(&m.middle, &d[1]),
        distal: at(&m.distal, &d[2]),
    })
}

fn config(hand: Hand, noiseless: bool) -> SimConfig {
    let base = if noiseless {
        SimConfig::noiseless()
    } else {
        SimConfig::default()
    };
    SimConfig {
        hand,
        hyperextension: true,
        seed: 7,
        two_receiver_s: 0.0,
        ..base
    }
}

fn model(subject: &Subject, config: &SimConfig) -> FingerModel {
    model_and_axis_errors(subject, config).0
}

/// The model of a simulated session and the angle of each of its axes from the true
/// axis, radians, `[mp, pip, dip]`.
fn model_and_axis_errors(subject: &Subject, config: &SimConfig) -> (FingerModel, [f64; 3]) {
    let session = simulate_session(subject, config);
    let model = build_model(&session.capture, &BuildOptions::default()).unwrap();
    let (m, t) = (&model.axes, &session.truth.axes);
    let errors = [m.mp.angle(&t.mp), m.pip.angle(&t.pip), m.dip.angle(&t.dip)];
    (model, errors)
}

/// Per joint and degree of freedom: largest and RMS error, degrees, and the truth's range.
#[derive(Debug, Default, Clone, Copy)]
struct Err3 {
    max: [f64; 3],
    sum_sq: [f64; 3],
    n: usize,
    range: [(f64, f64); 3],
}

impl Err3 {
    fn add(&mut self, got: &JcsAngles, truth: &JcsAngles) {
        let g = got.to_deg();
        let t = truth.to_deg();
        self.n += 1;
        for i in 0..3 {
            let (Some(g), Some(t)) = (g[i], t[i]) else {
                continue;
            };
            let e = (g - t).abs();
            self.max[i] = self.max[i].max(e);
            self.sum_sq[i] += e * e;
            let r = &mut self.range[i];
            *r = if self.n == 1 {
                (t, t)
            } else {
                (r.0.min(t), r.1.max(t))
            };
        }
    }

    fn rms(&self, i: usize) -> f64 {
        (self.sum_sq[i] / self.n.max(1) as f64).sqrt()
    }
}

/// Runs `frames` frames of `activity` through the angles of `method` and scores them
/// against the truth: `[mp, pip, dip]`.
fn score(
    subject: &Subject,
    config: &SimConfig,
    model: &FingerModel,
    activity: Activity,
    method: AngleMethod,
    frames: usize,
) -> [Err3; 3] {
    let mut live = LiveSubject::new(subject.clone(), config.clone());
    live.set_activity(activity);
    let jcs = JointCoordinateSystems::new(model).unwrap();
    let truth_jcs = true_jcs(&live);
    let mut tracker = Tracker::new(model, IkMethod::UserAxis).unwrap();
    let mut out = [Err3::default(); 3];
    for _ in 0..frames {
        let frame = live.next_frame();
        let got = match method {
            AngleMethod::Fk => fk_angles(&jcs, model, &frame),
            AngleMethod::Ik => match tracker.feed(&frame) {
                FrameOutcome::Tracked(t) => ik_angles(&jcs, model, &frame, &t).unwrap(),
                other => panic!("{other:?}"),
            },
        };
        let truth = true_angles(&live, &truth_jcs);
        for (k, joint) in [Joint::Mp, Joint::Pip, Joint::Dip].into_iter().enumerate() {
            let (g, t) = (got.get(joint).unwrap(), truth.get(joint).unwrap());
            // What the method does not estimate is empty, never a zero.
            let estimated = method.estimates(joint);
            for (i, v) in [g.flexion_rad, g.abduction_rad, g.rotation_rad]
                .iter()
                .enumerate()
            {
                assert_eq!(v.is_some(), estimated[i], "{joint} dof {i}");
            }
            out[k].add(g, t);
        }
    }
    out
}

#[test]
fn the_jcs_decomposes_a_constructed_rotation_with_the_anatomical_signs() {
    // A right hand in the simulator's hand frame: x distal, y radial (the thumb's
    // side), z dorsal. Segment frames: x proximal, y the flexion axis, z palmar.
    let f = segment_frame(&Vector3::x());
    let jcs = JointCoordinateSystems::from_reference(
        Hand::Right,
        &phalanx_core::capture::JointAxes {
            mp: Vector3::y(),
            pip: Vector3::y(),
            dip: Vector3::y(),
        },
        &PerReceiver {
            dorsum: f,
            proximal: f,
            middle: f,
            distal: f,
        },
    )
    .unwrap();
    let turn = |axis: Vector3, deg: f64| Rotation3::new(axis * deg.to_radians());
    let tip = |r: &Rotation3| r * Vector3::x();
    // Flexion: the fingertip goes palmar (−z).
    let flexed = turn(Vector3::y(), 30.0);
    assert!(tip(&flexed).z < 0.0);
    // Abduction towards the thumb: the fingertip goes radial (+y).
    let abducted = turn(Vector3::z(), 10.0);
    assert!(tip(&abducted).y > 0.0);
    // Pronation: the nail (+z, dorsal) turns towards the thumb (+y) about the bone.
    let pronated = turn(-Vector3::x(), 5.0);
    assert!((pronated * Vector3::z()).y > 0.0);
    for (motion, want) in [
        (flexed, [30.0, 0.0, 0.0]),
        (abducted, [0.0, 10.0, 0.0]),
        (pronated, [0.0, 0.0, 5.0]),
        (flexed * abducted * pronated, [30.0, 10.0, 5.0]),
    ] {
        let a = jcs.joint(Joint::Pip, &f, &(motion * f)).unwrap().to_deg();
        for (g, w) in a.iter().zip(want) {
            assert!((g.unwrap() - w).abs() < 1e-9, "{a:?} vs {want:?}");
        }
    }
    // The Cardan extraction of any rotation inside the range composes back.
    for (a, b, c) in [(0.3, -0.2, 0.1), (-1.2, 0.5, -0.7), (2.5, 1.2, 3.0)] {
        let m = Rotation3::from_axis_angle(&Vector3::x_axis(), a)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), b)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), c);
        let [x, y, z] = cardan_e1_e2_e3(&m);
        let back = Rotation3::from_axis_angle(&Vector3::x_axis(), x)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), y)
            * Rotation3::from_axis_angle(&Vector3::z_axis(), z);
        assert!(angle_between(&m, &back) < 1e-12);
    }
}

#[test]
fn noise_free_fk_angles_are_the_true_angles_for_either_hand_into_hyperextension() {
    // Without noise, artefact or drift the model is exact (METHODS: every step exact on
    // noise-free data), so the angles are the truth's to rounding.
    let subject = Subject::preset("B").unwrap();
    for hand in [Hand::Right, Hand::Left] {
        let config = config(hand, true);
        let model = model(&subject, &config);
        let err = score(
            &subject,
            &config,
            &model,
            Activity::Grasp,
            AngleMethod::Fk,
            2400,
        );
        for (joint, e) in ["mp", "pip", "dip"].iter().zip(&err) {
            // The grasp flexes and hyperextends every joint.
            assert!(
                e.range[0].0 < -2.0 && e.range[0].1 > 50.0,
                "{hand} {joint}: {:?}",
                e.range[0]
            );
            for i in 0..3 {
                assert!(e.max[i] < 1e-4, "{hand} {joint} dof {i}: {:.2e}°", e.max[i]);
            }
        }
    }
}

#[test]
fn fk_angles_follow_the_truth_within_the_simulated_artefact_for_either_hand() {
    // Flexion: the device's noise (0.05° per axis per receiver, ~0.07° on a relative
    // rotation, ~0.3° at 4σ over the frames) plus the soft-tissue artefact (the proximal
    // and middle receivers turn by up to 1° at full flexion, and FK reads that turn as
    // the bone's: both receivers of the PIP, up to 2°): at most 2.3°, and the RMS well
    // under the artefact's 1°. Abduction and rotation also take the model's axis error
    // δ: a flexion θ about an e1 off by δ shows as up to θ·sin δ of abduction or rotation.
    let subject = Subject::preset("B").unwrap();
    let mut right_left = Vec::new();
    for hand in [Hand::Right, Hand::Left] {
        let config = config(hand, false);
        let (model, axis_errors) = model_and_axis_errors(&subject, &config);
        let err = score(
            &subject,
            &config,
            &model,
            Activity::Grasp,
            AngleMethod::Fk,
            2400,
        );
        for ((joint, e), delta) in ["mp", "pip", "dip"].iter().zip(&err).zip(axis_errors) {
            let theta = e.range[0].0.abs().max(e.range[0].1).to_radians();
            let off_axis_deg = 2.3 + (theta * delta.sin()).to_degrees();
            eprintln!(
                "{hand} {joint}: flexion {:.2}° max {:.2}° rms, abduction {:.2} / {:.2}, rotation {:.2} / {:.2} (axis error {:.2}°, bound {off_axis_deg:.2}°)",
                e.max[0],
                e.rms(0),
                e.max[1],
                e.rms(1),
                e.max[2],
                e.rms(2),
                delta.to_degrees()
            );
            assert!(e.max[0] < 2.3, "{hand} {joint} flexion {:.2}°", e.max[0]);
            assert!(
                e.rms(0) < 1.0,
                "{hand} {joint} flexion rms {:.2}°",
                e.rms(0)
            );
            assert!(
                e.max[1] < off_axis_deg && e.max[2] < off_axis_deg,
                "{hand} {joint} {:?} over {off_axis_deg:.2}°",
                e.max
            );
        }
        right_left.push(err);
    }
    // The same subject's mirror image: the same angles, the same errors' size.
    for (k, (r, l)) in right_left[0].iter().zip(&right_left[1]).enumerate() {
        for i in 0..3 {
            assert!((r.range[i].0 - l.range[i].0).abs() < 1e-9);
            assert!((r.rms(i) - l.rms(i)).abs() < 1.0, "joint {k} dof {i}");
        }
    }
}

#[test]
fn ik_angles_follow_the_truth_in_the_two_receiver_trial_for_either_hand() {
    // The two-receiver trial (MP 30 ± 27°, PIP 32 ± 40° into hyperextension). The IK
    // carries no soft-tissue artefact (only the rigid dorsum and nail receivers) but
    // solves the PIP from the chain: ik_truth.rs holds its PIP error to 1 mm on
    // average, which over a 24 mm middle phalanx is 2.4° of DIP (and less of PIP and,
    // over the 40 mm proximal phalanx, MP) flexion; the worst frames about three times it.
    let subject = Subject::preset("B").unwrap();
    for hand in [Hand::Right, Hand::Left] {
        let config = config(hand, false);
        let model = model(&subject, &config);
        let err = score(
            &subject,
            &config,
            &model,
            Activity::TwoReceiverTrial,
            AngleMethod::Ik,
            2400,
        );
        for (joint, e) in ["mp", "pip", "dip"].iter().zip(&err) {
            eprintln!(
                "ik {hand} {joint}: flexion {:.2}° max {:.2}° rms; range {:.1}..{:.1}°; abduction {:.2}/{:.2}, rotation {:.2}/{:.2}",
                e.max[0],
                e.rms(0),
                e.range[0].0,
                e.range[0].1,
                e.max[1],
                e.rms(1),
                e.max[2],
                e.rms(2)
            );
            assert!(
                e.rms(0) < 2.4,
                "{hand} {joint} flexion rms {:.2}°",
                e.rms(0)
            );
            assert!(e.max[0] < 7.2, "{hand} {joint} flexion {:.2}°", e.max[0]);
        }
        // The MP's abduction and rotation, from the chain's proximal phalanx: 1 mm of
        // PIP error over the 40 mm proximal phalanx is 1.4°, three times at worst.
        assert!(
            err[0].max[1] < 4.3 && err[0].max[2] < 4.3,
            "{hand} mp {:?}",
            err[0].max
        );
        assert!(err[1].range[0].0 < -3.0, "the trial hyperextends the PIP");
    }
}

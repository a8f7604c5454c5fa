//! The two IKs against a known chain: exactness without noise, the right side of
//! the triangle in over-extension for both hands, and the geometry's invariants.
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

#[path = "ik_support/chain.rs"]
mod chain;

use chain::{Chain, Posture, grasp};
use phalanx_core::kinematics::ik::{
    ChainOptions, IkMethod, InverseKinematics, Posture as IkPosture, ThesisTriangulation,
    UserAxisChain, solver,
};
use phalanx_core::model::AxesKind;
use phalanx_core::pose::Pose;
use phalanx_core::sample::Hand;
use proptest::prelude::*;

/// Largest PIP error of `ik` over a path, and how many frames it called over-extension.
fn worst_pip(ik: &dyn InverseKinematics, chain: &Chain, path: &[(Posture, Pose)]) -> (f64, usize) {
    worst_pip_where(ik, chain, path, |_| true)
}

/// The same over the frames whose true posture passes `keep`.
fn worst_pip_where(
    ik: &dyn InverseKinematics,
    chain: &Chain,
    path: &[(Posture, Pose)],
    keep: impl Fn(&Posture) -> bool,
) -> (f64, usize) {
    let mut worst: f64 = 0.0;
    let mut over = 0;
    let mut prev = None;
    for (q, hand) in path {
        let poses = chain.receiver_poses(q, hand);
        let s = ik.solve(&poses[0], &poses[3], prev.as_ref()).unwrap();
        let truth = chain.joints(q, hand);
        if keep(q) {
            worst = worst.max((s.joints.pip - truth.pip).norm());
        }
        // MP, DIP and tip are read off the receivers: exact whatever the method.
        assert!((s.joints.mp - truth.mp).norm() < 1e-9);
        assert!((s.joints.dip - truth.dip).norm() < 1e-9);
        assert!((s.joints.tip - truth.tip).norm() < 1e-9);
        if s.posture == IkPosture::OverExtension {
            over += 1;
        }
        prev = Some(s);
    }
    (worst, over)
}

#[test]
fn both_methods_are_exact_on_orthogonal_axes_for_both_hands() {
    for hand in [Hand::Right, Hand::Left] {
        let mut chain = Chain::new(hand, 0.0, 0.0);
        chain.axes.mp = chain.sagittal_normal;
        // Without MP abduction every joint centre stays in the sagittal plane, which
        // is what the thesis's triangle assumes.
        let path = grasp(400, 2.0, 1.0, 0.0);
        let orth = chain.model(AxesKind::User);
        // The thesis decides flexion against over-extension from the fingertip
        // vector; the nail's tip sits 1.5 mm dorsal of the bone, so within a few
        // degrees of straight, with PIP and DIP bent opposite ways, it can pick the
        // mirror. Away from that it is exact.
        let clear = |q: &Posture| q.pip.abs() > 5f64.to_radians();
        let (thesis, over_t) = worst_pip_where(
            &ThesisTriangulation::new(&orth).unwrap(),
            &chain,
            &path,
            clear,
        );
        let (user, over_u) = worst_pip(
            &UserAxisChain::new(&orth, ChainOptions::default()).unwrap(),
            &chain,
            &path,
        );
        assert!(user < 1e-7, "{hand}: user-axis PIP off by {user} mm");
        assert!(thesis < 1e-7, "{hand}: thesis PIP off by {thesis} mm");
        assert!(
            over_t > 20 && over_u > 20,
            "{hand}: over-extension seen {over_t} / {over_u}"
        );
        // An abducting MP leaves that plane: the user-axis IK does not care.
        let path = grasp(400, 2.0, 1.0, 6.0);
        let (user, _) = worst_pip(
            &UserAxisChain::new(&orth, ChainOptions::default()).unwrap(),
            &chain,
            &path,
        );
        assert!(
            user < 1e-7,
            "{hand}: user-axis PIP off by {user} mm with MP abduction"
        );
    }
}

#[test]
fn user_axis_recovers_the_pip_on_tilted_axes_where_the_thesis_cannot() {
    for hand in [Hand::Right, Hand::Left] {
        let chain = Chain::new(hand, 10.0, 12.0);
        let path = grasp(400, 2.0, 1.0, 6.0);
        let user_model = chain.model(AxesKind::User);
        let orth_model = chain.model(AxesKind::Orthogonal);
        let (user, _) = worst_pip(
            &UserAxisChain::new(&user_model, ChainOptions::default()).unwrap(),
            &chain,
            &path,
        );
        let (thesis, _) = worst_pip(
            &ThesisTriangulation::new(&orth_model).unwrap(),
            &chain,
            &path,
        );
        assert!(user < 1e-6, "{hand}: user-axis PIP off by {user} mm");
        assert!(
            thesis > 1.0,
            "{hand}: thesis only {thesis} mm off on 12° tilted axes"
        );
    }
}

#[test]
fn over_extension_is_solved_on_the_right_side_for_both_hands() {
    for hand in [Hand::Right, Hand::Left] {
        let chain = Chain::new(hand, 8.0, 8.0);
        let user_model = chain.model(AxesKind::User);
        for method in IkMethod::ALL {
            let model = if method == IkMethod::Thesis {
                chain.model(AxesKind::Orthogonal)
            } else {
                user_model.clone()
            };
            let ik = solver(method, &model).unwrap();
            for (q, posture) in [
                (
                    Posture::deg(-15.0, -1.0, -20.0, -12.0),
                    IkPosture::OverExtension,
                ),
                (
                    Posture::deg(-5.0, 0.0, -8.0, -3.0),
                    IkPosture::OverExtension,
                ),
                (Posture::deg(30.0, 3.0, 45.0, 30.0), IkPosture::Flexion),
            ] {
                let hand_pose = Pose::identity();
                let poses = chain.receiver_poses(&q, &hand_pose);
                let s = ik.solve(&poses[0], &poses[3], None).unwrap();
                let truth = chain.joints(&q, &hand_pose);
                let err = (s.joints.pip - truth.pip).norm();
                // The mirror solution is the PIP reflected across the MP-DIP line, 2h
                // away: nearer the truth than h is the right side.
                let md = truth.dip - truth.mp;
                let h = (truth.pip - truth.mp).cross(&md).norm() / md.norm();
                let bound = if method == IkMethod::UserAxis {
                    1e-6
                } else {
                    h
                };
                assert!(
                    err < bound,
                    "{hand} {method} {q:?}: PIP {err} mm off (mirror at {})",
                    2.0 * h
                );
                assert_eq!(s.posture, posture, "{hand} {method} {q:?}");
            }
        }
    }
}

#[test]
fn refined_chain_is_exact_whatever_the_model_s_mp_axis() {
    // The chain's MP has a twist about the bone: a ball joint, so neither the
    // MP's abduction nor a model MP axis off the true one breaks the fit.
    use phalanx_core::math::{Rotation3, Vector3};
    let chain = Chain::new(Hand::Right, 9.0, 9.0);
    for off_deg in [0.0, 4.0] {
        let mut model = chain.model(AxesKind::User);
        let turn = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(1.0, 0.0, 1.0)),
            f64::to_radians(off_deg),
        );
        model.joints.mp.axis_in_parent = turn * model.joints.mp.axis_in_parent;
        model.axes.mp = turn * model.axes.mp;
        let ik = UserAxisChain::new(&model, ChainOptions::default()).unwrap();
        for q in [
            Posture::deg(40.0, 0.0, 60.0, 40.0),
            Posture::deg(55.0, 6.0, 80.0, 50.0),
            Posture::deg(-10.0, -3.0, -15.0, -10.0),
        ] {
            let poses = chain.receiver_poses(&q, &Pose::identity());
            let s = ik.solve(&poses[0], &poses[3], None).unwrap();
            let truth = chain.joints(&q, &Pose::identity());
            assert!(
                (s.joints.pip - truth.pip).norm() < 1e-6,
                "{off_deg}° {q:?} {s:?}"
            );
            assert!(
                s.residual_mm < 1e-6,
                "{off_deg}° {q:?}: residual {}",
                s.residual_mm
            );
            assert!((s.angles.pip_rad - q.pip).abs() < 1e-6);
            assert!((s.angles.dip_rad - q.dip).abs() < 1e-6);
            if off_deg == 0.0 {
                // The model's own MP: the twist stays at none, abduction is the true one.
                assert!(s.angles.mp_twist_rad.abs() < 1e-6, "{q:?} {s:?}");
                assert!((s.angles.mp_abduction_rad - q.mp_abd).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn a_stretched_frame_puts_the_pip_on_the_mp_dip_line() {
    let chain = Chain::new(Hand::Right, 0.0, 0.0);
    let model = chain.model(AxesKind::Orthogonal);
    let ik = ThesisTriangulation::new(&model).unwrap();
    let mut poses = chain.receiver_poses(&Posture::default(), &Pose::identity());
    // Pull the hand back 2 mm: no triangle closes.
    poses[0].translation.x -= 2.0;
    let s = ik.solve(&poses[0], &poses[3], None).unwrap();
    assert_eq!(s.posture, IkPosture::Stretched);
    assert!((s.miss_mm - 2.0).abs() < 1e-9);
    let dm = (s.joints.mp - s.joints.dip).normalize();
    let dp = s.joints.pip - s.joints.dip;
    assert!((dp.norm() - 24.5).abs() < 1e-9);
    assert!(dp.normalize().dot(&dm) > 1.0 - 1e-12);
    // The user-axis closed form takes the circle's point nearest the sphere and
    // reports the same miss.
    let user = UserAxisChain::new(&chain.model(AxesKind::User), ChainOptions::default()).unwrap();
    let s = user.solve(&poses[0], &poses[3], None).unwrap();
    assert_eq!(s.posture, IkPosture::Stretched);
    assert!((s.miss_mm - 2.0).abs() < 1e-6, "{}", s.miss_mm);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn solutions_respect_the_bones_and_the_dip_circle(
        flex in -15.0..70.0f64, abd in -5.0..8.0f64, pip in -15.0..100.0f64,
        tilt_pip in -15.0..15.0f64, tilt_dip in -15.0..15.0f64,
    ) {
        let dip = 0.7 * pip;
        let chain = Chain::new(Hand::Right, tilt_pip, tilt_dip);
        let q = Posture::deg(flex, abd, pip, dip);
        let poses = chain.receiver_poses(&q, &Pose::identity());
        let model = chain.model(AxesKind::User);
        let user = UserAxisChain::new(&model, ChainOptions::default()).unwrap();
        let s = user.solve(&poses[0], &poses[3], None).unwrap();
        let truth = chain.joints(&q, &Pose::identity());
        prop_assert!((s.joints.pip - truth.pip).norm() < 1e-6, "user {:?}", s);
        prop_assert!(((s.joints.pip - s.joints.mp).norm() - 41.0).abs() < 1e-6);
        // The PIP keeps its distance from the DIP axis and its place along it.
        let a = poses[3].transform_vector(&model.joints.dip.axis_in_child);
        let ref_off = chain.reference.pip - chain.reference.dip;
        let off = s.joints.pip - s.joints.dip;
        prop_assert!((off.dot(&a) - ref_off.dot(&chain.axes.dip)).abs() < 1e-6);

        // The thesis's triangle always closes with both bone lengths (law of cosines).
        let thesis = ThesisTriangulation::new(&chain.model(AxesKind::Orthogonal)).unwrap();
        let t = thesis.solve(&poses[0], &poses[3], None).unwrap();
        prop_assert!(((t.joints.pip - t.joints.dip).norm() - 24.5).abs() < 1e-6);
        // The triangle closes with the proximal length too when the MP lies in the
        // plane the method turns in (its residual is that distance).
        if t.posture != IkPosture::Stretched && t.residual_mm < 1e-9 {
            prop_assert!(((t.joints.pip - t.joints.mp).norm() - 41.0).abs() < 1e-6);
        }
    }
}

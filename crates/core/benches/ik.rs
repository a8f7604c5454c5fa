//! Per-frame cost of the two-receiver IKs, and of the `k` crate's Jacobian IK on
//! the same chain and frames, side by side (targets: user-axis ≤ 5 µs, thesis ≤ 1 µs a frame).
//!
//! `cargo bench -p phalanx-core --bench ik`
// The known chain of the tests is shared; its helpers unwrap on constants.
#![allow(clippy::unwrap_used, missing_docs)]

#[path = "../tests/ik_support/chain.rs"]
mod chain;

use chain::{Chain, grasp, two_receiver_frames};
use criterion::{Criterion, criterion_group, criterion_main};
use k::InverseKinematicsSolver as _;
use k::nalgebra as na30;
use phalanx_core::kinematics::ik::{
    ChainOptions, IkSolution, InverseKinematics, ThesisTriangulation, UserAxisChain,
};
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::model::{AxesKind, FingerModel};
use phalanx_core::pose::Pose;
use phalanx_core::sample::Hand;
use std::hint::black_box;

fn v30(v: &Vector3) -> na30::Vector3<f64> {
    na30::Vector3::new(v.x, v.y, v.z)
}

fn pose30(p: &Pose) -> na30::Isometry3<f64> {
    let m = p.rotation.matrix();
    let r = na30::Matrix3::from_fn(|i, j| m[(i, j)]);
    na30::Isometry3::from_parts(
        na30::Translation3::from(v30(&p.translation)),
        na30::UnitQuaternion::from_matrix(&r),
    )
}

/// The same five-angle chain as `UserAxisChain`'s, as a `k` serial chain in the
/// dorsum's reference coordinates: MP abduction (about the proximal segment frame's
/// `z`, fixed in the dorsum), MP flexion, MP twist (about the proximal bone), PIP,
/// DIP, ending in a frame at the DIP centre.
fn k_chain(model: &FingerModel) -> (k::SerialChain<f64>, Point3) {
    let r = &model.reference;
    let c_mp = model
        .reference_receivers
        .dorsum
        .transform_point(&model.joints.mp.centre_in_parent_mm);
    let c_dip = model
        .reference_receivers
        .distal
        .transform_point(&model.joints.dip.centre_in_child_mm);
    let a_mp = model
        .reference_receivers
        .dorsum
        .transform_vector(&model.joints.mp.axis_in_parent);
    let a_abd = -(model.reference_receivers.proximal.rotation
        * (model.segment_in_receiver.proximal * Vector3::z()));
    let a_twist = (r.pip - c_mp).normalize();
    let a_dip = model
        .reference_receivers
        .distal
        .transform_vector(&model.joints.dip.axis_in_child);
    let revolute = |name: &str, at: Vector3, axis: &Vector3, lim: (f64, f64)| {
        k::NodeBuilder::new()
            .name(name)
            .translation(na30::Translation3::from(v30(&at)))
            .joint_type(k::JointType::Rotational {
                axis: na30::Unit::new_normalize(v30(axis)),
            })
            .limits(Some(k::joint::Range::new(
                lim.0.to_radians(),
                lim.1.to_radians(),
            )))
            .into_node()
    };
    let j1 = revolute("mp_abduction", c_mp.coords, &a_abd, (-40.0, 40.0));
    let j2 = revolute("mp_flexion", Vector3::zeros(), &a_mp, (-50.0, 110.0));
    let j3 = revolute("mp_twist", Vector3::zeros(), &a_twist, (-30.0, 30.0));
    let j4 = revolute("pip", r.pip - c_mp, &model.axes.pip, (-40.0, 130.0));
    let j5 = revolute("dip", c_dip - r.pip, &a_dip, (-45.0, 110.0));
    let end = k::NodeBuilder::new()
        .name("dip_frame")
        .joint_type(k::JointType::Fixed)
        .into_node();
    j2.set_parent(&j1);
    j3.set_parent(&j2);
    j4.set_parent(&j3);
    j5.set_parent(&j4);
    end.set_parent(&j5);
    (k::SerialChain::from_end(&end), c_dip)
}

fn bench_ik(c: &mut Criterion) {
    let chain = Chain::new(Hand::Right, 10.0, 10.0);
    let user_model = chain.model(AxesKind::User);
    let orth_model = chain.model(AxesKind::Orthogonal);
    let path = grasp(480, 2.0, 0.5, 4.0);
    let frames = two_receiver_frames(&chain, &path, 0.1, 0.1, 11);
    let poses: Vec<(Pose, Pose)> = frames
        .iter()
        .map(|f| (*f.pose(1).unwrap(), *f.pose(4).unwrap()))
        .collect();
    let n = poses.len();

    let thesis = ThesisTriangulation::new(&orth_model).unwrap();
    let user = UserAxisChain::new(&user_model, ChainOptions::default()).unwrap();

    let mut group = c.benchmark_group("ik per frame");
    group.bench_function("thesis", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % n;
            let (d, t) = &poses[i];
            black_box(thesis.solve(black_box(d), black_box(t), None).unwrap())
        });
    });
    // Frame after frame, each solve continuing the last (as the tracker feeds it).
    let chained = |b: &mut criterion::Bencher, chain: &UserAxisChain| {
        let mut i = 0;
        let mut prev: Option<IkSolution> = None;
        b.iter(|| {
            i = (i + 1) % n;
            if i == 0 {
                prev = None;
            }
            let (d, t) = &poses[i];
            let s = chain
                .solve(black_box(d), black_box(t), prev.as_ref())
                .unwrap();
            prev = Some(s);
            black_box(s)
        });
    };
    group.bench_function("user-axis", |b| chained(b, &user));

    // The closed form and root choice alone: what the refinement costs on top.
    let closed = UserAxisChain::new(
        &user_model,
        ChainOptions {
            max_iterations: 0,
            ..ChainOptions::default()
        },
    )
    .unwrap();
    group.bench_function("user-axis without refinement", |b| chained(b, &closed));

    // k: the target is the distal receiver's motion in the dorsum's reference
    // coordinates, applied to the DIP frame; computed per frame as in `UserAxisChain`.
    let (arm, c_dip) = k_chain(&user_model);
    let solver = k::JacobianIkSolver::new(0.001, 0.001, 0.5, 100);
    // Five joints, six constraints: k wants as many constraints as joints; keep the
    // DIP position and the turns about the bone (world x here) and the flexion
    // direction (world y).
    let constraints = k::Constraints {
        rotation_z: false,
        ..k::Constraints::default()
    };
    let dorsum_ref = user_model.reference_receivers.dorsum;
    let distal_ref_inv = user_model.reference_receivers.distal.inverse();
    let target = |d: &Pose, t: &Pose| {
        let dorsum_motion = *d * dorsum_ref.inverse();
        let m = dorsum_motion.inverse() * *t * distal_ref_inv;
        pose30(&(m * Pose::new(phalanx_core::math::Rotation3::identity(), c_dip.coords)))
    };
    // Undamped Jacobian steps diverge from the straight finger, where the chain is
    // singular; start k where a live system would: at the first frame's solution
    // (here the user-axis one), then warm from frame to frame.
    let [flex, abd, pip, dip, twist] = user
        .solve(&poses[0].0, &poses[0].1, None)
        .unwrap()
        .angles
        .to_array();
    let start = [abd, flex, twist, pip, dip];
    arm.set_joint_positions_clamped(&start);
    // Accuracy of each on these noisy frames, outside the timing: PIP against truth.
    let mut err_k = 0.0;
    let mut err_user = 0.0;
    let mut fails = 0;
    let mut iterations = 0;
    let mut prev = None;
    for ((d, t), (q, hand)) in poses.iter().zip(&path) {
        let truth = chain.joints(q, hand);
        if let Err(e) = solver.solve_with_constraints(&arm, &target(d, t), &constraints) {
            if fails == 0 {
                let s = user.solve(d, t, None).unwrap();
                eprintln!(
                    "k: {e}; k angles {:?}, user-axis {:?}",
                    arm.joint_positions(),
                    s.angles.to_array()
                );
            }
            fails += 1;
        }
        arm.update_transforms();
        let pip_ref = arm
            .iter()
            .nth(3)
            .unwrap()
            .world_transform()
            .unwrap()
            .translation
            .vector;
        let dorsum_motion = *d * dorsum_ref.inverse();
        let pip_k = dorsum_motion.transform_point(&Point3::new(pip_ref.x, pip_ref.y, pip_ref.z));
        err_k += (pip_k - truth.pip).norm();
        let s = user.solve(d, t, prev.as_ref()).unwrap();
        err_user += (s.joints.pip - truth.pip).norm();
        iterations += s.iterations;
        prev = Some(s);
    }
    eprintln!(
        "mean PIP error on the bench frames: user-axis {:.3} mm ({:.1} Levenberg-Marquardt iterations a frame), k Jacobian {:.3} mm ({fails} of {n} frames did not converge)",
        err_user / n as f64,
        iterations as f64 / n as f64,
        err_k / n as f64
    );
    arm.set_joint_positions_clamped(&start);
    group.bench_function("k Jacobian IK (same chain)", |b| {
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % n;
            if i == 0 {
                arm.set_joint_positions_clamped(&start);
            }
            let (d, t) = &poses[i];
            let goal = target(d, t);
            let _ = black_box(solver.solve_with_constraints(&arm, &goal, &constraints));
            black_box(arm.end_transform())
        });
    });
    group.finish();
}

criterion_group!(benches, bench_ik);
criterion_main!(benches);

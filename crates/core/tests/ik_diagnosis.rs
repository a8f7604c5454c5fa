//! Where the two-receiver IK's error comes from: the IK run on models with some of
//! the estimated parameters replaced by the simulator's true ones.
#![allow(
    clippy::unwrap_used,
    clippy::struct_excessive_bools,
    clippy::format_push_string,
    clippy::cast_possible_truncation
)]

use phalanx_core::capture::{JointSample, Truth};
use phalanx_core::kinematics::evaluation::error_against_truth;
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::model::{AxesKind, BuildOptions, FingerModel, JointInReceivers, build_model};
use phalanx_core::synth::{SimConfig, Subject, TWO_RECEIVER_TRIAL, simulate_session};

#[derive(Clone, Copy)]
struct Parts {
    mp: bool,
    pip: bool,
    dip: bool,
    axes: bool,
}

/// The model with the chosen parts replaced by the truth (in the estimated reference
/// receiver poses, which hold no artefact at the reference posture).
fn with_truth(model: &FingerModel, truth: &Truth, parts: Parts) -> FingerModel {
    let mut m = model.clone();
    if parts.mp {
        m.reference.mp = truth.reference.mp;
    }
    if parts.pip {
        m.reference.pip = truth.reference.pip;
    }
    if parts.dip {
        m.reference.dip = truth.reference.dip;
        m.reference.tip = truth.reference.tip;
    }
    if parts.axes && m.axes_kind == AxesKind::User {
        m.axes = truth.axes;
    }
    let r = m.reference;
    m.lengths_mm.proximal = (r.mp - r.pip).norm();
    m.lengths_mm.middle = (r.pip - r.dip).norm();
    m.lengths_mm.distal = (r.dip - r.tip).norm();
    let refs = m.reference_receivers;
    let j = |c, a, parent: &phalanx_core::pose::Pose, child: &phalanx_core::pose::Pose| {
        JointInReceivers {
            centre_in_parent_mm: parent.inverse_transform_point(c),
            centre_in_child_mm: child.inverse_transform_point(c),
            axis_in_parent: parent.inverse_transform_vector(a),
            axis_in_child: child.inverse_transform_vector(a),
        }
    };
    m.joints.mp = j(&r.mp, &m.axes.mp, &refs.dorsum, &refs.proximal);
    m.joints.pip = j(&r.pip, &m.axes.pip, &refs.proximal, &refs.middle);
    m.joints.dip = j(&r.dip, &m.axes.dip, &refs.middle, &refs.distal);
    m.tip_in_distal_mm = refs.distal.inverse_transform_point(&r.tip);
    m
}

#[test]
#[ignore = "diagnostic: prints where the error comes from"]
fn error_budget() {
    let mut subjects: Vec<Subject> = ["A", "B", "C", "D", "E"]
        .iter()
        .map(|id| Subject::preset(id).unwrap())
        .collect();
    subjects.extend((0..20).map(|seed| Subject::random(1000 + seed)));
    let none = Parts {
        mp: false,
        pip: false,
        dip: false,
        axes: false,
    };
    let variants = [
        ("est", none),
        (
            "all",
            Parts {
                mp: true,
                pip: true,
                dip: true,
                axes: true,
            },
        ),
        ("mp", Parts { mp: true, ..none }),
        ("pip", Parts { pip: true, ..none }),
        ("dip", Parts { dip: true, ..none }),
        ("axes", Parts { axes: true, ..none }),
        (
            "centres",
            Parts {
                mp: true,
                pip: true,
                dip: true,
                axes: false,
            },
        ),
    ];
    println!(
        "subject: centre errors mp pip dip | axis err deg pip dip | PIP mean user [thesis] per variant"
    );
    for (i, s) in subjects.iter().enumerate() {
        let config = SimConfig {
            seed: i as u64,
            two_receiver_s: 8.0,
            ..SimConfig::default()
        };
        let session = simulate_session(s, &config);
        let build = |axes| {
            build_model(
                &session.capture,
                &BuildOptions {
                    axes,
                    ..BuildOptions::default()
                },
            )
            .unwrap()
        };
        let (user, orth) = (build(AxesKind::User), build(AxesKind::Orthogonal));
        let trial = session.capture.trial(TWO_RECEIVER_TRIAL).unwrap();
        let truth: &[JointSample] = &session
            .truth_joints
            .iter()
            .find(|r| r.name == TWO_RECEIVER_TRIAL)
            .unwrap()
            .joints;
        let t = &session.truth;
        let mut line = format!(
            "{:>12}: {:.2} {:.2} {:.2} | {:.1} {:.1} |",
            s.id,
            (user.reference.mp - t.reference.mp).norm(),
            (user.reference.pip - t.reference.pip).norm(),
            (user.reference.dip - t.reference.dip).norm(),
            user.axes.pip.angle(&t.axes.pip).to_degrees(),
            user.axes.dip.angle(&t.axes.dip).to_degrees(),
        );
        for (name, parts) in variants {
            let u = error_against_truth(
                &with_truth(&user, t, parts),
                IkMethod::UserAxis,
                &trial.frames,
                truth,
            )
            .unwrap();
            let th = error_against_truth(
                &with_truth(&orth, t, parts),
                IkMethod::Thesis,
                &trial.frames,
                truth,
            )
            .unwrap();
            line += &format!(" {name} {:.3} [{:.3}]", u.pip.mean_mm, th.pip.mean_mm);
        }
        println!("{line}");
    }
}

/// The frames of one subject where the user-axis PIP is far off, with the chain's
/// state: `IK_SUBJECT=random-1010 IK_INDEX=15`.
#[test]
#[ignore = "diagnostic: prints the worst frames of one subject"]
fn worst_frames() {
    use phalanx_core::kinematics::tracker::Tracker;
    use phalanx_core::sample::Joint;
    let index: u64 = std::env::var("IK_INDEX")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15);
    let subject = if index < 5 {
        Subject::preset(["A", "B", "C", "D", "E"][index as usize]).unwrap()
    } else {
        Subject::random(1000 + index - 5)
    };
    let config = SimConfig {
        seed: index,
        two_receiver_s: 8.0,
        ..SimConfig::default()
    };
    let session = simulate_session(&subject, &config);
    let user = build_model(
        &session.capture,
        &BuildOptions {
            axes: AxesKind::User,
            ..BuildOptions::default()
        },
    )
    .unwrap();
    let trial = session.capture.trial(TWO_RECEIVER_TRIAL).unwrap();
    let truth: &[JointSample] = &session
        .truth_joints
        .iter()
        .find(|r| r.name == TWO_RECEIVER_TRIAL)
        .unwrap()
        .joints;
    let truth_pip: std::collections::HashMap<u64, phalanx_core::math::Point3> = truth
        .iter()
        .filter(|s| s.joint == Joint::Pip)
        .map(|s| (s.frame, s.position))
        .collect();
    let mut tracker = Tracker::new(&user, IkMethod::UserAxis).unwrap();
    for (i, f) in trial.frames.iter().enumerate() {
        let Some(t) = tracker.feed(f).tracked().copied() else {
            continue;
        };
        let e = (t.solution.joints.pip - truth_pip[&t.frame]).norm();
        if e > 1.5 || i % 100 == 0 {
            let q = t.solution.angles.to_array().map(f64::to_degrees);
            println!(
                "{i:5} err {e:6.3} q [{:6.1} {:5.1} {:6.1} {:6.1} {:5.1}] res {:.3} miss {:.3} it {} {:?}",
                q[0],
                q[1],
                q[2],
                q[3],
                q[4],
                t.solution.residual_mm,
                t.solution.miss_mm,
                t.solution.iterations,
                t.solution.posture
            );
        }
    }
}

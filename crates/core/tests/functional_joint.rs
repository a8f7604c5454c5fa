//! `functional_joint::analyse` on simulated finger sessions, against the simulator's
//! truth: between the dorsum and proximal receivers it must find the MP, between the
//! proximal and middle the PIP, between the middle and distal the DIP.
//!
//! Tolerances, from what the simulation puts between the estimate and the truth:
//! - axis direction: the receivers' noise (0.05° per axis) over a 60-90° range tilts a
//!   SARA axis by hundredths of a degree, and the skin artefact (up to 1° at full
//!   flexion) by a fraction of a degree; the MP also abducts as it flexes (the truth's
//!   MP axis is its pure flexion axis, the hinge fitted over the grasp a mean of
//!   flexion and that coupled abduction), which tilts its axis by up to a few degrees.
//!   PIP and DIP within 1.5°, MP within 5°.
//! - centre: the true centre's distance from the fitted axis line. The skin under the
//!   proximal and middle receivers slides up to 1 mm at full flexion (the subject's own
//!   artefact) and plain SCoRE averages that slide into the centre (the reason the model
//!   builder solves a drift): PIP and DIP within 2 mm; the MP's coupled abduction moves
//!   its best fixed point by about the same again: within 3 mm.
//! - range: the angle about the axis against the true bones' angle change, which differ
//!   by the skin artefact's 1° and, for a tilted axis, by the projection: within 4°.

#![allow(clippy::unwrap_used, missing_docs)]

use phalanx_core::functional_joint::{FunctionalJointOptions, JointKind, analyse};
use phalanx_core::joint::distance_to_line;
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::pose::{Pose, mean_pose};
use phalanx_core::sample::{Frame, Hand, Joint, Segment};
use phalanx_synth::{SimConfig, Subject, simulate_session};

struct Case {
    joint: Joint,
    parent: Segment,
    child: Segment,
    axis_deg: f64,
    centre_mm: f64,
}

const CASES: [Case; 3] = [
    Case {
        joint: Joint::Mp,
        parent: Segment::Dorsum,
        child: Segment::Proximal,
        axis_deg: 5.0,
        centre_mm: 3.0,
    },
    Case {
        joint: Joint::Pip,
        parent: Segment::Proximal,
        child: Segment::Middle,
        axis_deg: 1.5,
        centre_mm: 2.0,
    },
    Case {
        joint: Joint::Dip,
        parent: Segment::Middle,
        child: Segment::Distal,
        axis_deg: 1.5,
        centre_mm: 2.0,
    },
];
const RANGE_DEG: f64 = 4.0;

fn mean_reference(frames: &[Frame], station: u8) -> Pose {
    let poses: Vec<Pose> = frames
        .iter()
        .filter_map(|f| f.pose(station).copied())
        .collect();
    mean_pose(&poses).unwrap()
}

/// The true bone angle change over the grasp: the child bone's direction relative to
/// the parent bone (the dorsum receiver's frame stands for the metacarpal).
fn true_range_deg(
    joint: Joint,
    truth: &[phalanx_core::capture::JointSample],
    grasp: &[Frame],
    dorsum: u8,
) -> f64 {
    let at = |frame: u64, j: Joint| {
        truth
            .iter()
            .find(|s| s.frame == frame && s.joint == j)
            .map(|s| s.position)
    };
    let mut angles = Vec::new();
    let mut first: Option<(Vector3, Vector3)> = None;
    for f in grasp {
        let (Some(mp), Some(pip), Some(dip), Some(tip)) = (
            at(f.frame, Joint::Mp),
            at(f.frame, Joint::Pip),
            at(f.frame, Joint::Dip),
            at(f.frame, Joint::Tip),
        ) else {
            continue;
        };
        if joint == Joint::Mp {
            // The metacarpal is the dorsum receiver's frame: the proximal bone's turn in it.
            let Some(d) = f.pose(dorsum) else { continue };
            let bone = d.inverse_transform_vector(&(pip - mp));
            let (b0, _) = *first.get_or_insert((bone, bone));
            angles.push(bone.angle(&b0).to_degrees());
            continue;
        }
        let (parent_dir, child_dir) = match joint {
            Joint::Pip => (pip - mp, dip - pip),
            _ => (dip - pip, tip - dip),
        };
        let (p0, c0) = *first.get_or_insert((parent_dir, child_dir));
        let a0 = p0.angle(&c0);
        angles.push((parent_dir.angle(&child_dir) - a0).to_degrees());
    }
    let lo = angles.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = angles.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    hi - lo
}

fn check(subject: &str, seed: u64, hand: Hand) {
    let config = SimConfig {
        hand,
        keep_every: 4,
        seed,
        ..SimConfig::default()
    };
    let session = simulate_session(&Subject::from_id(subject, seed), &config);
    let c = &session.capture;
    let map = &c.meta.stations;
    let truth_grasp = &session
        .truth_joints
        .iter()
        .find(|t| t.name == "grasp")
        .unwrap()
        .joints;
    for case in &CASES {
        let (ps, cs) = (
            map.station(case.parent).unwrap(),
            map.station(case.child).unwrap(),
        );
        let frames: Vec<(f64, Pose, Pose)> = c
            .grasp
            .iter()
            .filter_map(|f| Some((f.t_s, *f.pose(ps)?, *f.pose(cs)?)))
            .collect();
        let j = analyse(&frames, &FunctionalJointOptions::default()).unwrap();
        let what = format!("{subject} {hand} {}", case.joint);
        assert_eq!(j.kind, JointKind::Hinge, "{what}: {:?}", j.warnings);
        // A point where the motion fixes one, else the axis line's point: either lies
        // on the axis, and the truth is compared with the axis line.
        let (centre_in_parent, centre_in_child): (Point3, Point3) = j
            .centre
            .map(|c| (c.in_parent_mm, c.in_child_mm))
            .or(j
                .axis_line
                .map(|l| (l.point_in_parent_mm, l.point_in_child_mm)))
            .unwrap_or_else(|| panic!("{what}: no centre: {}", j.verdict));
        // Into the world at the reference posture, where the truth is.
        let parent_ref = mean_reference(&c.reference, ps);
        let axis_world = parent_ref.transform_vector(&j.axis_in_parent);
        let axes = &session.truth.axes;
        let true_axis = match case.joint {
            Joint::Mp => axes.mp,
            Joint::Pip => axes.pip,
            _ => axes.dip,
        };
        let axis_err = axis_world.angle(&true_axis).to_degrees();
        let true_centre =
            parent_ref.inverse_transform_point(&session.truth.reference.get(case.joint));
        let centre_err = distance_to_line(&true_centre, &centre_in_parent, &j.axis_in_parent);
        let range_err = (j.angle_deg.range
            - true_range_deg(
                case.joint,
                truth_grasp,
                &c.grasp,
                map.station(Segment::Dorsum).unwrap(),
            ))
        .abs();
        eprintln!(
            "{what}: axis {axis_err:.2}°, centre {centre_err:.2} mm off the axis, range {:.1}° ({range_err:.2}° off), off-axis {:.2}°, halves {:?} mm",
            j.angle_deg.range, j.off_axis_rms_deg, j.centre_halves_mm
        );
        assert!(axis_err < case.axis_deg, "{what}: axis {axis_err}°");
        assert!(
            centre_err < case.centre_mm,
            "{what}: centre {centre_err} mm"
        );
        assert!(range_err < RANGE_DEG, "{what}: range {range_err}°");
        assert!(centre_in_child.coords.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn joints_between_the_finger_receivers_are_the_models_mp_pip_dip() {
    check("A", 1, Hand::Right);
    check("B", 2, Hand::Right);
    check("random", 7, Hand::Left);
}

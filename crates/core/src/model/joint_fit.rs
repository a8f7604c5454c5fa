//! One joint from the grasp (thesis 4-1-2, METHODS §4-6): its cycles, the SCoRE centre,
//! the SARA or line-fit axis, the MP's reference-posture axis and, when asked, the
//! drifting-offset centre solve, all in the parent receiver's frame.

use super::{
    AxisMethod, BuildOptions, CycleTimes, DriftDiagnostics, Finding, JointQuality, ModelError,
};
use crate::cycles::extract_cycles;
use crate::joint::{
    DriftFit, Picked, PosePairs, distance_to_line, flexion_axis_at_reference, flexion_sign_with,
    motion_in_parent, relative_rotation, sara_axis, score_pairs, score_with_drift_pairs,
    thesis_axis, twist_angle,
};
use crate::math::{Point3, Rotation3, Vector3};
use crate::pose::{Pose, rotation_angle};
use crate::sample::{Frame, Joint, Segment, Station};

/// Which of a joint's two receivers have their drift solved in its centre fit (parent,
/// child).
///
/// The proximal and middle receivers sit on the soft dorsal skin of the phalanges, which
/// the flexion of the joints at both ends of the bone stretches and folds; the dorsum
/// receiver sits over the metacarpals, which the finger's flexion does not deform, and
/// the fingertip receiver on the nail, which is fixed to the distal phalanx: MP solves the
/// proximal receiver's drift against the rigid dorsum, DIP the middle receiver's against
/// the rigid nail. The PIP has a sliding receiver on both sides, and solving both drifts
/// is ill-conditioned (a shift of the centre balanced by opposite drifts shows only at
/// third order in the angle, with one side at second: `score_with_drift`), so it takes
/// the middle receiver's drift from the DIP solve, carried over the short middle phalanx
/// (~25 mm, so a receiver turn of 1° moves it by < 0.5 mm between the two centres), and
/// solves the proximal receiver's.
pub fn drifting_receivers(joint: Joint) -> (bool, bool) {
    match joint {
        Joint::Mp => (false, true),
        Joint::Pip | Joint::Dip | Joint::Tip => (true, false),
    }
}

/// The white-noise part of a SCoRE fit's residual, mm (3-D RMS), from runs of
/// consecutive frames.
///
/// The residual `r_i = t_P + R_P c_P − t_C − R_C c_C` of a fit holds the receivers'
/// white noise and whatever the model does not describe (soft-tissue artefact, the
/// tracker's systematic error); the latter is smooth in time, the noise is not. The
/// second difference `r_{i+1} − 2 r_i + r_{i−1}` of white noise has six times its
/// variance and takes out anything smooth, so `√(mean |Δ²r|² / 6)` is the noise alone
/// (to the extent that the smooth part does not bend within three frames: at 30 frames a
/// second during a grasp, 4° of flexion per frame, it is a few percent of it).
/// `None` with fewer than 10 second differences.
pub fn residual_noise_floor_mm(
    fit: &crate::joint::ScoreFit,
    runs: &[Vec<(Pose, Pose)>],
) -> Option<f64> {
    noise_floor(fit, runs.iter().map(Vec::as_slice))
}

/// [`residual_noise_floor_mm`] over runs of any [`PosePairs`].
fn noise_floor<'r, P: PosePairs + ?Sized + 'r>(
    fit: &crate::joint::ScoreFit,
    runs: impl Iterator<Item = &'r P>,
) -> Option<f64> {
    let residual = |(p, c): (&Pose, &Pose)| {
        p.translation + p.rotation * fit.centre_in_parent.coords
            - c.translation
            - c.rotation * fit.centre_in_child.coords
    };
    let mut sum = 0.0;
    let mut n = 0usize;
    for run in runs {
        // The last two residuals: the second difference of each three in a row.
        let mut last: [Option<Vector3>; 2] = [None, None];
        for i in 0..run.count() {
            let r = residual(run.pair(i));
            if let [Some(r0), Some(r1)] = last {
                sum += (r - 2.0 * r1 + r0).norm_squared();
                n += 1;
            }
            last = [last[1], Some(r)];
        }
    }
    (n >= 10).then(|| (sum / n as f64 / 6.0).sqrt())
}

/// One joint's estimate in its parent receiver's frame.
pub(super) struct JointEstimate {
    /// The drifting-offset solve, when made.
    pub(super) drift: Option<DriftFit>,
    /// The relative rotation at the reference and the axis the drift's angle is taken about.
    pub(super) angle_frame: (Rotation3, Vector3),
    pub(super) point_in_parent: Point3,
    /// The direction along which `point_in_parent` is undetermined: the centre at the
    /// reference is where the line along it crosses the sagittal plane.
    pub(super) line_in_parent: Vector3,
    pub(super) axis_in_parent: Vector3,
    pub(super) quality: JointQuality,
}

/// Estimates one joint from the grasp (thesis 4-1-2, METHODS §4-6).
pub(super) fn estimate_joint(
    joint: Joint,
    grasp: &[Frame],
    stations: (Station, Station),
    segments: (Segment, Segment),
    reference: (&Pose, &Pose),
    options: &BuildOptions,
    known: &dyn Fn(&Frame) -> Option<(Vector3, Vector3)>,
) -> Result<JointEstimate, ModelError> {
    let name = joint.name();
    // The frames holding both receivers: their times, poses (not copied) and places in
    // the grasp.
    let mut t = Vec::with_capacity(grasp.len());
    let mut series: Vec<(&Pose, &Pose)> = Vec::with_capacity(grasp.len());
    let mut frame_of = Vec::with_capacity(grasp.len());
    for (k, f) in grasp.iter().enumerate() {
        if let (Some(p), Some(c)) = (f.pose(stations.0), f.pose(stations.1)) {
            t.push(f.t_s);
            series.push((p, c));
            frame_of.push(k);
        }
    }
    if series.len() < 20 {
        let (segment, station) = if grasp.iter().all(|f| f.pose(stations.0).is_none()) {
            (segments.0, stations.0)
        } else {
            (segments.1, stations.1)
        };
        return Err(ModelError::StationAbsent {
            recording: "grasp.csv".into(),
            segment,
            station,
            frames: series.len(),
            needed: 20,
        });
    }
    let rel_ref = relative_rotation(reference.0, reference.1);
    let motions: Vec<Rotation3> = series
        .iter()
        .map(|&(p, c)| motion_in_parent(&relative_rotation(p, c), &rel_ref))
        .collect();
    let angle: Vec<f64> = motions.iter().map(rotation_angle).collect();
    let cycles = extract_cycles(name, &t, &angle, &options.cycles)?;
    let picked = |index| Picked {
        series: &series,
        index,
    };
    let all_dynamic: Vec<usize> = cycles
        .cycles
        .iter()
        .flat_map(|c| c.dynamic.iter().copied())
        .collect();
    let fit = score_pairs(name, &picked(&all_dynamic), true)?;
    let sara = sara_axis(&fit);
    let sara_dir = sara.dir_in_parent * flexion_sign_with(&sara.dir_in_parent, &motions, &angle);
    let mut cycle_centres = Vec::with_capacity(cycles.cycles.len());
    let mut cycle_residual_rms_mm = Vec::with_capacity(cycles.cycles.len());
    for c in &cycles.cycles {
        let f = score_pairs(name, &picked(&c.dynamic), false)?;
        cycle_centres.push(f.centre_in_parent);
        cycle_residual_rms_mm.push(f.residual_rms_mm);
    }
    let thesis = thesis_axis(name, &cycle_centres);
    let thesis_line = thesis.as_ref().ok().map(|axis| {
        let a = axis.dir_in_parent;
        (
            axis.point_in_parent,
            a * flexion_sign_with(&a, &motions, &angle),
        )
    });
    let (mut point, mut dir, used) = match (options.axis_method, thesis_line) {
        (AxisMethod::Thesis, Some((e, a))) => (e, a, AxisMethod::Thesis),
        _ => (sara.point_in_parent, sara_dir, AxisMethod::Sara),
    };
    let mut line = dir;
    let reference_axis = if joint == Joint::Mp {
        flexion_axis_at_reference(&motions, &dir)
    } else {
        None
    };
    let reference_axis_from_hinge_deg = reference_axis.map(|a| a.angle(&dir).to_degrees());
    if options.mp_reference_axis
        && let Some(a) = reference_axis
    {
        dir = a;
    }
    // Runs of consecutive frames within each cycle's dynamic period, for the noise floor.
    let mut runs: Vec<Picked<'_>> = Vec::new();
    for c in &cycles.cycles {
        let mut start = 0;
        for k in 1..=c.dynamic.len() {
            if k == c.dynamic.len() || c.dynamic[k] != c.dynamic[k - 1] + 1 {
                runs.push(picked(&c.dynamic[start..k]));
                start = k;
            }
        }
    }
    let noise_floor = noise_floor(&fit, runs.iter());
    let mut drift_fit = None;
    let mut drift_diagnostics = None;
    if options.artefact_drift {
        // The signed flexion of each dynamic frame (the twist about the flexion axis),
        // and what the neighbouring joints already know of the receivers' drift.
        let mut pairs = Vec::with_capacity(all_dynamic.len());
        let mut angles = Vec::with_capacity(all_dynamic.len());
        let mut known_offsets = Vec::with_capacity(all_dynamic.len());
        let mut cycle_of = Vec::with_capacity(all_dynamic.len());
        for (k_cycle, c) in cycles.cycles.iter().enumerate() {
            for &i in &c.dynamic {
                if let Some(k) = known(&grasp[frame_of[i]]) {
                    pairs.push(i);
                    angles.push(twist_angle(&motions[i], &dir));
                    known_offsets.push(k);
                    cycle_of.push(k_cycle);
                }
            }
        }
        let drift = score_with_drift_pairs(
            name,
            &picked(&pairs),
            &angles,
            drifting_receivers(joint),
            &known_offsets,
        )?;
        // The same two solves on the even and on the odd cycles alone: how far each
        // centre moves with the data it is given.
        let half = |parity: usize| -> Option<(Point3, Point3)> {
            let keep: Vec<usize> = (0..pairs.len())
                .filter(|&i| cycle_of[i] % 2 == parity)
                .collect();
            let p: Vec<usize> = keep.iter().map(|&i| pairs[i]).collect();
            let a: Vec<f64> = keep.iter().map(|&i| angles[i]).collect();
            let k: Vec<(Vector3, Vector3)> = keep.iter().map(|&i| known_offsets[i]).collect();
            let p = Picked {
                series: &series,
                index: &p,
            };
            let d = score_with_drift_pairs(name, &p, &a, drifting_receivers(joint), &k).ok()?;
            let s = score_pairs(name, &p, true).ok()?;
            Some((d.centre_in_parent, s.centre_in_parent))
        };
        let off_axis = |a: &Point3, b: &Point3| {
            let v = a - b;
            (v - sara_dir * v.dot(&sara_dir)).norm()
        };
        let (split, plain_split) = match (half(0), half(1)) {
            (Some(even), Some(odd)) => (
                Some(off_axis(&even.0, &odd.0)),
                Some(off_axis(&even.1, &odd.1)),
            ),
            _ => (None, None),
        };
        let ratio = drift.residual_rms_mm / fit.residual_rms_mm.max(1e-12);
        drift_diagnostics = Some(DriftDiagnostics {
            residual_rms_mm: drift.residual_rms_mm,
            explained_fraction: (1.0 - ratio * ratio).clamp(0.0, 1.0),
            drift_per_90deg_mm: [
                drift.drift_in_parent.norm() * std::f64::consts::FRAC_PI_2,
                drift.drift_in_child.norm() * std::f64::consts::FRAC_PI_2,
            ],
            centre_shift_mm: off_axis(&drift.centre_in_parent, &sara.point_in_parent),
            split_shift_mm: split,
            plain_split_shift_mm: plain_split,
        });
        point = drift.centre_in_parent;
        line = drift.undetermined_in_parent;
        drift_fit = Some(drift);
    }
    let to_world = |v: &Vector3| reference.0.rotation * v;
    let quality = JointQuality {
        cycles: cycles
            .cycles
            .iter()
            .map(|c| CycleTimes {
                start_s: t[c.start],
                peak_s: t[c.peak],
                end_s: t[c.end],
                dynamic_frames: c.dynamic.len(),
            })
            .collect(),
        range_deg: cycles.range_deg,
        score_residual_rms_mm: fit.residual_rms_mm,
        singular_values: fit.singular_values,
        sara_axis: to_world(&sara_dir),
        thesis_axis: thesis_line.map(|(_, a)| to_world(&a)),
        thesis_axis_error: thesis.as_ref().err().cloned().map(Finding::Made),
        sara_thesis_angle_deg: thesis_line.map(|(_, a)| a.angle(&sara_dir).to_degrees()),
        axis_method_used: used,
        cycle_centre_to_sara_axis_mm: cycle_centres
            .iter()
            .map(|c| distance_to_line(c, &sara.point_in_parent, &sara_dir))
            .collect(),
        cycle_centre_to_thesis_axis_mm: thesis_line.map(|(e, a)| {
            cycle_centres
                .iter()
                .map(|c| distance_to_line(c, &e, &a))
                .collect()
        }),
        cycle_residual_rms_mm,
        tilt_from_plane_normal_deg: 0.0,
        drift: drift_diagnostics,
        residual_noise_floor_mm: noise_floor,
        reference_axis_from_hinge_deg,
    };
    Ok(JointEstimate {
        drift: drift_fit,
        angle_frame: (rel_ref, dir),
        point_in_parent: point,
        line_in_parent: line,
        axis_in_parent: dir,
        quality,
    })
}

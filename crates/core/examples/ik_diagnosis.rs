//! Where the two-receiver IK's error comes from: the IK run on models with some of
//! the estimated parameters replaced by the simulator's true ones.
#![allow(
    clippy::unwrap_used,
    clippy::struct_excessive_bools,
    clippy::format_push_string,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::cast_precision_loss,
    clippy::too_many_lines
)]

use phalanx_core::capture::{JointSample, Truth};
use phalanx_core::kinematics::evaluation::error_against_truth;
use phalanx_core::kinematics::ik::IkMethod;
use phalanx_core::model::{AxesKind, BuildOptions, FingerModel, JointInReceivers, build_model};
use phalanx_core::sample::Frame;
use phalanx_synth::{SimConfig, SimulatedSession, Subject, TWO_RECEIVER_TRIAL, simulate_session};

/// One simulated subject: its session (default noise and artefact, an 8-s
/// two-receiver trial) and both models built from it.
struct Case {
    subject: Subject,
    session: SimulatedSession,
    user: FingerModel,
    orth: FingerModel,
}

impl Case {
    /// Subject `index` of [`subject`]'s list, simulated with `index` as the noise seed.
    fn new(subject: Subject, index: u64) -> Self {
        let config = SimConfig {
            seed: index,
            two_receiver_s: 8.0,
            ..SimConfig::default()
        };
        let session = simulate_session(&subject, &config);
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
        Self {
            subject,
            session,
            user,
            orth,
        }
    }

    /// The two-receiver trial's frames.
    fn trial(&self) -> &[Frame] {
        &self
            .session
            .capture
            .trial(TWO_RECEIVER_TRIAL)
            .unwrap()
            .frames
    }

    /// The trial's true joint positions.
    fn truth(&self) -> &[JointSample] {
        &self
            .session
            .truth_joints
            .iter()
            .find(|r| r.name == TWO_RECEIVER_TRIAL)
            .unwrap()
            .joints
    }

    /// The thesis method's errors on the trial.
    fn thesis_errors(&self) -> phalanx_core::kinematics::evaluation::IkTruthErrors {
        error_against_truth(&self.orth, IkMethod::Thesis, self.trial(), self.truth()).unwrap()
    }
}

/// Subject `index`: 0-4 the presets A-E, then random subjects from `seed0`.
fn subject(index: u64, seed0: u64) -> Subject {
    match index {
        0..5 => Subject::preset(["A", "B", "C", "D", "E"][index as usize]).unwrap(),
        _ => Subject::random(seed0 + index - 5),
    }
}

/// The presets and 20 random subjects from `seed0`, each simulated as it is needed.
fn cases(seed0: u64) -> impl Iterator<Item = Case> {
    (0..25).map(move |i| Case::new(subject(i, seed0), i))
}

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

/// Both IKs' PIP error on the presets and random subjects 1000-1019 with the
/// estimated model and with parts of it replaced by the truth (`all`, `mp`,
/// `pip`, `dip`: that centre; `axes`; `centres`: all three centres):
/// `cargo run -p phalanx-core --release --example ik_diagnosis -- error_budget`. Measured (orientation weight 160 mm/rad): the user-axis
/// IK is at 0.10-0.22 mm with the true model (the device noise near the straight
/// finger), 0.13-0.35 mm with the true centres and the estimated axes, 0.20-0.80
/// mm with the estimated model; so the centres' error (0.1-1 mm from the grasp's
/// soft-tissue artefact) is the user-axis method's error, and no single centre
/// dominates. The thesis method with the true model is still at 0.3-2.9 mm: its
/// own assumption (the MP in the plane normal to the orthogonal axis).
fn error_budget() {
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
    for case in cases(1000) {
        let (user, orth) = (&case.user, &case.orth);
        let t = &case.session.truth;
        let mut line = format!(
            "{:>12}: {:.2} {:.2} {:.2} | {:.1} {:.1} |",
            case.subject.id,
            (user.reference.mp - t.reference.mp).norm(),
            (user.reference.pip - t.reference.pip).norm(),
            (user.reference.dip - t.reference.dip).norm(),
            user.axes.pip.angle(&t.axes.pip).to_degrees(),
            user.axes.dip.angle(&t.axes.dip).to_degrees(),
        );
        for (name, parts) in variants {
            let errors = |model, method| {
                error_against_truth(
                    &with_truth(model, t, parts),
                    method,
                    case.trial(),
                    case.truth(),
                )
                .unwrap()
            };
            let u = errors(user, IkMethod::UserAxis);
            let th = errors(orth, IkMethod::Thesis);
            line += &format!(" {name} {:.3} [{:.3}]", u.pip.mean_mm, th.pip.mean_mm);
        }
        println!("{line}");
    }
}

/// The frames of one subject where the user-axis PIP is far off, with the chain's
/// state, and how much of the error is a fixed offset in the dorsum receiver's
/// frame (the model's): `IK_INDEX=15` (0-4 the presets, then random 1000+).
fn worst_frames() {
    use phalanx_core::kinematics::tracker::Tracker;
    use phalanx_core::sample::Joint;
    let index: u64 = std::env::var("IK_INDEX")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15);
    let case = Case::new(subject(index, 1000), index);
    let (user, trial, truth) = (&case.user, case.trial(), case.truth());
    let truth_pip: std::collections::HashMap<u64, phalanx_core::math::Point3> = truth
        .iter()
        .filter(|s| s.joint == Joint::Pip)
        .map(|s| (s.frame, s.position))
        .collect();
    let mut tracker = Tracker::new(user, IkMethod::UserAxis).unwrap();
    let (mut sum_vec, mut sum_norm, mut count) = (phalanx_core::math::Vector3::zeros(), 0.0, 0.0);
    for (i, f) in trial.iter().enumerate() {
        let Some(t) = tracker.feed(f).tracked().copied() else {
            continue;
        };
        let e = (t.solution.joints.pip - truth_pip[&t.frame]).norm();
        let ev = f
            .pose(1)
            .unwrap()
            .inverse_transform_vector(&(t.solution.joints.pip - truth_pip[&t.frame]));
        sum_vec += ev;
        sum_norm += e;
        count += 1.0;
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
    println!(
        "mean error {:.3} mm; mean error vector in the dorsum receiver's frame {:.3} mm",
        sum_norm / count,
        (sum_vec / count).norm()
    );
}

/// The user-axis options' effect on the targets: `IK_W` (orientation
/// weight, mm/rad), `IK_TWIST_DEG`, `IK_ROOT_TWIST_DEG`, `IK_ANGLE_DEG` (the priors'
/// spreads), `IK_ITER` (steps), `IK_SEED0` (first random seed). Measured, misses
/// of 25 (seeds 1000+ / 2000+): weight 10: 6, 20: 3 / 4, 40: 2, 80: 2 / 2, 160: 1 /
/// 2, 400: 1; the twist prior and step count change the means by under 0.01 mm.
fn options_sweep() {
    use phalanx_core::kinematics::evaluation::errors_of;
    use phalanx_core::kinematics::ik::{ChainOptions, UserAxisChain};
    use phalanx_core::kinematics::tracker::{QualityOptions, Tracker};
    use phalanx_core::sample::Segment;
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let defaults = ChainOptions::default();
    let options = ChainOptions {
        orientation_weight_mm_per_rad: env("IK_W", defaults.orientation_weight_mm_per_rad),
        twist_sd_rad: env("IK_TWIST_DEG", defaults.twist_sd_rad.to_degrees()).to_radians(),
        angle_sd_rad: env("IK_ANGLE_DEG", defaults.angle_sd_rad.to_degrees()).to_radians(),
        max_iterations: env("IK_ITER", defaults.max_iterations as f64) as usize,
        root_twist_sd_rad: env("IK_ROOT_TWIST_DEG", defaults.root_twist_sd_rad.to_degrees())
            .to_radians(),
        ..defaults
    };
    let seed0 = env("IK_SEED0", 1000.0) as u64;
    let (mut fails, mut sum_ratio, mut n) = (0, 0.0, 0.0);
    for case in cases(seed0) {
        let (s, user) = (&case.subject, &case.user);
        let th = case.thesis_errors();
        let ik = UserAxisChain::new(user, options).unwrap();
        let st = |seg| user.stations.station(seg).unwrap();
        let mut tracker = Tracker::with_solver(
            Box::new(ik),
            st(Segment::Dorsum),
            st(Segment::Distal),
            QualityOptions::default(),
        );
        let tracked = tracker.track(case.trial());
        let u = errors_of(IkMethod::UserAxis, &tracked, case.truth(), tracker.stats()).unwrap();
        let tilt = s.axis_tilt[1].angle_deg.max(s.axis_tilt[2].angle_deg);
        let ok = u.pip.mean_mm <= 1.0
            && if tilt >= 5.0 {
                u.pip.mean_mm <= 0.7 * th.pip.mean_mm
            } else {
                u.pip.mean_mm <= th.pip.mean_mm + 0.1
            };
        sum_ratio += u.pip.mean_mm / th.pip.mean_mm;
        n += 1.0;
        if !ok {
            fails += 1;
            println!(
                "  miss {} tilt {tilt:.1}: user {:.3} thesis {:.3}",
                s.id, u.pip.mean_mm, th.pip.mean_mm
            );
        }
    }
    println!(
        "{options:?}\n  seeds {seed0}+: {fails} misses, mean ratio {:.3}",
        sum_ratio / n
    );
}

/// Moves the model's joint centres at the reference by `d` (mp, pip, dip; world, mm).
fn shifted(model: &FingerModel, d: &[f64]) -> FingerModel {
    use phalanx_core::math::Vector3;
    let mut t = Truth {
        reference: model.reference,
        axes: model.axes,
        lengths_mm: model.lengths_mm,
        stylus_tip_in_sensor_mm: Vector3::zeros(),
    };
    t.reference.mp += Vector3::new(d[0], d[1], d[2]);
    t.reference.pip += Vector3::new(d[3], d[4], d[5]);
    t.reference.dip += Vector3::new(d[6], d[7], d[8]);
    with_truth(
        model,
        &t,
        Parts {
            mp: true,
            pip: true,
            dip: true,
            axes: false,
        },
    )
}

/// Self-calibration of the centres from the two-receiver trial (feasibility): the
/// chain's misfit over a quarter of the trial's frames minimised over shifts of the
/// MP, PIP and DIP centres (`IK_FREE=3`: the MP's only), each frame's angles
/// re-solved (variable projection). Measured: the MP centre's error mostly halves
/// when all nine are free, but the PIP and DIP centres wander by as much, and the
/// PIP error grows on 15 of 25 subjects; with the MP alone it trades millimetres of
/// MP error for the others' compensation. Not adopted: the two receivers do not
/// pin the centres down better than the grasp does.
fn centres_from_the_trial() {
    use nalgebra::{DMatrix, DVector};
    use phalanx_core::kinematics::ik::{ChainOptions, UserAxisChain};
    use phalanx_core::kinematics::tracker::Tracker;
    for case in cases(1000) {
        let (s, user) = (&case.subject, &case.user);
        let (trial, truth) = (case.trial(), case.truth());
        let th = case.thesis_errors();
        let before = error_against_truth(user, IkMethod::UserAxis, trial, truth).unwrap();
        let mut tracker = Tracker::new(user, IkMethod::UserAxis).unwrap();
        let tracked = tracker.track(trial);
        let step = 4;
        let mut data: Vec<_> = tracked
            .iter()
            .step_by(step)
            .map(|t| {
                let f = trial.iter().find(|f| f.frame == t.frame).unwrap();
                (*f.pose(1).unwrap(), *f.pose(4).unwrap(), t.solution.angles)
            })
            .collect();
        let n = data.len();
        let stack = |p: &[f64],
                     data: &mut Vec<(
            phalanx_core::pose::Pose,
            phalanx_core::pose::Pose,
            phalanx_core::kinematics::ik::ChainAngles,
        )>,
                     update: bool| {
            let ik = UserAxisChain::new(&shifted(user, p), ChainOptions::default()).unwrap();
            let mut r = DVector::zeros(6 * data.len() + 9);
            for (k, (d, t, q)) in data.iter_mut().enumerate() {
                let (q2, rr) = ik.misfit(d, t, q);
                if update {
                    *q = q2;
                }
                for m in 0..6 {
                    r[6 * k + m] = rr[m];
                }
            }
            for m in 0..9 {
                r[6 * data.len() + m] = p[m];
            }
            r
        };
        let mut p = vec![0.0; 9];
        for _ in 0..4 {
            let r0 = stack(&p, &mut data, true);
            let mut jac = DMatrix::zeros(6 * n + 9, 9);
            let free: usize = std::env::var("IK_FREE")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(9);
            for c in 0..free {
                let mut pc = p.clone();
                pc[c] += 1e-3;
                let rc = stack(&pc, &mut data.clone(), false);
                jac.set_column(c, &((rc - &r0) / 1e-3));
            }
            let h = jac.transpose() * &jac + DMatrix::identity(9, 9) * 1e-3;
            let g = jac.transpose() * &r0;
            let dp = h.cholesky().unwrap().solve(&(-g));
            for c in 0..9 {
                p[c] += dp[c];
            }
        }
        let cal = shifted(user, &p);
        let after = error_against_truth(&cal, IkMethod::UserAxis, trial, truth).unwrap();
        let t = &case.session.truth;
        println!(
            "{:>12}: thesis {:.3} user {:.3} -> calibrated {:.3} | centre err before {:.2} {:.2} {:.2} after {:.2} {:.2} {:.2}",
            s.id,
            th.pip.mean_mm,
            before.pip.mean_mm,
            after.pip.mean_mm,
            (user.reference.mp - t.reference.mp).norm(),
            (user.reference.pip - t.reference.pip).norm(),
            (user.reference.dip - t.reference.dip).norm(),
            (cal.reference.mp - t.reference.mp).norm(),
            (cal.reference.pip - t.reference.pip).norm(),
            (cal.reference.dip - t.reference.dip).norm(),
        );
    }
}

/// The reports by name, in the order they run when none is named.
const REPORTS: [(&str, fn()); 4] = [
    ("error_budget", error_budget),
    ("worst_frames", worst_frames),
    ("options_sweep", options_sweep),
    ("centres_from_the_trial", centres_from_the_trial),
];

fn main() -> std::process::ExitCode {
    let names: Vec<String> = std::env::args().skip(1).collect();
    for name in &names {
        if !REPORTS.iter().any(|(n, _)| n == name) {
            let known: Vec<&str> = REPORTS.iter().map(|(n, _)| *n).collect();
            eprintln!(
                "ik_diagnosis: no report `{name}`; the reports: {}",
                known.join(", ")
            );
            return std::process::ExitCode::from(2);
        }
    }
    for (name, report) in REPORTS {
        if names.is_empty() || names.iter().any(|n| n == name) {
            println!("== {name}");
            report();
        }
    }
    std::process::ExitCode::SUCCESS
}

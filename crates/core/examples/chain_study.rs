//! The centres at the reference posture, joint by joint, against the simulated truth:
//! the textbook plain SCoRE + SARA (every grasp frame, no cycles, no weighting: what
//! `python/numpy_model_build.py` computes), our plain build, the default build, and the
//! whole-chain fit with each of its ingredients alone (METHODS §6b).
//!
//! `cargo run -p phalanx-core --release --example chain_study -- [SUBJECTS] [REALISM] [FIRST_SEED] [--sessions]`
//! (defaults: 4 subjects, both hands, `thesis`, seed 1000; `--sessions` prints every
//! session's row). With `CHAIN_STUDY_DEPTH_SHIFT_MM=a,b,c` every simulated subject's
//! MP, PIP and DIP sit `a`, `b`, `c` mm deeper under their landmarks than drawn (the
//! simulator draws 6-9, 4-6, 3-4.5 mm): the landmark priors (`phalanx_core::model::landmark_priors`)
//! then miss by that much, and the study shows what a prior wrong for a population
//! costs.

// A report on fixed seeds: a failed unwrap is a bug in the simulator.
#![allow(clippy::unwrap_used)]

use phalanx_core::capture::Capture;
use phalanx_core::joint::{sara_axis, score};
use phalanx_core::math::Point3;
use phalanx_core::model::{
    AxisMethod, BuildOptions, ChainOptions, FingerModel, ModelQuality, SelectionReason,
    build_model_report, chain_fit,
};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Hand, Segment};
use phalanx_synth::study::{StudyOptions, study_session, study_session_with};

/// The textbook plain SCoRE + SARA of one joint over every grasp frame holding both
/// receivers, its centre where the SARA axis crosses the build's sagittal plane.
fn textbook(capture: &Capture, model: &FingerModel, q: &ModelQuality) -> [Point3; 3] {
    let map = &capture.meta.stations;
    let st = |s| map.station(s).unwrap();
    let refs = &model.reference_receivers;
    let plane = &q.sagittal_plane;
    let joints = [
        ("mp", Segment::Dorsum, Segment::Proximal, refs.dorsum),
        ("pip", Segment::Proximal, Segment::Middle, refs.proximal),
        ("dip", Segment::Middle, Segment::Distal, refs.middle),
    ];
    joints.map(|(name, p, c, reference): (&str, Segment, Segment, Pose)| {
        let pairs: Vec<(Pose, Pose)> = capture
            .grasp
            .iter()
            .filter_map(|f| Some((*f.pose(st(p))?, *f.pose(st(c))?)))
            .collect();
        let fit = score(name, &pairs, true).unwrap();
        let axis = sara_axis(&fit);
        let p0 = reference.transform_point(&fit.centre_in_parent);
        let a = reference.rotation * axis.dir_in_parent;
        p0 + a * ((plane.point - p0).dot(&plane.normal) / a.dot(&plane.normal))
    })
}

fn plain() -> BuildOptions {
    BuildOptions {
        axis_method: AxisMethod::Sara,
        artefact_drift: false,
        mp_reference_axis: false,
        choose_centres_from_data: false,
        choose_mp_axis_from_data: false,
        ..BuildOptions::default()
    }
}

/// One joint's diagnosis: SCoRE's error, its measured SD, the landmark prior's error, χ².
type Diagnosis = (f64, f64, f64, f64);

struct Row {
    name: String,
    /// Landmarks alone, per joint: (score error, score SD, landmark prior error, chi²).
    diag: [Diagnosis; 3],
    /// The default chain fit's χ² (6 degrees of freedom).
    chi2: f64,
    /// What the default's gate chose: fused, a prior left out, textbook.
    gate: String,
    /// Per method, centre errors [mp, pip, dip] and length errors [prox, mid, dist].
    centre: Vec<[f64; 3]>,
    length: Vec<[f64; 3]>,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let positional: Vec<&String> = args
        .iter()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let per_session = args.iter().any(|a| a == "--sessions");
    let per_joint = args.iter().any(|a| a == "--joints");
    let defaults = StudyOptions::default();
    let options = StudyOptions {
        subjects: positional.first().map_or(4, |s| s.parse().unwrap()),
        realism: positional
            .get(1)
            .map_or(defaults.realism, |s| s.parse().unwrap()),
        first_seed: positional
            .get(2)
            .map_or(defaults.first_seed, |s| s.parse().unwrap()),
        ..defaults
    };
    let methods: Vec<(&str, Option<ChainOptions>)> = vec![
        ("textbook", None),
        ("plain", None),
        ("default", None),
        ("default + chain fit", None),
        ("chain, nothing on", Some(ChainOptions::none())),
        ("chain, all", Some(ChainOptions::all())),
        (
            "landmarks alone",
            Some(ChainOptions {
                landmarks: true,
                ..ChainOptions::none()
            }),
        ),
        (
            "landmarks + depth",
            Some(ChainOptions {
                landmarks: true,
                common_depth: true,
                ..ChainOptions::none()
            }),
        ),
        (
            "landmarks + shrink",
            Some(ChainOptions {
                landmarks: true,
                shrink: true,
                ..ChainOptions::none()
            }),
        ),
        ("chain default", Some(ChainOptions::default())),
        (
            "both receivers alone",
            Some(ChainOptions {
                both_receivers: true,
                ..ChainOptions::none()
            }),
        ),
        (
            "grasp weights alone",
            Some(ChainOptions {
                grasp_weights: true,
                ..ChainOptions::none()
            }),
        ),
    ];
    let shift: Option<[f64; 3]> = std::env::var("CHAIN_STUDY_DEPTH_SHIFT_MM").ok().map(|v| {
        let d: Vec<f64> = v.split(',').map(|x| x.trim().parse().unwrap()).collect();
        [d[0], d[1], d[2]]
    });
    if let Some([mp, pip, dip]) = shift {
        println!("landmarks {mp:+} / {pip:+} / {dip:+} mm deeper than drawn");
    }
    let mut rows = Vec::new();
    for k in 0..options.subjects {
        for hand in [Hand::Right, Hand::Left] {
            let (s, seed) = match shift {
                None => study_session(&options, k, hand),
                Some(d) => study_session_with(&options, k, hand, |subject| {
                    for (depth, s) in subject.landmark_depth_mm.iter_mut().zip(d) {
                        *depth += s;
                    }
                }),
            };
            let truth = &s.truth;
            let t = [truth.reference.mp, truth.reference.pip, truth.reference.dip];
            let tl = [
                truth.lengths_mm.proximal,
                truth.lengths_mm.middle,
                truth.lengths_mm.distal,
            ];
            let err = |c: &[Point3; 3]| std::array::from_fn(|i| (c[i] - t[i]).norm());
            let lerr = |c: &[Point3; 3], tip: &Point3| {
                let l = [
                    (c[0] - c[1]).norm(),
                    (c[1] - c[2]).norm(),
                    (c[2] - tip).norm(),
                ];
                std::array::from_fn(|i| (l[i] - tl[i]).abs())
            };
            let (pm, pq) = build_model_report(&s.capture, &plain()).unwrap();
            let (dm, dq) = build_model_report(&s.capture, &BuildOptions::default()).unwrap();
            // What the default's gate made of the priors (METHODS §6b).
            let gate = dq
                .selection
                .as_ref()
                .and_then(|sel| {
                    sel.reasons.iter().find_map(|r| match r.made()? {
                        SelectionReason::ChainFused { .. } => Some("fused".to_owned()),
                        SelectionReason::ChainFusedLeftOut { joint, .. } => {
                            Some(format!("{joint} left out"))
                        }
                        SelectionReason::ChainTextbook { .. } => Some("textbook".to_owned()),
                        _ => None,
                    })
                })
                .unwrap_or_else(|| "no chain fit".to_owned());
            let (cm, _) = build_model_report(
                &s.capture,
                &BuildOptions {
                    chain_fit: true,
                    ..BuildOptions::default()
                },
            )
            .unwrap();
            let centres = |m: &FingerModel| [m.reference.mp, m.reference.pip, m.reference.dip];
            let tip = pm.reference.tip;
            let mut centre = Vec::new();
            let mut length = Vec::new();
            let lm = chain_fit(
                &s.capture,
                &pm,
                &pq,
                &ChainOptions {
                    landmarks: true,
                    ..ChainOptions::none()
                },
            )
            .unwrap();
            let diag = std::array::from_fn(|j| {
                let c = &lm.joints[j];
                (
                    (c.score_centre - t[j]).norm(),
                    c.score_sd_mm,
                    c.landmark_centre.map_or(f64::NAN, |l| (l - t[j]).norm()),
                    c.chi2.unwrap_or(f64::NAN),
                )
            });
            if per_joint {
                // Each joint's SCoRE and landmark-prior errors along the true bone and dorsal
                // (in the sagittal plane, towards the landmark), for the analysis of §6b.
                let n = pq.sagittal_plane.normal;
                let l = &pq.landmarks;
                let marks = [l.mp.world, l.pip.world, l.dip.world];
                let tt = [t[0], t[1], t[2], truth.reference.tip];
                let df = chain_fit(&s.capture, &pm, &pq, &ChainOptions::default()).unwrap();
                for j in 0..3 {
                    let d = |a: &Point3, b: &Point3| (b - a).normalize();
                    let bone = if j == 0 {
                        d(&tt[0], &tt[1])
                    } else {
                        (d(&tt[j - 1], &tt[j]) + d(&tt[j], &tt[j + 1])).normalize()
                    };
                    let bone = (bone - n * n.dot(&bone)).normalize();
                    let mut dorsal = n.cross(&bone);
                    if dorsal.dot(&(marks[j] - t[j])) < 0.0 {
                        dorsal = -dorsal;
                    }
                    let c = &lm.joints[j];
                    let es = c.score_centre - t[j];
                    let el = c.landmark_centre.unwrap() - t[j];
                    let ef = df.joints[j].centre - t[j];
                    eprintln!(
                        "J,s{seed},{hand},{j},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
                        es.dot(&bone),
                        es.dot(&dorsal),
                        el.dot(&bone),
                        el.dot(&dorsal),
                        ef.dot(&bone),
                        ef.dot(&dorsal),
                        c.score_sd_mm,
                        c.score_random_mm,
                        df.joints[j].chi2.unwrap_or(f64::NAN),
                        (marks[j] - t[j]).dot(&dorsal),
                        df.joints[j].shrink.unwrap_or(f64::NAN),
                        df.joints[j].sd_mm[0],
                        df.joints[j].sd_mm[1],
                    );
                }
            }
            for (name, chain) in &methods {
                let c = match (*name, chain) {
                    ("textbook", _) => textbook(&s.capture, &pm, &pq),
                    ("plain", _) => centres(&pm),
                    ("default", _) => centres(&dm),
                    ("default + chain fit", _) => centres(&cm),
                    (_, Some(o)) => {
                        let fit = chain_fit(&s.capture, &pm, &pq, o).unwrap();
                        fit.centres()
                    }
                    _ => unreachable!(),
                };
                centre.push(err(&c));
                length.push(lerr(&c, &tip));
            }
            let row = Row {
                name: format!("s{seed} {hand}"),
                diag,
                chi2: chain_fit(&s.capture, &pm, &pq, &ChainOptions::default())
                    .unwrap()
                    .chi2()
                    .unwrap_or(f64::NAN),
                gate,
                centre,
                length,
            };
            if per_session {
                let cells: Vec<String> = row
                    .centre
                    .iter()
                    .map(|c| format!("{:.2}/{:.2}/{:.2}", c[0], c[1], c[2]))
                    .collect();
                eprintln!(
                    "{:<14} χ² {:>6.1} {:<13} {}",
                    row.name,
                    row.chi2,
                    row.gate,
                    cells.join("  ")
                );
            }
            rows.push(row);
        }
    }
    let n = rows.len() as f64;
    for (j, name) in ["MP", "PIP", "DIP"].iter().enumerate() {
        let m = |f: &dyn Fn(&Diagnosis) -> f64| rows.iter().map(|r| f(&r.diag[j])).sum::<f64>() / n;
        println!(
            "{name}: SCoRE error {:.2} mm, its measured SD {:.2} mm (2-D RMS {:.2}), landmark prior error {:.2} mm, χ² {:.1}",
            m(&|d| d.0),
            m(&|d| d.1),
            m(&|d| d.1 * std::f64::consts::SQRT_2),
            m(&|d| d.2),
            m(&|d| d.3)
        );
    }
    let mut gates = std::collections::BTreeMap::<&str, usize>::new();
    for r in &rows {
        *gates.entry(r.gate.as_str()).or_default() += 1;
    }
    let gates: Vec<String> = gates.iter().map(|(g, n)| format!("{g} {n}")).collect();
    println!(
        "the default chain fit's gate (χ² ≤ {} on 6 degrees of freedom, each joint's ≤ {} on 2): {} of {} sessions",
        phalanx_core::model::CHI2_6DOF_99,
        phalanx_core::model::CHI2_2DOF_99_OF_3,
        gates.join(", "),
        rows.len()
    );
    println!(
        "{} sessions ({} subjects × 2 hands), realism {}, first seed {}",
        rows.len(),
        options.subjects,
        options.realism,
        options.first_seed
    );
    println!(
        "{:<22} {:>22} {:>8} {:>30} {:>26} {:>12}",
        "method",
        "centre MP/PIP/DIP mm",
        "mean",
        "worst vs textbook [> 0.3] mm",
        "length err mean (max) mm",
        "vs plain %"
    );
    let plain_mean: f64 = rows
        .iter()
        .map(|r| r.centre[1].iter().sum::<f64>())
        .sum::<f64>()
        / (3.0 * n);
    for (m, (name, _)) in methods.iter().enumerate() {
        let mean = |j: usize| rows.iter().map(|r| r.centre[m][j]).sum::<f64>() / n;
        let all = (mean(0) + mean(1) + mean(2)) / 3.0;
        let worst_vs_textbook = rows
            .iter()
            .flat_map(|r| (0..3).map(move |j| r.centre[m][j] - r.centre[0][j]))
            .fold(f64::NEG_INFINITY, f64::max);
        let over = rows
            .iter()
            .flat_map(|r| (0..3).map(move |j| r.centre[m][j] - r.centre[0][j]))
            .filter(|&d| d > 0.3)
            .count();
        let worst_vs_plain = rows
            .iter()
            .flat_map(|r| (0..3).map(move |j| r.centre[m][j] - r.centre[1][j]))
            .fold(f64::NEG_INFINITY, f64::max);
        let lmean = rows
            .iter()
            .map(|r| r.length[m].iter().sum::<f64>())
            .sum::<f64>()
            / (3.0 * n);
        let lmax = rows
            .iter()
            .flat_map(|r| r.length[m].iter().copied())
            .fold(0.0, f64::max);
        println!(
            "{:<22} {:>22} {:>8.2} {:>30} {:>26} {:>12}",
            name,
            format!("{:.2} / {:.2} / {:.2}", mean(0), mean(1), mean(2)),
            all,
            format!("{worst_vs_textbook:+.2} [{over}] (plain {worst_vs_plain:+.2})"),
            format!("{lmean:.2} ({lmax:.2})"),
            format!("{:+.0}", 100.0 * (all / plain_mean - 1.0)),
        );
    }
}

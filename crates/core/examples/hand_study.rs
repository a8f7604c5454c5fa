//! The whole hand against the simulated truth (HAND.md's targets): the thumb CMC's two
//! axes (direction, place), every digit's model centres, six-receiver tracking RMS per
//! `DIGIT.JOINT`, and the pinch trial's thumb-tip-to-fingertip distances at contact.
//!
//! `cargo run -p phalanx-core --release --example hand_study -- [SUBJECTS] [REALISM] [DIGITS] [FIRST_SEED]`
//! (defaults: 4 subjects, both hands, `thesis`, `thumb,index,middle`, first seed 1).
//! `phalanx evaluate --subjects N --digits …` reports the same figures from the command line.
//! With `HAND_STUDY_NO_TRACKER_ERROR` set, the tracker's systematic error is off (the
//! soft-tissue artefact and axis tilts stay): what each error source contributes.
//! `HAND_STUDY_MIN_VALLEY=R` sets the CMC fit's `min_valley_ratio` (default 1.5); each
//! thumb's ratio is listed with its axes' errors. `HAND_STUDY_SOFT_TISSUE=K` scales the
//! preset's soft-tissue artefact by K (a simulator whose skin slides more than ours).

// A report on fixed seeds: a failed unwrap is a bug in the simulator.
#![allow(clippy::unwrap_used)]

use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel, HandTracker};
use phalanx_core::hand_capture::joint_name;
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::sample::{Hand, Joint};
use phalanx_synth::hand::{HandSubject, PINCH_TRIAL, SIX_RECEIVER_TRIAL, simulate_hand};
use phalanx_synth::{Realism, SimConfig};
use std::collections::BTreeMap;

/// The distance from a point to a line.
fn to_line(p: &Point3, c: &Point3, a: &Vector3) -> f64 {
    let d = p - c;
    (d - a * d.dot(a)).norm()
}

fn deg(a: &Vector3, b: &Vector3) -> f64 {
    a.normalize()
        .dot(&b.normalize())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

#[derive(Default)]
struct Row {
    cmc: Option<[f64; 4]>,
    valley: Option<f64>,
    centres: BTreeMap<String, f64>,
    tracking: BTreeMap<String, f64>,
    pinch: BTreeMap<String, f64>,
    error: Option<String>,
}

fn one(seed: u64, hand: Hand, realism: Realism, digits: &[Digit]) -> Row {
    let mut subject = HandSubject::random(&format!("s{seed}"), seed);
    if realism == Realism::Thesis {
        subject = subject.realistic();
    }
    let mut config = realism.config(SimConfig {
        seed,
        hand,
        ..SimConfig::default()
    });
    if std::env::var_os("HAND_STUDY_NO_TRACKER_ERROR").is_some() {
        config.tracker_error = None;
    }
    if let Some(k) = std::env::var("HAND_STUDY_SOFT_TISSUE")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
    {
        config.soft_tissue *= k;
    }
    let sim = simulate_hand(&subject, &config, digits);
    let mut options = HandBuildOptions::default();
    if let Some(r) = std::env::var("HAND_STUDY_MIN_VALLEY")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        options.cmc.min_valley_ratio = r;
    }
    let model = match HandModel::build(&sim.capture, &options) {
        Ok(m) => m,
        Err(e) => {
            return Row {
                error: Some(e.to_string()),
                ..Row::default()
            };
        }
    };
    let mut row = Row::default();
    for truth in &sim.truth.digits {
        let m = model.digit(truth.digit).unwrap();
        let r = &m.chain.reference;
        let t = &truth.reference;
        for (j, e, tr) in [
            (Joint::Mp, r.mp, t.mp),
            (Joint::Pip, r.pip, t.pip),
            (Joint::Dip, r.dip, t.dip),
        ] {
            row.centres
                .insert(joint_name(truth.digit, j), (e - tr).norm());
        }
        if let (Some(c), Some(ct)) = (m.cmc, truth.cmc) {
            let d = &m.chain.reference_receivers.dorsum;
            let f = c.flexion_in_dorsum;
            let a = c.abduction_in_dorsum();
            let (fa, fp) = (
                d.transform_vector(&f.direction),
                d.transform_point(&f.point_mm),
            );
            let (aa, ap) = (
                d.transform_vector(&a.direction),
                d.transform_point(&a.point_mm),
            );
            row.valley = c.quality.flexion_valley_ratio;
            row.cmc = Some([
                deg(&fa, &ct.flexion_axis),
                deg(&aa, &ct.abduction_axis),
                to_line(&ct.flexion_point, &fp, &fa),
                to_line(&ct.abduction_point, &ap, &aa),
            ]);
        }
    }
    let truth_of = |name: &str| {
        let rows = &sim
            .truth_joints
            .iter()
            .find(|r| r.name == name && r.digit.is_none())
            .unwrap()
            .joints;
        let mut map = BTreeMap::new();
        for s in rows {
            map.insert((s.frame, s.digit, s.joint), s.position);
        }
        map
    };
    let mut tracker = HandTracker::new(&model).unwrap();
    let truth = truth_of(SIX_RECEIVER_TRIAL);
    let mut sq = BTreeMap::<String, (f64, usize)>::new();
    for frame in &sim.capture.trial(SIX_RECEIVER_TRIAL).unwrap().frames {
        for s in tracker.feed(frame).joint_samples() {
            if s.joint == Joint::Tip {
                continue;
            }
            let t = truth[&(s.frame, s.digit, s.joint)];
            let e = sq.entry(s.name()).or_default();
            e.0 += (s.position - t).norm_squared();
            e.1 += 1;
        }
    }
    for (k, (s, n)) in sq {
        row.tracking.insert(k, (s / n as f64).sqrt());
    }
    if sim.capture.trial(PINCH_TRIAL).is_some() {
        tracker.reset();
        let truth = truth_of(PINCH_TRIAL);
        // Per finger: (true distance, tracked distance) per frame.
        let mut series = BTreeMap::<Digit, Vec<(f64, f64)>>::new();
        for frame in &sim.capture.trial(PINCH_TRIAL).unwrap().frames {
            let tips: BTreeMap<Digit, Point3> = tracker
                .feed(frame)
                .joint_samples()
                .into_iter()
                .filter(|s| s.joint == Joint::Tip)
                .map(|s| (s.digit, s.position))
                .collect();
            let Some(thumb) = tips.get(&Digit::Thumb) else {
                continue;
            };
            let t_thumb = truth[&(frame.frame, Digit::Thumb, Joint::Tip)];
            for (d, p) in &tips {
                if *d == Digit::Thumb {
                    continue;
                }
                let t = truth[&(frame.frame, *d, Joint::Tip)];
                series
                    .entry(*d)
                    .or_default()
                    .push(((t - t_thumb).norm(), (p - thumb).norm()));
            }
        }
        // Contact: the frames within 2 mm of the finger's closest true approach.
        for (d, s) in series {
            let closest = s.iter().map(|x| x.0).fold(f64::INFINITY, f64::min);
            let contact: Vec<f64> = s
                .iter()
                .filter(|x| x.0 < closest + 2.0)
                .map(|x| (x.1 - x.0).powi(2))
                .collect();
            let rms = (contact.iter().sum::<f64>() / contact.len() as f64).sqrt();
            row.pinch.insert(format!("thumb-{}", d.name()), rms);
        }
    }
    row
}

fn summary(label: &str, values: &[f64]) {
    if values.is_empty() {
        return;
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let worst = values.iter().copied().fold(0.0, f64::max);
    println!(
        "{label:<28} mean {mean:6.2}  worst {worst:6.2}  (n {})",
        values.len()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let n: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(4);
    let realism: Realism = args
        .get(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(Realism::Thesis);
    let digits: Vec<Digit> = args
        .get(2)
        .map_or("thumb,index,middle", String::as_str)
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    let first: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let jobs: Vec<(u64, Hand)> = (first..first + n)
        .flat_map(|s| [(s, Hand::Right), (s, Hand::Left)])
        .collect();
    let rows: Vec<Row> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .chunks(jobs.len().div_ceil(2).max(1))
            .map(|chunk| {
                let digits = &digits;
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|&(s, h)| one(s, h, realism, digits))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    println!(
        "{} hands at {}, digits {:?}",
        rows.len(),
        realism.name(),
        digits
    );
    for (k, r) in rows.iter().enumerate() {
        if let Some(e) = &r.error {
            println!("hand {k} ({:?}): {e}", jobs[k]);
        }
    }
    println!(
        "-- each thumb: flexion valley ratio; CMC flexion, abduction direction (deg), places (mm)"
    );
    for (k, r) in rows.iter().enumerate() {
        if let (Some(v), Some(c)) = (r.valley, r.cmc) {
            println!(
                "hand {k:2} ({:?}): ratio {v:7.2}; {:5.2} {:5.2} {:5.2} {:5.2}",
                jobs[k], c[0], c[1], c[2], c[3]
            );
        }
    }
    let ok: Vec<&Row> = rows.iter().filter(|r| r.error.is_none()).collect();
    let cmc: Vec<[f64; 4]> = ok.iter().filter_map(|r| r.cmc).collect();
    for (i, label) in [
        "cmc flexion axis, deg",
        "cmc abduction axis, deg",
        "cmc flexion place, mm",
        "cmc abduction place, mm",
    ]
    .iter()
    .enumerate()
    {
        summary(label, &cmc.iter().map(|c| c[i]).collect::<Vec<_>>());
    }
    let collect = |f: &dyn Fn(&Row) -> &BTreeMap<String, f64>| {
        let mut by: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        for r in &ok {
            for (k, v) in f(r) {
                by.entry(k.clone()).or_default().push(*v);
            }
        }
        by
    };
    println!("-- model centres at the reference, mm");
    for (k, v) in collect(&|r| &r.centres) {
        summary(&k, &v);
    }
    println!("-- six-receiver tracking RMS, mm");
    for (k, v) in collect(&|r| &r.tracking) {
        summary(&k, &v);
    }
    println!("-- pinch: tracked minus true tip distance at contact, RMS mm");
    for (k, v) in collect(&|r| &r.pinch) {
        summary(&k, &v);
    }
}

//! Per-frame cost of whole-hand tracking from six receivers (target: ≤ 25 µs a frame
//! on one core, 5 × the finger's): `HandTracker::feed` on a five-digit hand, four
//! fingers by the user-axis chain and the thumb by `ThumbChain`, and the fingers'
//! and the thumb's chains alone.
//!
//! `cargo bench -p phalanx-core --bench hand_ik`
//!
//! The hand: the four fingers are models built from simulated sessions of four
//! subjects (the `basic` simulator); each digit reads the same two stations of one
//! session's `two_receiver` trial, so every chain solves a real frame. The thumb's
//! chain is the first subject's finger with a CMC whose two axes are its MP's flexion
//! and abduction axes (4.6 mm apart, as Chang & Pollard's): the thumb's IK then
//! solves that finger's frames with its four angles, as many iterations as a thumb.
// Bench fixtures unwrap what the simulator always provides.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use phalanx_core::digit::Digit;
use phalanx_core::hand::{DigitModel, HandModel, HandStations, HandTracker};
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::model::{
    AxisInFrame, BuildOptions, CmcModel, CmcQuality, FingerModel, build_model,
};
use phalanx_core::sample::{Frame, Segment};
use phalanx_synth::{SimConfig, Subject, TWO_RECEIVER_TRIAL, simulate_session};
use std::collections::BTreeMap;
use std::hint::black_box;

/// A CMC on a finger's MP: flexion about its MP axis, abduction about its
/// proximal segment frame's dorsal direction, the two 4.6 mm apart.
fn cmc_on(model: &FingerModel) -> CmcModel {
    let refs = &model.reference_receivers;
    let flexion = model.joints.mp.axis_in_parent;
    let centre = model.joints.mp.centre_in_parent_mm;
    let metacarpal = refs.proximal.relative_to(&refs.dorsum);
    let abd_in_meta = -(model.segment_in_receiver.proximal * Vector3::z());
    let abd_in_dorsum = metacarpal.transform_vector(&abd_in_meta);
    let n = flexion.cross(&abd_in_dorsum).normalize();
    let foot2 = centre + n * 4.6;
    CmcModel {
        flexion_in_dorsum: AxisInFrame {
            point_mm: centre,
            direction: flexion,
        },
        abduction_in_metacarpal: AxisInFrame {
            point_mm: metacarpal.inverse_transform_point(&foot2),
            direction: abd_in_meta,
        },
        metacarpal_at_reference: metacarpal,
        centre_in_dorsum_mm: Point3::from((centre.coords + foot2.coords) / 2.0),
        centre_in_metacarpal_mm: metacarpal
            .inverse_transform_point(&Point3::from((centre.coords + foot2.coords) / 2.0)),
        separation_mm: 4.6,
        angle_between_deg: flexion.angle(&abd_in_dorsum).to_degrees(),
        quality: CmcQuality {
            frames: 0,
            position_rms_mm: 0.0,
            orientation_rms_deg: 0.0,
            flexion_range_deg: 0.0,
            abduction_range_deg: 0.0,
            iterations: 0,
            closed_form_change_deg: [0.0; 2],
            direction_se_deg: Some([0.0; 2]),
            place_se_mm: Some([0.0; 2]),
        },
    }
}

fn hand() -> (HandModel, Vec<Frame>) {
    let sessions: Vec<_> = ["A", "B", "C", "D"]
        .iter()
        .map(|id| simulate_session(&Subject::preset(id).unwrap(), &SimConfig::default()))
        .collect();
    let models: Vec<FingerModel> = sessions
        .iter()
        .map(|s| build_model(&s.capture, &BuildOptions::default()).unwrap())
        .collect();
    let frames = sessions[0]
        .capture
        .trial(TWO_RECEIVER_TRIAL)
        .unwrap()
        .frames
        .clone();
    // Every digit on the first session's stations (all four sessions number them alike).
    let st = &models[0].stations;
    let mut digits = BTreeMap::new();
    let mut thumb = models[0].clone();
    thumb.finger = "thumb".into();
    let cmc = cmc_on(&thumb);
    digits.insert(
        Digit::Thumb,
        DigitModel {
            chain: thumb,
            cmc: Some(cmc),
        },
    );
    for (digit, model) in [Digit::Index, Digit::Middle, Digit::Ring, Digit::Little]
        .into_iter()
        .zip(&models)
    {
        let mut m = model.clone();
        m.finger = digit.name().into();
        m.stations = st.clone();
        digits.insert(
            digit,
            DigitModel {
                chain: m,
                cmc: None,
            },
        );
    }
    let distal = st.station(Segment::Distal).unwrap();
    let model = HandModel {
        subject: "A".into(),
        hand: models[0].hand,
        stations: HandStations {
            dorsum: st.station(Segment::Dorsum).unwrap(),
            distal: Digit::ALL.iter().map(|&d| (d, distal)).collect(),
            stylus: None,
        },
        digits,
    };
    (model, frames)
}

fn bench(c: &mut Criterion) {
    let (model, frames) = hand();
    let n = frames.len();
    let mut group = c.benchmark_group("hand_ik");
    // One iteration = the whole trial; criterion reports it, the per-frame figure is
    // that over the frame count (printed below).
    group.bench_function(format!("five digits, {n} frames"), |b| {
        b.iter(|| {
            let mut tracker = HandTracker::new(&model).unwrap();
            for f in &frames {
                black_box(tracker.feed(black_box(f)));
            }
        });
    });
    for (label, only) in [("thumb alone", Digit::Thumb), ("index alone", Digit::Index)] {
        let mut one = model.clone();
        one.digits.retain(|d, _| *d == only);
        group.bench_function(format!("{label}, {n} frames"), |b| {
            b.iter(|| {
                let mut tracker = HandTracker::new(&one).unwrap();
                for f in &frames {
                    black_box(tracker.feed(black_box(f)));
                }
            });
        });
    }
    group.finish();
    // The thumb's fit to the finger's frames: how hard its chain works here.
    let mut tracker = HandTracker::new(&model).unwrap();
    let mut iterations = 0usize;
    let mut residual = Vec::new();
    for f in &frames {
        let out = tracker.feed(f);
        if let Some(t) = out.digit(Digit::Thumb).and_then(|o| o.tracked()) {
            iterations += t.solution.iterations;
            residual.push(t.solution.residual_mm);
        }
    }
    residual.sort_by(f64::total_cmp);
    println!(
        "thumb chain: {:.1} iterations a frame, median misfit {:.3} mm over {} frames",
        iterations as f64 / residual.len().max(1) as f64,
        residual
            .get(residual.len() / 2)
            .copied()
            .unwrap_or(f64::NAN),
        residual.len()
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);

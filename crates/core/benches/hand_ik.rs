//! Per-frame cost of whole-hand tracking from six receivers (target: ≤ 25 µs a frame
//! on one core, 5 × the finger's): `HandTracker::feed` on a five-digit hand, four
//! fingers by the user-axis chain and the thumb by `ThumbChain`, and the thumb's and
//! the index's chains alone.
//!
//! `cargo bench -p phalanx-core --bench hand_ik`
//!
//! The hand: a simulated whole right hand (`phalanx-synth`'s whole-hand simulator,
//! `basic` errors), its model built from its five passes by `HandModel::build`, and
//! its `six_receiver` trial: every chain solves the frames it would in a lab.
// Bench fixtures unwrap what the simulator always provides.
#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandBuildOptions, HandModel, HandTracker};
use phalanx_core::sample::Frame;
use phalanx_synth::SimConfig;
use phalanx_synth::hand::{HandSubject, SIX_RECEIVER_TRIAL, simulate_hand};
use std::hint::black_box;

fn hand() -> (HandModel, Vec<Frame>) {
    let sim = simulate_hand(
        &HandSubject::random("bench", 1),
        &SimConfig::default(),
        &Digit::ALL,
    );
    let model = HandModel::build(&sim.capture, &HandBuildOptions::default()).unwrap();
    let frames = sim
        .capture
        .trial(SIX_RECEIVER_TRIAL)
        .unwrap()
        .frames
        .clone();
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
    // How hard the thumb's chain works on its frames.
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

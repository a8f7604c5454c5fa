//! Criterion bench of `build_model` on one full simulated session: subject A at 240 Hz
//! with the default noise and soft-tissue artefact (10 s pivot, 3 s reference, four
//! landmarks, ten grasp cycles of four receivers); and each digit's build of a
//! simulated whole hand (`hand::build_digit`: the thumb's with its two-axis CMC fit,
//! METHODS §17), one core.

#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use phalanx_core::model::{AxisMethod, BuildOptions, build_model};
use phalanx_synth::{SimConfig, Subject, simulate_session};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let Some(subject) = Subject::preset("A") else {
        return;
    };
    let capture = simulate_session(&subject, &SimConfig::default()).capture;
    let mut group = c.benchmark_group("model_build");
    group.sample_size(20);
    for method in [AxisMethod::Sara, AxisMethod::Thesis] {
        let options = BuildOptions {
            axis_method: method,
            ..BuildOptions::default()
        };
        group.bench_function(method.name(), |b| {
            b.iter(|| build_model(black_box(&capture), &options));
        });
    }
    // The thesis's estimator without the artefact model: plain SCoRE centres, a hinge MP.
    let plain = BuildOptions {
        artefact_drift: false,
        mp_reference_axis: false,
        ..BuildOptions::default()
    };
    group.bench_function("sara_plain", |b| {
        b.iter(|| build_model(black_box(&capture), &plain));
    });
    // A whole hand's passes, digit by digit (the hand's build shares them out over
    // the cores; each is this).
    let hand = phalanx_synth::hand::simulate_hand(
        &phalanx_synth::hand::HandSubject::random("bench", 1),
        &SimConfig::default(),
        &[
            phalanx_core::digit::Digit::Thumb,
            phalanx_core::digit::Digit::Index,
        ],
    );
    let options = phalanx_core::hand::HandBuildOptions::default();
    for pass in &hand.capture.passes {
        group.bench_function(format!("hand pass {}", pass.digit), |b| {
            b.iter(|| phalanx_core::hand::build_digit(black_box(pass), &options));
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

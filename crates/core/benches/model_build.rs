//! Criterion bench of `build_model` on one full simulated session: subject A at 240 Hz
//! with the default noise and soft-tissue artefact (10 s pivot, 3 s reference, four
//! landmarks, ten grasp cycles of four receivers).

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
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Criterion bench of `build_model` on one full session (pivot, reference,
//! landmarks, ten grasp cycles of four receivers).

#![allow(missing_docs)]

#[path = "../tests/model_support/mod.rs"]
mod model_support;

use criterion::{Criterion, criterion_group, criterion_main};
use phalanx_core::model::{AxisMethod, BuildOptions, build_model};
use phalanx_core::sample::Hand;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let ch = model_support::chain(8.0);
    let capture = model_support::session(&ch, Hand::Right, 10, 0.05, 0.05);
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
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

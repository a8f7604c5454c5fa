//! How long a simulated session and a live frame take.

use criterion::{Criterion, criterion_group, criterion_main};
use phalanx_synth::{Activity, LiveSubject, SimConfig, Subject, simulate_session};
use std::hint::black_box;

fn session(c: &mut Criterion) {
    let subject = Subject::preset("B").unwrap_or_else(|| Subject::random(0));
    let config = SimConfig::default();
    c.bench_function("simulate_session 5 stations 240 Hz", |b| {
        b.iter(|| simulate_session(black_box(&subject), black_box(&config)));
    });
    let mut live = LiveSubject::new(subject, config);
    live.set_activity(Activity::Grasp);
    c.bench_function("LiveSubject::next_frame 5 stations", |b| {
        b.iter(|| black_box(live.next_frame()));
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = session
}
criterion_main!(benches);

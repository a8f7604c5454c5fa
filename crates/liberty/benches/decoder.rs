//! Decoder throughput (MB/s) against the demand of 16 stations at 240 Hz
//! (16 × 240 × 40 bytes = 153.6 kB/s with the driver's output list).
#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use phalanx_liberty::driver::SamplePipeline;
use phalanx_liberty::protocol::{OutputList, Rate, Units};
use phalanx_liberty::record::{DataRecord, Decoder, Values, encode_data};
use std::hint::black_box;

fn stream(frames: u32, stations: u8) -> Vec<u8> {
    let list = OutputList::capture();
    let mut out = Vec::new();
    for f in 0..frames {
        for s in 1..=stations {
            let x = f as f32 * 0.01;
            let r = DataRecord {
                station: s,
                command: b'C',
                flag: None,
                values: Values {
                    frame_count: Some(f),
                    timestamp_ms: Some(u32::try_from(u64::from(f) * 1000 / 240).unwrap()),
                    position: Some([30.0 + x.sin(), f32::from(s), 5.0]),
                    euler_deg: Some([x.cos() * 10.0, 5.0, f32::from(s)]),
                    ..Values::default()
                },
            };
            out.extend(encode_data(&r, &list));
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    // One second of 16 stations at 240 Hz.
    let bytes = stream(240, 16);
    let demand = 16.0 * 240.0 * OutputList::capture().record_len() as f64;
    eprintln!(
        "demand of 16 stations at 240 Hz: {demand} B/s = {:.4} MB/s",
        demand / 1e6
    );
    let mut group = c.benchmark_group("decoder");
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.bench_function(
        "records, 1 s of 16 stations at 240 Hz, 512-byte reads",
        |b| {
            b.iter(|| {
                let mut d = Decoder::new();
                d.set_all_output_lists(&OutputList::capture());
                let mut n = 0;
                for chunk in bytes.chunks(512) {
                    d.push(chunk);
                    while d.next_event().is_some() {
                        n += 1;
                    }
                }
                while d.next_event_at_pause().is_some() {
                    n += 1;
                }
                black_box(n)
            });
        },
    );
    let stations: Vec<u8> = (1..=16).collect();
    group.bench_function(
        "samples in mm (decoder + frame checks + motion check)",
        |b| {
            b.iter(|| {
                let mut p = SamplePipeline::new(
                    &stations,
                    &OutputList::capture(),
                    Units::Centimetres,
                    Rate::Hz240,
                    Some(phalanx_liberty::frames::Plausibility::default()),
                );
                let mut out = Vec::with_capacity(4096);
                for chunk in bytes.chunks(512) {
                    p.push(chunk, &mut out);
                }
                p.pause(&mut out);
                black_box(out.len())
            });
        },
    );
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! A stream damaged at 1 byte in 10⁴ (bytes inserted, flipped or dropped): no damaged
//! record is accepted beyond what no decoder can see, and every intact record is recovered.
#![allow(clippy::unwrap_used)]

mod common;

use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose, angle_between};
use phalanx_core::sample::Station;
use phalanx_liberty::driver::{DriverEvent, SamplePipeline};
use phalanx_liberty::frames::Plausibility;
use phalanx_liberty::protocol::{OutputList, Rate, Units};
use phalanx_liberty::record::{DataRecord, Values, encode_data};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeMap, BTreeSet};

const STATIONS: u8 = 5;
const FIRST: u32 = 1000;
const RECORD: usize = 40;
/// Bytes of the header, frame count and timestamp: the rest is the pose's six floats.
const POSE_FROM: usize = 16;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Damage {
    /// A flip inside a pose float: invisible to structure and clock checks.
    PoseFlip,
    /// Anything else: an insert, a drop, a flip of the header, counter or timestamp.
    Structural,
}

fn record(i: u32, station: Station) -> DataRecord {
    let p = common::pose(u64::from(i), station);
    let t = p.translation / 10.0;
    let e = p.euler().to_deg();
    #[allow(clippy::cast_possible_truncation)]
    let values = Values {
        frame_count: Some(FIRST + i),
        timestamp_ms: Some(u32::try_from(u64::from(FIRST + i) * 1000 / 240).unwrap()),
        position: Some([t.x as f32, t.y as f32, t.z as f32]),
        euler_deg: Some([e[0] as f32, e[1] as f32, e[2] as f32]),
        ..Values::default()
    };
    DataRecord {
        station,
        command: b'C',
        flag: None,
        values,
    }
}

/// The pose the driver makes of an intact record.
fn expected(r: &DataRecord) -> Pose {
    let p = r.values.position.unwrap();
    let e = r.values.euler_deg.unwrap();
    Pose::from_liberty(
        Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) * 10.0,
        Euler::from_deg(f64::from(e[0]), f64::from(e[1]), f64::from(e[2])),
    )
}

#[test]
fn damage_at_one_in_ten_thousand_is_refused_and_intact_records_recovered() {
    let frames: u32 = 20_000;
    let list = OutputList::capture();
    let records: Vec<DataRecord> = (0..frames)
        .flat_map(|i| (1..=STATIONS).map(move |s| record(i, s)))
        .collect();
    let clean: Vec<u8> = records.iter().flat_map(|r| encode_data(r, &list)).collect();
    assert_eq!(clean.len(), records.len() * RECORD);

    let mut rng = ChaCha8Rng::seed_from_u64(20_261_213);
    let mut damaged: BTreeMap<usize, Damage> = BTreeMap::new();
    let mut mark = |r: usize, d: Damage| {
        let e = damaged.entry(r).or_insert(d);
        *e = (*e).max(d);
    };
    let mut bytes = Vec::with_capacity(clean.len() + 1000);
    let mut events = 0;
    for (at, &b) in clean.iter().enumerate() {
        let r = at / RECORD;
        let offset = at % RECORD;
        if !rng.random_bool(1e-4) {
            bytes.push(b);
            continue;
        }
        events += 1;
        if offset < 2 && r > 0 {
            // Damage to a record's "LY" (or garbage just before it) also costs the
            // record before: its end no longer meets a header.
            mark(r - 1, Damage::Structural);
        }
        match rng.random_range(0..3) {
            0 => {
                bytes.push(rng.random());
                bytes.push(b);
                mark(r, Damage::Structural);
            }
            1 => {
                bytes.push(b ^ rng.random_range(1..=255u8));
                let kind = if offset >= POSE_FROM {
                    Damage::PoseFlip
                } else {
                    Damage::Structural
                };
                mark(r, kind);
            }
            _ => mark(r, Damage::Structural),
        }
    }

    let stations: Vec<Station> = (1..=STATIONS).collect();
    let mut pipeline = SamplePipeline::new(
        &stations,
        &list,
        Units::Centimetres,
        Rate::Hz240,
        Some(Plausibility::default()),
    );
    let mut out = Vec::new();
    let mut rest = &bytes[..];
    while !rest.is_empty() {
        let n = rng.random_range(1..300).min(rest.len());
        pipeline.push(&rest[..n], &mut out);
        rest = &rest[n..];
    }
    pipeline.finish(&mut out);
    let stats = pipeline.stats();

    let bound = Plausibility::default();
    let reach = bound.max_speed_mm_s / 240.0 * 2.0 + bound.position_margin_mm;
    let mut received: BTreeSet<usize> = BTreeSet::new();
    let mut undetectable = 0;
    for e in &out {
        let DriverEvent::Sample(s) = e else { continue };
        let index = s
            .frame
            .checked_sub(u64::from(FIRST))
            .filter(|i| *i < u64::from(frames))
            .and_then(|i| usize::try_from(i).ok())
            .expect("a frame counter the stream never had");
        let r = index * usize::from(STATIONS) + usize::from(s.station - 1);
        assert!(received.insert(r), "record {r} delivered twice");
        let want = expected(&records[r]);
        let exact = s.pose == want;
        match damaged.get(&r) {
            None => assert!(exact, "intact record {r} changed"),
            Some(Damage::Structural) => assert!(exact, "damaged record {r} accepted: {s:?}"),
            Some(Damage::PoseFlip) if !exact => {
                // No checksum: a flip in a float's low bits is indistinguishable from
                // motion. It must stay within the plausibility bound.
                let dp = (s.pose.translation - want.translation).norm();
                let da = angle_between(&s.pose.rotation, &want.rotation).to_degrees();
                assert!(dp <= reach && da <= 20.0, "record {r}: {dp} mm, {da} deg");
                undetectable += 1;
            }
            Some(Damage::PoseFlip) => {}
        }
    }

    // Every intact record is recovered, except in a frame that holds a damaged
    // record, where the damage may cost one intact neighbour per damaged record
    // (a station byte damaged into a station already present: both copies go).
    let per_frame = usize::from(STATIONS);
    let mut lost_intact = 0;
    for f in 0..usize::try_from(frames).unwrap() {
        let span = f * per_frame..(f + 1) * per_frame;
        let bad = span.clone().filter(|r| damaged.contains_key(r)).count();
        let lost = span
            .filter(|r| !damaged.contains_key(r) && !received.contains(r))
            .count();
        assert!(
            lost <= bad,
            "frame {f}: {lost} intact records lost, {bad} damaged"
        );
        lost_intact += lost;
    }
    eprintln!(
        "{} bytes, {events} damage events, {} records damaged, {} delivered, {undetectable} \
         damaged floats within the motion bound, {lost_intact} intact neighbours lost; \
         {} resyncs, {} skipped bytes, {} rejected, {} implausible, {} dropped frames",
        bytes.len(),
        damaged.len(),
        received.len(),
        stats.resyncs,
        stats.skipped_bytes,
        stats.rejected_records,
        stats.implausible,
        stats.dropped_frames,
    );
    assert!(events > 300, "the damage rate is exercised");
}

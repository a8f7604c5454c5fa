//! Structure-aware fuzzing of the decoder and the sample pipeline.
//!
//! Each input starts from what a unit really sends — P&O records of a random
//! output list and stations, binary replies and error responses with their text,
//! ASCII replies, records, error texts and `LIBERTY Ready!` — and is then damaged:
//! bytes flipped (whole bytes or single bits), inserted, dropped, a slice
//! repeated, or the stream cut short; every prefix of some streams is an input of
//! its own ("cut at every length"). Each input is read in random chunk sizes.
//!
//! What is checked, per input:
//!
//! - nothing panics (decoder in binary and auto mode, the pipeline, the reply
//!   readers on every reply);
//! - the decoder ends with nothing pending at a pause and counts what it skipped;
//! - every sample the pipeline delivers is one that was sent: its frame and
//!   station are a sent record's, each at most once, and it equals the sent
//!   sample (pose, runtime letter, distortion level), or is damaged in a way no
//!   reader can see: a pose within the motion check's reach of the true pose,
//!   or of the station's delivered pose before or after it (a run of poses
//!   damaged alike looks like motion to any reader), a runtime letter or a
//!   distortion level changed into another valid one. Anything else is counted
//!   as **corrupt accepted**.
//!
//! The Liberty's records carry no checksum: those invisible changes are counted
//! apart (`undetectable_value_changes`); they are not corrupt records passed on
//! as sound, since nothing about them could say so.
//!
//! `cargo run --release -p phalanx-liberty --example fuzz -- --inputs 10000000`
//! runs the long version; `tests/fuzz.rs` a short one.

use crate::ascii;
use crate::driver::{DriverEvent, SamplePipeline};
use crate::frames::Plausibility;
use crate::protocol::{ErrorCode, Item, OutputList, Rate, STATION_ENABLE, Units, WHO_AM_I};
use crate::record::{DataRecord, Decoder, Event, Values, encode_data, encode_error, encode_record};
use crate::reply::{self as replies, StationMaps, WhoAmI};
use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose, angle_between};
use phalanx_core::sample::Station;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{HashMap, HashSet};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// What a fuzzing run found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Report {
    /// Inputs decoded.
    pub inputs: u64,
    /// Bytes decoded.
    pub bytes: u64,
    /// Inputs that made something panic.
    pub panics: u64,
    /// Inputs that left bytes pending after a pause, or counted wrong.
    pub decoder_faults: u64,
    /// Samples sent (P&O records in binary streams).
    pub samples_sent: u64,
    /// Samples the pipeline delivered.
    pub samples_accepted: u64,
    /// Delivered samples equal to what was sent.
    pub intact_accepted: u64,
    /// Delivered samples that were not sent, delivered twice, or damaged beyond
    /// what the motion check could tell from motion.
    pub corrupt_accepted: u64,
    /// Delivered samples whose pose a damaged float moved within the motion
    /// bound, or whose distortion level a damaged byte changed to another valid
    /// level: invisible without a checksum.
    pub undetectable_value_changes: u64,
    /// Events the decoder yielded on the mixed binary/ASCII streams.
    pub mixed_events: u64,
    /// Samples sent in streams left undamaged (whole, only chunked).
    pub clean_sent: u64,
    /// Of those, delivered intact: every one must be.
    pub clean_delivered: u64,
}

impl Report {
    /// Adds another run's counts.
    pub fn add(&mut self, other: &Report) {
        self.inputs += other.inputs;
        self.bytes += other.bytes;
        self.panics += other.panics;
        self.decoder_faults += other.decoder_faults;
        self.samples_sent += other.samples_sent;
        self.samples_accepted += other.samples_accepted;
        self.intact_accepted += other.intact_accepted;
        self.corrupt_accepted += other.corrupt_accepted;
        self.undetectable_value_changes += other.undetectable_value_changes;
        self.mixed_events += other.mixed_events;
        self.clean_sent += other.clean_sent;
        self.clean_delivered += other.clean_delivered;
    }
}

/// The motion check's reach over `gap` frames, plus the true motion of this
/// stream's receivers (under 1 mm and 1° a frame).
fn bound(gap: u64, rate: Rate) -> (f64, f64) {
    let b = Plausibility::default();
    let dt = gap as f64 / f64::from(rate.hz());
    let motion = gap as f64;
    (
        b.max_speed_mm_s * dt + b.position_margin_mm + motion,
        b.max_turn_deg_s * dt + b.angle_margin_deg + motion,
    )
}

/// A sent record: what the sample made of it must equal.
#[derive(Debug, Clone, Copy)]
struct Sent {
    pose: Pose,
    flag: Option<char>,
    distortion: Option<u8>,
}

/// A binary P&O stream and what it holds.
struct DataStream {
    bytes: Vec<u8>,
    list: OutputList,
    stations: Vec<Station>,
    rate: Rate,
    sent: HashMap<(u64, Station), Sent>,
}

/// The pose of a station at a frame index: smooth motion in front of the transmitter
/// (+x), within a hand's speed. The fuzzer's stream and the integration tests' moving
/// receivers (`tests/common`) both follow it.
pub fn pose(i: u64, station: Station) -> Pose {
    let t = i as f64 / 240.0;
    let s = f64::from(station);
    Pose::from_liberty(
        Vector3::new(
            250.0 + 15.0 * s + 20.0 * (1.3 * t + s).sin(),
            -40.0 + 12.0 * s + 15.0 * (0.7 * t).cos(),
            60.0 + 5.0 * (2.1 * t + s).sin(),
        ),
        Euler::from_deg(
            30.0 * (0.9 * t + s).sin(),
            20.0 * (0.5 * t).cos(),
            10.0 * s + 25.0 * (1.7 * t).sin(),
        ),
    )
}

/// The pose the pipeline makes of a record in centimetres.
fn pose_of(values: &Values) -> Pose {
    let p = values.position.unwrap_or_default();
    let e = values.euler_deg.unwrap_or_default();
    Pose::from_liberty(
        Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2])) * 10.0,
        Euler::from_deg(f64::from(e[0]), f64::from(e[1]), f64::from(e[2])),
    )
}

#[allow(clippy::cast_possible_truncation)]
fn data_stream(rng: &mut ChaCha8Rng) -> DataStream {
    let list = if rng.random_bool(0.5) {
        OutputList::capture_with_distortion()
    } else {
        OutputList::capture()
    };
    let mut stations: Vec<Station> = (1..=16).filter(|_| rng.random_bool(0.25)).collect();
    if stations.is_empty() {
        stations.push(rng.random_range(1..=16));
    }
    stations.truncate(6);
    let rate = if rng.random_bool(0.8) {
        Rate::Hz240
    } else {
        Rate::Hz120
    };
    let frames: u64 = rng.random_range(2..=6);
    let first: u64 = rng.random_range(0..1_000_000);
    let offset_ms: u64 = rng.random_range(0..100_000);
    let distortion: Vec<u8> = stations.iter().map(|_| rng.random_range(0..=2)).collect();
    let mut bytes = Vec::new();
    let mut sent = HashMap::new();
    for f in 0..frames {
        let count = first + f;
        if rng.random_bool(0.05) {
            // A reply or error between frames (a query sent while streaming).
            if rng.random_bool(0.5) {
                bytes.extend(encode_record(0, b'R', 0, &4i32.to_le_bytes()));
            } else {
                bytes.extend(encode_error(0, b'R', ErrorCode::InvalidParameter));
            }
        }
        for (k, &s) in stations.iter().enumerate() {
            let p = pose(count, s);
            let t = p.translation / 10.0;
            let e = p.euler().to_deg();
            let flag = rng.random_bool(0.05).then_some('u');
            let values = Values {
                frame_count: Some(count as u32),
                timestamp_ms: Some((count * 1000 / u64::from(rate.hz()) + offset_ms) as u32),
                position: Some([t.x as f32, t.y as f32, t.z as f32]),
                euler_deg: Some([e[0] as f32, e[1] as f32, e[2] as f32]),
                distortion: list
                    .contains(Item::Distortion)
                    .then(|| i32::from(distortion[k])),
                ..Values::default()
            };
            let r = DataRecord {
                station: s,
                command: b'C',
                flag,
                values,
            };
            bytes.extend(encode_data(&r, &list));
            sent.insert(
                (count, s),
                Sent {
                    pose: pose_of(&values),
                    flag,
                    distortion: list.contains(Item::Distortion).then_some(distortion[k]),
                },
            );
        }
    }
    DataStream {
        bytes,
        list,
        stations,
        rate,
        sent,
    }
}

/// A stream of everything a unit says during a bring-up, binary and ASCII mixed.
fn mixed_stream(rng: &mut ChaCha8Rng) -> (Vec<u8>, OutputList) {
    let list = match rng.random_range(0..3) {
        0 => OutputList::power_on(),
        1 => OutputList::capture_with_distortion(),
        _ => OutputList::new(Item::ALL),
    };
    let mut out = Vec::new();
    for _ in 0..rng.random_range(1..8) {
        let values = Values {
            position: Some([rng.random_range(-90.0..90.0), 1.5, -2.25]),
            euler_deg: Some([10.0, -20.0, rng.random_range(-180.0..180.0)]),
            direction_cosines: Some([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]),
            quaternion: Some([1.0, 0.0, 0.0, 0.0]),
            timestamp_ms: Some(rng.random()),
            frame_count: Some(rng.random()),
            stylus: Some(0),
            distortion: Some(rng.random_range(0..=2)),
            external_sync: Some(0),
        };
        let r = DataRecord {
            station: rng.random_range(1..=16),
            command: if rng.random_bool(0.5) { b'C' } else { b'P' },
            flag: rng.random_bool(0.1).then_some('u'),
            values,
        };
        match rng.random_range(0..10) {
            0 => out.extend(encode_data(&r, &list)),
            1 => out.extend(ascii::encode_record(&r, &list).into_bytes()),
            2 => out.extend(b"LIBERTY Ready!\r\n"),
            3 => out.extend(b"00F  1\r\n00U  0\r\n00R  4\r\n"),
            4 => out.extend(b"01H  1.000  0.000  0.000\r\n01O  2 4 1\r\n00u  001F001F\r\n"),
            5 => {
                let mut body = vec![16, 0, 0];
                body.extend_from_slice(
                    b"Polhemus LIBERTY 16 Stations\r\n\r\nFirmware Packet Load: X\r\n",
                );
                out.extend(encode_record(0, WHO_AM_I, 0, &body));
            }
            6 => out.extend(encode_record(
                0,
                STATION_ENABLE,
                0,
                &0x001F_001Fu32.to_le_bytes(),
            )),
            7 => out.extend(encode_error(
                rng.random_range(0..=16),
                b'O',
                ErrorCode::from_byte(rng.random_range(1..=24)),
            )),
            8 => out.extend(
                format!(
                    "{}\r\n",
                    ErrorCode::from_byte(rng.random_range(1..=24)).text()
                )
                .into_bytes(),
            ),
            _ => out.extend(
                b"00v  \r\nPolhemus LIBERTY 16 Stations\r\n\r\nFirmware Packet Load: X\r\n",
            ),
        }
    }
    (out, list)
}

/// Damages a stream in one of the ways a link does; `false` when it left it whole.
fn mutate(rng: &mut ChaCha8Rng, bytes: &mut Vec<u8>) -> bool {
    if bytes.is_empty() {
        return false;
    }
    let at = |rng: &mut ChaCha8Rng, len: usize| rng.random_range(0..len);
    match rng.random_range(0..8) {
        0 => return false,
        1 => {
            for _ in 0..rng.random_range(1..=3) {
                let i = at(rng, bytes.len());
                bytes[i] ^= rng.random_range(1..=255u8);
            }
        }
        2 => {
            let i = at(rng, bytes.len());
            bytes[i] ^= 1 << rng.random_range(0..8);
        }
        3 => {
            for _ in 0..rng.random_range(1..=3) {
                let i = rng.random_range(0..=bytes.len());
                bytes.insert(i, rng.random());
            }
        }
        4 => {
            for _ in 0..rng.random_range(1..=3) {
                if !bytes.is_empty() {
                    let i = at(rng, bytes.len());
                    bytes.remove(i);
                }
            }
        }
        5 => {
            let a = at(rng, bytes.len());
            let b = (a + rng.random_range(1..64)).min(bytes.len());
            let slice = bytes[a..b].to_vec();
            let i = rng.random_range(0..=bytes.len());
            bytes.splice(i..i, slice);
        }
        6 => {
            let n = at(rng, bytes.len());
            bytes.truncate(n);
        }
        _ => {
            // Several kinds at once.
            for _ in 0..2 {
                let i = at(rng, bytes.len());
                bytes[i] ^= rng.random_range(1..=255u8);
                let j = rng.random_range(0..=bytes.len());
                bytes.insert(j, rng.random());
            }
        }
    }
    true
}

/// Pushes bytes through a decoder in random chunks; every event, and whether
/// the decoder ended with nothing pending and counts that add up.
fn decode(rng: &mut ChaCha8Rng, d: &mut Decoder, bytes: &[u8]) -> (Vec<Event>, bool) {
    let mut events = Vec::new();
    let mut rest = bytes;
    while !rest.is_empty() {
        let n = rng.random_range(1..=64).min(rest.len());
        d.push(&rest[..n]);
        while let Some(e) = d.next_event() {
            events.push(e);
        }
        rest = &rest[n..];
    }
    while let Some(e) = d.next_event_at_pause() {
        events.push(e);
    }
    let s = d.stats();
    let sound =
        d.pending() == 0 && s.bytes == bytes.len() as u64 && s.records == events.len() as u64;
    if !sound && std::env::var("FUZZ_DEBUG").is_ok() {
        eprintln!(
            "UNSOUND pending {} mode {:?} bytes {:?}",
            d.pending(),
            d.mode(),
            &bytes[bytes.len().saturating_sub(d.pending() + 8)..]
        );
    }
    (events, sound)
}

/// Reads every reply with every reader (none may panic).
fn read_replies(events: &[Event]) {
    for e in events {
        if let Event::Reply(r) = e {
            let _ = replies::int(r);
            let _ = replies::floats(r, 3);
            let _ = replies::floats(r, 4);
            let _ = replies::output_list(r);
            let _ = StationMaps::parse(r);
            let _ = WhoAmI::parse(r);
            let _ = replies::config_ids(r);
        }
    }
}

/// With `FUZZ_VERBOSE` set, says what a corrupt sample was.
fn explain(what: &str, key: (u64, Station), detail: &dyn std::fmt::Debug) {
    if std::env::var_os("FUZZ_VERBOSE").is_some() {
        eprintln!("corrupt sample {key:?}: {what}: {detail:?}");
    }
}

fn check_samples(stream: &DataStream, out: &[DriverEvent], report: &mut Report) {
    let mut seen: HashSet<(u64, Station)> = HashSet::new();
    let mut level: HashMap<Station, u8> = HashMap::new();
    // Each station's delivered poses in order, and which of them were damaged.
    let mut delivered: HashMap<Station, Vec<(u64, Pose, bool)>> = HashMap::new();
    for e in out {
        match e {
            DriverEvent::Distortion {
                station, level: l, ..
            } => {
                level.insert(*station, *l);
            }
            DriverEvent::Sample(s) => {
                report.samples_accepted += 1;
                let key = (s.frame, s.station);
                let Some(sent) = stream.sent.get(&key) else {
                    report.corrupt_accepted += 1;
                    explain("not sent", key, &stream.sent.keys().collect::<Vec<_>>());
                    continue;
                };
                if !seen.insert(key) {
                    report.corrupt_accepted += 1;
                    explain("delivered twice", key, &"");
                    continue;
                }
                let distortion_ok = sent.distortion == level.get(&s.station).copied();
                let intact = s.pose == sent.pose && distortion_ok && sent.flag == s.flag;
                if intact {
                    report.intact_accepted += 1;
                }
                delivered
                    .entry(s.station)
                    .or_default()
                    .push((s.frame, s.pose, !intact));
            }
            _ => {}
        }
    }
    // A damaged sample the pipeline delivered must be one its motion check
    // could not tell from motion: within reach of the true pose, or of the
    // station's delivered pose before or after it (a run of damaged poses alike
    // is motion to any reader).
    for (station, samples) in &delivered {
        for (k, (frame, pose, damaged)) in samples.iter().enumerate() {
            if !damaged {
                continue;
            }
            let within = |reference: &Pose, gap: u64| {
                let (reach_mm, turn_deg) = bound(gap.max(1), stream.rate);
                let dp = (pose.translation - reference.translation).norm();
                let da = angle_between(&pose.rotation, &reference.rotation).to_degrees();
                dp <= reach_mm && da <= turn_deg
            };
            let near_neighbour = [k.checked_sub(1), Some(k + 1)]
                .iter()
                .flatten()
                .filter_map(|i| samples.get(*i))
                .any(|(f, p, _)| within(p, f.abs_diff(*frame)));
            let near_truth = stream
                .sent
                .get(&(*frame, *station))
                .is_some_and(|t| within(&t.pose, 2));
            if near_neighbour || near_truth {
                report.undetectable_value_changes += 1;
            } else {
                report.corrupt_accepted += 1;
                explain("beyond the motion bound", (*frame, *station), pose);
            }
        }
    }
}

fn one_data(
    rng: &mut ChaCha8Rng,
    stream: &DataStream,
    bytes: &[u8],
    clean: bool,
    report: &mut Report,
) {
    let mut pipeline = SamplePipeline::new(
        &stream.stations,
        &stream.list,
        Units::Centimetres,
        stream.rate,
        Some(Plausibility::default()),
    );
    let mut out = Vec::new();
    let mut rest = bytes;
    while !rest.is_empty() {
        let n = rng.random_range(1..=128).min(rest.len());
        pipeline.push(&rest[..n], &mut out);
        rest = &rest[n..];
    }
    pipeline.finish(&mut out);
    let intact_before = report.intact_accepted;
    let corrupt_before = report.corrupt_accepted;
    check_samples(stream, &out, report);
    if report.corrupt_accepted > corrupt_before && std::env::var_os("FUZZ_VERBOSE").is_some() {
        eprintln!(
            "in a stream of stations {:?}, list {}, original {:02x?}\ndamaged {:02x?}\nout {out:?}",
            stream.stations, stream.list, stream.bytes, bytes
        );
    }
    if clean {
        report.clean_sent += stream.sent.len() as u64;
        report.clean_delivered += report.intact_accepted - intact_before;
    }
    // The same bytes through a bare decoder, both modes.
    for auto in [false, true] {
        let mut d = if auto {
            Decoder::auto()
        } else {
            Decoder::new()
        };
        d.set_all_output_lists(&stream.list);
        let (events, sound) = decode(rng, &mut d, bytes);
        report.decoder_faults += u64::from(!sound);
        read_replies(&events);
    }
}

fn one_mixed(rng: &mut ChaCha8Rng, bytes: &[u8], list: &OutputList, report: &mut Report) {
    let mut d = Decoder::auto();
    d.set_all_output_lists(list);
    let (events, sound) = decode(rng, &mut d, bytes);
    report.decoder_faults += u64::from(!sound);
    report.mixed_events += events.len() as u64;
    read_replies(&events);
}

/// Runs `inputs` fuzz inputs from a seed.
pub fn run(seed: u64, inputs: u64) -> Report {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut report = Report::default();
    while report.inputs < inputs {
        let cut_every_length = rng.random_bool(0.01);
        let mixed = rng.random_bool(0.3);
        let input_seed: u64 = rng.random();
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let mut local = Report::default();
            let mut r = ChaCha8Rng::seed_from_u64(input_seed);
            if mixed {
                let (mut bytes, list) = mixed_stream(&mut r);
                if cut_every_length {
                    for n in 0..=bytes.len() {
                        one_mixed(&mut r, &bytes[..n], &list, &mut local);
                        local.inputs += 1;
                        local.bytes += n as u64;
                    }
                } else {
                    mutate(&mut r, &mut bytes);
                    one_mixed(&mut r, &bytes, &list, &mut local);
                    local.inputs += 1;
                    local.bytes += bytes.len() as u64;
                }
            } else {
                let stream = data_stream(&mut r);
                if cut_every_length {
                    for n in 0..=stream.bytes.len() {
                        let whole = n == stream.bytes.len();
                        one_data(&mut r, &stream, &stream.bytes[..n], whole, &mut local);
                        local.inputs += 1;
                        local.bytes += n as u64;
                        local.samples_sent += stream.sent.len() as u64;
                    }
                } else {
                    let mut bytes = stream.bytes.clone();
                    let damaged = mutate(&mut r, &mut bytes);
                    one_data(&mut r, &stream, &bytes, !damaged, &mut local);
                    local.inputs += 1;
                    local.bytes += bytes.len() as u64;
                    local.samples_sent += stream.sent.len() as u64;
                }
            }
            local
        }));
        if let Ok(local) = outcome {
            report.add(&local);
        } else {
            report.inputs += 1;
            report.panics += 1;
        }
    }
    report
}

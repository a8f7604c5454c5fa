//! The decoder and encoder against the manual's layouts, and against noise.

use super::*;
use crate::protocol::{ErrorCode, OutputList, STATION_ENABLE, WHO_AM_I};
use proptest::prelude::*;

fn record(station: Station, frame: u32) -> DataRecord {
    DataRecord {
        station,
        command: b'C',
        flag: None,
        values: Values {
            position: Some([1.5, -2.25, f32::from(station)]),
            euler_deg: Some([10.0, -20.0, 30.0]),
            frame_count: Some(frame),
            timestamp_ms: Some(frame * 4),
            ..Values::default()
        },
    }
}

fn stream(frames: u32, stations: Station) -> Vec<u8> {
    let list = OutputList::capture();
    let mut out = Vec::new();
    for f in 0..frames {
        for s in 1..=stations {
            out.extend(encode_data(&record(s, f), &list));
        }
    }
    out
}

fn decoder() -> Decoder {
    let mut d = Decoder::new();
    d.set_all_output_lists(&OutputList::capture());
    d
}

fn drain(d: &mut Decoder) -> Vec<Event> {
    let mut out = Vec::new();
    while let Some(e) = d.next_event() {
        out.push(e);
    }
    while let Some(e) = d.next_event_at_pause() {
        out.push(e);
    }
    out
}

#[test]
fn decodes_a_fragmented_stream_exactly() {
    let bytes = stream(50, 5);
    let mut d = decoder();
    let mut events = Vec::new();
    for chunk in bytes.chunks(7) {
        d.push(chunk);
        while let Some(e) = d.next_event() {
            events.push(e);
        }
    }
    events.extend(drain(&mut d));
    assert_eq!(events.len(), 250);
    for (i, e) in events.iter().enumerate() {
        let want = record(
            u8::try_from(i % 5).unwrap() + 1,
            u32::try_from(i / 5).unwrap(),
        );
        assert_eq!(e, &Event::Data(want));
    }
    assert_eq!(d.stats().resyncs, 0);
    assert_eq!(d.stats().skipped_bytes, 0);
    assert_eq!(d.stats().records, 250);
}

#[test]
fn resyncs_after_garbage_and_counts_it() {
    let mut bytes = b"LYxx\x01garbageLY".to_vec();
    bytes.extend(stream(3, 2));
    let mut d = decoder();
    d.push(&bytes);
    let events = drain(&mut d);
    assert_eq!(events.len(), 6);
    assert_eq!(d.stats().resyncs, 1);
    assert_eq!(d.stats().skipped_bytes, 14);
}

#[test]
fn a_record_with_an_inserted_byte_is_rejected_and_the_next_recovered() {
    let mut bytes = stream(3, 1);
    bytes.insert(40 + 20, 0xAB);
    let mut d = decoder();
    d.push(&bytes);
    let frames: Vec<u32> = drain(&mut d)
        .into_iter()
        .filter_map(|e| match e {
            Event::Data(r) => r.values.frame_count,
            _ => None,
        })
        .collect();
    assert_eq!(frames, vec![0, 2]);
}

#[test]
fn replies_and_errors_with_their_text_are_typed_events() {
    let mut bytes = encode_record(0, WHO_AM_I, 0, b"\x10\x00\x00Polhemus LIBERTY\r\n");
    bytes.extend(encode_record(
        0,
        STATION_ENABLE,
        0,
        &0x001F_000Fu32.to_le_bytes(),
    ));
    bytes.extend(encode_error(0, b'Z', ErrorCode::InvalidCommand));
    bytes.extend(encode_record(2, b'O', 3, b""));
    let mut d = Decoder::new();
    d.push(&bytes);
    let events = drain(&mut d);
    assert_eq!(events.len(), 4, "{events:?}");
    assert!(matches!(&events[1], Event::Reply(r) if r.command == STATION_ENABLE && r.station == 0));
    assert_eq!(
        events[2],
        Event::Error(DeviceError {
            command: Some(b'Z'),
            station: 0,
            code: ErrorCode::InvalidCommand,
            text: "Invalid Command".into(),
        })
    );
    assert!(matches!(&events[3], Event::Error(e) if e.text == "Invalid Parameter"));
}

#[test]
fn unexpected_replies_are_refused() {
    let mut d = decoder();
    d.expect_replies(b"U");
    let mut bytes = encode_record(0, b'R', 0, &4i32.to_le_bytes());
    bytes.extend(encode_record(0, b'U', 0, &1i32.to_le_bytes()));
    d.push(&bytes);
    let events = drain(&mut d);
    assert_eq!(events.len(), 1);
    assert!(matches!(&events[0], Event::Reply(r) if r.command == b'U'));
}

#[test]
fn runtime_letters_flag_records_and_impossible_values_are_refused() {
    let list = OutputList::capture_with_distortion();
    let mut r = record(2, 9);
    r.flag = Some('u');
    r.values.distortion = Some(1);
    let mut d = Decoder::new();
    d.set_all_output_lists(&list);
    d.push(&encode_data(&r, &list));
    assert_eq!(d.next_event_at_pause(), Some(Event::Data(r)));
    r.values.distortion = Some(3);
    d.push(&encode_data(&r, &list));
    assert_eq!(d.next_event_at_pause(), None);
}

#[test]
fn auto_mode_reads_ascii_replies_errors_text_and_records_between_binary_frames() {
    let mut d = Decoder::auto();
    d.set_all_output_lists(&OutputList::power_on());
    let mut bytes = b"LIBERTY Ready!\r\n00F  0\r\nInvalid Parameter\r\n".to_vec();
    bytes.extend(b"01P    16.082   -0.387    0.713    3.051    1.126   -0.674 \r\n");
    bytes.extend(encode_record(0, b'F', 0, &1i32.to_le_bytes()));
    bytes.extend(b"00v  \r\nPolhemus LIBERTY 16 Stations\r\n\r\nFirmware Packet Load: X1\r\n");
    bytes.extend(b"00u 001F000F\r\n");
    d.push(&bytes);
    let events = drain(&mut d);
    assert_eq!(events.len(), 7, "{events:#?}");
    assert_eq!(events[0], Event::Text("LIBERTY Ready!".into()));
    assert!(
        matches!(&events[1], Event::Reply(r) if r.command == b'F' && r.body == b"0" && r.format == Format::Ascii)
    );
    assert!(
        matches!(&events[2], Event::Error(e) if e.code == ErrorCode::InvalidParameter && e.command.is_none())
    );
    assert!(matches!(&events[3], Event::Data(r) if r.station == 1 && r.command == b'P'));
    assert!(
        matches!(&events[4], Event::Reply(r) if r.command == b'F' && r.format == Format::Binary)
    );
    let Event::Reply(who) = &events[5] else {
        panic!()
    };
    assert_eq!(who.command, WHO_AM_I);
    assert!(String::from_utf8_lossy(&who.body).contains("Packet Load: X1"));
    assert!(
        matches!(&events[6], Event::Reply(r) if r.command == STATION_ENABLE && r.body == b"001F000F")
    );
    assert_eq!(d.stats().skipped_bytes, 0);
}

proptest! {
    // PROPTEST_CASES=200000 for a long run; the structure-aware fuzzing is
    // `cargo run --release -p phalanx-liberty --example fuzz`.
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(1000)
    ))]
    #[test]
    fn random_input_never_panics(
        bytes in proptest::collection::vec(any::<u8>(), 0..600),
        chunk in 1usize..64,
        magic_at in proptest::collection::vec(0usize..600, 0..8),
        auto in any::<bool>(),
    ) {
        let mut bytes = bytes;
        // Seed headers into the noise so the deeper checks are exercised too.
        for at in magic_at {
            if at + 8 < bytes.len() {
                bytes[at] = b'L';
                bytes[at + 1] = b'Y';
                bytes[at + 2] %= 18;
                bytes[at + 7] = 0;
            }
        }
        let mut d = if auto { Decoder::auto() } else { decoder() };
        d.set_all_output_lists(&OutputList::capture());
        let mut n = 0u64;
        for c in bytes.chunks(chunk) {
            d.push(c);
            while d.next_event().is_some() { n += 1; }
        }
        while d.next_event_at_pause().is_some() { n += 1; }
        prop_assert_eq!(d.stats().records, n);
        prop_assert_eq!(d.stats().bytes, bytes.len() as u64);
        prop_assert_eq!(d.pending(), 0);
    }
}

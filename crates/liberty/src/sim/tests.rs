//! The simulator against the manual, over an in-memory pipe.

use super::*;
use crate::ascii;
use crate::protocol::{ErrorCode, Item, OutputList};
use crate::record::{DataRecord, Decoder, Event};
use crate::reply::StationMaps;
use crate::source::{ReplaySource, shared};
use crate::transport::{PipeEnd, pipe_pair};
use phalanx_core::pose::Euler;

fn unit_with(config: SimConfig, stations: &[Station]) -> (SimHandle, PipeEnd) {
    let mut f = Frame::new(0, 0.0);
    for &s in stations {
        f.insert(
            s,
            Pose::from_liberty(
                Vector3::new(254.0, -25.4, 50.8),
                Euler::from_deg(10.0, 20.0, 30.0),
            ),
            None,
        );
    }
    let (a, b) = pipe_pair();
    let sim = SimulatedLiberty::new(config, shared(ReplaySource::new(vec![f; 1000])));
    (sim.spawn(a).unwrap(), b)
}

fn unit(stations: &[Station]) -> (SimHandle, PipeEnd) {
    unit_with(SimConfig::new(stations.iter().copied()), stations)
}

fn ask(t: &mut PipeEnd, bytes: &[u8]) -> Vec<u8> {
    t.write_all(bytes).unwrap();
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        let n = t.read(&mut buf, Duration::from_millis(60)).unwrap();
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&buf[..n]);
    }
}

fn events(bytes: &[u8]) -> Vec<Event> {
    let mut d = Decoder::auto();
    d.set_all_output_lists(&OutputList::power_on());
    d.push(bytes);
    let mut out = Vec::new();
    while let Some(e) = d.next_event().or_else(|| d.next_event_at_pause()) {
        out.push(e);
    }
    out
}

#[test]
fn power_on_state_is_ascii_inches_2_4_1() {
    let (_sim, mut t) = unit(&[1, 3]);
    let text = String::from_utf8(ask(&mut t, b"\x16\r")).unwrap();
    assert!(text.starts_with("00v  \r\nPolhemus LIBERTY"), "{text}");
    let p = String::from_utf8(ask(&mut t, b"P")).unwrap();
    let lines: Vec<&str> = p.split_terminator("\r\n").collect();
    assert_eq!(lines.len(), 2, "{p:?}");
    let second = &p.as_bytes()[lines[0].len() + 2..];
    let ascii::Parsed::Record(r, _) = ascii::parse_record(second, &OutputList::power_on(), true)
    else {
        panic!("{p:?}")
    };
    assert_eq!(r.station, 3);
    assert_eq!(r.command, b'P');
    // 254 mm is 10 inches at power-on.
    assert_eq!(r.values.position, Some([10.0, -1.0, 2.0]));
    assert_eq!(ask(&mut t, b"\x150\r"), b"00u  00050005\r\n");
}

#[test]
fn binary_mode_units_and_refusals_with_their_text() {
    let (_sim, mut t) = unit(&[2]);
    assert!(ask(&mut t, b"F1\rU1\r").is_empty(), "setters are silent");
    let mut d = Decoder::new();
    d.set_all_output_lists(&OutputList::power_on());
    d.push(&ask(&mut t, b"P"));
    let Some(Event::Data(r)) = d.next_event_at_pause() else {
        panic!()
    };
    assert_eq!(r.values.position, Some([25.4, -2.54, 5.08]));
    let refused = |t: &mut PipeEnd, cmd: &[u8]| match events(&ask(t, cmd)).as_slice() {
        [Event::Error(e)] => (e.command, e.station, e.code, e.text.clone()),
        other => panic!("{cmd:?}: {other:?}"),
    };
    assert_eq!(
        refused(&mut t, b"R7\r"),
        (
            Some(b'R'),
            0,
            ErrorCode::InvalidParameter,
            "Invalid Parameter".into()
        )
    );
    assert_eq!(refused(&mut t, b"W\r").2, ErrorCode::InvalidCommand);
    assert_eq!(refused(&mut t, b"O2,2,13\r").1, 2);
    assert_eq!(refused(&mut t, b"O17,2\r").2, ErrorCode::InvalidStation);
    assert_eq!(
        refused(&mut t, b"H2,1,0,0,0\r").2,
        ErrorCode::TooManyParameters
    );
    assert_eq!(refused(&mut t, b"U1,1\r").2, ErrorCode::TooManyParameters);
    assert_eq!(
        refused(&mut t, b"X0.2,0.9,0.8,0.95\r").2,
        ErrorCode::ParameterAboveLimit
    );
    let e = events(&ask(&mut t, b"F\r"));
    assert!(
        matches!(&e[..], [Event::Reply(r)] if r.command == b'F' && r.body == 1i32.to_le_bytes())
    );
}

#[test]
fn self_test_silence_then_ready_and_the_saved_configuration() {
    let config = SimConfig::new([1])
        .with_boot(Duration::from_millis(300))
        .with_saved(SavedStart::new(Units::Centimetres, Rate::Hz120));
    let (_sim, mut t) = unit_with(config, &[1]);
    assert!(ask(&mut t, b"U\r").is_empty(), "silent while self-testing");
    std::thread::sleep(Duration::from_millis(300));
    let mut got = ask(&mut t, b"");
    got.extend(ask(&mut t, b"U\rR\r"));
    assert_eq!(
        String::from_utf8(got).unwrap(),
        "LIBERTY Ready!\r\n00U  1\r\n00R  3\r\n"
    );
}

#[test]
fn saved_configurations_echo_and_reinitialise() {
    let mut config = SimConfig::new([1]);
    config.reinit_silence = Duration::from_millis(200);
    let (_sim, mut t) = unit_with(config, &[1]);
    assert!(ask(&mut t, b"U1\rR3\r\x18mine\r\x0b2\r\x172\r").is_empty());
    assert_eq!(
        ask(&mut t, b"\x051\rU0\r"),
        b"\x051\r\nU0\r\n",
        "echoes of setters"
    );
    ask(&mut t, b"\x050\r\x19\r");
    std::thread::sleep(Duration::from_millis(250));
    assert_eq!(
        ask(&mut t, b"U\rR\r\x05\r"),
        b"00U  1\r\n00R  3\r\n00e  0\r\n"
    );
    let ids = String::from_utf8(ask(&mut t, b"\x18\r")).unwrap();
    assert!(ids.starts_with("00x  mine "), "{ids:?}");
    assert!(ids.contains(UNDEFINED_ID), "{ids:?}");
}

#[test]
fn ascii_continuous_output_streams_text_records() {
    let (_sim, mut t) = unit(&[1]);
    t.write_all(b"C\r").unwrap();
    let mut bytes = Vec::new();
    let mut buf = [0u8; 4096];
    let until = Instant::now() + Duration::from_millis(100);
    while Instant::now() < until {
        let n = t.read(&mut buf, Duration::from_millis(10)).unwrap();
        bytes.extend_from_slice(&buf[..n]);
    }
    ask(&mut t, b"P");
    let data: Vec<DataRecord> = events(&bytes)
        .into_iter()
        .filter_map(|e| match e {
            Event::Data(r) => Some(r),
            _ => None,
        })
        .collect();
    assert!(data.len() > 5, "{}", data.len());
    assert!(data.iter().all(|r| (r.station, r.command) == (1, b'C')));
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(cases(300)))]
    #[test]
    fn random_commands_never_panic(
        lines in proptest::collection::vec(
            proptest::collection::vec(proptest::prelude::any::<u8>(), 0..24), 0..20),
        texts in proptest::collection::vec("[A-Za-z@^*0-9,.\\-]{0,20}", 0..10),
        binary in proptest::prelude::any::<bool>(),
    ) {
        let (mut a, _b) = pipe_pair();
        let mut f = Frame::new(0, 0.0);
        f.insert(2, Pose::identity(), Some('u'));
        let mut sim = SimulatedLiberty::new(
            SimConfig::new([1, 2, 16]),
            shared(ReplaySource::new(vec![f; 3])),
        );
        if binary {
            for &byte in b"F1\r" {
                sim.feed(byte, &mut a).unwrap();
            }
        }
        let controls: Vec<Vec<u8>> = texts
            .iter()
            .map(|t| t.replace('^', "\x15").into_bytes())
            .collect();
        for line in lines.iter().chain(texts.iter().map(|t| t.as_bytes().to_vec()).collect::<Vec<_>>().iter()).chain(controls.iter()) {
            for &byte in line.iter().chain(b"\r") {
                if byte != 0x19 {
                    sim.feed(byte, &mut a).unwrap();
                }
            }
        }
        sim.feed(b'P', &mut a).unwrap();
    }
}

fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn hemisphere_output_list_and_station_enable() {
    let (_sim, mut t) = unit(&[1, 2]);
    ask(&mut t, b"F1\rU1\rH*,-1,0,0\r\x152,0\rO1,9,2\r");
    let mut d = Decoder::new();
    d.set_output_list(1, Some(OutputList::new([Item::FrameCount, Item::Position])));
    d.push(&ask(&mut t, b"P"));
    let Some(Event::Data(r)) = d.next_event_at_pause() else {
        panic!()
    };
    assert_eq!(
        r.values.position,
        Some([-25.4, 2.54, -5.08]),
        "mirrored into the -x hemisphere"
    );
    assert!(d.next_event_at_pause().is_none(), "station 2 is disabled");
    let maps = events(&ask(&mut t, b"\x150\r"));
    let [Event::Reply(reply)] = maps.as_slice() else {
        panic!("{maps:?}")
    };
    let maps = StationMaps::parse(reply).unwrap();
    assert_eq!((maps.detected, maps.active), (0b11, 0b01));
}

#[test]
fn a_busy_unit_ignores_a_command_arriving_while_it_executes_the_last() {
    let busy = Duration::from_millis(200);
    let (sim, mut t) = unit_with(SimConfig::new([1]).with_busy(busy), &[1]);
    // `U` is executed and answered; `F`, right behind it, is lost.
    let text = String::from_utf8(ask(&mut t, b"U\rF\r")).unwrap();
    assert!(text.contains('0'), "{text:?}");
    assert_eq!(text.matches("\r\n").count(), 1, "one answer: {text:?}");
    // Once the unit is ready again the same question is answered.
    std::thread::sleep(busy);
    let text = String::from_utf8(ask(&mut t, b"F\r")).unwrap();
    assert_eq!(text.matches("\r\n").count(), 1, "{text:?}");
    let report = sim.stop().unwrap();
    assert_eq!(report.ignored_busy, 1);
    assert_eq!(report.commands, 2);
}

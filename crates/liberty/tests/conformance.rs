//! The simulated Liberty and the decoder held to the manual (LIBERTY User Manual
//! Rev. H, August 2012): each row is a command of the manual's tables or
//! examples, the bytes the manual says a unit answers (widths from its tables,
//! the printed page in the row), and what the decoder must make of them. Every
//! row runs against a fresh simulated unit on an in-memory link; the expected
//! bytes are written out here, not made by the encoder under test.
//!
//! Where the manual leaves a byte open (which separator, which case of a hex
//! digit), the row says so and the crate README lists the choice.
#![allow(clippy::unwrap_used)]

use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::Frame;
use phalanx_liberty::protocol::{ErrorCode, Format, OutputList};
use phalanx_liberty::record::{Decoder, Event, Reply};
use phalanx_liberty::reply::{self, StationMaps, WhoAmI};
use phalanx_liberty::sim::{SimConfig, SimHandle, SimulatedLiberty};
use phalanx_liberty::source::{ReplaySource, shared};
use phalanx_liberty::transport::{PipeEnd, Transport, pipe_pair};
use std::time::Duration;

/// A binary frame written out by table 2-2 (p. 20): `"LY"`, station, initiating
/// command, error, reserved 0, the body's size as a little-endian SH, the body.
fn frame(station: u8, command: u8, error: u8, body: &[u8]) -> Vec<u8> {
    let mut out = vec![b'L', b'Y', station, command, error, 0];
    out.extend_from_slice(&u16::try_from(body.len()).unwrap().to_le_bytes());
    out.extend_from_slice(body);
    out
}

fn ints(values: &[i32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn floats(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// What the decoder must read out of the reply.
#[derive(Debug, Clone)]
enum Decoded {
    /// No reply at all.
    Nothing,
    /// One integer (I).
    Int(i32),
    /// Floats (FL).
    Floats(Vec<f32>),
    /// An output list.
    List(Vec<i64>),
    /// Detected and active station bitmaps.
    Maps(u16, u16),
    /// An error response with this code.
    Error(ErrorCode),
    /// A WhoAmI whose text holds this.
    Who(&'static str),
    /// A P&O record of station 1 at (10, -1, 2) inches, angles (10, 20, 30).
    Record,
    /// Something checked by the bytes alone.
    Bytes,
}

struct Row {
    /// The printed page and table of the manual.
    page: &'static str,
    /// Sent first, its answers not checked.
    setup: &'static [u8],
    /// The command.
    send: &'static [u8],
    /// The bytes the unit answers.
    expect: Vec<u8>,
    /// What the decoder makes of them.
    decoded: Decoded,
}

fn row(
    page: &'static str,
    setup: &'static [u8],
    send: &'static [u8],
    expect: impl Into<Vec<u8>>,
    decoded: Decoded,
) -> Row {
    Row {
        page,
        setup,
        send,
        expect: expect.into(),
        decoded,
    }
}

/// A unit with receivers on stations 1-5; station 1 streams a fixed pose:
/// 254, -25.4, 50.8 mm (10, -1, 2 inches), azimuth 10°, elevation 20°, roll 30°.
fn unit(config: SimConfig) -> (SimHandle, PipeEnd) {
    let mut f = Frame::new(0, 0.0);
    f.insert(
        1,
        Pose::from_liberty(
            Vector3::new(254.0, -25.4, 50.8),
            Euler::from_deg(10.0, 20.0, 30.0),
        ),
        None,
    );
    let (a, b) = pipe_pair();
    let sim = SimulatedLiberty::new(config, shared(ReplaySource::new(vec![f; 100])));
    (sim.spawn(a).unwrap(), b)
}

fn five() -> SimConfig {
    SimConfig::new(1..=5)
}

/// Sends bytes and collects the answer until the link has been quiet for 80 ms.
fn ask(t: &mut PipeEnd, bytes: &[u8]) -> Vec<u8> {
    t.write_all(bytes).unwrap();
    let mut out = Vec::new();
    let mut buf = [0u8; 8192];
    loop {
        let n = t.read(&mut buf, Duration::from_millis(80)).unwrap();
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&buf[..n]);
    }
}

/// Decodes with station 1's list as the rows set it: `2,4,1` (the power-on
/// list) for ASCII, `2,4` for the binary `P` row.
fn decode(bytes: &[u8]) -> Vec<Event> {
    let mut d = Decoder::auto();
    d.set_all_output_lists(&OutputList::power_on());
    if bytes.starts_with(b"LY") {
        d.set_output_list(
            1,
            Some(OutputList::new([
                phalanx_liberty::protocol::Item::Position,
                phalanx_liberty::protocol::Item::Euler,
            ])),
        );
    }
    d.push(bytes);
    let mut out = Vec::new();
    while let Some(e) = d.next_event().or_else(|| d.next_event_at_pause()) {
        out.push(e);
    }
    out
}

fn the_reply(events: &[Event]) -> &Reply {
    match events {
        [Event::Reply(r)] => r,
        other => panic!("expected one reply, got {other:?}"),
    }
}

fn check_decoded(page: &str, events: &[Event], decoded: &Decoded) {
    let near = |a: &[f32], b: &[f32]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-4)
    };
    match decoded {
        Decoded::Nothing => assert!(events.is_empty(), "{page}: {events:?}"),
        Decoded::Bytes => {}
        Decoded::Int(v) => assert_eq!(reply::int(the_reply(events)).unwrap(), *v, "{page}"),
        Decoded::Floats(v) => {
            let got = reply::floats(the_reply(events), v.len()).unwrap();
            assert!(near(&got, v), "{page}: {got:?}");
        }
        Decoded::List(v) => {
            assert_eq!(&reply::output_list(the_reply(events)).unwrap(), v, "{page}");
        }
        Decoded::Maps(d, a) => {
            let m = StationMaps::parse(the_reply(events)).unwrap();
            assert_eq!((m.detected, m.active), (*d, *a), "{page}");
        }
        Decoded::Error(code) => match events {
            [Event::Error(e)] => {
                assert_eq!(e.code, *code, "{page}");
                assert_eq!(e.text, code.text(), "{page}");
            }
            other => panic!("{page}: expected one error, got {other:?}"),
        },
        Decoded::Who(text) => {
            let w = WhoAmI::parse(the_reply(events)).unwrap();
            assert!(w.text.contains(text), "{page}: {w:?}");
            assert_eq!(w.stations, Some(16), "{page}: {w:?}");
        }
        Decoded::Record => match events {
            [Event::Data(r)] => {
                assert_eq!((r.station, r.command, r.flag), (1, b'P', None), "{page}");
                assert!(
                    near(&r.values.position.unwrap(), &[10.0, -1.0, 2.0]),
                    "{page}: {r:?}"
                );
                assert!(
                    near(&r.values.euler_deg.unwrap(), &[10.0, 20.0, 30.0]),
                    "{page}: {r:?}"
                );
            }
            other => panic!("{page}: expected one record, got {other:?}"),
        },
    }
}

fn run(rows: &[Row]) {
    let mut failures = Vec::new();
    for r in rows {
        let (_sim, mut t) = unit(five());
        if !r.setup.is_empty() {
            ask(&mut t, r.setup);
        }
        let got = ask(&mut t, r.send);
        if got != r.expect {
            failures.push(format!(
                "{}: sent {:?}\n  expected {:?}\n  got      {:?}",
                r.page,
                String::from_utf8_lossy(r.send),
                String::from_utf8_lossy(&r.expect),
                String::from_utf8_lossy(&got)
            ));
            continue;
        }
        check_decoded(r.page, &decode(&got), &r.decoded);
    }
    assert!(
        failures.is_empty(),
        "{} rows differ from the manual:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn ascii_replies_follow_the_manuals_tables() {
    use Decoded::{Bytes, Error, Floats, Int, List, Maps, Nothing, Record};
    let rows = vec![
        // The power-on state (p. 29 ASCII, p. 42 inches, p. 41 240 Hz, p. 39 2,4,1).
        row("p. 30, table 2-9: F", b"", b"F\r", "00F  0\r\n", Int(0)),
        row("p. 42, table 2-24: U", b"", b"U\r", "00U  0\r\n", Int(0)),
        row("p. 41, table 2-22: R", b"", b"R\r", "00R  4\r\n", Int(4)),
        row(
            "p. 40, table 2-20: O1 (default 2,4,1, p. 39)",
            b"",
            b"O1\r",
            "01O  2 4 1\r\n",
            List(vec![2, 4, 1]),
        ),
        row(
            "p. 34, table 2-13: H1 (default +X, p. 33)",
            b"",
            b"H1\r",
            "01H    1.000  0.000  0.000\r\n",
            Floats(vec![1.0, 0.0, 0.0]),
        ),
        row(
            "p. 45, table 2-26: X (default 0.2 0.2 0.8 0.95)",
            b"",
            b"X\r",
            "00X   0.200  0.200  0.800  0.950 \r\n",
            Floats(vec![0.2, 0.2, 0.8, 0.95]),
        ),
        row(
            "p. 47, table 2-28: Y",
            b"",
            b"Y\r",
            "00Y   0.200  0.200  0.800  0.950 \r\n",
            Floats(vec![0.2, 0.2, 0.8, 0.95]),
        ),
        row(
            "p. 31, table 2-11: G (default 0,0,0)",
            b"",
            b"G\r",
            "00G     0.000    0.000    0.000 \r\n",
            Floats(vec![0.0; 3]),
        ),
        row(
            "p. 27, table 2-5: B1",
            b"",
            b"B1\r",
            "01B     0.00    0.00    0.00 \r\n",
            Floats(vec![0.0; 3]),
        ),
        row(
            "p. 25, table 2-3: A1 (default 0,0,0,1,0,0,0,1,0, p. 24)",
            b"",
            b"A1\r",
            "01A     0.00   0.00   0.00\r\n   1.00   0.00   0.00\r\n   0.00   1.00   0.00\r\n",
            Floats(vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        ),
        row(
            "p. 38, table 2-17: N1",
            b"",
            b"N1\r",
            "01N   0.000  0.000  0.000 \r\n",
            Floats(vec![0.0; 3]),
        ),
        row(
            "p. 28, table 2-7: D (compensation off by default)",
            b"",
            b"D\r",
            "00D  0\r\n",
            Int(0),
        ),
        row(
            "p. 36, table 2-15: L1 (marker mode by default, p. 35)",
            b"",
            b"L1\r",
            "01L  0\r\n",
            Int(0),
        ),
        row(
            "p. 48, table 2-30: Z (off by default)",
            b"",
            b"Z\r",
            "00Z  0\r\n",
            Int(0),
        ),
        row(
            "p. 50, table 2-32: ^E (off by default)",
            b"",
            b"\x05\r",
            "00e  0\r\n",
            Int(0),
        ),
        row(
            "p. 60, table 2-44: @B (on by default, p. 59)",
            b"",
            b"@B\r",
            "00@  1\r\n",
            Int(1),
        ),
        row(
            "p. 52, table 2-36: ^O (115200, no parity by default, p. 51)",
            b"",
            b"\x0f\r",
            "00o  115200 0\r\n",
            Bytes,
        ),
        // Hex digits in upper case: the manual shows none.
        row(
            "p. 55, table 2-40: ^U0 (detected 1-5, active 1-5)",
            b"",
            b"\x150\r",
            "00u  001F001F\r\n",
            Maps(0x1F, 0x1F),
        ),
        row(
            "p. 55, table 2-39: ^U1 (states of stations 1-16)",
            b"",
            b"\x151\r",
            "01u  1111100000000000\r\n",
            Maps(0x1F, 0x1F),
        ),
        row(
            "p. 56: ^U0,15 turns on 1, 3 and 5 only",
            b"\x150,15\r",
            b"\x150\r",
            "00u  001F0015\r\n",
            Maps(0x1F, 0x15),
        ),
        row(
            "p. 54: ^U3,0 turns station 3 off",
            b"\x153,0\r",
            b"\x150\r",
            "00u  001F001B\r\n",
            Maps(0x1F, 0x1B),
        ),
        row(
            "p. 69, table 2-50: ^T (240/16, no BIT errors)",
            b"",
            b"\x14\r",
            "00t  0x00000000\r\n0x00000000 0x00000000 0x00000000 0x00000000\r\n0x00000000 0x00000000 0x00000000 0x00000000\r\n0x00000000\r\n0x00000000 0x00000000 0x00000000 0x00000000\r\n0x00000000 0x00000000 0x00000000 0x00000000\r\n",
            Bytes,
        ),
        row("p. 68: ^T0 clears, no output", b"", b"\x140\r", "", Nothing),
        row(
            "p. 57, table 2-42: ^X (current, slots 1-3; 15 asterisks undefined)",
            b"",
            b"\x18\r",
            "00x  Default          ***************  ***************  ***************\r\n",
            Bytes,
        ),
        row(
            "p. 58: ^XConfiguration#3, ^K3, ^W3",
            b"\x18Configuration#3\r\x0b3\r\x173\r",
            b"\x18\r",
            "00x  Configuration#3  ***************  ***************  Configuration#3\r\n",
            Bytes,
        ),
        row(
            "p. 66, ^D1: no maps stored",
            b"",
            b"\x041\r",
            "00d  0\r\n",
            Int(0),
        ),
        // Appendix B-1 and table 2-19: 3(Sxxx.xxxB) position, 3(Sxxx.xxxB) angles, CR LF.
        row(
            "p. 63, table 2-46 and B-1: P (no CR, p. 63)",
            b"",
            b"P",
            "01P    10.000   -1.000    2.000   10.000   20.000   30.000 \r\n",
            Record,
        ),
        // Pages 18 and 23: not case sensitive, setters silent, omitted parameters
        // keep their values, `*` is every station.
        row(
            "p. 18: commands are not case sensitive",
            b"",
            b"u\r",
            "00U  0\r\n",
            Int(0),
        ),
        row("p. 23: a setter answers nothing", b"", b"U1\r", "", Nothing),
        row("p. 42: U1 then U", b"U1\r", b"U\r", "00U  1\r\n", Int(1)),
        row("p. 41: R3 then R", b"R3\r", b"R\r", "00R  3\r\n", Int(3)),
        row(
            "p. 18: G0,180,0 then G0,,180 keeps el",
            b"G0,180,0\rG0,,180\r",
            b"G\r",
            "00G     0.000  180.000  180.000 \r\n",
            Floats(vec![0.0, 180.0, 180.0]),
        ),
        row(
            "p. 18: H*,0,0,1 sets every station",
            b"H*,0,0,1\r",
            b"H2\r",
            "02H    0.000  0.000  1.000\r\n",
            Floats(vec![0.0, 0.0, 1.0]),
        ),
        row(
            "p. 18: 3.0E+00 is a number",
            b"H1,0,0,1.0E+00\r",
            b"H1\r",
            "01H    0.000  0.000  1.000\r\n",
            Floats(vec![0.0, 0.0, 1.0]),
        ),
        row(
            "p. 34: H1,-1,0,0 back hemisphere",
            b"H1,-1,0,0\r",
            b"H1\r",
            "01H   -1.000  0.000  0.000\r\n",
            Floats(vec![-1.0, 0.0, 0.0]),
        ),
        row(
            "p. 45: X0,1,0,0 turns the position filter off",
            b"X0,1,0,0\r",
            b"X\r",
            "00X   0.000  1.000  0.000  0.000 \r\n",
            Floats(vec![0.0, 1.0, 0.0, 0.0]),
        ),
        row(
            "p. 40: O1,6,1 direction cosines",
            b"O1,6,1\r",
            b"O1\r",
            "01O  6 1\r\n",
            List(vec![6, 1]),
        ),
        row(
            "p. 59: @B0 disables USB buffering",
            b"@B0\r",
            b"@B\r",
            "00@  0\r\n",
            Int(0),
        ),
        // Echo mode (p. 50): a setter is echoed back.
        row(
            "p. 50: ^E1 echoes setters",
            b"",
            b"\x051\rU1\r",
            "\x051\r\nU1\r\n",
            Bytes,
        ),
        // Error responses in ASCII carry no header, only the text (pp. 20, 22).
        row(
            "p. 22: an unknown command",
            b"",
            b"W\r",
            "Invalid Command\r\n",
            Error(ErrorCode::InvalidCommand),
        ),
        row(
            "p. 22: R7 (only 3 and 4, p. 41)",
            b"",
            b"R7\r",
            "Invalid Parameter\r\n",
            Error(ErrorCode::InvalidParameter),
        ),
        row(
            "p. 22: station 17 on a 240/16",
            b"",
            b"O17,2\r",
            "Invalid Station\r\n",
            Error(ErrorCode::InvalidStation),
        ),
        row(
            "p. 22: U with two parameters",
            b"",
            b"U1,1\r",
            "Too Many Parameters\r\n",
            Error(ErrorCode::TooManyParameters),
        ),
        row(
            "p. 22: ^K without a slot",
            b"",
            b"\x0b\r",
            "Too Few Parameters\r\n",
            Error(ErrorCode::TooFewParameters),
        ),
        row(
            "p. 22: a line of 129 characters",
            b"",
            &[b'X'; 130],
            "Excessive Command Characters Entered\r\n",
            Error(ErrorCode::CommandTooLong),
        ),
    ];
    run(&rows);
}

#[test]
fn binary_replies_follow_the_manuals_tables() {
    use Decoded::{Bytes, Error, Floats, Int, List, Maps, Record, Who};
    let rows = vec![
        row(
            "p. 30, table 2-10: F",
            b"F1\r",
            b"F\r",
            frame(0, b'F', 0, &ints(&[1])),
            Int(1),
        ),
        row(
            "p. 42, table 2-25: U",
            b"F1\r",
            b"U\r",
            frame(0, b'U', 0, &ints(&[0])),
            Int(0),
        ),
        row(
            "p. 41, table 2-23: R",
            b"F1\r",
            b"R\r",
            frame(0, b'R', 0, &ints(&[4])),
            Int(4),
        ),
        // The list's valid items end with -1 (p. 40).
        row(
            "p. 40, table 2-21: O1",
            b"F1\r",
            b"O1\r",
            frame(1, b'O', 0, &ints(&[2, 4, 1, -1])),
            List(vec![2, 4, 1]),
        ),
        row(
            "p. 34, table 2-14: H1",
            b"F1\r",
            b"H1\r",
            frame(1, b'H', 0, &floats(&[1.0, 0.0, 0.0])),
            Floats(vec![1.0, 0.0, 0.0]),
        ),
        // Table 2-27 lists the position filter's high value before its low one.
        row(
            "p. 45, table 2-27: X (F, FHigh, FLow, FACTOR)",
            b"F1\r",
            b"X\r",
            frame(0, b'X', 0, &floats(&[0.2, 0.8, 0.2, 0.95])),
            Floats(vec![0.2, 0.8, 0.2, 0.95]),
        ),
        row(
            "p. 47, table 2-29: Y (F, FLow, FHigh, FACTOR)",
            b"F1\r",
            b"Y\r",
            frame(0, b'Y', 0, &floats(&[0.2, 0.2, 0.8, 0.95])),
            Floats(vec![0.2, 0.2, 0.8, 0.95]),
        ),
        row(
            "p. 31, table 2-12: G",
            b"F1\r",
            b"G\r",
            frame(0, b'G', 0, &floats(&[0.0; 3])),
            Floats(vec![0.0; 3]),
        ),
        row(
            "p. 27, table 2-6: B1",
            b"F1\r",
            b"B1\r",
            frame(1, b'B', 0, &floats(&[0.0; 3])),
            Floats(vec![0.0; 3]),
        ),
        row(
            "p. 25, table 2-4: A1",
            b"F1\r",
            b"A1\r",
            frame(
                1,
                b'A',
                0,
                &floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
            ),
            Floats(vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        ),
        row(
            "p. 28, table 2-8: D",
            b"F1\r",
            b"D\r",
            frame(0, b'D', 0, &ints(&[0])),
            Int(0),
        ),
        row(
            "p. 36, table 2-16: L1",
            b"F1\r",
            b"L1\r",
            frame(1, b'L', 0, &ints(&[0])),
            Int(0),
        ),
        row(
            "p. 48, table 2-31: Z",
            b"F1\r",
            b"Z\r",
            frame(0, b'Z', 0, &ints(&[0])),
            Int(0),
        ),
        row(
            "p. 50, table 2-33: ^E",
            b"F1\r",
            b"\x05\r",
            frame(0, 0x05, 0, &ints(&[0])),
            Int(0),
        ),
        row(
            "p. 60, table 2-45: @B",
            b"F1\r",
            b"@B\r",
            frame(0, b'@', 0, &ints(&[1])),
            Int(1),
        ),
        row(
            "p. 52, tables 2-37, 2-38: ^O (code 7 = 115200, parity 0)",
            b"F1\r",
            b"\x0f\r",
            frame(0, 0x0F, 0, &ints(&[7, 0])),
            Bytes,
        ),
        // One I: detected stations in the upper 16 bits, active in the lower (p. 55).
        row(
            "p. 55, table 2-41: ^U0",
            b"F1\r",
            b"\x150\r",
            frame(0, 0x15, 0, &ints(&[0x001F_001F])),
            Maps(0x1F, 0x1F),
        ),
        row(
            "p. 55: binary ^U1 is the same as ^U0",
            b"F1\r",
            b"\x151\r",
            frame(1, 0x15, 0, &ints(&[0x001F_001F])),
            Maps(0x1F, 0x1F),
        ),
        row(
            "p. 70, table 2-51: ^T (240/16: 18 DW)",
            b"F1\r",
            b"\x14\r",
            frame(0, 0x14, 0, &[0u8; 72]),
            Bytes,
        ),
        row(
            "p. 66, table 2-49: ^D0 (no maps)",
            b"F1\r",
            b"\x040\r",
            frame(0, 0x04, 0, &[0u8; 48]),
            Bytes,
        ),
        row(
            "p. 63, table 2-47: P with O1,2,4",
            b"F1\rO1,2,4\r",
            b"P",
            frame(1, b'P', 0, &floats(&[10.0, -1.0, 2.0, 10.0, 20.0, 30.0])),
            Record,
        ),
        // Binary errors: the header with the code, then the text (p. 20).
        row(
            "p. 20: R7 refused",
            b"F1\r",
            b"R7\r",
            frame(0, b'R', 3, b"Invalid Parameter"),
            Error(ErrorCode::InvalidParameter),
        ),
        row(
            "p. 20: O17,2 refused",
            b"F1\r",
            b"O17,2\r",
            frame(0, b'O', 2, b"Invalid Station"),
            Error(ErrorCode::InvalidStation),
        ),
        row(
            "p. 20: H2 with four parameters",
            b"F1\r",
            b"H2,1,0,0,0\r",
            frame(2, b'H', 5, b"Too Many Parameters"),
            Error(ErrorCode::TooManyParameters),
        ),
        row(
            "p. 44: X with FLow above FHigh",
            b"F1\r",
            b"X0.2,0.9,0.8,0.95\r",
            frame(0, b'X', 7, b"Parameter Above Limit"),
            Error(ErrorCode::ParameterAboveLimit),
        ),
        // The echo is prefixed by the binary header (p. 50).
        row(
            "p. 50: ^E1 echoes in binary",
            b"F1\r",
            b"\x051\rU1\r",
            [frame(0, 0x05, 0, b"\x051"), frame(0, b'U', 0, b"U1")].concat(),
            Bytes,
        ),
    ];
    run(&rows);
    // ^V (p. 71, table 2-53): UC sensor count, UC tracker type 0, UC reserved, the text.
    let (_sim, mut t) = unit(five());
    ask(&mut t, b"F1\r");
    let got = ask(&mut t, b"\x16\r");
    assert_eq!(&got[..4], b"LY\x00\x16");
    let len = usize::from(u16::from_le_bytes([got[6], got[7]]));
    assert_eq!(got.len(), 8 + len);
    assert_eq!(&got[8..11], &[16, 0, 0]);
    assert!(got[11..].starts_with(b"Polhemus LIBERTY 16 Stations\r\n"));
    check_decoded("p. 71", &decode(&got), &Who("Firmware Packet Load"));
    // ^X (p. 57, table 2-43): six 16-byte IDs, NUL-padded.
    let got = ask(&mut t, b"\x18\r");
    assert_eq!(got.len(), 8 + 96);
    let ids = reply::config_ids(the_reply(&decode(&got)));
    assert_eq!(
        ids,
        [
            "Default",
            "Default",
            "***************",
            "***************",
            "***************",
            "Default"
        ]
    );
    // ^Z (p. 77, table 2-58): 2376 bytes; the ID, the mode bits (binary, echo
    // off, buffering on, stations 1-16 enabled), the rate code at byte 76.
    let got = ask(&mut t, b"\x1a\r");
    assert_eq!(got.len(), 8 + 2376);
    assert_eq!(&got[8..15], b"Default");
    let word = |at: usize| u32::from_le_bytes(got[at..at + 4].try_into().unwrap());
    assert_eq!(word(24) & 0b111, 7, "115200 baud");
    let mode = word(28);
    assert_eq!(mode & 0b10, 0b10, "binary");
    assert_eq!((mode >> 10) & 0xFFFF, 0xFFFF, "every station enabled");
    assert_eq!(mode >> 27 & 1, 1, "buffering on");
    assert_eq!(word(76), 4, "240 Hz");
    assert_eq!(
        &got[1104..1116],
        &ints(&[2, 4, 1])[..],
        "station 1's output list"
    );
}

#[test]
fn the_self_test_is_silent_then_ready_and_y_starts_it_again() {
    // p. 86: 5-10 s of self-test, then `LIBERTY Ready!` on RS-232; p. 74: ^Y is a
    // power cycle. Shortened to 300 ms here.
    let mut config = five().with_boot(Duration::from_millis(300));
    config.reinit_silence = Duration::from_millis(300);
    let (_sim, mut t) = unit(config);
    assert_eq!(
        ask(&mut t, b"U\r"),
        b"",
        "nothing is heard during the self-test"
    );
    std::thread::sleep(Duration::from_millis(350));
    let mut got = ask(&mut t, b"");
    got.extend(ask(&mut t, b"U\r"));
    assert_eq!(got, b"LIBERTY Ready!\r\n00U  0\r\n");
    // p. 73: ^W0 then ^Y: the factory configuration again after the self-test.
    ask(&mut t, b"U1\r\x170\r\x19\r");
    assert_eq!(ask(&mut t, b"U\r"), b"");
    std::thread::sleep(Duration::from_millis(350));
    let mut got = ask(&mut t, b"");
    got.extend(ask(&mut t, b"U\r"));
    assert_eq!(got, b"LIBERTY Ready!\r\n00U  0\r\n");
}

#[test]
fn a_host_may_send_a_byte_at_a_time_or_many_commands_at_once() {
    let (_sim, mut t) = unit(five());
    // Several commands in one write (p. 23's setters, then three queries).
    let got = ask(&mut t, b"U1\rR3\rF1\rU\rR\rF\r");
    assert_eq!(
        got,
        [
            frame(0, b'U', 0, &ints(&[1])),
            frame(0, b'R', 0, &ints(&[3])),
            frame(0, b'F', 0, &ints(&[1]))
        ]
        .concat()
    );
    // A command a byte at a time with long gaps: complete only at its CR.
    for &b in b"O1,9,8,2" {
        assert_eq!(ask(&mut t, &[b]), b"");
    }
    assert_eq!(ask(&mut t, b"\r"), b"");
    assert_eq!(
        ask(&mut t, b"O1\r"),
        frame(1, b'O', 0, &ints(&[9, 8, 2, -1]))
    );
    // LF after CR is ignored, so is a CR alone.
    assert_eq!(ask(&mut t, b"\r\n\rU\r\n"), frame(0, b'U', 0, &ints(&[1])));
    let events = decode(&ask(&mut t, b"F0\rF\r"));
    assert!(
        matches!(&events[..], [Event::Reply(r)] if r.format == Format::Ascii && r.body == b"0")
    );
}

//! The USB transport's framing, driven through a fake pair of bulk endpoints: no
//! Liberty on USB is at hand, so these tests hold `UsbTransport` to what a USB
//! stack can deliver (records split anywhere, several to a packet, zero-length
//! packets, halts, an unplug) and to what the decoder and driver need of it (the
//! bytes that were sent, in order, and the serial transport's disconnect).
#![allow(clippy::unwrap_used, clippy::missing_panics_doc)]

use phalanx_core::sample::{Frame, Station};
use phalanx_liberty::driver::{Driver, DriverConfig, DriverEvent};
use phalanx_liberty::protocol::OutputList;
use phalanx_liberty::record::{Decoder, Event, encode_record};
use phalanx_liberty::sim::{Pacing, SimConfig, SimulatedLiberty};
use phalanx_liberty::source::{self, ReplaySource};
use phalanx_liberty::transport::{PipeEnd, Transport, TransportError, pipe_pair};
use phalanx_liberty::usb::{
    BulkEndpoints, BulkError, ENDPOINT_IN, ENDPOINT_OUT, Sent, UsbTransport,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the fake IN endpoint does at its next transfer.
#[derive(Debug, Clone)]
enum In {
    /// A transfer that ends with these bytes (a short packet).
    Packet(Vec<u8>),
    /// A zero-length packet.
    Zlp,
    /// The device answers STALL (after sending these bytes): the endpoint stays
    /// halted until its halt is cleared.
    Stall(Vec<u8>),
    /// A protocol fault.
    Fault,
    /// The cable is pulled (after these bytes arrived).
    Unplug(Vec<u8>),
}

/// What the fake OUT endpoint does with the next transfer.
#[derive(Debug, Clone, Copy)]
enum Out {
    /// Takes at most this many bytes.
    Take(usize),
    /// Answers STALL, taking nothing.
    Stall,
    /// Takes nothing until the timeout.
    Refuse,
}

// One flag per condition a device can be in: clearer as bools than as a state enum.
#[allow(clippy::struct_excessive_bools)]
#[derive(Debug, Default)]
struct FakeState {
    script: VecDeque<In>,
    out_script: VecDeque<Out>,
    /// Every OUT transfer, as the device saw it (an empty one: a zero-length packet).
    written: Vec<Vec<u8>>,
    /// Halts cleared, by endpoint address.
    cleared: Vec<u8>,
    in_halted: bool,
    out_halted: bool,
    unplugged: bool,
    /// Whether clearing a halt fails.
    clear_fails: bool,
    /// IN transfers asked for.
    reads: usize,
}

/// A pair of bulk endpoints whose behaviour the test scripts; the test keeps a
/// handle on the state to add to the script and look at what was written.
#[derive(Debug, Clone)]
struct FakeBulk {
    state: Arc<Mutex<FakeState>>,
    packet_out: usize,
}

impl FakeBulk {
    fn new(script: impl IntoIterator<Item = In>) -> Self {
        let state = FakeState {
            script: script.into_iter().collect(),
            ..FakeState::default()
        };
        Self {
            state: Arc::new(Mutex::new(state)),
            packet_out: 64,
        }
    }

    fn push(&self, event: In) {
        self.state.lock().unwrap().script.push_back(event);
    }

    fn state(&self) -> std::sync::MutexGuard<'_, FakeState> {
        self.state.lock().unwrap()
    }
}

impl BulkEndpoints for FakeBulk {
    fn read_in(&mut self, into: &mut Vec<u8>, timeout: Duration) -> Result<(), BulkError> {
        let event = {
            let mut s = self.state.lock().unwrap();
            s.reads += 1;
            if s.unplugged {
                return Err(BulkError::Disconnected);
            }
            if s.in_halted {
                return Err(BulkError::Stall);
            }
            s.script.pop_front()
        };
        let Some(event) = event else {
            // Nothing to send: a real transfer waits out its timeout.
            std::thread::sleep(timeout);
            return Err(BulkError::Timeout);
        };
        let mut s = self.state.lock().unwrap();
        match event {
            In::Packet(bytes) => into.extend_from_slice(&bytes),
            In::Zlp => {}
            In::Stall(bytes) => {
                into.extend_from_slice(&bytes);
                s.in_halted = true;
                return Err(BulkError::Stall);
            }
            In::Fault => return Err(BulkError::Fault("protocol error (EPROTO)".into())),
            In::Unplug(bytes) => {
                into.extend_from_slice(&bytes);
                s.unplugged = true;
                return Err(BulkError::Disconnected);
            }
        }
        Ok(())
    }

    fn write_out(&mut self, bytes: &[u8], timeout: Duration) -> Sent {
        let mut s = self.state.lock().unwrap();
        if s.unplugged {
            return Sent {
                len: 0,
                status: Err(BulkError::Disconnected),
            };
        }
        if s.out_halted {
            return Sent {
                len: 0,
                status: Err(BulkError::Stall),
            };
        }
        match s.out_script.pop_front().unwrap_or(Out::Take(usize::MAX)) {
            Out::Take(n) => {
                let n = n.min(bytes.len());
                s.written.push(bytes[..n].to_vec());
                Sent {
                    len: n,
                    status: Ok(()),
                }
            }
            Out::Stall => {
                s.out_halted = true;
                Sent {
                    len: 0,
                    status: Err(BulkError::Stall),
                }
            }
            Out::Refuse => {
                drop(s);
                std::thread::sleep(timeout);
                Sent {
                    len: 0,
                    status: Err(BulkError::Timeout),
                }
            }
        }
    }

    fn clear_halt(&mut self, address: u8) -> Result<(), BulkError> {
        let mut s = self.state.lock().unwrap();
        if s.unplugged {
            return Err(BulkError::Disconnected);
        }
        if s.clear_fails {
            return Err(BulkError::Fault("CLEAR_FEATURE refused".into()));
        }
        s.cleared.push(address);
        if address == ENDPOINT_IN {
            s.in_halted = false;
        } else {
            s.out_halted = false;
        }
        Ok(())
    }

    fn max_packet_size_out(&self) -> usize {
        self.packet_out
    }
}

/// A binary data record as a Liberty sends it for the capture output list
/// (frame count, timestamp, position, Euler angles: 8 + 32 bytes).
fn record(station: Station, frame: u32) -> Vec<u8> {
    let mut payload = Vec::new();
    payload.extend_from_slice(&frame.to_le_bytes());
    payload.extend_from_slice(&(frame * 1000 / 240).to_le_bytes());
    for v in [10.0f32, -3.5, 7.25, 30.0, -12.5, 5.0] {
        payload.extend_from_slice(&(v + f32::from(station)).to_le_bytes());
    }
    encode_record(station, b'C', 0, &payload)
}

/// `frames` frames of `stations`, back to back.
fn stream(frames: u32, stations: &[Station]) -> Vec<u8> {
    (0..frames)
        .flat_map(|f| stations.iter().flat_map(move |&s| record(s, f)))
        .collect()
}

/// Reads until the fake has nothing more (a read returns 0) or the link fails,
/// in reads of `buf_len` bytes.
fn read_all<B: BulkEndpoints>(
    t: &mut UsbTransport<B>,
    buf_len: usize,
) -> (Vec<u8>, Option<TransportError>) {
    let mut got = Vec::new();
    let mut buf = vec![0u8; buf_len];
    for _ in 0..1_000_000 {
        match t.read(&mut buf, Duration::from_millis(2)) {
            Ok(0) => return (got, None),
            Ok(n) => got.extend_from_slice(&buf[..n]),
            Err(e) => return (got, Some(e)),
        }
    }
    panic!("read_all did not end");
}

/// The (station, frame count) of every data record the decoder finds in `bytes`.
fn decoded(bytes: &[u8]) -> Vec<(Station, u32)> {
    let mut d = Decoder::new();
    d.set_all_output_lists(&OutputList::capture());
    d.push(bytes);
    let mut out = Vec::new();
    while let Some(e) = d.next_event().or_else(|| d.next_event_at_pause()) {
        if let Event::Data(r) = e {
            out.push((r.station, r.values.frame_count.unwrap()));
        }
    }
    out
}

fn transport(script: impl IntoIterator<Item = In>) -> (UsbTransport<FakeBulk>, FakeBulk) {
    let fake = FakeBulk::new(script);
    (UsbTransport::new(fake.clone(), "usb:fake"), fake)
}

#[test]
fn records_split_at_every_byte_arrive_whole_and_in_order() {
    let sent = stream(2, &[1, 2]);
    assert_eq!(decoded(&sent), vec![(1, 0), (2, 0), (1, 1), (2, 1)]);
    // Two transfers, the cut at every byte of the four records.
    for cut in 1..sent.len() {
        let (mut t, _) = transport([
            In::Packet(sent[..cut].to_vec()),
            In::Packet(sent[cut..].to_vec()),
        ]);
        let (got, err) = read_all(&mut t, 512);
        assert!(err.is_none(), "cut {cut}: {err:?}");
        assert_eq!(got, sent, "cut at byte {cut}");
    }
    // Every byte its own transfer.
    let (mut t, _) = transport(sent.iter().map(|&b| In::Packet(vec![b])));
    let (got, _) = read_all(&mut t, 64);
    assert_eq!(got, sent);
    assert_eq!(decoded(&got), decoded(&sent));
}

#[test]
fn several_records_per_packet_and_packets_of_any_size_reassemble() {
    // A frame of 16 stations is 640 bytes: more than one 512-byte packet.
    let stations: Vec<Station> = (1..=16).collect();
    let sent = stream(60, &stations);
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    for trial in 0..20 {
        let mut packets = Vec::new();
        let mut at = 0;
        while at < sent.len() {
            let n = rng.random_range(1..=2048).min(sent.len() - at);
            packets.push(In::Packet(sent[at..at + n].to_vec()));
            at += n;
        }
        let (mut t, _) = transport(packets);
        // Readers ask for any amount, smaller or larger than a transfer.
        let buf_len = rng.random_range(1..=1500);
        let (got, err) = read_all(&mut t, buf_len);
        assert!(err.is_none(), "trial {trial}: {err:?}");
        assert_eq!(got.len(), sent.len(), "trial {trial}");
        assert!(got == sent, "trial {trial}: bytes differ");
    }
    let want: Vec<(Station, u32)> = (0..60)
        .flat_map(|f| stations.iter().map(move |&s| (s, f)))
        .collect();
    assert_eq!(decoded(&sent), want);
}

#[test]
fn zero_length_packets_carry_nothing_and_do_not_end_a_read_early() {
    let a = record(1, 0);
    let b = record(2, 0);
    let (mut t, _) = transport([
        In::Zlp,
        In::Zlp,
        In::Packet(a.clone()),
        In::Zlp,
        In::Packet(b.clone()),
        In::Zlp,
    ]);
    let mut buf = [0u8; 256];
    let n = t.read(&mut buf, Duration::from_millis(200)).unwrap();
    assert_eq!(
        &buf[..n],
        &a[..],
        "the read waits past the zero-length packets"
    );
    let n = t.read(&mut buf, Duration::from_millis(200)).unwrap();
    assert_eq!(&buf[..n], &b[..]);
    // Only a zero-length packet, then nothing: the read ends at its timeout with 0.
    let t0 = Instant::now();
    assert_eq!(t.read(&mut buf, Duration::from_millis(30)).unwrap(), 0);
    let took = t0.elapsed();
    assert!(
        took >= Duration::from_millis(30) && took < Duration::from_millis(200),
        "{took:?}"
    );
}

#[test]
fn a_halted_in_endpoint_is_cleared_and_reading_goes_on_without_loss() {
    let sent = stream(3, &[1, 2, 3]);
    let (first, rest) = sent.split_at(50);
    let (middle, last) = rest.split_at(7);
    let (mut t, fake) = transport([
        In::Packet(first.to_vec()),
        In::Stall(middle.to_vec()),
        In::Packet(last.to_vec()),
    ]);
    let (got, err) = read_all(&mut t, 100);
    assert!(err.is_none(), "{err:?}");
    assert_eq!(got, sent, "the bytes that came with the stall are kept");
    assert_eq!(fake.state().cleared, vec![ENDPOINT_IN]);
    assert_eq!(decoded(&got).len(), 9);
}

#[test]
fn an_endpoint_that_stalls_again_and_again_is_a_clear_error() {
    let (mut t, fake) = transport((0..10).map(|_| In::Stall(Vec::new())));
    let mut buf = [0u8; 64];
    let t0 = Instant::now();
    let err = t.read(&mut buf, Duration::from_secs(5)).unwrap_err();
    assert!(t0.elapsed() < Duration::from_secs(1), "reported at once");
    let text = err.to_string();
    assert!(matches!(err, TransportError::Io { .. }), "{err:?}");
    assert!(
        text.contains("0x88") && text.contains("stalled 4 times"),
        "{text}"
    );
    assert!(text.contains("plug it in again"), "{text}");
    assert_eq!(
        fake.state().cleared.len(),
        3,
        "three halts cleared before giving up"
    );

    // A halt that cannot be cleared is reported as such.
    let (mut t, fake) = transport([In::Stall(Vec::new())]);
    fake.state().clear_fails = true;
    let err = t
        .read(&mut buf, Duration::from_secs(5))
        .unwrap_err()
        .to_string();
    assert!(err.contains("halt could not be cleared"), "{err}");
}

#[test]
fn protocol_faults_are_retried_then_reported() {
    let a = record(1, 0);
    let (mut t, _) = transport([In::Fault, In::Fault, In::Packet(a.clone())]);
    let (got, err) = read_all(&mut t, 64);
    assert!(err.is_none());
    assert_eq!(got, a);
    let (mut t, _) = transport((0..10).map(|_| In::Fault));
    let err = t
        .read(&mut [0u8; 8], Duration::from_secs(1))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("failed 4 times") && err.contains("EPROTO"),
        "{err}"
    );
}

#[test]
fn an_unplug_mid_record_delivers_what_arrived_then_the_serial_disconnect() {
    let whole = record(1, 0);
    let half = record(2, 0)[..13].to_vec();
    let (mut t, _) = transport([In::Packet(whole.clone()), In::Unplug(half.clone())]);
    let (got, err) = read_all(&mut t, 7);
    let mut want = whole;
    want.extend_from_slice(&half);
    assert_eq!(
        got, want,
        "every byte that arrived is read before the unplug"
    );
    let err = err.expect("the unplug is reported");
    let TransportError::Disconnected { what, detail } = &err else {
        panic!("{err:?}")
    };
    assert_eq!(what, "usb:fake");
    assert!(detail.contains("disconnected"), "{detail}");
    // As the serial transport words it: "<port>: disconnected (...)".
    assert!(
        err.to_string().starts_with("usb:fake: disconnected"),
        "{err}"
    );
    // Gone for good: reads, writes and flushes all say so, at once.
    let t0 = Instant::now();
    assert!(matches!(
        t.read(&mut [0u8; 8], Duration::from_secs(1)),
        Err(TransportError::Disconnected { .. })
    ));
    assert!(matches!(
        t.write_all(b"P"),
        Err(TransportError::Disconnected { .. })
    ));
    assert!(matches!(
        t.clear_input(),
        Err(TransportError::Disconnected { .. })
    ));
    assert!(t0.elapsed() < Duration::from_millis(100));
    // The decoder keeps the whole record and holds the partial one.
    assert_eq!(decoded(&got), vec![(1, 0)]);
}

#[test]
fn an_unplug_while_idle_is_reported_on_the_next_read() {
    let (mut t, fake) = transport([]);
    assert_eq!(t.read(&mut [0u8; 8], Duration::from_millis(5)).unwrap(), 0);
    fake.push(In::Unplug(Vec::new()));
    let err = t
        .read(&mut [0u8; 8], Duration::from_millis(50))
        .unwrap_err();
    assert!(
        matches!(err, TransportError::Disconnected { .. }),
        "{err:?}"
    );
}

#[test]
fn writes_go_out_whole_with_a_zero_length_packet_after_a_full_last_packet() {
    let (mut t, fake) = transport([]);
    t.write_all(b"P\r").unwrap();
    assert_eq!(fake.state().written, vec![b"P\r".to_vec()]);

    // 64 bytes fill the 64-byte packet exactly: a zero-length packet ends the transfer.
    fake.state().written.clear();
    let long = [b'x'; 64];
    t.write_all(&long).unwrap();
    assert_eq!(fake.state().written, vec![long.to_vec(), Vec::new()]);

    // A device that takes a few bytes at a time gets all of them, in order.
    fake.state().written.clear();
    fake.state()
        .out_script
        .extend([Out::Take(3), Out::Take(1), Out::Take(2)]);
    t.write_all(b"O*,9,8,2,4\r").unwrap();
    let got: Vec<u8> = fake.state().written.concat();
    assert_eq!(got, b"O*,9,8,2,4\r");
}

#[test]
fn a_halted_out_endpoint_is_cleared_and_the_command_sent_again() {
    let (mut t, fake) = transport([]);
    fake.state().out_script.push_back(Out::Stall);
    t.write_all(b"F1\r").unwrap();
    let s = fake.state();
    assert_eq!(s.cleared, vec![ENDPOINT_OUT]);
    assert_eq!(s.written, vec![b"F1\r".to_vec()]);
}

#[test]
fn a_unit_that_takes_nothing_fails_the_write_within_its_timeout() {
    let fake = FakeBulk::new([]);
    let mut t =
        UsbTransport::new(fake.clone(), "usb:fake").with_write_timeout(Duration::from_millis(80));
    fake.state().out_script.extend([Out::Refuse; 4]);
    let t0 = Instant::now();
    let err = t.write_all(b"C\r").unwrap_err();
    let took = t0.elapsed();
    assert!(took < Duration::from_millis(300), "{took:?}");
    let text = err.to_string();
    assert!(
        text.contains("0x04") && text.contains("2 of 2 bytes not sent"),
        "{text}"
    );
}

#[test]
fn clear_input_drops_what_was_received_and_not_read() {
    let old = stream(2, &[1]);
    let (mut t, fake) = transport([In::Packet(old.clone()), In::Packet(old)]);
    let mut buf = [0u8; 1];
    assert_eq!(t.read(&mut buf, Duration::from_millis(50)).unwrap(), 1);
    t.clear_input().unwrap();
    assert!(
        fake.state().script.is_empty(),
        "completed transfers drained"
    );
    let new = record(3, 7);
    fake.push(In::Packet(new.clone()));
    let (got, _) = read_all(&mut t, 256);
    assert_eq!(got, new);
}

#[test]
fn clearing_the_input_of_a_unit_that_never_stops_ends() {
    let (mut t, fake) = transport((0..10_000).map(|f| In::Packet(record(1, f))));
    let t0 = Instant::now();
    t.clear_input().unwrap();
    assert!(t0.elapsed() < Duration::from_millis(100));
    assert!(
        fake.state().reads <= 64,
        "{} transfers drained",
        fake.state().reads
    );
}

/// Bulk endpoints in front of a simulated Liberty: what it sends comes out in
/// transfers of random length (records cut anywhere, several to a transfer) with
/// zero-length packets between; what is written goes to it.
struct SimulatedBulk {
    link: PipeEnd,
    carry: VecDeque<u8>,
    rng: ChaCha8Rng,
    zero_length_packets: u64,
}

impl BulkEndpoints for SimulatedBulk {
    fn read_in(&mut self, into: &mut Vec<u8>, timeout: Duration) -> Result<(), BulkError> {
        if self.carry.is_empty() {
            let mut buf = [0u8; 4096];
            match self.link.read(&mut buf, timeout) {
                Ok(0) => return Err(BulkError::Timeout),
                Ok(n) => self.carry.extend(&buf[..n]),
                Err(_) => return Err(BulkError::Disconnected),
            }
        }
        if self.rng.random_range(0..8) == 0 {
            self.zero_length_packets += 1;
            return Ok(());
        }
        let n = self.rng.random_range(1..=700).min(self.carry.len());
        into.extend(self.carry.drain(..n));
        Ok(())
    }

    fn write_out(&mut self, bytes: &[u8], _timeout: Duration) -> Sent {
        match self.link.write_all(bytes) {
            Ok(()) => Sent {
                len: bytes.len(),
                status: Ok(()),
            },
            Err(_) => Sent {
                len: 0,
                status: Err(BulkError::Disconnected),
            },
        }
    }

    fn clear_halt(&mut self, _address: u8) -> Result<(), BulkError> {
        Ok(())
    }

    fn max_packet_size_out(&self) -> usize {
        512
    }
}

#[test]
fn the_driver_brings_a_simulated_unit_up_and_streams_through_usb_transfers() {
    let stations: Vec<Station> = vec![1, 2, 3, 4, 5];
    let n = 1200u64;
    let frames: Vec<Frame> = (0..n)
        .map(|i| {
            let mut f = Frame::new(i, i as f64 / 240.0);
            for &s in &stations {
                let p = phalanx_core::math::Vector3::new(
                    250.0 + f64::from(s),
                    10.0 * f64::from(s),
                    40.0,
                );
                let e = phalanx_core::pose::Euler::from_deg(0.01 * i as f64, 5.0, f64::from(s));
                f.insert(s, phalanx_core::pose::Pose::from_liberty(p, e), None);
            }
            f
        })
        .collect();
    let (unit_end, host_end) = pipe_pair();
    let sim = SimulatedLiberty::new(
        SimConfig::new(stations.clone()).with_pacing(Pacing::AsFastAsLinkAllows),
        source::shared(ReplaySource::new(frames)),
    )
    .spawn(unit_end)
    .unwrap();
    let bulk = SimulatedBulk {
        link: host_end,
        carry: VecDeque::new(),
        rng: ChaCha8Rng::seed_from_u64(4),
        zero_length_packets: 0,
    };
    let mut driver = Driver::start(
        Box::new(UsbTransport::new(bulk, "usb:sim")),
        DriverConfig::default(),
    )
    .unwrap();
    assert_eq!(driver.info().stations(), stations);
    let mut samples = Vec::new();
    let t0 = Instant::now();
    let want = stations.len() * usize::try_from(n).unwrap();
    while samples.len() < want && t0.elapsed() < Duration::from_secs(20) {
        if let Ok(DriverEvent::Sample(s)) = driver.events().recv_timeout(Duration::from_millis(200))
        {
            samples.push(s);
        }
    }
    driver.stop();
    let stats = driver.stats();
    drop(sim);
    assert_eq!(samples.len(), want, "every record of every frame arrived");
    assert_eq!(stats.dropped_frames, 0);
    assert_eq!(
        stats.resyncs, 0,
        "no record boundary was lost across transfers"
    );
    for (k, s) in samples.iter().enumerate() {
        assert_eq!(s.station, stations[k % stations.len()]);
    }
}

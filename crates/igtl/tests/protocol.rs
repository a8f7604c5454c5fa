//! The messages against the reference implementation's test vectors, and the server
//! against clients that read, stall and leave (loopback only, every loop bounded).
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]
// The reference message's values must come back as the very floats: exact comparisons.
#![allow(clippy::float_cmp)]

use phalanx_core::math::{Rotation3, Vector3};
use phalanx_igtl::crc64::{TABLE, crc64};
use phalanx_igtl::message::{Timestamp, decode, encode, encode_transform};
use phalanx_igtl::server::{FrameMessages, Server, ServerConfig};
use std::io::Read;
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// `Testing/igtlutil/igtl_test_data_transform.h` of the OpenIGTLink library
/// (BSD-style licence, Insight Software Consortium): the TRANSFORM message that
/// `igtl_transform_test.c` builds, byte for byte.
const REFERENCE_TRANSFORM: [u8; 106] = [
    0x00, 0x01, // version
    0x54, 0x52, 0x41, 0x4e, 0x53, 0x46, 0x4f, 0x52, 0x4d, 0x00, 0x00, 0x00, // TRANSFORM
    0x44, 0x65, 0x76, 0x69, 0x63, 0x65, 0x4e, 0x61, 0x6d, 0x65, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, // DeviceName
    0x00, 0x00, 0x00, 0x00, 0x49, 0x96, 0x02, 0xd4, // time stamp
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x30, // body size
    0xf6, 0xdd, 0x2b, 0x8e, 0xb4, 0xdf, 0x6d, 0xd2, // CRC
    0xBF, 0x74, 0x73, 0xCD, 0x3E, 0x49, 0x59, 0xE6, 0xBE, 0x63, 0xDD, 0x98, 0xBE, 0x49, 0x59, 0xE6,
    0x3E, 0x12, 0x49, 0x1B, 0x3F, 0x78, 0x52, 0xD6, 0x3E, 0x63, 0xDD, 0x98, 0x3F, 0x78, 0x52, 0xD6,
    0xBD, 0xC8, 0x30, 0xAE, 0x42, 0x38, 0x36, 0x60, 0x41, 0x9B, 0xC4, 0x67, 0x42, 0x38, 0x36, 0x60,
];

/// The values `igtl_transform_test.c` puts in the body (already in wire order).
const REFERENCE_VALUES: [f32; 12] = [
    -0.954_892,
    0.196_632,
    -0.222_525,
    -0.196_632,
    0.142_857,
    0.970_014,
    0.222_525,
    0.970_014,
    -0.097_749_1,
    46.0531,
    19.4709,
    46.0531,
];

#[test]
fn the_reference_librarys_transform_message_byte_for_byte() {
    let mut body = Vec::new();
    for v in REFERENCE_VALUES {
        body.extend_from_slice(&v.to_be_bytes());
    }
    let mut bytes = Vec::new();
    // The test's time stamp is the raw 64-bit value 1234567892.
    encode(
        &mut bytes,
        "TRANSFORM",
        "DeviceName",
        Timestamp(1_234_567_892),
        &body,
    );
    assert_eq!(bytes, REFERENCE_TRANSFORM);
    assert_eq!(crc64(&body), 0xf6dd_2b8e_b4df_6dd2);
    // The same message from a rotation and a translation (the body's column order).
    let v = REFERENCE_VALUES.map(f64::from);
    let m = phalanx_core::math::Matrix3::new(v[0], v[3], v[6], v[1], v[4], v[7], v[2], v[5], v[8]);
    let mut from_pose = Vec::new();
    encode_transform(
        &mut from_pose,
        "DeviceName",
        Timestamp(1_234_567_892),
        &Rotation3::from_matrix_unchecked(m),
        &Vector3::new(v[9], v[10], v[11]),
    );
    assert_eq!(from_pose, REFERENCE_TRANSFORM);
    let (message, used) = decode(&REFERENCE_TRANSFORM).unwrap().unwrap();
    assert_eq!(used, 106);
    assert_eq!(message.transform().unwrap(), REFERENCE_VALUES);
}

#[test]
fn crc64_is_ecma_182_as_the_reference_table_and_catalogue_say() {
    // igtl_util.c's table starts 0, 0x42F0E1EBA9EA3693, 0x85E1C3D753D46D26, 0xC711223CFA3E5BB5.
    assert_eq!(
        &TABLE[..4],
        &[
            0,
            0x42F0_E1EB_A9EA_3693,
            0x85E1_C3D7_53D4_6D26,
            0xC711_223C_FA3E_5BB5
        ]
    );
    assert_eq!(TABLE[255], 0x9AFC_E626_CE85_B507);
    assert_eq!(crc64(b"123456789"), 0x6C40_DF5F_0B49_7347);
    assert_eq!(crc64(b""), 0);
    // A flipped bit in the body is caught.
    let mut bad = REFERENCE_TRANSFORM;
    bad[70] ^= 1;
    assert!(decode(&bad).is_err());
}

#[test]
fn time_stamps_are_32_32_fixed_point_seconds() {
    let t = Timestamp::from_secs(1_700_000_000.25);
    assert_eq!(t.0 >> 32, 1_700_000_000);
    assert_eq!(t.0 & 0xFFFF_FFFF, 0x4000_0000);
    assert!((Timestamp::from_secs(12.345_678_9).secs() - 12.345_678_9).abs() < 1e-9);
    assert_eq!(Timestamp::from_secs(-1.0), Timestamp(0));
}

fn frame(messages: usize, k: u64) -> FrameMessages {
    let mut f = FrameMessages::new(Instant::now());
    for i in 0..messages {
        f.push_transform(
            &format!("station_{i}"),
            Timestamp::from_secs(k as f64 / 240.0),
            &Rotation3::identity(),
            &Vector3::new(k as f64, i as f64, 0.0),
        );
    }
    f
}

/// Reads messages until `frames` frames of `per_frame` messages have come, or the
/// deadline; returns the frame numbers seen (the first station's x).
fn read_frames(mut s: TcpStream, per_frame: usize, frames: usize, deadline: Duration) -> Vec<u64> {
    s.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let end = Instant::now() + deadline;
    let mut buf = Vec::new();
    let mut chunk = vec![0u8; 65536];
    let mut seen = Vec::new();
    let mut in_frame = 0;
    while seen.len() < frames && Instant::now() < end {
        match s.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(_) => continue,
        }
        let mut at = 0;
        while let Some((m, used)) = decode(&buf[at..]).unwrap() {
            at += used;
            if in_frame == 0 {
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                seen.push(m.transform().unwrap()[9] as u64);
            }
            in_frame = (in_frame + 1) % per_frame;
        }
        buf.drain(..at);
    }
    seen
}

#[test]
fn a_stuck_client_is_dropped_and_neither_the_publisher_nor_a_reader_waits_for_it() {
    let server = Server::bind("127.0.0.1:0", ServerConfig::default()).unwrap();
    let addr = server.local_addr();
    let reader = TcpStream::connect(addr).unwrap();
    // The reading thread drops its handle as soon as it has every frame; this one keeps
    // the connection open until the server's figures are read (else it may have left).
    let reader_open = reader.try_clone().unwrap();
    // Connects and never reads: the kernel's buffers fill (loopback's take megabytes),
    // then its writer blocks past the write timeout, or its queue fills.
    let stuck = TcpStream::connect(addr).unwrap();
    let per_frame = 400;
    let n = 720u64;
    let reading =
        std::thread::spawn(move || read_frames(reader, per_frame, 720, Duration::from_secs(30)));
    // Both clients accepted before the first frame.
    let wait = Instant::now();
    while server.stats().clients < 2 && wait.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(server.stats().clients, 2);
    let mut slowest = Duration::ZERO;
    let start = Instant::now();
    for k in 0..n {
        // 240 Hz, 400 messages a frame (42 kB, 10 MB/s): three seconds.
        let due = start + Duration::from_secs_f64(k as f64 / 240.0);
        if let Some(w) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
        let t = Instant::now();
        server.publish(frame(per_frame, k));
        slowest = slowest.max(t.elapsed());
    }
    let stats = server.stats();
    let seen = reading.join().unwrap();
    assert_eq!(seen, (0..n).collect::<Vec<_>>(), "the reader lost frames");
    assert_eq!(stats.dropped_slow, 1, "{stats:?}");
    assert_eq!(stats.clients, 1, "{stats:?}");
    // Handing a frame over is a queue push per client, never a write.
    assert!(
        slowest < Duration::from_millis(20),
        "publish took {slowest:?}"
    );
    let latency = stats.latency.unwrap();
    eprintln!("{stats:?}");
    assert!(latency.p50_us < 10_000.0, "{latency:?}");
    drop(stuck);
    drop(reader_open);
}

#[test]
fn clients_that_leave_are_forgotten_and_late_ones_get_the_frames_from_then_on() {
    let server = Server::bind("127.0.0.1:0", ServerConfig::default()).unwrap();
    let addr = server.local_addr();
    for _ in 0..3 {
        drop(TcpStream::connect(addr).unwrap());
    }
    let wait = Instant::now();
    while server.stats().accepted < 3 && wait.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(5));
    }
    for k in 0..50 {
        server.publish(frame(2, k));
        std::thread::sleep(Duration::from_millis(2));
    }
    let wait = Instant::now();
    while server.stats().left < 3 && wait.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(server.stats().left, 3);
    let late = TcpStream::connect(addr).unwrap();
    let wait = Instant::now();
    while server.stats().clients < 1 && wait.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(5));
        server.publish(frame(2, 999));
    }
    // Any number of 999 frames may have reached it while it was being accepted, so it
    // reads (with a short read timeout) until the deadline rather than up to a count,
    // which a 999 would take a place of.
    late.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let reading = std::thread::spawn(move || read_frames(late, 2, 1_000, Duration::from_secs(2)));
    for k in 1000..1010 {
        server.publish(frame(2, k));
    }
    let seen = reading.join().unwrap();
    let stats = server.shutdown();
    // The late one left too, once it had its frames.
    assert_eq!((stats.accepted, stats.dropped_slow), (4, 0), "{stats:?}");
    // The late client: any 999 frames sent while it was being accepted, then 1000-1009.
    let tail: Vec<u64> = seen.into_iter().filter(|&f| f != 999).collect();
    assert_eq!(tail, (1000..1010).collect::<Vec<_>>());
}

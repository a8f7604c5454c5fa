//! No input makes a reader panic: random bytes, and random edits (deleted,
//! inserted and flipped bytes, cut lines) of valid files, through every reader.
//! Whatever a reader accepts, it accepts whole; whatever it refuses, it refuses
//! with a message naming the file.

// Test helpers, like the tests, fail by panicking.
#![allow(clippy::unwrap_used)]

use phalanx_session::{
    read_joints, read_landmarks, read_partial_recording, read_recording, read_session_meta,
    read_truth_json,
};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn corpus(rel: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/corpus")
            .join(rel),
    )
    .unwrap()
}

const RECORDING: &str = "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg,flags\n\
0,0.000000,1,251.301200,-12.071100,40.221000,1.502100,-3.204400,0.113000,\n\
0,0.000000,2,231.005700,-10.991300,38.102200,2.010000,-2.900000,0.500000,u\n\
3,0.012500,1,251.301200,-12.071100,40.221000,1.502100,-3.204400,0.113000,\n";

const LANDMARKS: &str = "label,frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg\n\
tip,0,0.000000,1,251.301200,-12.071100,40.221000,1.502100,-3.204400,0.113000\n\
tip,0,0.000000,5,231.005700,-10.991300,38.102200,2.010000,-2.900000,0.500000\n\
dip,1,0.004167,1,251.301200,-12.071100,40.221000,1.502100,-3.204400,0.113000\n";

const JOINTS: &str = "frame,t_s,joint,x_mm,y_mm,z_mm\n\
0,0.000000,mp,1.000000,2.000000,3.000000\n\
0,0.000000,tip,4.000000,5.000000,6.000000\n\
2,0.008333,mp,1.000000,2.000000,3.000000\n";

/// Runs every reader on `bytes`; each must return (not panic), and an error must name the file.
fn read_all(dir: &Path, bytes: &[u8]) {
    let path: PathBuf = dir.join("input");
    std::fs::write(&path, bytes).unwrap();
    let shown = path.display().to_string();
    let check = |r: Result<(), phalanx_session::SessionError>| {
        if let Err(e) = r {
            let msg = e.to_string();
            assert!(msg.starts_with(&shown), "{msg}");
            assert!(!msg.contains('\n'), "one line: {msg}");
        }
    };
    check(read_recording(&path, None).map(|_| ()));
    check(read_partial_recording(&path, None).map(|_| ()));
    check(read_landmarks(&path, None).map(|_| ()));
    check(read_joints(&path).map(|_| ()));
    check(read_session_meta(&path).map(|_| ()));
    check(read_truth_json(&path).map(|_| ()));
}

#[derive(Debug, Clone)]
enum Edit {
    Delete(usize),
    Insert(usize, u8),
    Flip(usize, u8),
    /// Cut the file at this byte (a truncated last line).
    Cut(usize),
    /// Drop the line holding this byte.
    DropLine(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    // Bytes that matter to the formats, and any byte.
    let byte = prop_oneof![
        prop::sample::select(b",.\n\r\"-+e0123456789{}[]:".to_vec()),
        any::<u8>(),
    ];
    prop_oneof![
        any::<usize>().prop_map(Edit::Delete),
        (any::<usize>(), byte.clone()).prop_map(|(i, b)| Edit::Insert(i, b)),
        (any::<usize>(), 1u8..=255).prop_map(|(i, b)| Edit::Flip(i, b)),
        any::<usize>().prop_map(Edit::Cut),
        any::<usize>().prop_map(Edit::DropLine),
    ]
}

fn apply(mut bytes: Vec<u8>, edits: &[Edit]) -> Vec<u8> {
    for e in edits {
        if bytes.is_empty() {
            break;
        }
        let n = bytes.len();
        match *e {
            Edit::Delete(i) => {
                bytes.remove(i % n);
            }
            Edit::Insert(i, b) => bytes.insert(i % (n + 1), b),
            Edit::Flip(i, b) => bytes[i % n] ^= b,
            Edit::Cut(i) => bytes.truncate(i % n),
            Edit::DropLine(i) => {
                let at = i % n;
                let start = bytes[..at]
                    .iter()
                    .rposition(|&b| b == b'\n')
                    .map_or(0, |p| p + 1);
                let end = bytes[at..]
                    .iter()
                    .position(|&b| b == b'\n')
                    .map_or(n, |p| at + p + 1);
                bytes.drain(start..end);
            }
        }
    }
    bytes
}

fn valid_files() -> Vec<Vec<u8>> {
    vec![
        RECORDING.as_bytes().to_vec(),
        LANDMARKS.as_bytes().to_vec(),
        JOINTS.as_bytes().to_vec(),
        corpus("session/valid.json"),
        corpus("truth/valid.json"),
        corpus("recording/valid_crlf_bom.csv"),
    ]
}

/// Inputs proptest once found, kept as plain tests (its seeds differ from run to run).
#[test]
fn found_inputs_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let found: &[&[u8]] = &[
        // A quoted header field holding line breaks, then a byte that is not UTF-8:
        // the message named the field as written and spanned three lines.
        &[34, 10, 0, 10, 128],
        b"\"x\ny\",t_s\n1,\xff\n",
        b"\"a\tb\r\",frame\n\x80\n",
    ];
    for bytes in found {
        read_all(dir.path(), bytes);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let dir = tempfile::tempdir().unwrap();
        read_all(dir.path(), &bytes);
    }

    #[test]
    fn random_edits_of_valid_files_never_panic(
        which in 0usize..6,
        edits in proptest::collection::vec(edit(), 1..6),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let bytes = apply(valid_files()[which].clone(), &edits);
        read_all(dir.path(), &bytes);
    }
}

#[test]
fn the_unedited_files_read() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f");
    let files = valid_files();
    std::fs::write(&path, &files[0]).unwrap();
    assert_eq!(read_recording(&path, None).unwrap().0.len(), 2);
    std::fs::write(&path, &files[1]).unwrap();
    assert_eq!(read_landmarks(&path, None).unwrap().0.len(), 2);
    std::fs::write(&path, &files[2]).unwrap();
    assert_eq!(read_joints(&path).unwrap().len(), 3);
    std::fs::write(&path, &files[3]).unwrap();
    read_session_meta(&path).unwrap();
    std::fs::write(&path, &files[4]).unwrap();
    read_truth_json(&path).unwrap();
}

#[test]
fn deep_nesting_is_an_error_not_a_stack_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("session.json");
    std::fs::write(&path, "[".repeat(100_000)).unwrap();
    let err = read_session_meta(&path).unwrap_err();
    assert!(
        err.to_string().contains("nested deeper than 64 levels"),
        "{err}"
    );
}

//! The corpus of malformed session files: each must fail with exactly its
//! `file:line: field F: problem` message, and the valid oddities (CRLF, a BOM,
//! reordered and extra columns, no final newline) must read.

// Test helpers, like the tests, fail by panicking.
#![allow(clippy::unwrap_used)]

use phalanx_core::sample::{Segment, StationMap};
use phalanx_session::{
    Problem, SessionError, Warning, read_joints, read_landmarks, read_recording, read_session_meta,
    read_truth_json,
};
use std::path::{Path, PathBuf};

fn corpus(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus")
        .join(rel)
}

/// Reads `rel` with the reader its folder names and returns the error.
fn error_of(rel: &str) -> SessionError {
    let path = corpus(rel);
    let result = match rel.split('/').next() {
        Some("recording") => read_recording(&path, None).map(|_| ()),
        Some("landmarks") => read_landmarks(&path, None).map(|_| ()),
        Some("joints") => read_joints(&path).map(|_| ()),
        Some("session") => read_session_meta(&path).map(|_| ()),
        Some("truth") => read_truth_json(&path).map(|_| ()),
        other => panic!("no reader for {other:?}"),
    };
    match result {
        Ok(()) => panic!("{rel} read without error"),
        Err(e) => e,
    }
}

/// Every malformed file and the message after its path.
const CASES: &[(&str, &str)] = &[
    (
        "recording/missing_column.csv",
        ":1: field elevation_deg: required column is missing from the header",
    ),
    (
        "recording/text_in_number.csv",
        ":4: field elevation_deg: \"abc\" is not a number",
    ),
    (
        "recording/nan.csv",
        ":3: field x_mm: \"NaN\" is not a finite number",
    ),
    (
        "recording/inf.csv",
        ":3: field y_mm: \"inf\" is not a finite number",
    ),
    (
        "recording/station_zero.csv",
        ":3: field station: station 0 is outside 1-16",
    ),
    (
        "recording/station_17.csv",
        ":3: field station: station 17 is outside 1-16",
    ),
    (
        "recording/station_text.csv",
        ":3: field station: \"two\" is not a non-negative integer",
    ),
    (
        "recording/frames_backwards.csv",
        ":4: field frame: frame 9 comes after frame 11 (line 3): frames must increase",
    ),
    (
        "recording/frame_repeated.csv",
        ":4: field frame: frame 5 comes after frame 6 (line 3): frames must increase",
    ),
    (
        "recording/time_mismatch.csv",
        ":3: field t_s: t_s 0.0001 differs from t_s 0 of the other rows of frame 0",
    ),
    (
        "recording/time_backwards.csv",
        ":3: field t_s: t_s 0 of frame 1 is before t_s 0.004167 of the frame before",
    ),
    (
        "recording/duplicate_station.csv",
        ":4: field station: station 1 appears twice in frame 0",
    ),
    (
        "recording/too_few_fields.csv",
        ":3: field elevation_deg: missing: the row has 7 fields, the header 9",
    ),
    (
        "recording/truncated_row.csv",
        ":4: field y_mm: the last line is cut short (no newline at the end of the file; 4 of 9 fields)",
    ),
    (
        "recording/truncated_number.csv",
        ":4: field roll_deg: the last line is cut short (no newline at the end of the file; \"0.11\" has fewer than 4 decimals)",
    ),
    (
        "recording/angle_out_of_range.csv",
        ":3: field azimuth_deg: 190 is outside (-180, 180] degrees",
    ),
    (
        "recording/angle_minus_180.csv",
        ":3: field roll_deg: -180.5 is outside (-180, 180] degrees",
    ),
    (
        "recording/bad_flag.csv",
        ":3: field flags: \"u1\" holds '1': flags are letters, one per mark (the device's a-g, A-G, I, u, phalanx's m)",
    ),
    (
        "recording/negative_frame.csv",
        ":2: field frame: \"-1\" is not a non-negative integer",
    ),
    (
        "recording/fractional_frame.csv",
        ":2: field frame: \"1.5\" is not a non-negative integer",
    ),
    (
        "recording/duplicate_column.csv",
        ":1: field x_mm: column appears twice in the header (first as column 4)",
    ),
    (
        "recording/empty.csv",
        ":1: field header: the file is empty (no header row)",
    ),
    (
        "recording/not_utf8.csv",
        ":3: field x_mm: the file is not valid UTF-8",
    ),
    (
        "recording/header_only_cut.csv",
        ":1: field elevation_deg: required column is missing from the header",
    ),
    (
        "landmarks/empty_label.csv",
        ":3: field label: the label is empty",
    ),
    (
        "landmarks/label_repeated.csv",
        ":4: field label: label \"tip\" appears again after other labels (its rows began on line 2)",
    ),
    (
        "landmarks/label_splits_frame.csv",
        ":3: field label: frame 0 carries two labels, \"tip\" and \"dip\"",
    ),
    (
        "landmarks/missing_label.csv",
        ":1: field label: required column is missing from the header",
    ),
    (
        "landmarks/frames_backwards.csv",
        ":3: field frame: frame 4 comes after frame 5 (line 2): frames must increase",
    ),
    (
        "joints/unknown_joint.csv",
        ":3: field joint: \"thumb\" is not a joint (expected mp, pip, dip or tip)",
    ),
    (
        "joints/duplicate_joint.csv",
        ":4: field joint: joint mp appears twice in frame 0",
    ),
    (
        "joints/frames_backwards.csv",
        ":3: field frame: frame 2 comes after frame 3 (line 2): frames must increase",
    ),
    (
        "joints/truncated.csv",
        ":3: field z_mm: the last line is cut short (no newline at the end of the file; \"3.\" has fewer than 4 decimals)",
    ),
    (
        "session/unknown_format.json",
        ":2: field format: unknown format \"phalanx-session/2\" (this reader reads \"phalanx-session/1\")",
    ),
    (
        "session/duplicate_role.json",
        ":10: field stations.dorsum: key \"dorsum\" appears twice (first on line 8)",
    ),
    (
        "session/unknown_segment.json",
        ":9: field stations.thumb: \"thumb\" is not a segment (expected dorsum, proximal, middle, distal or stylus)",
    ),
    (
        "session/station_17.json",
        ":8: field stations.dorsum: station 17 is outside 1-16",
    ),
    (
        "session/station_fraction.json",
        ":8: field stations.dorsum: \"2.5\" is not a non-negative integer",
    ),
    (
        "session/shared_station.json",
        ":9: field stations.distal: station 1 is already mapped to dorsum",
    ),
    (
        "session/missing_hand.json",
        ":1: field hand: required key is missing",
    ),
    (
        "session/rate_as_text.json",
        ":6: field rate_hz: expected a number, found a string",
    ),
    (
        "session/unknown_hand.json",
        ":4: field hand: \"middle\" is not a hand (expected right or left)",
    ),
    (
        "session/trailing_comma.json",
        ":10: field (top level): expected a key, found '}'",
    ),
    (
        "session/duplicate_top_key.json",
        ":5: field subject: key \"subject\" appears twice (first on line 3)",
    ),
    (
        "session/not_json.json",
        ":1: field (top level): expected a value, found 's'",
    ),
    (
        "truth/unknown_format.json",
        ":2: field format: unknown format \"phalanx-model/1\" (this reader reads \"phalanx-truth/1\")",
    ),
    (
        "truth/axis_not_unit.json",
        ":6: field axes.pip: axis has length 2, not 1",
    ),
    (
        "truth/short_array.json",
        ":5: field reference.pip: expected 3 numbers, found 2",
    ),
    (
        "truth/missing_stylus.json",
        ":1: field stylus_tip_in_sensor_mm: required key is missing",
    ),
    (
        "truth/negative_length.json",
        ":5: field lengths_mm.middle: -25 is not positive",
    ),
];

#[test]
fn every_malformed_file_gives_its_file_line_field_message() {
    let mut failures = Vec::new();
    for (rel, rest) in CASES {
        let path = corpus(rel);
        let expected = format!("{}{rest}", path.display());
        let got = error_of(rel).to_string();
        if got != expected {
            failures.push(format!("{rel}:\n  expected {expected}\n  got      {got}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_corpus_file_is_covered() {
    let mut listed: Vec<&str> = CASES.iter().map(|(rel, _)| *rel).collect();
    listed.sort_unstable();
    for dir in ["recording", "landmarks", "joints", "session", "truth"] {
        for entry in std::fs::read_dir(corpus(dir)).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            let rel = format!("{dir}/{name}");
            if !name.starts_with("valid") {
                assert!(
                    listed.binary_search(&rel.as_str()).is_ok(),
                    "{rel} has no expected message"
                );
            }
        }
    }
}

#[test]
fn errors_carry_path_line_and_field_as_data() {
    let err = error_of("recording/text_in_number.csv");
    assert_eq!(
        err.path(),
        Some(corpus("recording/text_in_number.csv").as_path())
    );
    assert_eq!(err.line(), Some(4));
    assert_eq!(err.field(), Some("elevation_deg"));
    assert_eq!(
        err.problem(),
        Some(&Problem::NotANumber {
            text: "abc".to_owned()
        })
    );
}

#[test]
fn a_complete_last_row_without_newline_reads() {
    let (frames, warnings) =
        read_recording(&corpus("recording/valid_no_final_newline.csv"), None).unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1].samples.len(), 2);
    assert!(warnings.is_empty());
}

#[test]
fn crlf_and_bom_read_like_plain_lf() {
    let plain = read_recording(&corpus("recording/valid_no_final_newline.csv"), None).unwrap();
    let crlf = read_recording(&corpus("recording/valid_crlf_bom.csv"), None).unwrap();
    assert_eq!(plain, crlf);
}

#[test]
fn columns_by_name_extra_columns_flags_jumps_and_dropouts() {
    let path = corpus("recording/valid_reordered_extra.csv");
    let (frames, warnings) = read_recording(&path, None).unwrap();
    assert!(warnings.is_empty());
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].frame, 1000);
    assert_eq!(frames[1].frame, 1003);
    // Stations come in ascending order whatever the row order.
    assert_eq!(frames[0].stations().collect::<Vec<_>>(), vec![1, 2]);
    assert_eq!(frames[0].sample(1).unwrap().flag, Some('u'));
    assert_eq!(frames[0].sample(2).unwrap().flag, None);
    let p = frames[0].pose(2).unwrap();
    assert!((p.translation.x - 231.0057).abs() < 1e-12);
    let [az, el, roll] = p.euler().to_deg();
    assert!((az - 2.01).abs() < 1e-9 && (el + 2.9).abs() < 1e-9 && (roll - 0.5).abs() < 1e-9);
    // Station 2 dropped out of frame 1003: it stays missing.
    assert!(frames[1].pose(2).is_none());
    assert!(frames[1].pose(5).is_some());

    // A map without station 5 ignores it, with one warning naming where it began.
    let map = StationMap::new([(Segment::Dorsum, 1), (Segment::Distal, 2)]).unwrap();
    let (frames, warnings) = read_recording(&path, Some(&map)).unwrap();
    assert!(frames[1].pose(5).is_none());
    assert_eq!(
        warnings,
        vec![Warning::UnmappedStation {
            path: path.clone(),
            station: 5,
            first_line: 5,
            rows: 1
        }]
    );
    assert_eq!(
        warnings[0].to_string(),
        format!(
            "{}:5: field station: station 5 is not mapped in session.json; its 1 rows are ignored",
            path.display()
        )
    );
}

#[test]
fn valid_json_files_read() {
    let meta = read_session_meta(&corpus("session/valid.json")).unwrap();
    assert_eq!(meta.stations, StationMap::standard());
    assert!((meta.rate_hz - 240.0).abs() < 1e-12);
    let truth = read_truth_json(&corpus("truth/valid.json")).unwrap();
    assert!((truth.lengths_mm.middle - 25.0).abs() < 1e-12);
    assert!((truth.stylus_tip_in_sensor_mm.x - 120.0).abs() < 1e-12);
}

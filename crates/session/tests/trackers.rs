//! `phalanx_session::import` on files the trackers labs own wrote (FORMATS.md,
//! "Importing recordings made elsewhere"; the files and their sources in
//! `tests/trackers/README.md`):
//!
//! - a real NDI Aurora log (a preamble before the header, the time of day split over
//!   hour/minute/second/ms columns, a sensor not seen written as all zeros, a trailing
//!   delimiter on every row, the last line cut short);
//! - PLUS toolkit sequence files (`.mha`, `.seq.nrrd`) of two tools, one of them
//!   `INVALID` in some frames, written as PLUS writes them, from simulated motion;
//! - a status column and a `MISSING` word.
//!
//! Every number is checked against the file's own text or the simulated truth; the
//! recording keeps 6 decimals of mm and of degrees, so a position is within 5e-7 mm
//! of its source and an orientation within the three rounded angles' 8.7e-7°.

#![allow(clippy::unwrap_used, missing_docs)]

use phalanx_core::math::{Rotation3, Vector3};
use phalanx_core::pose::{Pose, angle_between};
use phalanx_session::import::{ImportError, ImportOptions, ImportSource, import_file, read_layout};
use phalanx_session::read_recording;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Half a unit of the recording's 6th decimal of mm.
const POSITION_TOL_MM: f64 = 5e-7;
/// Three angles each off by half a unit of the 6th decimal of a degree.
const ANGLE_TOL_DEG: f64 = 1e-6;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/trackers")
        .join(name)
}

/// The rotation of the quaternion `w + xi + yj + zk` (normalised), by its angle and
/// axis: `2 atan2(|v|, w)` about `v / |v|` (not the import's matrix formula).
fn quaternion(w: f64, x: f64, y: f64, z: f64) -> Rotation3 {
    let v = Vector3::new(x, y, z);
    let s = v.norm();
    if s == 0.0 {
        return Rotation3::identity();
    }
    Rotation3::new(v / s * (2.0 * s.atan2(w)))
}

/// The NDI log read naively: per data line, its line number, `Sample:`, the time in
/// seconds and each sensor's numbers (None when all zero); the cut last line left out.
/// One data row of the NDI log: line, `Sample:`, time (s), each sensor's numbers.
type NdiRow = (u64, u64, f64, Vec<Option<[f64; 7]>>);

fn ndi_rows(text: &str) -> Vec<NdiRow> {
    let mut rows = Vec::new();
    for (k, line) in text.split("\r\n").enumerate().skip(5) {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() < 33 {
            continue;
        }
        let n = |i: usize| f[i].parse::<f64>().unwrap();
        let t = n(1) * 3600.0 + n(2) * 60.0 + n(3) + n(4) / 1000.0;
        let sensors = (0..4)
            .map(|s| {
                let v: [f64; 7] = std::array::from_fn(|i| n(5 + 7 * s + i));
                v.iter().any(|x| *x != 0.0).then_some(v)
            })
            .collect();
        rows.push((k as u64 + 1, f[0].parse().unwrap(), t, sensors));
    }
    rows
}

#[test]
fn an_ndi_aurora_log_with_a_preamble_split_time_zeros_and_a_cut_last_line() {
    let input = data("ndi_aurora_snakeraven_2021-02-02.csv");
    let layout = read_layout(&data("ndi_aurora_snakeraven.layout.json")).unwrap();
    let source = ImportSource::Layout(layout);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ndi.csv");

    // Without --skip-bad-rows the cut last line is an error naming file, line, field.
    let err = import_file(&input, &source, &out, &ImportOptions::default()).unwrap_err();
    assert!(matches!(err, ImportError::CutShort { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("ndi_aurora_snakeraven_2021-02-02.csv:164: field Xa"),
        "{text}"
    );
    assert!(text.contains("cut short"), "{text}");
    assert!(!out.exists());

    let options = ImportOptions {
        skip_bad_rows: true,
        repair_hemisphere: false,
        ..ImportOptions::default()
    };
    let report = import_file(&input, &source, &out, &options).unwrap();
    assert_eq!(report.cut_last_line, Some(164), "{report}");
    assert_eq!(report.skipped_rows(), 1, "{report}");
    // The file's own rows, read naively.
    let raw = std::fs::read_to_string(&input).unwrap();
    let rows = ndi_rows(&raw);
    let seen: Vec<_> = rows
        .iter()
        .filter(|r| r.3.iter().any(Option::is_some))
        .collect();
    assert_eq!(report.frames, seen.len() as u64, "{report}");
    for s in 0..4 {
        let missing = rows.iter().filter(|r| r.3[s].is_none()).count() as u64;
        let station = u8::try_from(s + 1).unwrap();
        assert_eq!(
            report.stations[&station].missing, missing,
            "station {station}"
        );
    }
    assert!(
        report.to_string().contains("rows without it (not seen)"),
        "{report}"
    );
    assert!(
        report
            .to_string()
            .contains("the last line (164) is cut short")
    );

    let (frames, _) = read_recording(&out, None).unwrap();
    assert_eq!(frames.len(), seen.len());
    let t0 = seen[0].2;
    for (f, (_, sample, t, sensors)) in frames.iter().zip(&seen) {
        assert_eq!(f.frame, *sample);
        // The host clock's seconds, rounded to the recording's 6 decimals.
        assert!((f.t_s - (t - t0)).abs() < 1e-6, "{} vs {}", f.t_s, t - t0);
        for (s, v) in sensors.iter().enumerate() {
            let station = u8::try_from(s + 1).unwrap();
            match v {
                None => assert!(f.pose(station).is_none()),
                Some(v) => {
                    let pose = f.pose(station).unwrap();
                    let want = Pose::new(
                        quaternion(v[3], v[4], v[5], v[6]),
                        Vector3::new(v[0], v[1], v[2]),
                    );
                    assert!(
                        (pose.translation - want.translation).norm() <= POSITION_TOL_MM * 2.0,
                        "frame {sample} station {station}"
                    );
                    assert!(
                        angle_between(&pose.rotation, &want.rotation).to_degrees() <= ANGLE_TOL_DEG,
                        "frame {sample} station {station}"
                    );
                }
            }
        }
    }
}

#[test]
fn a_preamble_longer_than_the_layout_says_is_an_error_on_the_header_line() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("log.csv");
    std::fs::write(&input, "Test Date:\n\n\nt,x,y,z,w,qx,qy,qz\n").unwrap();
    let layout = phalanx_session::import::parse_layout(
        Path::new("l.json"),
        br#"{"format": "phalanx-layout/1", "shape": "wide", "header_line": 2, "units": "mm",
            "time": {"column": "t"}, "receivers": [{"station": 1, "position": ["x","y","z"],
            "quaternion_wxyz": ["w","qx","qy","qz"]}]}"#,
    )
    .unwrap();
    let err = import_file(
        &input,
        &ImportSource::Layout(layout),
        &dir.path().join("o.csv"),
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("log.csv:2: field header_line"), "{err}");
    assert!(err.contains("next line with text is 4"), "{err}");
}

#[test]
fn a_status_column_and_a_missing_word_leave_the_receiver_out() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("track.csv");
    let mut text = "Frame,Port,State,Tx,Ty,Tz,Q0,Qx,Qy,Qz,\n".to_owned();
    for i in 0..6u32 {
        for port in 1..=2u32 {
            let (state, x) = match (i, port) {
                (2, 1) => ("Missing", "MISSING".to_owned()),
                (4, 2) => ("Partially Out of Volume", format!("{}", 10 * i)),
                (5, 1) => ("OK", "missing".to_owned()),
                _ => ("OK", format!("{}", 10 * i + port)),
            };
            writeln!(text, "{i},{port},{state},{x},2,3,1,0,0,0,").unwrap();
        }
    }
    std::fs::write(&input, &text).unwrap();
    let layout = phalanx_session::import::parse_layout(
        Path::new("l.json"),
        br#"{"format": "phalanx-layout/1", "shape": "long", "station_column": "Port",
            "frame": "Frame", "rate_hz": 40, "units": "mm",
            "missing": {"words": ["MISSING"], "status_ok": ["OK"]},
            "status": "State", "position": ["Tx","Ty","Tz"],
            "quaternion_wxyz": ["Q0","Qx","Qy","Qz"]}"#,
    )
    .unwrap();
    let out = dir.path().join("o.csv");
    let report = import_file(
        &input,
        &ImportSource::Layout(layout),
        &out,
        &ImportOptions {
            repair_hemisphere: false,
            ..ImportOptions::default()
        },
    )
    .unwrap();
    // Port 1 missing in frames 2 (status and word) and 5 (the word, any case); port 2
    // in frame 4 (a status that is not OK).
    assert_eq!(report.stations[&1].missing, 2, "{report}");
    assert_eq!(report.stations[&2].missing, 1, "{report}");
    let (frames, _) = read_recording(&out, None).unwrap();
    assert_eq!(frames.len(), 6);
    for f in &frames {
        let i = f.frame;
        assert_eq!(f.pose(1).is_some(), i != 2 && i != 5, "frame {i}");
        assert_eq!(f.pose(2).is_some(), i != 4, "frame {i}");
        if let Some(p) = f.pose(2) {
            assert!((p.translation.x - (10 * i + 2) as f64).abs() < 1e-9);
        }
        assert!((f.t_s - i as f64 / 40.0).abs() < 1e-9);
    }
}

/// Two tools' true poses at frame `i`: a stylus swinging about its tip and a
/// reference turning slowly, millimetres.
fn plus_truth(i: u64) -> [Pose; 2] {
    let a = i as f64 * 0.05;
    let stylus = Pose::new(
        Rotation3::from_euler_angles(0.6 * a.sin(), 0.5 * a.cos(), 1.3 * a),
        Vector3::new(
            150.0 + 20.0 * a.sin(),
            -40.0 + 25.0 * a.cos(),
            -1200.5 + 3.0 * a,
        ),
    );
    let reference = Pose::new(
        Rotation3::from_euler_angles(0.1, -0.2 + 0.01 * a, 0.3),
        Vector3::new(-80.25, 12.0, -1350.0),
    );
    [stylus, reference]
}

/// Whether tool `k` is tracked in frame `i` (the stylus drops out now and then).
fn plus_valid(i: u64, k: usize) -> bool {
    !(k == 0 && i % 7 == 3)
}

fn matrix_text(p: &Pose) -> String {
    let r = p.rotation.matrix();
    let t = p.translation;
    let mut s = String::new();
    for row in 0..3 {
        for c in 0..3 {
            write!(s, " {}", r[(row, c)]).unwrap();
        }
        write!(s, " {}", t[row]).unwrap();
    }
    s.push_str(" 0 0 0 1");
    s
}

const TOOLS: [&str; 2] = ["Stylus", "Reference"];
const PLUS_FRAMES: u64 = 40;

/// A tracker-only PLUS sequence, MetaIO (`.mha`) or NRRD (`.seq.nrrd`), as PLUS
/// writes one (tests/trackers/README.md).
fn plus_file(nrrd: bool) -> String {
    let mut s = String::new();
    let sep = if nrrd { ":=" } else { " = " };
    if nrrd {
        s.push_str("NRRD0004\n# Complete NRRD file format specification at:\n# http://teem.sourceforge.net/nrrd/format.html\ntype: unsigned char\ndimension: 3\nspace: left-posterior-superior\n");
        writeln!(
            s,
            "sizes: 0 0 {PLUS_FRAMES}\nkinds: domain domain list\nencoding: raw"
        )
        .unwrap();
    } else {
        s.push_str("ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\nCompressedData = False\n");
        writeln!(s, "DimSize = 0 0 {PLUS_FRAMES}").unwrap();
        s.push_str("ElementSpacing = 1 1 1\nOffset = 0 0 0\nTransformMatrix = 1 0 0 0 1 0 0 0 1\nElementType = MET_UCHAR\nKinds = domain domain list\n");
    }
    for i in 0..PLUS_FRAMES {
        let truth = plus_truth(i);
        writeln!(s, "Seq_Frame{i:04}_FrameNumber{sep}{i}").unwrap();
        for (k, name) in TOOLS.iter().enumerate() {
            if plus_valid(i, k) {
                writeln!(
                    s,
                    "Seq_Frame{i:04}_{name}ToTrackerTransform{sep}{}",
                    matrix_text(&truth[k]).trim_start()
                )
                .unwrap();
                writeln!(s, "Seq_Frame{i:04}_{name}ToTrackerTransformStatus{sep}OK").unwrap();
            } else {
                writeln!(
                    s,
                    "Seq_Frame{i:04}_{name}ToTrackerTransform{sep}1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1"
                )
                .unwrap();
                writeln!(
                    s,
                    "Seq_Frame{i:04}_{name}ToTrackerTransformStatus{sep}INVALID"
                )
                .unwrap();
            }
        }
        let ts = 1234.5 + i as f64 / 30.0;
        writeln!(s, "Seq_Frame{i:04}_Timestamp{sep}{ts}").unwrap();
        writeln!(s, "Seq_Frame{i:04}_UnfilteredTimestamp{sep}{}", ts + 0.001).unwrap();
        writeln!(s, "Seq_Frame{i:04}_ImageStatus{sep}INVALID").unwrap();
    }
    if nrrd {
        s.push('\n');
    } else {
        s.push_str("ElementDataFile = LOCAL\n");
    }
    s
}

fn check_plus(path: &Path) {
    let dir = path.parent().unwrap();
    let out = dir.join(format!(
        "{}.csv",
        path.file_name().unwrap().to_string_lossy()
    ));
    let options = ImportOptions {
        repair_hemisphere: false,
        ..ImportOptions::default()
    };
    let report = import_file(path, &ImportSource::Plus, &out, &options).unwrap();
    assert_eq!(
        report.tools,
        vec![
            (1, "StylusToTrackerTransform".to_owned()),
            (2, "ReferenceToTrackerTransform".to_owned())
        ],
        "{report}"
    );
    let invalid = (0..PLUS_FRAMES).filter(|&i| !plus_valid(i, 0)).count() as u64;
    assert_eq!(report.stations[&1].missing, invalid, "{report}");
    assert_eq!(report.stations[&2].missing, 0, "{report}");
    let (frames, _) = read_recording(&out, None).unwrap();
    assert_eq!(frames.len() as u64, PLUS_FRAMES);
    for f in &frames {
        let truth = plus_truth(f.frame);
        assert!((f.t_s - f.frame as f64 / 30.0).abs() < 1e-6, "{}", f.t_s);
        for (k, station) in [1u8, 2].into_iter().enumerate() {
            match f.pose(station) {
                None => assert!(!plus_valid(f.frame, k), "frame {} tool {k}", f.frame),
                Some(p) => {
                    assert!(plus_valid(f.frame, k));
                    assert!((p.translation - truth[k].translation).norm() <= POSITION_TOL_MM * 2.0);
                    assert!(
                        angle_between(&p.rotation, &truth[k].rotation).to_degrees()
                            <= ANGLE_TOL_DEG
                    );
                }
            }
        }
    }
}

#[test]
fn plus_sequence_files_mha_and_nrrd_honour_the_transform_status() {
    let dir = tempfile::tempdir().unwrap();
    let mha = dir.path().join("TrackerOnly.seq.mha");
    std::fs::write(&mha, plus_file(false)).unwrap();
    check_plus(&mha);
    // Image data after the header are never read: binary bytes after ElementDataFile.
    let mut with_pixels = plus_file(false).into_bytes();
    with_pixels.extend([0u8, 255, 13, 10, 200, 0xC3]);
    let mha2 = dir.path().join("WithPixels.mha");
    std::fs::write(&mha2, with_pixels).unwrap();
    check_plus(&mha2);
    let nrrd = dir.path().join("TrackerOnly.seq.nrrd");
    std::fs::write(&nrrd, plus_file(true)).unwrap();
    check_plus(&nrrd);
}

#[test]
fn plus_errors_name_the_line_and_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.mha");
    let text = plus_file(false);
    // Frame 5's stylus transform with a letter in it.
    let bad = text.replacen(
        &format!(
            "Seq_Frame0005_StylusToTrackerTransform = {}",
            matrix_text(&plus_truth(5)[0]).trim_start()
        ),
        "Seq_Frame0005_StylusToTrackerTransform = 1 0 0 x 0 1 0 0 0 0 1 0 0 0 0 1",
        1,
    );
    assert_ne!(bad, text);
    let line = bad
        .lines()
        .position(|l| l.starts_with("Seq_Frame0005_StylusToTrackerTransform ="))
        .unwrap()
        + 1;
    std::fs::write(&path, bad).unwrap();
    let err = import_file(
        &path,
        &ImportSource::Plus,
        &dir.path().join("o.csv"),
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains(&format!(
            "bad.mha:{line}: field Seq_Frame0005_StylusToTrackerTransform"
        )),
        "{err}"
    );
    assert!(err.contains("\"x\" is not a number"), "{err}");
    // A header without its end: cut short, or not a sequence file.
    let cut: String = text.lines().take(30).flat_map(|l| [l, "\n"]).collect();
    std::fs::write(&path, cut).unwrap();
    let err = import_file(
        &path,
        &ImportSource::Plus,
        &dir.path().join("o.csv"),
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("bad.mha:30: field header"), "{err}");
    assert!(err.contains("ElementDataFile"), "{err}");
}

//! The exports read back by the readers labs use: ezc3d (C3D) and OpenSim's Python
//! package (TRC with `TimeSeriesTableVec3`, MOT with `TimeSeriesTable` and `Storage`),
//! from the virtual environment `.ci/python-env` makes. Values must come back equal:
//! points to 1e-3 mm (the files hold 32-bit floats in C3D, 6 decimals in TRC/MOT),
//! missing values as the format's "no data".
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]
// The files must hold the very values written: exact comparisons are the point.
#![allow(clippy::float_cmp)]

use phalanx_core::capture::JointSample;
use phalanx_core::math::Point3;
use phalanx_core::sample::Joint;
use phalanx_export::angles_csv::AnglesRow;
use phalanx_export::c3d::{C3dContents, MISSING_RESIDUAL, inspect, write_c3d};
use phalanx_export::markers::MarkerTable;
use phalanx_export::mot::{mot_columns, write_mot};
use phalanx_export::trc::write_trc;
use std::path::Path;
use std::process::Command;

use phalanx_testkit::python;

fn read_back(python: &Path, kind: &str, file: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_back.py");
    let out = Command::new(python)
        .arg(&script)
        .arg(kind)
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{kind} reader failed on {}:\n{}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// 50 frames of every 2nd device frame at 240 Hz (120 Hz), moving points, with
/// holes: `tip` missing in frames 3-5 (the last column), `pip` in frame 7, frame 20
/// lost altogether (a jump of the counter), `mp` missing in the last frame.
fn joints() -> Vec<JointSample> {
    let mut out = Vec::new();
    for k in 0..50u64 {
        if k == 20 {
            continue;
        }
        let frame = 1000 + 2 * k;
        let t_s = 2.0 * k as f64 / 240.0 + 0.5;
        for (j, joint) in Joint::ALL.into_iter().enumerate() {
            let missing = (joint == Joint::Tip && (3..=5).contains(&k))
                || (joint == Joint::Pip && k == 7)
                || (joint == Joint::Mp && k == 49);
            if missing {
                continue;
            }
            let s = t_s.sin();
            out.push(JointSample {
                frame,
                t_s,
                joint,
                position: Point3::new(
                    250.0 + 20.0 * j as f64 + 5.0 * s,
                    -12.345_678 * (j as f64 + 1.0) + s,
                    40.0 + 0.123_456 * k as f64,
                ),
            });
        }
    }
    out
}

fn table() -> MarkerTable {
    MarkerTable::from_joints(Path::new("joints.csv"), &joints(), None).unwrap()
}

fn assert_points(got: &serde_json::Value, table: &MarkerTable, tolerance_mm: f64, what: &str) {
    let frames = got.as_array().unwrap();
    assert_eq!(frames.len(), table.points.len(), "{what}: frames");
    for (k, (g, want)) in frames.iter().zip(&table.points).enumerate() {
        for (j, (g, w)) in g.as_array().unwrap().iter().zip(want).enumerate() {
            match w {
                None => assert!(
                    g.is_null(),
                    "{what}: frame {k} point {j}: {g} for a missing point"
                ),
                Some(p) => {
                    let xyz: Vec<f64> = g
                        .as_array()
                        .unwrap_or_else(|| panic!("{what}: frame {k} point {j} missing"))
                        .iter()
                        .map(|v| v.as_f64().unwrap())
                        .collect();
                    for (a, b) in xyz.iter().zip([p.x, p.y, p.z]) {
                        assert!(
                            (a - b).abs() < tolerance_mm,
                            "{what}: frame {k} point {j}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn c3d_passes_the_format_checks_and_ezc3d_reads_it_back() {
    let table = table();
    assert_eq!(table.points.len(), 50);
    assert!((table.grid.rate_hz() - 120.0).abs() < 1e-9);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trial.c3d");
    let w = write_c3d(&path, &table).unwrap();
    // tip 3 frames, pip 1, mp 1, and the lost frame's 4.
    assert_eq!((w.frames, w.missing), (50, 9));
    // Nothing else is left in the folder: the scratch and partial files are gone.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("trial.c3d")]);

    // Our reader of the format: header, parameters, and the repaired points.
    let c: C3dContents = inspect(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(c.labels(), ["mp", "pip", "dip", "tip"]);
    assert_eq!((c.frames, c.rate_hz, c.scale), ((1, 50), 120.0, -1.0));
    assert_eq!(c.points[20][0].1, MISSING_RESIDUAL);
    assert_eq!(c.points[4][3].1, MISSING_RESIDUAL);
    assert_eq!(c.points[4][2].1, 0.0);

    let Some(python) = python() else { return };
    let got = read_back(&python, "c3d", &path);
    assert_eq!(
        got["labels"],
        serde_json::json!(["mp", "pip", "dip", "tip"])
    );
    assert_eq!(got["units"], "mm");
    assert_eq!(got["rate"], 120.0);
    assert_eq!(got["header_rate"], 120.0);
    assert_eq!(
        (got["first_frame"].as_u64(), got["last_frame"].as_u64()),
        (Some(0), Some(49))
    );
    assert_points(&got["points"], &table, 1e-3, "ezc3d");
    assert_eq!(got["residuals"][20][1], -1.0);
}

#[test]
fn c3dio_alone_writes_a_file_ezc3d_refuses() {
    // Why c3d.rs repairs c3dio's output: its group records' offsets are one byte short.
    use c3dio::prelude::C3d;
    let mut c3d = C3d::new();
    for g in ["POINT", "ANALOG", "FORCE_PLATFORM", "EVENT"] {
        c3d.parameters.insert_group(g, "group".to_owned());
    }
    c3d.points
        .push_row(vec![c3dio::prelude::MarkerPoint::new(1.0, 2.0, 3.0)]);
    c3d.points.labels = vec!["mp".to_owned()];
    c3d.points.units = ['m', 'm', ' ', ' '];
    c3d.points.frame_rate = 240.0;
    c3d.points.scale_factor = 1.0;
    c3d.points.first_frame = 1;
    c3d.points.last_frame = 1;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("raw.c3d");
    c3d.write_path(path.clone()).unwrap();
    // Read by the format, the group descriptions' missing length bytes derail the walk.
    // Where it derails depends on the order c3dio writes its groups in (a hash map's),
    // so the first complaint varies from run to run: a bad offset or, read from a
    // misplaced offset, a bad data type. Either way the file is refused.
    let err = inspect(&std::fs::read(&path).unwrap()).unwrap_err();
    assert!(
        err.contains("offset to the next") || err.contains("data type"),
        "{err}"
    );
    let Some(python) = python() else { return };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_back.py");
    let out = Command::new(python)
        .arg(script)
        .arg("c3d")
        .arg(&path)
        .output()
        .unwrap();
    assert!(!out.status.success(), "ezc3d read c3dio's raw output");
}

#[test]
fn trc_is_read_by_opensim_with_missing_points_as_nan() {
    let table = table();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("trial.trc");
    write_trc(&path, &table).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    // Frame 4 (index 3) lacks its last point: three empty fields and OpenSim's extra tab.
    let row = text.lines().nth(6 + 3).unwrap();
    assert!(row.ends_with("\t\t\t\t"), "{row:?}");
    let Some(python) = python() else { return };
    let got = read_back(&python, "trc", &path);
    assert_eq!(
        got["labels"],
        serde_json::json!(["mp", "pip", "dip", "tip"])
    );
    assert_eq!(got["rate"], 120.0);
    assert_eq!(got["units"], "mm");
    let times: Vec<f64> = got["times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    for (k, t) in times.iter().enumerate() {
        assert!((t - table.grid.time_s(k)).abs() < 1e-6, "time {k}: {t}");
    }
    // Six decimals in the file.
    assert_points(&got["points"], &table, 1e-6, "OpenSim TRC");
}

fn angle_rows() -> Vec<AnglesRow> {
    let mut rows = Vec::new();
    for k in 0..30u64 {
        let t_s = k as f64 / 240.0;
        for (j, joint) in [Joint::Mp, Joint::Pip, Joint::Dip].into_iter().enumerate() {
            if joint == Joint::Pip && k == 10 {
                continue;
            }
            let a = 10.0 * (j as f64 + 1.0) + k as f64 * 0.5;
            rows.push(AnglesRow {
                frame: k,
                t_s,
                joint,
                // The hinges' abduction and rotation not estimated; the DIP's last column empty.
                angles_deg: if joint == Joint::Mp {
                    [Some(a), Some(-2.5 + 0.01 * k as f64), Some(1.25)]
                } else {
                    [Some(-a), None, None]
                },
            });
        }
    }
    rows
}

#[test]
fn mot_is_read_by_opensim_with_angles_not_estimated_as_nan() {
    let rows = angle_rows();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("angles.mot");
    write_mot(&path, &rows).unwrap();
    let Some(python) = python() else { return };
    let got = read_back(&python, "mot", &path);
    let labels: Vec<String> = mot_columns();
    assert_eq!(got["labels"], serde_json::json!(labels));
    assert_eq!(got["in_degrees"], "yes");
    let values = got["values"].as_array().unwrap();
    assert_eq!(values.len(), 30);
    for (k, row) in values.iter().enumerate() {
        let row = row.as_array().unwrap();
        for r in rows.iter().filter(|r| r.frame == k as u64) {
            let j = [Joint::Mp, Joint::Pip, Joint::Dip]
                .iter()
                .position(|&j| j == r.joint)
                .unwrap();
            for (i, want) in r.angles_deg.iter().enumerate() {
                let g = &row[3 * j + i];
                match want {
                    None => assert!(g.is_null(), "frame {k} {}: {g}", labels[3 * j + i]),
                    Some(w) => assert!(
                        (g.as_f64().unwrap() - w).abs() < 1e-6,
                        "frame {k} {}",
                        labels[3 * j + i]
                    ),
                }
            }
        }
        if k == 10 {
            assert!(row[3].is_null() && row[4].is_null() && row[5].is_null());
        }
    }
}

#[test]
fn a_complete_mot_is_read_by_opensim_storage_too() {
    // Storage splits on white space, so it reads only files without empty fields.
    let rows: Vec<AnglesRow> = angle_rows()
        .into_iter()
        .filter(|r| r.frame != 10)
        .map(|mut r| {
            r.angles_deg = r.angles_deg.map(|a| Some(a.unwrap_or(0.5)));
            r
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("complete.mot");
    write_mot(&path, &rows).unwrap();
    let Some(python) = python() else { return };
    let got = read_back(&python, "storage", &path);
    assert_eq!(got["in_degrees"], true);
    let labels = got["labels"].as_array().unwrap();
    assert_eq!(labels[0], "time");
    let values = got["values"].as_array().unwrap();
    assert_eq!(values.len(), 29);
    let frames: Vec<u64> = (0..30).filter(|&k| k != 10).collect();
    for (row, &k) in values.iter().zip(&frames) {
        let row = row.as_array().unwrap();
        for r in rows.iter().filter(|r| r.frame == k) {
            let j = [Joint::Mp, Joint::Pip, Joint::Dip]
                .iter()
                .position(|&j| j == r.joint)
                .unwrap();
            for (i, want) in r.angles_deg.iter().enumerate() {
                assert!((row[3 * j + i].as_f64().unwrap() - want.unwrap()).abs() < 1e-6);
            }
        }
    }
}

/// A hand's points: the thumb and the index finger, 40 frames of every 2nd device
/// frame at 240 Hz, the index's tip missing in frames 5-6 and the whole thumb in
/// frame 30 (its distal receiver lost: the tracker writes no thumb rows then).
fn hand_joints() -> Vec<phalanx_core::hand_capture::HandJointSample> {
    use phalanx_core::digit::Digit;
    let mut out = Vec::new();
    for k in 0..40u64 {
        let frame = 500 + 2 * k;
        let t_s = 2.0 * k as f64 / 240.0;
        for (d, digit) in [Digit::Thumb, Digit::Index].into_iter().enumerate() {
            if digit == Digit::Thumb && k == 30 {
                continue;
            }
            for (j, joint) in Joint::ALL.into_iter().enumerate() {
                if digit == Digit::Index && joint == Joint::Tip && (5..=6).contains(&k) {
                    continue;
                }
                out.push(phalanx_core::hand_capture::HandJointSample {
                    frame,
                    t_s,
                    digit,
                    joint,
                    position: Point3::new(
                        100.0 * d as f64 + 20.0 * j as f64 + t_s.cos(),
                        -3.25 * (j as f64 + 1.0),
                        10.0 + 0.5 * k as f64,
                    ),
                });
            }
        }
    }
    out
}

const HAND_LABELS: [&str; 8] = [
    "thumb.cmc",
    "thumb.mp",
    "thumb.ip",
    "thumb.tip",
    "index.mp",
    "index.pip",
    "index.dip",
    "index.tip",
];

/// A hand's points keep their `DIGIT.JOINT` names: C3D's `POINT:LABELS` and
/// OpenSim's TRC marker names take the dot (ezc3d and `TimeSeriesTableVec3` read
/// them back as written), the gaps as each format's "no data".
#[test]
fn a_hands_c3d_and_trc_are_read_back_with_digit_joint_labels() {
    let table =
        MarkerTable::from_hand_joints(Path::new("joints.csv"), &hand_joints(), None).unwrap();
    assert_eq!(table.labels, HAND_LABELS);
    assert_eq!(table.points.len(), 40);
    assert!(table.points[30][..4].iter().all(Option::is_none));
    assert!(table.points[5][7].is_none() && table.points[5][6].is_some());
    let dir = tempfile::tempdir().unwrap();
    let (c3d, trc) = (dir.path().join("hand.c3d"), dir.path().join("hand.trc"));
    let w = write_c3d(&c3d, &table).unwrap();
    assert_eq!((w.frames, w.points, w.missing), (40, 8, 6));
    assert_eq!(
        inspect(&std::fs::read(&c3d).unwrap()).unwrap().labels(),
        HAND_LABELS
    );
    write_trc(&trc, &table).unwrap();
    let Some(python) = python() else { return };
    let got = read_back(&python, "c3d", &c3d);
    assert_eq!(got["labels"], serde_json::json!(HAND_LABELS));
    assert_points(&got["points"], &table, 1e-3, "ezc3d, hand");
    let got = read_back(&python, "trc", &trc);
    assert_eq!(got["labels"], serde_json::json!(HAND_LABELS));
    assert_points(&got["points"], &table, 1e-6, "OpenSim TRC, hand");
}

/// A hand's angles: `angles.csv` with `DIGIT.JOINT` joints reads back as written, and
/// its MOT has a column per digit's joint and angle (`thumb.cmc_flexion`, …,
/// `index.dip_rotation`) that OpenSim's `TimeSeriesTable` reads, empty fields as NaN.
#[test]
fn a_hands_mot_is_read_by_opensim_with_digit_joint_columns() {
    use phalanx_core::digit::Digit;
    use phalanx_export::angles_csv::{HandAnglesRow, HandJoint, read_hand_angles, write_angles};
    use phalanx_export::mot::{hand_mot_columns, write_hand_mot};
    let mut rows = Vec::new();
    for k in 0..20u64 {
        for digit in [Digit::Thumb, Digit::Index] {
            for (j, joint) in [Joint::Mp, Joint::Pip, Joint::Dip].into_iter().enumerate() {
                if digit == Digit::Index && k == 4 {
                    continue;
                }
                let a = 5.0 * (j as f64 + 1.0) + 0.25 * k as f64;
                rows.push(HandAnglesRow {
                    frame: k,
                    // Exact in six decimals, so that it reads back equal.
                    t_s: k as f64 * 0.25,
                    joint: HandJoint { digit, joint },
                    angles_deg: if j == 0 {
                        [Some(a), Some(-a / 2.0), None]
                    } else {
                        [Some(a), None, None]
                    },
                });
            }
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("angles.csv");
    write_angles(&csv, &rows).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.lines().nth(1).unwrap().contains(",thumb.cmc,"),
        "{text}"
    );
    assert_eq!(read_hand_angles(&csv).unwrap(), rows);
    let columns = hand_mot_columns(&rows);
    assert_eq!(columns.len(), 18);
    assert_eq!(
        [&columns[0], &columns[4], &columns[9], &columns[17]],
        [
            "thumb.cmc_flexion",
            "thumb.mp_abduction",
            "index.mp_flexion",
            "index.dip_rotation"
        ]
    );
    let mot = dir.path().join("angles.mot");
    write_hand_mot(&mot, &rows).unwrap();
    let Some(python) = python() else { return };
    let got = read_back(&python, "mot", &mot);
    assert_eq!(got["labels"], serde_json::json!(columns));
    let values = got["values"].as_array().unwrap();
    assert_eq!(values.len(), 20);
    for r in &rows {
        let row = values[usize::try_from(r.frame).unwrap()]
            .as_array()
            .unwrap();
        let at = columns
            .iter()
            .position(|c| c == &format!("{}_flexion", r.joint))
            .unwrap();
        for (i, want) in r.angles_deg.iter().enumerate() {
            let g = &row[at + i];
            match want {
                None => assert!(g.is_null(), "{}: {g}", columns[at + i]),
                Some(w) => assert!(
                    (g.as_f64().unwrap() - w).abs() < 1e-6,
                    "{}",
                    columns[at + i]
                ),
            }
        }
    }
    assert!(
        values[4].as_array().unwrap()[9..]
            .iter()
            .all(serde_json::Value::is_null)
    );
}

//! `phalanx_session::import`: other tools' files against our own recordings.
//!
//! A recording of ours is exported by hand into every layout the contract names
//! (long and wide, PiMgr's, quaternions both ways, Euler, matrix, s and ms, inches,
//! centimetres, millimetres, metres), imported back, and compared with the original:
//! positions to 1e-6 mm, orientations to 1e-6°. The exports carry 12-15 significant
//! digits, so what is left is the 6 decimals the import writes: half a unit of the 6th
//! per position, and three angles each off by half a unit, 8.7e-7° at most together.

#![allow(clippy::unwrap_used, missing_docs)]

use phalanx_core::hemisphere::fold_frames;
use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::Frame;
use phalanx_session::import::{
    ImportError, ImportOptions, ImportSource, Units, import_file, parse_layout,
};
use phalanx_session::{read_recording, write_recording};
use phalanx_synth::{SimConfig, Subject, simulate_session};
use phalanx_testkit::Tolerance;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const POSITION_TOL_MM: f64 = 1e-6;
const ANGLE_TOL_DEG: f64 = 1e-6;

/// A deterministic recording of three receivers turning through every orientation
/// (elevation kept off ±90°, where Euler angles lose a degree of freedom), with a
/// dropout and a device flag, written and read back as ours.
fn ours(dir: &Path) -> Vec<Frame> {
    let mut frames = Vec::new();
    for i in 0..300u64 {
        let t = i as f64 / 240.0;
        let mut f = Frame::new(100 + i, t);
        for station in [1u8, 2, 5] {
            if station == 2 && i % 37 == 5 {
                continue; // a dropout stays a dropout
            }
            let a = t * 2.0 + f64::from(station);
            let pose = Pose::from_liberty(
                Vector3::new(
                    250.0 + 40.0 * a.sin(),
                    -30.0 + 20.0 * a.cos(),
                    60.0 + 15.0 * (1.7 * a).sin(),
                ),
                Euler::from_deg(
                    179.0 * (0.9 * a).sin(),
                    80.0 * (1.3 * a).cos(),
                    179.0 * (0.7 * a).cos(),
                ),
            );
            f.insert(station, pose, (i % 50 == 7).then_some('u'));
        }
        frames.push(f);
    }
    let path = dir.join("ours.csv");
    write_recording(&path, &frames).unwrap();
    read_recording(&path, None).unwrap().0
}

/// Times to a microsecond, poses to the bounds above; flags are not compared
/// (a foreign format carries none), frame numbers only where `check_frames`.
fn assert_same(what: &str, a: &[Frame], b: &[Frame], check_frames: bool) {
    let tol = Tolerance::new(1e-6, POSITION_TOL_MM, ANGLE_TOL_DEG.to_radians()).ignoring_flags();
    let tol = if check_frames {
        tol
    } else {
        tol.ignoring_frame_numbers()
    };
    phalanx_testkit::assert_frames_close(what, a, b, &tol);
}

fn quaternion(pose: &Pose) -> [f64; 4] {
    let q = phalanx_core::math::UnitQuaternion::from_rotation_matrix(&pose.rotation);
    [q.w, q.i, q.j, q.k]
}

/// The orientation columns of one form, and their values for a pose.
fn orientation(form: &str, pose: &Pose) -> (Vec<&'static str>, Vec<f64>) {
    match form {
        "quaternion_wxyz" => (vec!["qw", "qx", "qy", "qz"], quaternion(pose).to_vec()),
        "quaternion_xyzw" => {
            let [w, x, y, z] = quaternion(pose);
            // The sign of a quaternion is free: write the other one.
            (vec!["qx", "qy", "qz", "qw"], vec![-x, -y, -z, -w])
        }
        "euler_deg" => (vec!["az", "el", "roll"], pose.euler().to_deg().to_vec()),
        _ => (
            vec![
                "m00", "m01", "m02", "m10", "m11", "m12", "m20", "m21", "m22",
            ],
            pose.rotation.matrix().transpose().iter().copied().collect(),
        ),
    }
}

fn import(input: &Path, source: &ImportSource, options: &ImportOptions) -> (Vec<Frame>, PathBuf) {
    let out = input.with_extension("imported.csv");
    import_file(input, source, &out, options).unwrap();
    (read_recording(&out, None).unwrap().0, out)
}

#[test]
fn long_layouts_round_trip_in_every_orientation_form_and_unit() {
    let dir = tempfile::tempdir().unwrap();
    let reference = ours(dir.path());
    for form in ["quaternion_wxyz", "quaternion_xyzw", "euler_deg", "matrix"] {
        for (unit, mm) in [("in", 25.4), ("cm", 10.0), ("mm", 1.0), ("m", 1000.0)] {
            for (time_unit, per_s) in [("s", 1.0), ("ms", 1000.0)] {
                let (cols, _) = orientation(form, &Pose::identity());
                let mut text = format!("Frame;Sensor;T;X;Y;Z;{}\r\n", cols.join(";"));
                for f in &reference {
                    for s in &f.samples {
                        let p = s.pose.translation / mm;
                        let (_, values) = orientation(form, &s.pose);
                        let _ = write!(
                            text,
                            "{};{};{:.9};{:.12e};{:.12e};{:.12e}",
                            f.frame,
                            s.station,
                            f.t_s * per_s + 17.0,
                            p.x,
                            p.y,
                            p.z
                        );
                        for v in values {
                            let _ = write!(text, ";{v:.15}");
                        }
                        text.push_str("\r\n");
                    }
                }
                let input = dir
                    .path()
                    .join(format!("long_{form}_{unit}_{time_unit}.csv"));
                std::fs::write(&input, text).unwrap();
                let layout = format!(
                    r#"{{"format": "phalanx-layout/1", "shape": "long", "delimiter": ";",
                       "units": "{unit}", "time": {{"column": "T", "unit": "{time_unit}", "clock": "device"}},
                       "frame": "Frame", "station_column": "Sensor",
                       "position": ["X", "Y", "Z"], "{form}": {cols:?}}}"#
                );
                let layout = parse_layout(Path::new("layout.json"), layout.as_bytes()).unwrap();
                let (got, _) = import(
                    &input,
                    &ImportSource::Layout(layout),
                    &ImportOptions::default(),
                );
                assert_same(
                    &format!("{form} {unit} {time_unit}"),
                    &reference,
                    &got,
                    true,
                );
            }
        }
    }
}

/// PiMgr's export as FieldTrip's liberty_csv.m reads it: `Sensor,Sample,Timestamp`,
/// three position and three orientation columns, names in any case.
#[test]
fn pimgr_csv_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let reference = ours(dir.path());
    for (unit, mm, header) in [
        (
            Units::Inch,
            25.4,
            "Sensor,Sample,Timestamp,Position X,Position Y,Position Z,Orientation Azimuth,Orientation Elevation,Orientation Roll,Marker",
        ),
        (
            Units::Centimetre,
            10.0,
            "\u{feff}\"SENSOR\", \"sample\" ,TimeStamp,position_x,position_y,position_z,ORIENTATION_A,orientation_e,orientation_r,sync,",
        ),
    ] {
        let mut text = format!("{header}\n");
        for f in &reference {
            for s in &f.samples {
                let p = s.pose.translation / mm;
                let [a, e, r] = s.pose.euler().to_deg();
                let _ = writeln!(
                    text,
                    "{},{},{:.6},{:.12},{:.12},{:.12},{a:.12},{e:.12},{r:.12},{},",
                    s.station,
                    f.frame,
                    f.t_s * 1000.0,
                    p.x,
                    p.y,
                    p.z,
                    f.frame % 2
                );
            }
        }
        let input = dir.path().join(format!("pimgr_{}.csv", unit.name()));
        std::fs::write(&input, text).unwrap();
        let options = ImportOptions {
            units: Some(unit),
            ..ImportOptions::default()
        };
        let (got, out) = import(&input, &ImportSource::PiMgr, &options);
        assert_same(&format!("pimgr {}", unit.name()), &reference, &got, true);
        // marker / sync kept as an extra column.
        let header_out = std::fs::read_to_string(&out).unwrap();
        let first = header_out.lines().next().unwrap();
        assert!(
            first.ends_with(",marker") || first.ends_with(",sync"),
            "{first}"
        );
        // Units are required for PiMgr.
        let err = import_file(
            &input,
            &ImportSource::PiMgr,
            &out,
            &ImportOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(err, ImportError::UnitsNotStated { .. }), "{err}");
        assert!(err.to_string().contains("inches"), "{err}");
    }
}

/// A wide file (the real recording's layout): one row per frame, every receiver in it,
/// host time, repeats of an unchanged receiver.
#[test]
fn wide_host_clock_layout_round_trips_and_counts_repeats() {
    let dir = tempfile::tempdir().unwrap();
    let mut reference = ours(dir.path());
    for f in &mut reference {
        f.samples.retain(|s| s.station != 2);
    }
    let mut text =
        String::from("Time,w1,x1,y1,z1,w5,x5,y5,z5,loc1_x,loc1_y,loc1_z,loc5_x,loc5_y,loc5_z,\n");
    for (k, f) in reference.iter().enumerate() {
        let s1 = f.sample(1).unwrap();
        // Station 5 repeats its previous row every fourth row.
        let s5 = if k % 4 == 3 {
            reference[k - 1].sample(5).unwrap()
        } else {
            f.sample(5).unwrap()
        };
        let _ = write!(text, "{:.7}", 1_686_230_280.0 + f.t_s);
        for s in [s1, s5] {
            for v in quaternion(&s.pose) {
                let _ = write!(text, ",{v:.15}");
            }
        }
        for s in [s1, s5] {
            let p = s.pose.translation / 25.4;
            let _ = write!(text, ",{:.12},{:.12},{:.12}", p.x, p.y, p.z);
        }
        text.push_str(",\n");
    }
    let input = dir.path().join("wide.csv");
    std::fs::write(&input, &text).unwrap();
    let layout = parse_layout(
        Path::new("wide.layout.json"),
        br#"{"format": "phalanx-layout/1", "shape": "wide", "units": "in",
            "time": {"column": "Time", "unit": "s"}, "frame": null,
            "receivers": [
              {"station": 5, "position": ["loc5_x", "loc5_y", "loc5_z"], "quaternion_wxyz": ["w5", "x5", "y5", "z5"]},
              {"station": 1, "position": ["LOC1_X", "loc1_y", "loc1_z"], "quaternion_wxyz": ["w1", "x1", "y1", "z1"]}
            ]}"#,
    )
    .unwrap();
    let source = ImportSource::Layout(layout);
    let out = dir.path().join("wide.out.csv");
    let report = import_file(&input, &source, &out, &ImportOptions::default()).unwrap();
    assert_eq!(report.stations[&5].repeats, 75);
    assert_eq!(report.stations[&1].repeats, 0);
    assert_eq!(report.frames, 300);
    let (got, _) = read_recording(&out, None).unwrap();
    for (k, (a, b)) in reference.iter().zip(&got).enumerate() {
        assert_eq!(b.frame, k as u64, "frames numbered in row order");
        let d =
            (a.sample(1).unwrap().pose.translation - b.sample(1).unwrap().pose.translation).amax();
        assert!(d <= POSITION_TOL_MM);
        assert!((a.t_s - b.t_s).abs() < 1e-6);
    }
    let head = std::fs::read_to_string(&out).unwrap();
    assert!(head.starts_with(
        "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg,flags,host_t_s\n"
    ));
    assert!((report.intervals.rate_hz() - 240.0).abs() < 0.5, "{report}");
    // Dropped repeats: station 5 is missing from the repeating rows.
    let options = ImportOptions {
        drop_repeats: true,
        ..ImportOptions::default()
    };
    let report = import_file(&input, &source, &out, &options).unwrap();
    let (got, _) = read_recording(&out, None).unwrap();
    let with_5 = got.iter().filter(|f| f.sample(5).is_some()).count();
    assert_eq!(with_5, 225, "{report}");
}

#[test]
fn bad_rows_are_errors_with_file_line_and_column_or_counted_skips() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("bad.csv");
    std::fs::write(
        &input,
        "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg\n\
         0,0.0,1,1.0,2.0,3.0,0.0,0.0,0.0\n\
         1,0.004,1,1.0,abc,3.0,0.0,0.0,0.0\n\
         2,0.008,1,1.0,2.0,3.0,0.0,0.0\n\
         3,0.012,1,1.0,2.0,3.0,0.0,0.0,0.0\n\
         3,0.012,1,1.0,2.0,3.0,0.0,0.0,0.0\n\
         4,0.016,99,1.0,2.0,3.0,0.0,0.0,0.0\n\
         5,0.020,1,1.0,2.0,3.0,0.0,0.0,0.0\n",
    )
    .unwrap();
    let out = dir.path().join("out.csv");
    let err = import_file(
        &input,
        &ImportSource::Phalanx,
        &out,
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.ends_with("bad.csv:3: field y_mm: \"abc\" is not a number"),
        "{err}"
    );
    assert!(!out.exists() && !dir.path().join("out.csv.partial").exists());
    let options = ImportOptions {
        skip_bad_rows: true,
        ..ImportOptions::default()
    };
    let report = import_file(&input, &ImportSource::Phalanx, &out, &options).unwrap();
    assert_eq!(report.skipped_rows(), 4, "{report}");
    assert_eq!(report.frames, 3);
    let text = report.to_string();
    for reason in [
        "y_mm: not a number",
        "roll_deg: row too short",
        "station twice in a frame",
        "station outside 1-16",
    ] {
        assert!(text.contains(reason), "{reason}: {text}");
    }
    // A quaternion that is not one, and a layout naming a column the file lacks.
    let q = dir.path().join("q.csv");
    std::fs::write(&q, "t,s,x,y,z,qw,qx,qy,qz\n0,1,1,2,3,2,0,0,0\n").unwrap();
    let layout = |cols: &str| {
        parse_layout(
            Path::new("l.json"),
            format!(
                r#"{{"format": "phalanx-layout/1", "shape": "long", "units": "mm",
                "time": {{"column": "t"}}, "station_column": "s", "position": ["x", "y", "z"],
                "quaternion_wxyz": {cols}}}"#
            )
            .as_bytes(),
        )
        .unwrap()
    };
    let err = import_file(
        &q,
        &ImportSource::Layout(layout(r#"["qw","qx","qy","qz"]"#)),
        &out,
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("q.csv:2: field qw: the quaternion has length 2"),
        "{err}"
    );
    let err = import_file(
        &q,
        &ImportSource::Layout(layout(r#"["qw","qx","qy","w"]"#)),
        &out,
        &ImportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("q.csv:1:") && err.contains("\"w\""), "{err}");
}

/// A simulated session whose middle and distal receivers cross the hemisphere at every
/// flexion: restored exactly (negation is exact), flagged, counted; the same recording
/// without the fold comes out byte for byte unchanged.
#[test]
fn a_folded_simulated_grasp_is_restored_and_an_unfolded_one_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let config = SimConfig {
        keep_every: 8,
        seed: 3,
        ..SimConfig::default()
    };
    let session = simulate_session(&Subject::from_id("A", 3), &config);
    let truth = session.capture.grasp.clone();
    let clean = dir.path().join("grasp.csv");
    write_recording(&clean, &truth).unwrap();
    let (truth, _) = read_recording(&clean, None).unwrap();
    let mut folded = truth.clone();
    let zenith = Vector3::new(0.4, 0.0, -1.0);
    let n = fold_frames(&mut folded, &zenith);
    assert!(n > 100, "{n} samples folded");
    let folded_path = dir.path().join("folded.csv");
    write_recording(&folded_path, &folded).unwrap();
    let out = dir.path().join("repaired.csv");
    let report = import_file(
        &folded_path,
        &ImportSource::Phalanx,
        &out,
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(report.mirrored(), n as u64, "{report}");
    assert_eq!(
        report
            .stations
            .values()
            .map(|s| s.mirror.dropped)
            .sum::<u64>(),
        0
    );
    let (got, _) = read_recording(&out, None).unwrap();
    assert_eq!(got.len(), truth.len());
    let mut flagged = 0;
    for (a, b) in truth.iter().zip(&got) {
        for (sa, sb) in a.samples.iter().zip(&b.samples) {
            assert_eq!(sa.pose.translation, sb.pose.translation, "restored exactly");
            let was_folded = sa.pose.translation.dot(&zenith) < 0.0;
            assert_eq!(sb.flag == Some('m'), was_folded);
            flagged += usize::from(was_folded);
        }
    }
    assert_eq!(flagged, n);
    // Untouched: 0 false repairs, the same bytes.
    let again = dir.path().join("again.csv");
    let report = import_file(
        &clean,
        &ImportSource::Phalanx,
        &again,
        &ImportOptions::default(),
    )
    .unwrap();
    assert_eq!(report.mirrored(), 0);
    assert_eq!(
        std::fs::read(&clean).unwrap(),
        std::fs::read(&again).unwrap()
    );
}

fn real(name: &str) -> PathBuf {
    phalanx_testkit::data("real").join(name)
}

fn real_layout(name: &str) -> ImportSource {
    let path = real(&format!("{name}.layout.json"));
    ImportSource::Layout(phalanx_session::import::read_layout(&path).unwrap())
}

/// The real recordings: three without a hemisphere crossing (0 repairs), one with two
/// (receiver 2 on the boundary): one mirrored stretch, after which its path is
/// continuous (it jumped 1.6 m).
#[test]
fn real_recordings_import_and_only_the_crossing_is_repaired() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "liberty-two-receivers-rotation",
        "liberty-two-receivers-rotation-2",
        "liberty-two-receivers-rotation-3",
    ] {
        let out = dir.path().join(format!("{name}.csv"));
        let report = import_file(
            &real(&format!("{name}.csv")),
            &real_layout(name),
            &out,
            &ImportOptions::default(),
        )
        .unwrap();
        assert_eq!(report.mirrored(), 0, "{report}");
        assert_eq!(
            report
                .stations
                .values()
                .map(|s| s.mirror.dropped)
                .sum::<u64>(),
            0
        );
        assert!(report.repeats() > report.records / 2, "{report}");
        assert!(report.intervals.gaps() > 10, "bursts: {report}");
    }
    let name = "liberty-two-receivers-hemisphere";
    let out = dir.path().join("hemisphere.csv");
    let report = import_file(
        &real(&format!("{name}.csv")),
        &real_layout(name),
        &out,
        &ImportOptions::default(),
    )
    .unwrap();
    let m = report.stations[&2].mirror;
    assert_eq!(m.stretches, 1, "{report}");
    assert!(m.restored > 600 && m.dropped < 40, "{report}");
    assert_eq!(report.stations[&1].mirror.restored, 0);
    let (frames, _) = read_recording(&out, None).unwrap();
    let path: Vec<Vector3> = frames
        .iter()
        .filter_map(|f| f.pose(2).map(|p| p.translation))
        .collect();
    let worst = path
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .fold(0.0, f64::max);
    assert!(worst < 10.0, "largest step {worst} mm after the repair");
}

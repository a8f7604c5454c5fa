//! `phalanx pivot` (FORMATS.md, pivot.json): against scikit-surgery's published pivot
//! answer on its own recorded data (read as `--format matrix-blocks`, `tests/data/
//! README.md`), and against the simulated truth of a stylus with outliers in a
//! recording CSV.
#![allow(clippy::unwrap_used, clippy::missing_panics_doc)]

use phalanx_core::math::{Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::Frame;
use phalanx_testkit::noise::Noise;
use std::path::Path;
use std::process::Command;

const PHALANX: &str = env!("CARGO_BIN_EXE_phalanx");

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn vec3(v: &serde_json::Value) -> Vector3 {
    Vector3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

fn pivot(args: &[&str], out: &Path) -> serde_json::Value {
    let o = Command::new(PHALANX)
        .arg("pivot")
        .args(args)
        .arg("--json")
        .arg(out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(stdout.lines().count(), 1, "one line: {stdout}");
    assert!(stdout.starts_with("pivot station "), "{stdout}");
    json(out)
}

#[test]
fn scikit_surgerys_pivot_data_give_its_published_answer() {
    let data =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/sksurgery_pivot_calibration.txt");
    let data = data.to_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pivot.json");
    let read = [
        data,
        "--station",
        "1",
        "--format",
        "matrix-blocks",
        "--rate",
        "20",
        "--units",
        "mm",
    ];
    // Their answer is least squares over every frame (scikit-surgerycore
    // tests/algorithms/test_pivot.py), to its 3 decimals: within half a unit of the
    // last one, and the recording's own 6 decimals.
    let mut all = read.to_vec();
    all.push("--keep-outliers");
    let j = pivot(&all, &out);
    assert_eq!(j["format"], "phalanx-pivot/1");
    assert_eq!(j["frames_rejected"], 0, "{j}");
    assert_eq!(j["frames_used"], 1151);
    let tip = vec3(&j["tip_in_sensor_mm"]);
    let pivot_mm = vec3(&j["pivot_mm"]);
    let published_tip = Vector3::new(-14.476, 395.143, -7.558);
    let published_pivot = Vector3::new(-805.285, -85.448, -2112.066);
    for k in 0..3 {
        assert!(
            (tip[k] - published_tip[k]).abs() <= 5e-4 + 1e-6,
            "tip {tip:?}"
        );
        assert!(
            (pivot_mm[k] - published_pivot[k]).abs() <= 5e-4 + 1e-6,
            "pivot {pivot_mm:?}"
        );
    }
    // Their residual is the RMS over the 3N coordinates; ours over the N distances.
    let rms = j["rms_mm"].as_f64().unwrap() / 3f64.sqrt();
    assert!((rms - 1.838).abs() <= 5e-4 + 1e-6, "{rms}");
    // The method's own fit (the default) rejects the frames beyond three RMS and
    // solves again: a smaller residual, the tip within a millimetre of theirs.
    let j = pivot(&read, &out);
    let rejected = j["frames_rejected"].as_u64().unwrap();
    assert!(rejected > 0 && rejected < 1151 / 20, "{j}");
    assert!(j["rms_mm"].as_f64().unwrap() < rms * 3f64.sqrt());
    assert!(
        (vec3(&j["tip_in_sensor_mm"]) - published_tip).norm() < 1.0,
        "{j}"
    );
}

#[test]
fn a_simulated_stylus_with_outliers_gives_its_true_tip() {
    // The true tip in the receiver's frame and the pivot point, mm.
    let q = Vector3::new(2.0, -3.0, -140.0);
    let p = Vector3::new(250.0, 30.0, -20.0);
    let mut noise = Noise::new(7);
    // Uniform noise of ±0.35 mm a coordinate: SD 0.35/√3 = 0.2 mm.
    let a = 0.35;
    let n = 400u64;
    let mut frames = Vec::new();
    let mut truth = Vec::new();
    for i in 0..n {
        let phase = i as f64 * 0.07;
        let tilt = 0.6 * (0.3 + 0.7 * (0.5 + 0.5 * (0.13 * i as f64).sin()));
        let r = Rotation3::new(Vector3::new(
            tilt * phase.cos(),
            tilt * phase.sin(),
            0.4 * phase,
        ));
        let mut t = p - r * q + noise.vec(a);
        // Eight frames knocked 15 mm off (the stylus slipped): outliers.
        if i % 50 == 17 {
            t += Vector3::new(15.0, 0.0, 0.0);
        }
        let pose = Pose::new(r, t);
        truth.push(pose);
        let mut f = Frame::new(i, i as f64 / 240.0);
        f.insert(3, pose, None);
        frames.push(f);
    }
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("stylus_pivot.csv");
    phalanx_session::write_recording(&rec, &frames).unwrap();
    let out = dir.path().join("pivot.json");
    let o = Command::new(PHALANX)
        .arg("pivot")
        .arg(&rec)
        .args(["--station", "3", "--json"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = json(&out);
    assert_eq!(j["frames_rejected"], 8, "{j}");
    // The least-squares tip's SD is about σ / (√N · sin(swing)) = 0.2 / (20 · 0.5) =
    // 0.02 mm (tip and pivot alike); 0.15 mm is more than seven of them.
    let tip = vec3(&j["tip_in_sensor_mm"]);
    let pivot = vec3(&j["pivot_mm"]);
    assert!((tip - q).norm() < 0.15, "tip {tip:?}");
    assert!((pivot - p).norm() < 0.15, "pivot {pivot:?}");
    // RMS of the 3-D residual of the kept frames: σ√3 = 0.35 mm, less the six fitted
    // parameters' share; within 20 % for 392 frames.
    let rms = j["rms_mm"].as_f64().unwrap();
    assert!((rms - 0.35).abs() < 0.07, "{rms}");
    // Pratt's sphere fit, a cross-check over every frame (the outliers too).
    assert!(j["sphere"]["radius_mm"].as_f64().unwrap() > 0.0, "{j}");
    // A station with no samples is one line naming it.
    let o = Command::new(PHALANX)
        .arg("pivot")
        .arg(&rec)
        .args(["--station", "4"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("station 4 has no samples"), "{stderr}");
}

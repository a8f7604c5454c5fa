//! `phalanx angles`, `export` and `batch` on the repository's sessions and on a
//! simulated one, the exports read back by ezc3d and OpenSim (`.ci/python-env`).
// Test helpers outside #[test] fns: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

mod support;

use phalanx_testkit::copy_dir;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use support::{data, phalanx, python, run_ok, s};

fn read_back(python: &Path, kind: &str, file: &Path) -> serde_json::Value {
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../crates/export/tests/python/read_back.py");
    let out = Command::new(python)
        .arg(script)
        .arg(kind)
        .arg(file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{kind}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `frame → [mp, pip, dip, tip]` of a joints.csv.
fn joints(path: &Path) -> BTreeMap<u64, [Option<[f64; 3]>; 4]> {
    let mut out: BTreeMap<u64, [Option<[f64; 3]>; 4]> = BTreeMap::new();
    for j in phalanx_session::read_joints(path).unwrap() {
        let k = ["mp", "pip", "dip", "tip"]
            .iter()
            .position(|n| *n == j.joint.name())
            .unwrap();
        out.entry(j.frame).or_default()[k] = Some([j.position.x, j.position.y, j.position.z]);
    }
    out
}

/// The points an export reader returned, against the joints (on the grid of every
/// `step`-th frame from the first), to `tolerance_mm`.
fn same_points(
    got: &serde_json::Value,
    joints: &BTreeMap<u64, [Option<[f64; 3]>; 4]>,
    step: u64,
    tolerance_mm: f64,
) -> usize {
    let first = *joints.keys().next().unwrap();
    let mut missing = 0;
    for (k, row) in got.as_array().unwrap().iter().enumerate() {
        let frame = first + k as u64 * step;
        let want = joints.get(&frame).copied().unwrap_or_default();
        for (j, g) in row.as_array().unwrap().iter().enumerate() {
            match want[j] {
                None => {
                    assert!(
                        g.is_null(),
                        "frame {frame} point {j}: {g} for a missing point"
                    );
                    missing += 1;
                }
                Some(p) => {
                    let g: Vec<f64> = g
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_f64().unwrap())
                        .collect();
                    for i in 0..3 {
                        assert!(
                            (g[i] - p[i]).abs() < tolerance_mm,
                            "frame {frame} point {j}: {g:?} vs {p:?}"
                        );
                    }
                }
            }
        }
    }
    missing
}

#[test]
fn data_b_angles_and_exports_are_read_back_by_ezc3d_and_opensim() {
    let dir = tempfile::tempdir().unwrap();
    let t = |n: &str| dir.path().join(n);
    let model = t("model.json");
    run_ok(&["model", "build", s(&data("B")), "-o", s(&model)]);
    let grasp = data("B").join("grasp.csv");
    let trial = data("B").join("trials/two_receiver.csv");
    run_ok(&[
        "fk",
        "--model",
        s(&model),
        s(&grasp),
        "-o",
        s(&t("grasp.joints.csv")),
    ]);
    run_ok(&[
        "ik",
        "--model",
        s(&model),
        s(&trial),
        "-o",
        s(&t("trial.joints.csv")),
    ]);
    run_ok(&[
        "angles",
        "--model",
        s(&model),
        s(&grasp),
        "-o",
        s(&t("grasp.angles.csv")),
    ]);
    let out = run_ok(&[
        "angles",
        "--model",
        s(&model),
        s(&trial),
        "-o",
        s(&t("trial.angles.csv")),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("angles (ik)"));

    // angles.csv: fk fills every field; ik leaves the hinges' abduction and rotation empty.
    let fk_rows = phalanx_export::angles_csv::read_angles(&t("grasp.angles.csv")).unwrap();
    let ik_rows = phalanx_export::angles_csv::read_angles(&t("trial.angles.csv")).unwrap();
    assert!(
        fk_rows
            .iter()
            .all(|r| r.angles_deg.iter().all(Option::is_some))
    );
    for r in &ik_rows {
        let hinge = r.joint.name() != "mp";
        assert_eq!(r.angles_deg[1].is_none(), hinge, "{r:?}");
        assert_eq!(r.angles_deg[2].is_none(), hinge, "{r:?}");
        assert!(r.angles_deg[0].is_some());
    }
    // B over-extends at the open end of each grasp (data/README.md).
    let pip_min = fk_rows
        .iter()
        .filter(|r| r.joint.name() == "pip")
        .filter_map(|r| r.angles_deg[0])
        .fold(f64::INFINITY, f64::min);
    assert!(pip_min < -2.0, "PIP from {pip_min}°");
    let text = std::fs::read_to_string(t("trial.angles.csv")).unwrap();
    assert!(text.lines().nth(2).unwrap().ends_with(",,"), "{text:.200}");

    for name in ["grasp", "trial"] {
        let joints_csv = t(&format!("{name}.joints.csv"));
        run_ok(&[
            "export",
            s(&joints_csv),
            "--to",
            "c3d",
            "-o",
            s(&t(&format!("{name}.c3d"))),
        ]);
        run_ok(&[
            "export",
            s(&joints_csv),
            "--to",
            "trc",
            "-o",
            s(&t(&format!("{name}.trc"))),
        ]);
        run_ok(&[
            "export",
            s(&t(&format!("{name}.angles.csv"))),
            "--to",
            "mot",
            "-o",
            s(&t(&format!("{name}.mot"))),
        ]);
    }
    // The wrong input for a format is refused, naming what it takes.
    let wrong = phalanx()
        .args([
            "export",
            s(&t("grasp.angles.csv")),
            "--to",
            "c3d",
            "-o",
            s(&t("x.c3d")),
        ])
        .output()
        .unwrap();
    assert!(!wrong.status.success());
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("goes to --to mot"));
    assert!(!t("x.c3d").exists());

    let Some(python) = python() else { return };
    for name in ["grasp", "trial"] {
        let j = joints(&t(&format!("{name}.joints.csv")));
        let c3d = read_back(&python, "c3d", &t(&format!("{name}.c3d")));
        assert_eq!(
            c3d["labels"],
            serde_json::json!(["mp", "pip", "dip", "tip"])
        );
        assert_eq!(c3d["units"], "mm");
        // data/B keeps every 8th frame of 240 Hz.
        assert_eq!(c3d["rate"], 30.0);
        same_points(&c3d["points"], &j, 8, 1e-3);
        let trc = read_back(&python, "trc", &t(&format!("{name}.trc")));
        assert_eq!(trc["rate"], 30.0);
        same_points(&trc["points"], &j, 8, 1e-6);
        let rows =
            phalanx_export::angles_csv::read_angles(&t(&format!("{name}.angles.csv"))).unwrap();
        let mot = read_back(&python, "mot", &t(&format!("{name}.mot")));
        let values = mot["values"].as_array().unwrap();
        for r in &rows {
            let frame = rows
                .iter()
                .map(|x| x.frame)
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .position(|f| f == r.frame)
                .unwrap();
            let j = ["mp", "pip", "dip"]
                .iter()
                .position(|n| *n == r.joint.name())
                .unwrap();
            for (i, want) in r.angles_deg.iter().enumerate() {
                let g = &values[frame][3 * j + i];
                match want {
                    None => assert!(g.is_null()),
                    Some(w) => assert!((g.as_f64().unwrap() - w).abs() < 1e-6),
                }
            }
        }
    }
    // fk angles of a grasp with every receiver are complete: the legacy Storage reads them.
    let storage = read_back(&python, "storage", &t("grasp.mot"));
    assert_eq!(
        storage["values"].as_array().unwrap().len(),
        fk_rows.len() / 3
    );
}

#[test]
fn a_simulated_left_hand_with_dropouts_exports_its_gaps_as_no_data() {
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("left");
    run_ok(&[
        "simulate",
        "--subject",
        "C",
        "--seed",
        "3",
        "--out",
        s(&session),
        "--hand",
        "left",
        "--dropouts",
        "0.01",
        "--keep-every",
        "4",
        "--hyperextension",
    ]);
    let model = dir.path().join("model.json");
    run_ok(&["model", "build", s(&session), "-o", s(&model)]);
    let joints_csv = dir.path().join("grasp.joints.csv");
    run_ok(&[
        "fk",
        "--model",
        s(&model),
        s(&session.join("grasp.csv")),
        "-o",
        s(&joints_csv),
    ]);
    run_ok(&[
        "angles",
        "--model",
        s(&model),
        s(&session.join("grasp.csv")),
        "-o",
        s(&dir.path().join("a.csv")),
    ]);
    let c3d = dir.path().join("grasp.c3d");
    let out = run_ok(&["export", s(&joints_csv), "--to", "c3d", "-o", s(&c3d)]);
    let line = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(line.contains("at 60.000 Hz"), "{line}");
    let trc = dir.path().join("grasp.trc");
    run_ok(&["export", s(&joints_csv), "--to", "trc", "-o", s(&trc)]);
    let Some(python) = python() else { return };
    let j = joints(&joints_csv);
    let missing = same_points(&read_back(&python, "c3d", &c3d)["points"], &j, 4, 1e-3);
    // A station row lost 1% of the time: fk places a joint from either of its two
    // receivers, so only the tip (the distal receiver alone) goes missing.
    assert!(missing > 0, "no gap exported");
    let residuals = read_back(&python, "c3d", &c3d)["residuals"].clone();
    let negative = residuals
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap().clone())
        .filter(|v| v.as_f64().unwrap() < 0.0)
        .count();
    assert_eq!(negative, missing);
    assert_eq!(
        same_points(&read_back(&python, "trc", &trc)["points"], &j, 4, 1e-6),
        missing
    );
}

#[test]
fn angles_refuses_a_joints_csv_saying_why() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.json");
    run_ok(&["model", "build", s(&data("A")), "-o", s(&model)]);
    let joints = data("A").join("truth/grasp.joints.csv");
    let out = phalanx()
        .args([
            "angles",
            "--model",
            s(&model),
            s(&joints),
            "-o",
            s(&dir.path().join("a.csv")),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("grasp.joints.csv:1: field joint")
            && err.contains("flexion from hyperextension"),
        "{err}"
    );
    assert!(!dir.path().join("a.csv").exists());
    let help = run_ok(&["angles", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    for needle in [
        "Wu et al. 2005",
        "towards the thumb",
        "pronation",
        "Z-X-Y",
        "left empty",
    ] {
        assert!(help.contains(needle), "help lacks {needle:?}");
    }
}

#[test]
fn batch_does_every_session_and_lists_the_one_that_failed() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("sessions");
    copy_dir(&data("A"), &root.join("lab1/A"));
    copy_dir(&data("D"), &root.join("lab2/D"));
    // A session whose grasp recording breaks on line 10.
    copy_dir(&data("E"), &root.join("lab2/broken"));
    let grasp = root.join("lab2/broken/grasp.csv");
    let text = std::fs::read_to_string(&grasp).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[9] = lines[9].replacen(',', ",x", 3);
    std::fs::write(&grasp, lines.join("\n")).unwrap();
    let out_dir = dir.path().join("out");
    let out = phalanx()
        .args(["batch", s(&root), "-o", s(&out_dir), "--jobs", "2"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    let failed: Vec<&str> = err.lines().filter(|l| l.starts_with("FAILED")).collect();
    assert_eq!(failed.len(), 1, "{err}");
    assert!(
        failed[0].starts_with("FAILED lab2/broken: ") && failed[0].contains("grasp.csv:10"),
        "{}",
        failed[0]
    );
    assert!(err.contains("1 of 3 sessions failed"));
    let summary = std::fs::read_to_string(out_dir.join("summary.csv")).unwrap();
    let rows: Vec<&str> = summary.lines().collect();
    assert_eq!(rows.len(), 4, "{summary}");
    assert!(rows[1].starts_with("lab1/A,A,right,ok,38."), "{}", rows[1]);
    assert!(rows[2].starts_with("lab2/D,D,right,ok,"), "{}", rows[2]);
    assert!(
        rows[3].starts_with("lab2/broken,E,right,failed,"),
        "{}",
        rows[3]
    );
    for f in [
        "model.json",
        "evaluate.txt",
        "grasp.angles.csv",
        "grasp.c3d",
        "grasp.trc",
        "grasp.mot",
        "trials/two_receiver.mot",
        "trials/targets.c3d",
    ] {
        assert!(out_dir.join("lab1/A").join(f).is_file(), "{f}");
    }
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("FAILED") && stdout.contains("lab1/A"),
        "{stdout}"
    );
}

/// A hand's joints.csv (a simulated hand's `truth/six_receiver.joints.csv`, names
/// `DIGIT.JOINT`) exports to C3D and TRC under its own names, every point of every
/// frame as the file holds it (ezc3d: 32-bit floats, 1e-3 mm; TRC: six decimals,
/// 1e-6 mm); a hand's angles.csv to MOT. A single digit's export is unchanged (the
/// tests above).
#[test]
fn a_hands_joints_export_to_c3d_and_trc_with_digit_joint_labels() {
    let dir = tempfile::tempdir().unwrap();
    let hand = dir.path().join("hand");
    run_ok(&[
        "simulate",
        "--subject",
        "H",
        "--seed",
        "2",
        "--rate",
        "60",
        "--digits",
        "index,middle",
        "--created",
        "2026-12-20T10:00:00Z",
        "--out",
        s(&hand),
    ]);
    let input = hand.join("truth/six_receiver.joints.csv");
    let rows = phalanx_session::hand::read_hand_joints(&input).unwrap();
    let labels = [
        "index.mp",
        "index.pip",
        "index.dip",
        "index.tip",
        "middle.mp",
        "middle.pip",
        "middle.dip",
        "middle.tip",
    ];
    let (c3d, trc) = (dir.path().join("hand.c3d"), dir.path().join("hand.trc"));
    let out = run_ok(&["export", s(&input), "--to", "c3d", "-o", s(&c3d)]);
    let line = String::from_utf8_lossy(&out.stderr);
    let frames = rows.len() / 8;
    assert!(
        line.contains(&format!(
            "{frames} frames of 8 points at 60.000 Hz (0 missing"
        )),
        "{line}"
    );
    run_ok(&["export", s(&input), "--to", "trc", "-o", s(&trc)]);
    let text = std::fs::read_to_string(&trc).unwrap();
    assert!(
        text.lines()
            .nth(3)
            .unwrap()
            .contains("index.mp\t\t\tindex.pip")
    );
    let Some(python) = python() else { return };
    for (kind, file, tol) in [("c3d", &c3d, 1e-3), ("trc", &trc, 1e-6)] {
        let got = read_back(&python, kind, file);
        assert_eq!(got["labels"], serde_json::json!(labels), "{kind}");
        let points = got["points"].as_array().unwrap();
        assert_eq!(points.len(), frames, "{kind}");
        for (i, r) in rows.iter().enumerate() {
            let (k, j) = (i / 8, i % 8);
            assert_eq!(r.name(), labels[j]);
            let p = points[k][j].as_array().unwrap();
            for (a, b) in p.iter().zip([r.position.x, r.position.y, r.position.z]) {
                assert!((a.as_f64().unwrap() - b).abs() < tol, "{kind} {k} {j}");
            }
        }
    }
}

/// A hand's angles.csv refused for C3D like a single digit's, and a joint name that is
/// neither `DIGIT.JOINT` nor known is one line naming the file, line and field.
#[test]
fn a_hands_angles_csv_with_a_bad_joint_says_where() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("angles.csv");
    std::fs::write(
        &csv,
        "frame,t_s,joint,flexion_deg,abduction_deg,rotation_deg\n1,0.0,index.mp,1,2,3\n1,0.0,index.knuckle,1,,\n",
    )
    .unwrap();
    let out = phalanx()
        .args(["export", s(&csv), "--to", "mot", "-o"])
        .arg(dir.path().join("a.mot"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("angles.csv:3") && err.contains("index.knuckle"),
        "{err}"
    );
    assert!(!dir.path().join("a.mot").exists());
}

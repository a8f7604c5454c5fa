//! The issue-11 commands through the binary: `fk` / `ik` refusing results that cannot
//! be right (exit 3, nothing written) and never refusing a right model; `import` of the
//! real recording with one command line and `joint` on it; the simulator crossing the
//! hemisphere and `repair-hemisphere` restoring it.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn phalanx(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_phalanx"))
        .args(args)
        .output()
        .expect("cannot run phalanx")
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// Simulates and builds a model; returns the session folder and model.json.
fn session(dir: &Path, subject: &str, seed: u64, hand: &str) -> (PathBuf, PathBuf) {
    let folder = dir.join(format!("{subject}-{seed}-{hand}"));
    let seed_text = seed.to_string();
    ok(&phalanx(&[
        "simulate",
        "--subject",
        subject,
        "--seed",
        &seed_text,
        "--hand",
        hand,
        "--keep-every",
        "8",
        "--created",
        "2026-12-13T10:00:00Z",
        "--out",
        p(&folder),
    ]));
    let model = dir.join(format!("{subject}-{seed}-{hand}.model.json"));
    ok(&phalanx(&["model", "build", p(&folder), "-o", p(&model)]));
    (folder, model)
}

/// Runs fk on the grasp and ik on the two-receiver trial; returns their exit codes and
/// whether each wrote its output.
fn fk_ik(dir: &Path, model: &Path, grasp: &Path, trial: &Path) -> [(i32, bool, String); 2] {
    let run = |cmd: &str, rec: &Path| {
        let out = dir.join(format!("{cmd}.joints.csv"));
        let _ = std::fs::remove_file(&out);
        let o = phalanx(&[cmd, "--model", p(model), p(rec), "-o", p(&out)]);
        (
            o.status.code().unwrap_or(-1),
            out.exists(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    [run("fk", grasp), run("ik", trial)]
}

fn assert_refused(what: &str, results: &[(i32, bool, String); 2]) {
    for (cmd, (code, wrote, stderr)) in ["fk", "ik"].iter().zip(results) {
        assert_eq!(*code, 3, "{what} {cmd}: {stderr}");
        assert!(!wrote, "{what} {cmd} wrote its output");
        assert_eq!(
            stderr.lines().count(),
            1,
            "{what} {cmd}: one line: {stderr}"
        );
        assert!(
            stderr.contains("median of") || stderr.contains("no frame"),
            "{what} {cmd}: the figure: {stderr}"
        );
        assert!(stderr.contains("likely"), "{what} {cmd}: causes: {stderr}");
    }
}

/// Positions scaled by `1/k`: the recording as if written in another unit.
fn rescaled(from: &Path, to: &Path, k: f64) {
    let (mut frames, _) = phalanx_session::read_recording(from, None).unwrap();
    for f in &mut frames {
        for s in &mut f.samples {
            s.pose.translation /= k;
        }
    }
    phalanx_session::write_recording(to, &frames).unwrap();
}

/// The model with two stations swapped.
fn swapped(model: &Path, to: &Path, a: &str, b: &str) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model).unwrap()).unwrap();
    let st = v["stations"].as_object_mut().unwrap();
    let (x, y) = (st[a].clone(), st[b].clone());
    st.insert(a.into(), y);
    st.insert(b.into(), x);
    std::fs::write(to, serde_json::to_string(&v).unwrap()).unwrap();
}

#[test]
fn a_right_model_is_never_refused_and_a_wrong_one_always() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut sessions = Vec::new();
    for hand in ["right", "left"] {
        for (subject, seed) in [
            ("A", 1),
            ("B", 2),
            ("C", 3),
            ("D", 4),
            ("E", 5),
            ("random", 11),
            ("random", 12),
        ] {
            sessions.push(session(d, subject, seed, hand));
        }
    }
    for (k, (folder, model)) in sessions.iter().enumerate() {
        let grasp = folder.join("grasp.csv");
        let trial = folder.join("trials/two_receiver.csv");
        let what = folder.file_name().unwrap().to_string_lossy().into_owned();
        for (cmd, (code, wrote, stderr)) in ["fk", "ik"].iter().zip(fk_ik(d, model, &grasp, &trial))
        {
            assert_eq!(code, 0, "{what} {cmd}: {stderr}");
            assert!(wrote, "{what} {cmd}");
        }
        // Another subject's model (the next one, same hand).
        let other = &sessions[if k % 7 == 6 { k - 6 } else { k + 1 }].1;
        assert_refused(
            &format!("{what} with {}", other.display()),
            &fk_ik(d, other, &grasp, &trial),
        );
        // Another station map: fk's middle and distal swapped, ik's dorsum and distal.
        let md = d.join("swapped_md.json");
        swapped(model, &md, "middle", "distal");
        let dd = d.join("swapped_dd.json");
        swapped(model, &dd, "dorsum", "distal");
        let r = fk_ik(d, &md, &grasp, &trial);
        assert_refused(
            &format!("{what} stations"),
            &[r[0].clone(), fk_ik(d, &dd, &grasp, &trial)[1].clone()],
        );
        // Another unit: the recordings as if in inches, and in centimetres.
        for (unit, k) in [("in", 25.4), ("cm", 10.0)] {
            let g = d.join(format!("grasp_{unit}.csv"));
            let t = d.join(format!("trial_{unit}.csv"));
            rescaled(&grasp, &g, k);
            rescaled(&trial, &t, k);
            assert_refused(&format!("{what} {unit}"), &fk_ik(d, model, &g, &t));
        }
        // --allow-implausible writes it anyway.
        let out = d.join("forced.csv");
        let o = phalanx(&[
            "ik",
            "--allow-implausible",
            "--model",
            p(other),
            p(&trial),
            "-o",
            p(&out),
        ]);
        assert!(o.status.success() && out.exists());
        // The thesis method is judged too (by the user-axis chain).
        let o = phalanx(&[
            "ik",
            "--method",
            "thesis",
            "--model",
            p(model),
            p(&d.join("trial_in.csv")),
            "-o",
            p(&out),
        ]);
        assert_eq!(
            o.status.code(),
            Some(3),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

#[test]
fn the_sample_sessions_in_data_pass() {
    let dir = tempfile::tempdir().unwrap();
    for s in ["A", "B", "C", "D", "E"] {
        let folder = repo(&format!("data/{s}"));
        let model = dir.path().join(format!("{s}.json"));
        ok(&phalanx(&["model", "build", p(&folder), "-o", p(&model)]));
        for (cmd, (code, _, stderr)) in ["fk", "ik"].iter().zip(fk_ik(
            dir.path(),
            &model,
            &folder.join("grasp.csv"),
            &folder.join("trials/two_receiver.csv"),
        )) {
            assert_eq!(code, 0, "data/{s} {cmd}: {stderr}");
            assert!(!stderr.contains("session.json"), "{stderr}");
        }
    }
}

#[test]
fn the_real_recording_imports_with_one_line_and_shows_one_axis_and_a_loose_centre() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rotation.csv");
    let report = ok(&phalanx(&[
        "import",
        p(&repo("data/real/liberty-two-receivers-rotation.csv")),
        "-o",
        p(&out),
    ]));
    assert!(
        report.contains("host clock") && report.contains("repeats"),
        "{report}"
    );
    assert!(report.contains("bursts"), "{report}");
    let json = dir.path().join("joint.json");
    let png = dir.path().join("joint.png");
    let table = ok(&phalanx(&[
        "joint",
        p(&out),
        "--parent",
        "1",
        "--child",
        "2",
        "--json",
        p(&json),
        "--plot",
        p(&png),
    ]));
    assert!(table.contains("verdict"), "{table}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(j["format"], "phalanx-joint/1");
    assert_eq!(j["kind"], "hinge");
    let range = j["angle_deg"]["range"].as_f64().unwrap();
    assert!((80.0..100.0).contains(&range), "range {range}");
    // A receiver turned by hand has no fixed centre (the SCoRE fit leaves 26 mm RMS,
    // data/real/README.md): whatever centre is given is uncertain by centimetres.
    let u = j["centre_uncertainty_mm"].as_f64().unwrap();
    assert!(u > 20.0, "uncertainty {u} mm");
    assert!(j["verdict"].as_str().is_some_and(|v| !v.is_empty()));
    let off = j["off_axis_rms_deg"].as_f64().unwrap();
    assert!(off < 5.0, "a few degrees off the axis: {off}");
    let head = std::fs::read(&png).unwrap();
    assert!(head.starts_with(b"\x89PNG"), "a PNG");
    // Units are stated, never guessed: without the layout's "units", --units is needed.
    let bare = dir.path().join("bare.layout.json");
    let layout =
        std::fs::read_to_string(repo("data/real/liberty-two-receivers-rotation.layout.json"))
            .unwrap()
            .replace("\"units\": \"in\",", "");
    std::fs::write(&bare, layout).unwrap();
    let o = phalanx(&[
        "import",
        p(&repo("data/real/liberty-two-receivers-rotation.csv")),
        "--layout",
        p(&bare),
        "-o",
        p(&dir.path().join("x.csv")),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("--units") && err.contains("inches"),
        "{err}"
    );
    // With --drop-repeats the new records are packed into frames: the joint is the same.
    let packed = dir.path().join("packed.csv");
    ok(&phalanx(&[
        "import",
        p(&repo("data/real/liberty-two-receivers-rotation.csv")),
        "--drop-repeats",
        "-o",
        p(&packed),
    ]));
    let table = ok(&phalanx(&[
        "joint",
        p(&packed),
        "--parent",
        "1",
        "--child",
        "2",
    ]));
    assert!(
        table.contains("hinge") && table.contains("verdict"),
        "{table}"
    );
}

#[test]
fn a_simulated_session_across_the_hemisphere_is_repaired_to_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let sim = |name: &str, extra: &[&str]| {
        let folder = dir.path().join(name);
        let mut args = vec![
            "simulate",
            "--subject",
            "C",
            "--seed",
            "3",
            "--keep-every",
            "8",
            "--created",
            "2026-12-13T10:00:00Z",
            "--out",
            p(&folder),
        ];
        args.extend_from_slice(extra);
        ok(&phalanx(&args));
        folder
    };
    let clean = sim("clean", &[]);
    let folded = sim("folded", &["--hemisphere", "0.4,0,-1"]);
    let repaired = dir.path().join("repaired.csv");
    let report = ok(&phalanx(&[
        "repair-hemisphere",
        p(&folded.join("grasp.csv")),
        "-o",
        p(&repaired),
    ]));
    assert!(report.contains("samples restored"), "{report}");
    let (truth, _) = phalanx_session::read_recording(&clean.join("grasp.csv"), None).unwrap();
    let (got, _) = phalanx_session::read_recording(&repaired, None).unwrap();
    assert_eq!(truth.len(), got.len());
    let mut restored = 0;
    for (a, b) in truth.iter().zip(&got) {
        for (sa, sb) in a.samples.iter().zip(&b.samples) {
            // Negation is exact: the restored side is the truth to the written digits.
            assert!((sa.pose.translation - sb.pose.translation).amax() < 1e-9);
            restored += usize::from(sb.flag == Some('m'));
        }
    }
    assert!(restored > 100, "{restored}");
    // No mirrors, no repairs: the same bytes back.
    let again = dir.path().join("again.csv");
    ok(&phalanx(&[
        "repair-hemisphere",
        p(&clean.join("grasp.csv")),
        "-o",
        p(&again),
    ]));
    assert_eq!(
        std::fs::read(clean.join("grasp.csv")).unwrap(),
        std::fs::read(&again).unwrap()
    );
    // The repaired grasp analyses like the clean one (segment names from session.json).
    std::fs::copy(folded.join("session.json"), dir.path().join("session.json")).unwrap();
    let table = ok(&phalanx(&[
        "joint",
        p(&repaired),
        "--parent",
        "middle",
        "--child",
        "distal",
    ]));
    assert!(
        table.contains("hinge") && table.contains("axis line, parent"),
        "{table}"
    );
}

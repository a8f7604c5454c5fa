//! `repair-hemisphere`, `joint` and `model build` on recordings whose hemisphere side is
//! ambiguous (METHODS §13): the repair warns and leaves them flagged `h`, and the
//! analyses refuse them with a clear message instead of a silent result.
//!
//! The recordings: `phalanx_testkit::hemisphere` (a simulated knee, both receivers
//! starting on the mirror side of a Liberty's default hemisphere and crossing in at
//! different times, reported as the device does: folded, each switch blended by its
//! position filter) and a simulated finger session (`phalanx simulate`) with some grasp
//! samples flagged `h` as the import flags them.

#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use phalanx_testkit::hemisphere::{ZENITH, knee_truth, liberty_report};
use std::path::Path;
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

fn text(out: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn an_ambiguous_side_is_warned_about_and_joint_refuses_it_until_the_hemisphere_is_stated() {
    let dir = tempfile::tempdir().unwrap();
    let truth = knee_truth(10.0, |t| -60.0 + 160.0 * (t / 5.0).min(1.0));
    let (reported, _) = liberty_report(&truth, &ZENITH);
    let input = dir.path().join("knee.csv");
    phalanx_session::write_recording(&input, &reported).unwrap();
    let out = dir.path().join("repaired.csv");
    let run = phalanx(&["repair-hemisphere", p(&input), "-o", p(&out)]);
    let (stdout, stderr) = text(&run);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stdout.contains("AMBIGUOUS") && stdout.contains("WARNING"),
        "{stdout}"
    );
    assert!(stderr.contains("ambiguous"), "{stderr}");
    let run = phalanx(&["joint", p(&out), "--parent", "1", "--child", "2"]);
    let (stdout, stderr) = text(&run);
    assert!(!run.status.success(), "{stdout}");
    assert!(
        stderr.contains("the input is ambiguous") && stderr.contains("station 1"),
        "{stderr}"
    );
    // Stated, the hemisphere decides, and the joint is analysed.
    let run = phalanx(&[
        "repair-hemisphere",
        p(&input),
        "-o",
        p(&out),
        "--hemisphere",
        "1,0,0",
    ]);
    let (stdout, stderr) = text(&run);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stdout.contains("side from the stated hemisphere") && !stdout.contains("AMBIGUOUS"),
        "{stdout}"
    );
    let run = phalanx(&["joint", p(&out), "--parent", "1", "--child", "2"]);
    let (stdout, stderr) = text(&run);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stdout.contains("hinge") && stdout.contains("verdict"),
        "{stdout}"
    );
    // A zero zenith is tracking, not a side.
    let run = phalanx(&[
        "repair-hemisphere",
        p(&input),
        "-o",
        p(&out),
        "--hemisphere",
        "0,0,0",
    ]);
    assert!(!run.status.success());
}

#[test]
fn model_build_refuses_a_session_with_an_ambiguous_side() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("session");
    let run = phalanx(&[
        "simulate",
        "--subject",
        "A",
        "--seed",
        "1",
        "--keep-every",
        "8",
        "--created",
        "2026-12-13T10:00:00Z",
        "--out",
        p(&folder),
    ]);
    assert!(run.status.success(), "{}", text(&run).1);
    let grasp = folder.join("grasp.csv");
    let (mut frames, _) = phalanx_session::read_recording(&grasp, None).unwrap();
    for f in frames.iter_mut().skip(100).take(50) {
        for s in &mut f.samples {
            s.flag = Some(phalanx_core::hemisphere::AMBIGUOUS_FLAG);
        }
    }
    phalanx_session::write_recording(&grasp, &frames).unwrap();
    let model = dir.path().join("model.json");
    let run = phalanx(&["model", "build", p(&folder), "-o", p(&model)]);
    let (_, stderr) = text(&run);
    assert!(!run.status.success());
    assert!(
        stderr.contains("grasp.csv") && stderr.contains("the input is ambiguous"),
        "{stderr}"
    );
    assert!(!model.exists());
}

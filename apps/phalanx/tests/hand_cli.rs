//! The command line on a hand session folder: `model build` of the whole hand, `ik`
//! of every digit from the six staying receivers against the truth, a digit without
//! its distal receiver left out of those frames, `fk` of one pass, `angles` of every
//! digit against the truth's geometry, and bad hand folders refused in one line.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[allow(unused_imports)]
mod support;

use phalanx_core::digit::Digit;
use phalanx_core::hand::HandJointSample;
use phalanx_core::math::{Point3, Rotation3, Vector3};
use phalanx_core::sample::Joint;
use phalanx_testkit::copy_dir;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use support::{files, phalanx, run_ok, s};

/// A simulated hand (`basic` errors) with these digits, its model built; returns the
/// folder and model.json.
fn hand(dir: &Path, digits: &str) -> (PathBuf, PathBuf) {
    let folder = dir.join("hand");
    run_ok(&[
        "simulate",
        "--subject",
        "Q",
        "--seed",
        "4",
        "--digits",
        digits,
        "--keep-every",
        "4",
        "--created",
        "2026-12-20T10:00:00Z",
        "--out",
        s(&folder),
    ]);
    let model = dir.join("hand.model.json");
    let out = run_ok(&["model", "build", s(&folder), "-o", s(&model)]);
    let err = String::from_utf8_lossy(&out.stderr);
    for d in digits.split(',') {
        assert!(err.contains(&format!("{d}: model of Q")), "{err}");
    }
    (folder, model)
}

/// Rows by (frame, digit, joint).
fn by_key(rows: &[HandJointSample]) -> BTreeMap<(u64, Digit, Joint), Point3> {
    rows.iter()
        .map(|r| ((r.frame, r.digit, r.joint), r.position))
        .collect()
}

/// The RMS distance per `DIGIT.JOINT` of `got` from `truth`, every row of `got`
/// having its truth.
fn rms_per_joint(got: &[HandJointSample], truth: &[HandJointSample]) -> BTreeMap<String, f64> {
    let truth = by_key(truth);
    let mut sq: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for r in got {
        let t = truth[&(r.frame, r.digit, r.joint)];
        let e = sq.entry(r.name()).or_default();
        e.0 += (r.position - t).norm_squared();
        e.1 += 1;
    }
    sq.into_iter()
        .map(|(k, (s, n))| (k, (s / n as f64).sqrt()))
        .collect()
}

fn six_receiver_truth(folder: &Path) -> Vec<HandJointSample> {
    truth_of(folder, "six_receiver", None)
}

#[test]
fn a_hand_is_built_and_tracked_from_six_receivers_within_the_noise() {
    let dir = tempfile::tempdir().unwrap();
    let (folder, model) = hand(dir.path(), "thumb,index,middle");
    let text = std::fs::read_to_string(&model).unwrap();
    assert!(text.contains("\"format\": \"phalanx-hand-model/1\""));
    let trial = folder.join("trials/six_receiver.csv");
    let joints = dir.path().join("six.joints.csv");
    run_ok(&["ik", "--model", s(&model), s(&trial), "-o", s(&joints)]);
    assert!(!phalanx_session::partial_path(&joints).exists());
    let got = phalanx_session::hand::read_hand_joints(&joints).unwrap();
    let truth = six_receiver_truth(&folder);
    // Every digit in every frame (no receiver is missing in the simulated trial).
    assert_eq!(got.len(), truth.len());
    let rms = rms_per_joint(&got, &truth);
    assert_eq!(rms.len(), 12, "{rms:?}");
    for (name, e) in &rms {
        eprintln!("{name}: {e:.3} mm RMS");
        // The basic preset's two-receiver IK puts a finger's PIP 0.32 mm from the
        // truth on average and 0.54 mm at worst over 40 single-finger sessions
        // (README's table; the MP and DIP closer, from their receivers); each finger
        // of a hand is such a finger on the same dorsum, so twice that worst bounds
        // every joint of one session (as the core's hand test). The thumb's chain has
        // one more axis to fit and HAND.md allows its joints 4 mm where a finger's
        // get 3 (the thesis preset): the finger's bound in that ratio.
        let bound = if name.starts_with("thumb.") {
            1.1 * 4.0 / 3.0
        } else {
            1.1
        };
        assert!(*e < bound, "{name}: {e} mm");
    }

    // The same recording with the index's distal receiver blanked in a third of its
    // frames: the index is absent from those frames, the middle finger everywhere.
    let (frames, _) = phalanx_session::read_recording(&trial, None).unwrap();
    let meta = phalanx_session::hand::read_hand_meta(&folder.join("session.json")).unwrap();
    let index_distal = meta.stations.distal_of(Digit::Index).unwrap();
    let n = frames.len();
    let gap = (n / 3)..(2 * n / 3);
    let gap_frames: Vec<u64> = frames[gap.clone()].iter().map(|f| f.frame).collect();
    let mut blanked = frames.clone();
    for f in &mut blanked[gap] {
        f.samples.retain(|s| s.station != index_distal);
    }
    let cut = dir.path().join("cut.csv");
    phalanx_session::write_recording(&cut, &blanked).unwrap();
    let cut_joints = dir.path().join("cut.joints.csv");
    let out = run_ok(&["ik", "--model", s(&model), s(&cut), "-o", s(&cut_joints)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "index: {} of {n} frames solved",
            n - gap_frames.len()
        )),
        "{err}"
    );
    let rows = phalanx_session::hand::read_hand_joints(&cut_joints).unwrap();
    for f in &frames {
        let digits: Vec<Digit> = rows
            .iter()
            .filter(|r| r.frame == f.frame)
            .map(|r| r.digit)
            .collect();
        let count = |digit: Digit| digits.iter().filter(|d| **d == digit).count();
        let index = count(Digit::Index);
        assert_eq!(count(Digit::Middle), 4, "frame {}", f.frame);
        assert_eq!(count(Digit::Thumb), 4, "frame {}", f.frame);
        assert_eq!(
            index,
            if gap_frames.contains(&f.frame) { 0 } else { 4 },
            "frame {}",
            f.frame
        );
    }
    // The other digits' rows do not depend on the index's receiver.
    let full = by_key(&got);
    for r in rows.iter().filter(|r| r.digit != Digit::Index) {
        assert_eq!(full[&(r.frame, r.digit, r.joint)], r.position);
    }

    // A recording in centimetres read as millimetres cannot be this hand's: exit 3 in
    // one line naming the digit, nothing written.
    let mut cm = frames.clone();
    for f in &mut cm {
        for s in &mut f.samples {
            s.pose.translation /= 10.0;
        }
    }
    let cm_path = dir.path().join("cm.csv");
    phalanx_session::write_recording(&cm_path, &cm).unwrap();
    let cm_out = dir.path().join("cm.joints.csv");
    let o = phalanx()
        .args(["ik", "--model", s(&model), s(&cm_path), "-o", s(&cm_out)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        ["thumb: ", "index: ", "middle: "]
            .iter()
            .any(|d| err.starts_with(&format!("phalanx: {d}")))
            && err.contains("likely"),
        "{err}"
    );
    assert!(!cm_out.exists() && !phalanx_session::partial_path(&cm_out).exists());

    // fk: a hand trial has no roaming receiver (an error naming ik, nothing written);
    // a pass's grasp is its digit's.
    let fk_out = dir.path().join("fk.joints.csv");
    let o = phalanx()
        .args(["fk", "--model", s(&model), s(&trial), "-o", s(&fk_out)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("use phalanx ik"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!fk_out.exists());
    // A pass recording that carries another digit's distal receiver too: the roaming
    // receivers could be either's, so fk asks which, and takes --digit.
    let (mut grasp, _) =
        phalanx_session::read_recording(&folder.join("index/grasp.csv"), None).unwrap();
    let middle_distal = meta.stations.distal_of(Digit::Middle).unwrap();
    for f in &mut grasp {
        let mut extra = *f
            .samples
            .iter()
            .find(|s| s.station == index_distal)
            .unwrap();
        extra.station = middle_distal;
        f.samples.push(extra);
        f.samples.sort_by_key(|s| s.station);
    }
    let both = dir.path().join("both.csv");
    phalanx_session::write_recording(&both, &grasp).unwrap();
    let o = phalanx()
        .args(["fk", "--model", s(&model), s(&both), "-o", s(&fk_out)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("--digit"), "{err}");
    assert!(err.contains("index, middle"), "{err}");
    assert!(!fk_out.exists());
    run_ok(&[
        "fk",
        "--model",
        s(&model),
        "--digit",
        "index",
        s(&both),
        "-o",
        s(&fk_out),
    ]);
    let rows = phalanx_session::hand::read_hand_joints(&fk_out).unwrap();
    assert!(!rows.is_empty() && rows.iter().all(|r| r.digit == Digit::Index));
    for digit in [Digit::Middle, Digit::Thumb] {
        let grasp = folder.join(digit.name()).join("grasp.csv");
        run_ok(&["fk", "--model", s(&model), s(&grasp), "-o", s(&fk_out)]);
        let rows = phalanx_session::hand::read_hand_joints(&fk_out).unwrap();
        assert!(!rows.is_empty() && rows.iter().all(|r| r.digit == digit));
    }
}

/// The angle between two bones' directions, radians.
fn between(a: &Vector3, b: &Vector3) -> f64 {
    a.normalize().dot(&b.normalize()).clamp(-1.0, 1.0).acos()
}

#[test]
fn the_hinge_angles_of_every_finger_agree_with_the_truths_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let (folder, model) = hand(dir.path(), "index,middle");
    let trial = folder.join("trials/six_receiver.csv");
    let angles = dir.path().join("six.angles.csv");
    run_ok(&["angles", "--model", s(&model), s(&trial), "-o", s(&angles)]);
    let (truth, _) = phalanx_session::hand::read_hand_truth(&folder)
        .unwrap()
        .unwrap();
    let truth_rows = by_key(&six_receiver_truth(&folder));
    let text = std::fs::read_to_string(&angles).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("frame,t_s,joint,flexion_deg,abduction_deg,rotation_deg")
    );
    let mut sq: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let (digit, joint) = phalanx_core::hand_capture::parse_joint_name(f[2]).unwrap();
        // The two-receiver IK estimates a hinge's flexion alone (FORMATS.md).
        if joint != Joint::Mp {
            assert!(f[4].is_empty() && f[5].is_empty(), "{line}");
        }
        if joint == Joint::Mp {
            continue;
        }
        let frame: u64 = f[0].parse().unwrap();
        let flexion = f[3].parse::<f64>().unwrap().to_radians();
        // A hinge turns the distal bone about its axis, fixed in the proximal bone:
        // the angle between the bones' directions (joint to joint, each fixed in its
        // segment) is that of the reference's bones with the distal one turned by
        // the flexion. The truth's reference bones and axis make it from the file's
        // flexion; the truth's joints of the frame make it directly.
        let d = truth.digits.iter().find(|t| t.digit == digit).unwrap();
        let r = &d.reference;
        let (k, axis) = match joint {
            Joint::Pip => (0, d.axes[1]),
            _ => (1, d.axes[2]),
        };
        let refs = [r.mp, r.pip, r.dip, r.tip];
        let (u0, v0) = (refs[k + 1] - refs[k], refs[k + 2] - refs[k + 1]);
        let turned = Rotation3::new(axis.normalize() * flexion) * v0;
        let from_file = between(&u0, &turned);
        let p = |j: usize| truth_rows[&(frame, digit, Joint::ALL[j])];
        let from_truth = between(&(p(k + 1) - p(k)), &(p(k + 2) - p(k + 1)));
        let e = sq.entry(f[2].to_owned()).or_default();
        e.0 += (from_file - from_truth).powi(2);
        e.1 += 1;
    }
    assert_eq!(sq.len(), 4, "{sq:?}");
    for (name, (s2, n)) in &sq {
        let rms_deg = (s2 / *n as f64).sqrt().to_degrees();
        eprintln!("{name}: flexion {rms_deg:.2}° RMS from the truth's geometry over {n} frames");
        // The IK's joints lie within 1.1 mm of the truth (the bound above); a hinge
        // angle is the angle between two bones, each turned by at most its end's
        // error over its length: 1.1 mm over the shortest bone concerned (a middle
        // or distal phalanx, ≥ 15 mm) on each side, 2 × 1.1 / 15 rad = 8.4°. The
        // bound is a worst case; the RMS is asked to stay under half of it.
        assert!(rms_deg < 4.2, "{name}: {rms_deg}°");
    }
}

/// A change that spoils a copied hand folder.
type Spoil<'a> = &'a dyn Fn(&Path);

#[test]
fn a_bad_hand_folder_is_one_line_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let (folder, _) = hand(dir.path(), "index,middle");
    let cases: [(&str, Spoil); 3] = [
        (
            "station dorsum is 9, the hand's dorsum is 1",
            &|d: &Path| {
                let p = d.join("index/session.json");
                let t = std::fs::read_to_string(&p).unwrap();
                std::fs::write(&p, t.replace("\"dorsum\": 1", "\"dorsum\": 9")).unwrap();
            },
        ),
        ("missing: the hand lists middle", &|d: &Path| {
            std::fs::remove_dir_all(d.join("middle")).unwrap();
        }),
        ("a pass from another subject", &|d: &Path| {
            let p = d.join("middle/session.json");
            let t = std::fs::read_to_string(&p).unwrap();
            std::fs::write(&p, t.replace("\"subject\": \"Q\"", "\"subject\": \"B\"")).unwrap();
        }),
    ];
    for (k, (expect, spoil)) in cases.iter().enumerate() {
        let bad = dir.path().join(format!("bad{k}"));
        copy_dir(&folder, &bad);
        spoil(&bad);
        let out = dir.path().join(format!("bad{k}.json"));
        let o = phalanx()
            .args(["model", "build", s(&bad), "-o", s(&out)])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(expect) && err.contains("pass "), "{err}");
        assert!(err.contains("session.json"), "{err}");
        assert!(!out.exists() && !phalanx_session::partial_path(&out).exists());
    }
}

#[test]
fn batch_takes_a_hand_as_one_entry_beside_an_unchanged_finger() {
    let dir = tempfile::tempdir().unwrap();
    let (folder, _) = hand(dir.path(), "thumb,index,middle");
    let (alone, both) = (dir.path().join("alone"), dir.path().join("both"));
    copy_dir(&support::data("A"), &alone.join("A"));
    copy_dir(&support::data("A"), &both.join("A"));
    copy_dir(&folder, &both.join("lab/hand"));
    let (out_alone, out_both) = (dir.path().join("out_alone"), dir.path().join("out_both"));
    run_ok(&["batch", s(&alone), "-o", s(&out_alone), "--jobs", "1"]);
    run_ok(&["batch", s(&both), "-o", s(&out_both), "--jobs", "2"]);
    // The finger's outputs and summary row, byte for byte as without the hand.
    assert_eq!(files(&out_alone.join("A")), files(&out_both.join("A")));
    let summary = std::fs::read_to_string(out_both.join("summary.csv")).unwrap();
    let alone_summary = std::fs::read_to_string(out_alone.join("summary.csv")).unwrap();
    let rows: Vec<&str> = summary.lines().collect();
    assert_eq!(rows.len(), 5, "{summary}");
    assert_eq!(rows[1], alone_summary.lines().nth(1).unwrap());
    // The hand: one row per digit, named by its pass folder, thumb first; every
    // digit tracked in both its trials.
    for (row, digit) in rows[2..].iter().zip(["thumb", "index", "middle"]) {
        assert!(
            row.starts_with(&format!("lab/hand/{digit},Q,right,ok,")),
            "{row}"
        );
        assert_eq!(row.split(',').nth(16), Some("2"), "{row}");
        // A finger's evaluation columns are its pass's; the thumb has none.
        let evaluated = (12..=14).all(|k| row.split(',').nth(k).is_some_and(|f| !f.is_empty()));
        assert_eq!(evaluated, digit != "thumb", "{row}");
    }
    let hand_out = out_both.join("lab/hand");
    let model = std::fs::read_to_string(hand_out.join("model.json")).unwrap();
    assert!(model.contains("phalanx-hand-model/1"));
    let joints =
        phalanx_session::hand::read_hand_joints(&hand_out.join("trials/six_receiver.joints.csv"))
            .unwrap();
    assert_eq!(joints.len(), six_receiver_truth(&folder).len());
    let angles = std::fs::read_to_string(hand_out.join("trials/six_receiver.angles.csv")).unwrap();
    assert!(angles.contains(",middle.dip,") && angles.contains(",thumb.cmc,"));
    for ext in ["c3d", "trc", "mot"] {
        assert!(
            hand_out.join(format!("trials/pinch.{ext}")).is_file(),
            "{ext}"
        );
    }
    assert!(!hand_out.join("index").exists());
    // The hand's evaluation, as `phalanx evaluate HAND --json` gives it.
    assert!(hand_out.join("evaluate.txt").is_file());
    let batch: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(hand_out.join("evaluate.json")).unwrap())
            .unwrap();
    let alone = run_ok(&["evaluate", s(&folder), "--json"]);
    let alone: serde_json::Value = serde_json::from_slice(&alone.stdout).unwrap();
    assert_eq!(batch["format"], "phalanx-hand-evaluation/1");
    assert!(batch["truth"].is_object(), "{batch}");
    assert_eq!(batch["truth"], alone["truth"]);
}

/// `(frame, DIGIT.JOINT) → [flexion, abduction, rotation]` of a hand's angles.csv,
/// degrees, by the exports' reader (`phalanx_export::angles_csv::read_hand_angles`).
fn read_angles(path: &Path) -> BTreeMap<(u64, String), [Option<f64>; 3]> {
    phalanx_export::angles_csv::read_hand_angles(path)
        .unwrap()
        .into_iter()
        .map(|r| ((r.frame, r.joint.to_string()), r.angles_deg))
        .collect()
}

/// A rotation by `angle` about the line through `c` along `a`, applied to `p`.
fn about(a: &Vector3, c: &Point3, angle: f64, p: &Point3) -> Point3 {
    c + Rotation3::new(a.normalize() * angle) * (p - c)
}

/// The truth of one recording: a hand trial's (`digit` `None`) or a pass's.
fn truth_of(folder: &Path, name: &str, digit: Option<Digit>) -> Vec<HandJointSample> {
    let (_, recordings) = phalanx_session::hand::read_hand_truth(folder)
        .unwrap()
        .unwrap();
    recordings
        .into_iter()
        .find(|r| r.name == name && r.digit == digit)
        .unwrap()
        .joints
}

/// The RMS, degrees, of the thumb's angles in `angles_path` (of `recording`) from the
/// truth's: the CMC's two against the two angles that carry the true MP centre about
/// the true axes (the simulator's metacarpal turns about exactly those), the MP and
/// IP hinges against the truth's bones. `hinges_only`: the file's MP and IP have
/// flexion alone (ik).
fn thumb_errors(
    folder: &Path,
    recording: &Path,
    truth_rows: &[HandJointSample],
    angles_path: &Path,
    hinges_only: bool,
) -> BTreeMap<&'static str, f64> {
    let angles = read_angles(angles_path);
    let (truth, _) = phalanx_session::hand::read_hand_truth(folder)
        .unwrap()
        .unwrap();
    let t = truth
        .digits
        .iter()
        .find(|d| d.digit == Digit::Thumb)
        .unwrap();
    let cmc = t.cmc.unwrap();
    let r = &t.reference;
    let truth_rows = by_key(truth_rows);
    // The hand's motion from the reference: the dorsum receiver against its mean
    // over the thumb pass's reference recording.
    let meta = phalanx_session::hand::read_hand_meta(&folder.join("session.json")).unwrap();
    let dorsum = meta.stations.dorsum;
    let (reference, _) =
        phalanx_session::read_recording(&folder.join("thumb/reference.csv"), None).unwrap();
    let at_ref = phalanx_core::pose::mean_pose(
        &reference
            .iter()
            .filter_map(|f| f.pose(dorsum).copied())
            .collect::<Vec<_>>(),
    )
    .unwrap();
    let (frames, _) = phalanx_session::read_recording(recording, None).unwrap();
    let (mut theta, mut misfit_max) = ([0.0f64; 2], 0.0f64);
    let mut sq: BTreeMap<&str, (f64, usize)> = BTreeMap::new();
    let mut add = |k: &'static str, e: f64| {
        let v = sq.entry(k).or_default();
        v.0 += e * e;
        v.1 += 1;
    };
    for f in &frames {
        let Some(d) = f.pose(dorsum) else { continue };
        let motion = *d * at_ref.inverse();
        let p = |j: Joint| motion.inverse_transform_point(&truth_rows[&(f.frame, Digit::Thumb, j)]);
        let (mp, ip, tip) = (p(Joint::Pip), p(Joint::Dip), p(Joint::Tip));
        // Gauss-Newton on the two angles: the MP centre turned about the abduction
        // axis (placed at the reference), then the flexion axis.
        let place = |th: [f64; 2]| {
            let inner = about(&cmc.abduction_axis, &cmc.abduction_point, th[1], &r.pip);
            about(&cmc.flexion_axis, &cmc.flexion_point, th[0], &inner)
        };
        for _ in 0..20 {
            let x = place(theta);
            let h = 1e-6;
            let j0 = (place([theta[0] + h, theta[1]]) - x) / h;
            let j1 = (place([theta[0], theta[1] + h]) - x) / h;
            let e = mp - x;
            let (a, b, c) = (j0.dot(&j0), j0.dot(&j1), j1.dot(&j1));
            let (g0, g1) = (j0.dot(&e), j1.dot(&e));
            let det = a * c - b * b;
            theta[0] += (c * g0 - b * g1) / det;
            theta[1] += (a * g1 - b * g0) / det;
        }
        misfit_max = misfit_max.max((place(theta) - mp).norm());
        let Some(got) = angles.get(&(f.frame, "thumb.cmc".to_owned())) else {
            continue;
        };
        assert!(got[2].is_none(), "the CMC has no third angle");
        add("cmc flexion", got[0].unwrap() - theta[0].to_degrees());
        add("cmc abduction", got[1].unwrap() - theta[1].to_degrees());
        // The metacarpal's turn (both CMC angles) applied to a vector fixed in it.
        let meta = |v: Vector3| {
            let r2 = Rotation3::new(cmc.abduction_axis.normalize() * theta[1]);
            Rotation3::new(cmc.flexion_axis.normalize() * theta[0]) * (r2 * v)
        };
        let hinge = |name: &str, axis: &Vector3, u0: Vector3, v0: Vector3| {
            let got = angles[&(f.frame, name.to_owned())];
            if hinges_only {
                assert!(got[1].is_none() && got[2].is_none(), "{name}: a hinge");
            }
            between(
                &u0,
                &(Rotation3::new(axis.normalize() * got[0].unwrap().to_radians()) * v0),
            )
        };
        let mp_file = hinge("thumb.mp", &t.axes[1], r.pip - r.mp, r.dip - r.pip);
        add(
            "mp",
            (mp_file - between(&meta(r.pip - r.mp), &(ip - mp))).to_degrees(),
        );
        let ip_file = hinge("thumb.ip", &t.axes[2], r.dip - r.pip, r.tip - r.dip);
        add(
            "ip",
            (ip_file - between(&(ip - mp), &(tip - ip))).to_degrees(),
        );
    }
    eprintln!("the truth's two CMC angles miss its MP centre by {misfit_max:.4} mm at most");
    // The two true axes carry the true MP exactly; what is left is the dorsum
    // receiver's white noise (0.05 mm, 0.05° per axis) at the 60-100 mm from it to
    // the thumb's MP (0.05° is 0.09 mm there), a few tenths of a mm at most.
    assert!(misfit_max < 0.5, "{misfit_max}");
    assert_eq!(sq.len(), 4, "{sq:?}");
    sq.into_iter()
        .map(|(k, (s2, n))| (k, (s2 / n as f64).sqrt()))
        .collect()
}

/// The thumb of a simulated hand, by ik from the six receivers and by fk from its
/// pass's grasp: its CMC's two angles against the truth's, its MP and IP hinges
/// against the truth's geometry.
#[test]
fn the_thumbs_angles_agree_with_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (folder, model) = hand(dir.path(), "thumb,index,middle");
    let cases = [
        (
            "ik",
            "trials/six_receiver.csv",
            truth_of(&folder, "six_receiver", None),
        ),
        (
            "fk",
            "thumb/grasp.csv",
            truth_of(&folder, "grasp", Some(Digit::Thumb)),
        ),
    ];
    for (method, rec, truth_rows) in &cases {
        let recording = folder.join(rec);
        let out = dir.path().join(format!("{method}.angles.csv"));
        run_ok(&[
            "angles",
            "--model",
            s(&model),
            "--method",
            method,
            s(&recording),
            "-o",
            s(&out),
        ]);
        let errors = thumb_errors(&folder, &recording, truth_rows, &out, *method == "ik");
        for (name, rms) in errors {
            eprintln!("thumb {name} ({method}, {rec}): {rms:.2}° RMS from the truth");
            // The thumb's joints are placed within HAND.md's 4 mm (its target for the
            // harsher thesis preset; basic is kinder). A CMC angle turns the whole
            // metacarpal: 4 mm at the MP, 46.2 mm out (the mean metacarpal, HAND.md),
            // is 5.0°. A hinge angle is between two bones, the MP and IP placed within
            // 4 mm on the shorter bone's 31.6 mm (the mean proximal phalanx): 7.2°.
            let bound = if name.starts_with("cmc") {
                (4.0f64 / 46.2).atan().to_degrees()
            } else {
                (4.0f64 / 31.6).atan().to_degrees()
            };
            assert!(rms < bound, "{method} {name}: {rms}° (bound {bound:.1}°)");
        }
    }
}

/// A hand whose thumb cannot be built (its metacarpal receiver's rows lost from the
/// thumb's recordings): `model build` writes the model of the fingers, with one
/// warning naming the thumb's pass and why; `--all-digits` refuses the hand in one
/// line and writes nothing.
#[test]
fn a_digit_that_does_not_build_is_left_out_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let (folder, _) = hand(dir.path(), "thumb,index");
    let meta = std::fs::read_to_string(folder.join("thumb/session.json")).unwrap();
    let at = meta.find("\"metacarpal\": ").unwrap() + "\"metacarpal\": ".len();
    let station: String = meta[at..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    for name in ["grasp.csv", "circumduction.csv", "opposition.csv"] {
        let path = folder.join("thumb").join(name);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut kept = String::new();
        for l in text
            .lines()
            .filter(|l| l.split(',').nth(2) != Some(station.as_str()))
        {
            kept.push_str(l);
            kept.push('\n');
        }
        std::fs::write(&path, kept).unwrap();
    }
    let model = dir.path().join("fingers.json");
    let out = run_ok(&["model", "build", s(&folder), "-o", s(&model)]);
    let err = String::from_utf8_lossy(&out.stderr);
    let warnings: Vec<&str> = err.lines().filter(|l| l.contains("left out")).collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(warnings[0].starts_with("phalanx: warning: ") && warnings[0].contains("thumb/: "));
    assert!(
        err.contains("hand model of Q (right hand): index\n"),
        "{err}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    let digits: Vec<&String> = json["digits"].as_object().unwrap().keys().collect();
    assert_eq!(digits, ["index"]);
    // `evaluate` on the same folder: the hand's figures of the digits that build.
    let out = run_ok(&["evaluate", s(&folder)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.lines()
            .any(|l| l.contains("thumb/: ") && l.contains("left out")),
        "{err}"
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("index.pip"));
    let refused = dir.path().join("refused.json");
    let o = phalanx()
        .args([
            "model",
            "build",
            s(&folder),
            "--all-digits",
            "-o",
            s(&refused),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("thumb/: "), "{err}");
    assert!(!refused.exists() && !phalanx_session::partial_path(&refused).exists());
}

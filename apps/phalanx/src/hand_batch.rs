//! `phalanx batch` on a hand folder (FORMATS.md, the command table): one entry for
//! the hand, not one per pass. Into `OUT/<hand>/`: the hand's `model.json` (every
//! digit that builds), its evaluation (`evaluate.txt`, `evaluate.json`: what
//! `phalanx evaluate HAND` prints, against the truth when there is one), and per hand
//! trial `trials/NAME.joints.csv` and `trials/NAME.angles.csv` (every digit tracked
//! from the six staying receivers) with their exports `NAME.c3d`, `NAME.trc`,
//! `NAME.mot`; one summary row per digit, its session `HAND/DIGIT` (its pass folder),
//! a finger's evaluation columns its pass's.

use crate::batch::Summary;
use crate::export::{Format, export};
use anyhow::Context as _;
use phalanx_core::hand::{HandBuildOptions, HandModel, HandTracker};
use phalanx_core::kinematics::angles::AngleMethod;
use phalanx_session::atomic::write_atomic;
use phalanx_session::{HandAnglesWriter, HandJointsWriter};
use std::path::Path;

/// The hand's rows: one per digit (a digit whose build failed says why), or one
/// failed row for the hand when its folder cannot be read.
pub fn hand_session(rel: &str, dir: &Path, out: &Path) -> Vec<Summary> {
    let mut rows = Vec::new();
    if let Err(e) = hand_steps(rel, dir, out, &mut rows) {
        let text = format!("{e:#}");
        let line = text.lines().next().unwrap_or("failed").to_owned();
        if rows.is_empty() {
            rows.push(Summary {
                session: rel.to_owned(),
                error: Some(line),
                ..Summary::default()
            });
        } else {
            // A trial failed: every digit's outputs are incomplete.
            for r in &mut rows {
                r.error.get_or_insert_with(|| line.clone());
            }
        }
    }
    rows
}

fn joined(rel: &str, name: &str) -> String {
    if rel == "." {
        name.to_owned()
    } else {
        format!("{rel}/{name}")
    }
}

fn hand_steps(rel: &str, dir: &Path, out: &Path, rows: &mut Vec<Summary>) -> anyhow::Result<()> {
    let (capture, warnings) =
        phalanx_session::hand::read_hand(dir).map_err(|e| anyhow::anyhow!("{e}"))?;
    let options = HandBuildOptions::default();
    let built = HandModel::build_passes(&capture, &options)?;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let truth = phalanx_session::hand::read_hand_truth(dir)?;
    let mut model = HandModel {
        subject: capture.meta.subject.clone(),
        hand: capture.meta.hand,
        stations: capture.meta.stations.clone(),
        digits: std::collections::BTreeMap::new(),
    };
    for (digit, built) in built {
        let mut s = Summary {
            session: joined(rel, digit.name()),
            subject: capture.meta.subject.clone(),
            hand: capture.meta.hand.to_string(),
            ..Summary::default()
        };
        if rows.is_empty() {
            s.warnings.extend(warnings.iter().map(ToString::to_string));
        }
        match built {
            Ok(m) => {
                let q = &m.chain.quality;
                let l = m.chain.lengths_mm;
                s.lengths_mm = Some([l.proximal, l.middle, l.distal]);
                s.tilt_deg = Some([
                    q.joints.mp.tilt_from_plane_normal_deg,
                    q.joints.pip.tilt_from_plane_normal_deg,
                    q.joints.dip.tilt_from_plane_normal_deg,
                ]);
                s.pivot_rms_mm = Some(q.pivot.rms_mm);
                s.cycles = Some(
                    q.joints
                        .mp
                        .cycles
                        .len()
                        .min(q.joints.pip.cycles.len())
                        .min(q.joints.dip.cycles.len()),
                );
                s.warnings
                    .extend(q.length_warnings.iter().map(ToString::to_string));
                // The second joint's centre (a finger's PIP, the thumb's MP) against
                // the truth's.
                s.truth_pip_mm = truth.as_ref().and_then(|(t, _)| {
                    let d = t.digits.iter().find(|d| d.digit == digit)?;
                    Some((m.chain.reference.pip - d.reference.pip).norm())
                });
                model.digits.insert(digit, m);
            }
            Err(e) => s.error = Some(format!("{digit}/: model build: {e}")),
        }
        rows.push(s);
    }
    if model.digits.is_empty() {
        return Ok(());
    }
    write_atomic(&out.join("model.json"), model.to_json()?.as_bytes())?;
    // The evaluation `phalanx evaluate HAND` prints, of the model just written.
    let report = crate::evaluate::hand::hand_report_of(
        dir,
        &capture,
        truth.as_ref(),
        &model,
        &options.finger,
    )
    .context("evaluate")?;
    write_atomic(&out.join("evaluate.txt"), report.to_table().as_bytes())?;
    let json = serde_json::to_string_pretty(&report.to_json()?)?;
    write_atomic(&out.join("evaluate.json"), json.as_bytes())?;
    // A finger's row takes its pass's evaluation columns, as a finger session's does.
    for (digit, pass) in &report.passes {
        let (Some(row), crate::evaluate::hand::PassReport::Done(r)) = (
            rows.iter_mut()
                .find(|r| r.session == joined(rel, digit.name())),
            pass,
        ) else {
            continue;
        };
        let e = &r.eval;
        row.centre_to_axis_mm = Some([e.centre_to_axis_mm.pip.mean, e.centre_to_axis_mm.dip.mean]);
        row.fingertip_mm = Some(e.fingertip_user_mm.mean);
    }
    let digits = model.digit_list();
    let trials_out = out.join("trials");
    for t in &capture.trials {
        std::fs::create_dir_all(&trials_out)
            .with_context(|| format!("{}: cannot create", trials_out.display()))?;
        let context = || format!("trials/{}", t.name);
        let mut tracker = HandTracker::new(&model).with_context(context)?;
        let joints_path = trials_out.join(format!("{}.joints.csv", t.name));
        let mut joints = HandJointsWriter::create(&joints_path)?;
        let mut placed = 0usize;
        let mut written: anyhow::Result<()> = Ok(());
        for f in &t.frames {
            let samples = tracker.feed(f).joint_samples();
            placed += samples.len();
            if let Err(e) = joints.write_frame(&samples) {
                written = Err(e.into());
                break;
            }
        }
        if written.is_ok() && placed == 0 {
            written = Err(anyhow::anyhow!(
                "trials/{}: no frame holds the dorsum with any digit's distal receiver",
                t.name
            ));
        }
        if let Err(e) = written {
            joints.discard();
            return Err(e);
        }
        joints.finish()?;
        let mut angles =
            HandAnglesWriter::create(&trials_out.join(format!("{}.angles.csv", t.name)))?;
        let written =
            crate::hand_angles::each_frame(&model, &digits, AngleMethod::Ik, &t.frames, |r| {
                angles.write_frame(&r).map_err(Into::into)
            });
        if let Err(e) = written {
            angles.discard();
            return Err(e.context(context()));
        }
        let angles_path = angles.finish()?;
        for (to, ext, input) in [
            (Format::C3d, "c3d", &joints_path),
            (Format::Trc, "trc", &joints_path),
            (Format::Mot, "mot", &angles_path),
        ] {
            export(
                input,
                to,
                &trials_out.join(format!("{}.{ext}", t.name)),
                None,
            )
            .with_context(|| format!("trials/{}.{ext}", t.name))?;
        }
        for r in rows.iter_mut().filter(|r| r.error.is_none()) {
            r.recordings += 1;
        }
    }
    Ok(())
}

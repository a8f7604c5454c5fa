//! `phalanx fk` and `phalanx ik` with a hand model (FORMATS.md, "joints.csv of a
//! hand"; METHODS §18): the joints of every digit, named `DIGIT.JOINT`, streamed to
//! disk under the output's `.partial` name and renamed when complete.
//!
//! - `ik` places every digit from the dorsum and that digit's distal receiver (the
//!   user-axis chain per finger, the thumb's chain from its CMC); a digit whose
//!   distal receiver is missing from a frame is left out of that frame, the others
//!   are written.
//! - `fk` places one digit from the receivers on all its segments. The two roaming
//!   receivers move from pass to pass under the same station numbers, so a recording
//!   only says whose they are through the distal receiver beside them: the digit is
//!   the one whose four receivers appear together (or `--digit`). A hand trial
//!   (`six_receiver`) carries no roaming receiver: fk there is an error pointing to ik.

use crate::fk::CannotBeRight;
use anyhow::{Context as _, bail};
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandJointSample, HandModel, HandTracker};
use phalanx_core::kinematics::fk::{fk_recording, joint_samples};
use phalanx_core::kinematics::tracker::FrameOutcome;
use phalanx_core::model::FingerModel;
use phalanx_core::plausibility::{FK_LIMIT_MM, IK_LIMIT_MM, judge_fk, judge_ik};
use phalanx_core::sample::{Frame, Segment};
use phalanx_session::HandJointsWriter;
use std::collections::BTreeMap;
use std::path::Path;

/// A `model.json` of either kind.
#[derive(Debug)]
pub enum AnyModel {
    /// A single finger's (`phalanx-model/1`): today's commands, unchanged.
    Finger(Box<FingerModel>),
    /// A hand's (`phalanx-hand-model/1`).
    Hand(Box<HandModel>),
}

/// Reads a `model.json`, a finger's or a hand's (by its `format` tag).
pub fn read_any_model(path: &Path) -> anyhow::Result<AnyModel> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    if HandModel::is_hand_json(&text) {
        let model = HandModel::from_json(&text).with_context(|| format!("{}", path.display()))?;
        Ok(AnyModel::Hand(Box::new(model)))
    } else {
        let model = FingerModel::from_json(&text).with_context(|| format!("{}", path.display()))?;
        Ok(AnyModel::Finger(Box::new(model)))
    }
}

/// Reads a recording, printing the reader's warnings.
fn read_frames(path: &Path) -> anyhow::Result<Vec<Frame>> {
    let (frames, warnings) = phalanx_session::read_recording(path, None)?;
    for w in warnings {
        eprintln!("phalanx: warning: {w}");
    }
    Ok(frames)
}

/// Writes the rows frame by frame through `writer`; on any error the partial file is
/// removed.
fn write_all(
    mut writer: HandJointsWriter,
    rows: impl Iterator<Item = Vec<HandJointSample>>,
) -> anyhow::Result<()> {
    for frame in rows {
        if let Err(e) = writer.write_frame(&frame) {
            writer.discard();
            return Err(e.into());
        }
    }
    writer.finish()?;
    Ok(())
}

/// The stations of one digit's chain as `segment station` pairs, for messages.
fn chain_stations(chain: &FingerModel, digit: Digit) -> String {
    chain
        .stations
        .iter()
        .map(|(seg, st)| {
            format!(
                "{} {st}",
                phalanx_core::hand_capture::station_name(digit, seg)
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The digit `fk` places: `asked`, or the one whose dorsum, two roaming and distal
/// receivers appear together in a frame of the recording.
pub(crate) fn fk_digit(
    model: &HandModel,
    model_path: &Path,
    recording: &Path,
    frames: &[Frame],
    asked: Option<Digit>,
) -> anyhow::Result<Digit> {
    if let Some(d) = asked {
        if model.digit(d).is_none() {
            bail!(
                "--digit {d}: {} models {}, not {d}",
                model_path.display(),
                names(&model.digit_list())
            );
        }
        return Ok(d);
    }
    let complete = |chain: &FingerModel| {
        let st: Option<Vec<_>> = [
            Segment::Dorsum,
            Segment::Proximal,
            Segment::Middle,
            Segment::Distal,
        ]
        .iter()
        .map(|&s| chain.stations.station(s))
        .collect();
        st.is_some_and(|st| {
            frames
                .iter()
                .any(|f| st.iter().all(|&s| f.pose(s).is_some()))
        })
    };
    let found: Vec<Digit> = model
        .digits
        .iter()
        .filter(|(_, m)| complete(&m.chain))
        .map(|(d, _)| *d)
        .collect();
    match found.as_slice() {
        [d] => Ok(*d),
        [] => bail!(
            "{}: no frame holds the receivers on every segment of any digit of {} ({}): fk needs them all; \
             a hand trial carries only the dorsum and distal receivers: use phalanx ik",
            recording.display(),
            model_path.display(),
            model
                .digits
                .iter()
                .map(|(d, m)| format!("{d}: {}", chain_stations(&m.chain, *d)))
                .collect::<Vec<_>>()
                .join("; ")
        ),
        several => bail!(
            "{}: the receivers of {} all appear (the roaming receivers keep their stations from pass to pass): \
             name the digit they were on with --digit",
            recording.display(),
            names(several)
        ),
    }
}

/// Digits' names, comma-separated.
pub(crate) fn names(digits: &[Digit]) -> String {
    digits
        .iter()
        .map(|d| d.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// `phalanx fk` with a hand model: one digit from the receivers on all its segments.
pub fn fk(args: &crate::fk::Args, model: &HandModel) -> anyhow::Result<()> {
    let frames = read_frames(&args.recording)?;
    let digit = fk_digit(model, &args.model, &args.recording, &frames, args.digit)?;
    let chain = model
        .digit(digit)
        .map(|m| &m.chain)
        .context("the digit's model")?;
    let fk = fk_recording(chain, &frames);
    let judged = judge_fk(&fk, FK_LIMIT_MM);
    if judged.implausible() && !args.allow_implausible {
        return Err(CannotBeRight::Digit(digit, judged).into());
    }
    let rows = joint_samples(&fk);
    let writer = HandJointsWriter::create(&args.output)?;
    write_all(
        writer,
        rows.chunk_by(|a, b| a.frame == b.frame).map(|chunk| {
            chunk
                .iter()
                .map(|s| HandJointSample::of(digit, s))
                .collect()
        }),
    )?;
    eprintln!(
        "fk: {digit}: {} frames; largest disagreement between adjacent receivers {:.3} mm (median of the worst per frame {:.3} mm)",
        fk.len(),
        judged.max_mm,
        judged.median_mm,
    );
    if judged.implausible() {
        eprintln!("phalanx: warning: written anyway (--allow-implausible): {digit}: {judged}");
    }
    Ok(())
}

/// One digit's figures over a recording.
#[derive(Default)]
struct DigitRun {
    residuals: Vec<f64>,
    first_failure: Option<(u64, String)>,
}

/// `phalanx ik` with a hand model: every digit from the dorsum and its distal receiver.
pub fn ik(args: &crate::ik::Args, model: &HandModel) -> anyhow::Result<()> {
    if args.method == crate::ik::MethodArg::Thesis {
        bail!(
            "--method thesis: {} is a hand model, tracked by each digit's user-axis chain (the thumb's from its CMC); \
             the thesis method is a single finger's",
            args.model.display()
        );
    }
    let mut tracker =
        HandTracker::new(model).with_context(|| format!("{}", args.model.display()))?;
    let frames = read_frames(&args.recording)?;
    let mapped: Vec<u8> = model.stations.named().iter().map(|(_, s)| *s).collect();
    let mut unmapped: BTreeMap<u8, usize> = BTreeMap::new();
    for f in &frames {
        for s in f.samples.iter().filter(|s| !mapped.contains(&s.station)) {
            *unmapped.entry(s.station).or_default() += 1;
        }
    }
    crate::ik::note_unmapped(
        &args.recording,
        &args.model,
        &unmapped,
        "is none of the hand's staying stations in",
        model
            .stations
            .named()
            .iter()
            .map(|(k, s)| format!("{k} {s}")),
    );
    let mut runs: BTreeMap<Digit, DigitRun> = BTreeMap::new();
    let mut writer = HandJointsWriter::create(&args.output)?;
    for frame in &frames {
        let placed = tracker.feed(frame);
        for (digit, outcome) in &placed.digits {
            let run = runs.entry(*digit).or_default();
            match outcome {
                FrameOutcome::Tracked(t) => run.residuals.push(t.quality.residual_mm),
                FrameOutcome::Failed { frame, error } => {
                    run.first_failure.get_or_insert((*frame, error.to_string()));
                }
                FrameOutcome::Skipped { .. } => {}
            }
        }
        if let Err(e) = writer.write_frame(&placed.joint_samples()) {
            writer.discard();
            return Err(e.into());
        }
    }
    let judged: Vec<(Digit, phalanx_core::plausibility::Plausibility)> = runs
        .iter()
        .filter(|(_, r)| !r.residuals.is_empty())
        .map(|(d, r)| (*d, judge_ik(&r.residuals, IK_LIMIT_MM)))
        .collect();
    if !args.allow_implausible {
        if let Some((d, j)) = judged.iter().find(|(_, j)| j.implausible()) {
            writer.discard();
            return Err(CannotBeRight::Digit(*d, *j).into());
        }
        let any = tracker
            .digits()
            .iter()
            .filter_map(|d| tracker.digit(*d))
            .any(|t| t.stats().tracked + t.stats().failed > 0);
        if !frames.is_empty() && !any {
            writer.discard();
            return Err(CannotBeRight::NoReceivers(format!(
                "no frame of {} holds the dorsum (station {}) with any digit's distal receiver of {} ({}): \
                 likely another station map",
                args.recording.display(),
                model.stations.dorsum,
                args.model.display(),
                model
                    .stations
                    .distal
                    .iter()
                    .map(|(d, s)| format!("{d}.distal {s}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
            .into());
        }
    }
    writer.finish()?;
    for digit in tracker.digits() {
        let Some(t) = tracker.digit(digit) else {
            continue;
        };
        let stats = t.stats();
        let run = runs.remove(&digit).unwrap_or_default();
        let mut residuals = run.residuals;
        residuals.sort_by(f64::total_cmp);
        let median = residuals.get(residuals.len() / 2).copied().unwrap_or(0.0);
        // The thumb's chain starts at its two-axis CMC (METHODS §18), a finger's is the
        // user-axis chain.
        let method = if digit.is_thumb() {
            "thumb chain"
        } else {
            "user-axis"
        };
        eprintln!(
            "ik ({method}): {digit}: {} of {} frames solved; skipped {} without dorsum, {} without distal; \
             {} unsolvable; {} suspect; median residual {median:.3} mm",
            stats.tracked,
            stats.frames,
            stats.missing_dorsum,
            stats.missing_distal,
            stats.failed,
            stats.suspect,
        );
        if let Some((frame, error)) = run.first_failure {
            eprintln!("phalanx: warning: {digit}: frame {frame} (first unsolvable): {error}");
        }
    }
    for (d, j) in judged.iter().filter(|(_, j)| j.implausible()) {
        eprintln!("phalanx: warning: written anyway (--allow-implausible): {d}: {j}");
    }
    Ok(())
}

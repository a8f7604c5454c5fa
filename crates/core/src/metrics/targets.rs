//! Fingertip against the evaluation target's notches (thesis 4-2-4, Figures 4.17 and 4.18).
//!
//! The thesis validates the skeletal model on a wooden target with notches 20 mm apart
//! (thesis 3-1, Figure 3.4): their positions are digitised beforehand with the stylus,
//! then the subject touches each notch with the index fingertip and holds it there
//! (3-2-2-2), and three fingertips are compared with the notch: the point fixed in the
//! distal receiver (the `tip` landmark's offset, the green boxes of Figure 4.18), the
//! user-axis model's and the orthogonal-axis model's (blue and red). Thesis: user-axis
//! 2.6 (0.9) mm against orthogonal 4.7 (1.7) mm over all targets.
//!
//! Method, step by step:
//!
//! 1. **Notches** (3-1-1, 4-1-1). Each `target_N` landmark of `landmarks.csv` is fixed in
//!    the world (the target does not move with the hand), so its position is the mean
//!    over its frames of the stylus tip in the world, `t + R q`, with the tip `q` of the
//!    stylus calibration the model was built with ([`crate::model::ModelQuality::pivot`]);
//!    the thesis averages five stylus measurements. The RMS spread of the frames about
//!    the mean is reported.
//! 2. **Holds** (3-2-2-2: the subject keeps the posture on each notch until told). No
//!    truth is used: a frame of the `targets` trial holds on a notch when the fingertip
//!    fixed in the distal receiver is within [`TargetOptions::radius_mm`] of it (the
//!    nearest notch) and is still, its speed under [`TargetOptions::still_mm_s`] both
//!    over the last and over the next [`TargetOptions::window_s`] of device time
//!    (`t_s`, so that subsampled files and dropouts are handled: the neighbour taken is
//!    the nearest frame at least that far away that carries the distal receiver, and
//!    no more than [`TargetOptions::max_neighbour_s`] away; a frame without the distal
//!    receiver is skipped, never filled in).
//! 3. **Figures** (4-2-4). Over the holding frames in which every fingertip below is
//!    defined (the same frames for all, so the comparison is paired), the distance to
//!    the notch of: the distal receiver's fingertip; the user-axis and the
//!    orthogonal-axis model fingertips from the receivers
//!    ([`crate::kinematics::fk::fk_frame`]: the middle receiver and the DIP twist about
//!    the model's axis, as in 4-2-3); and the two-receiver IK's fingertip
//!    ([`crate::kinematics::tracker::Tracker`], `user-axis` on the user model and the
//!    thesis method on the orthogonal model, as chapter 5 pairs them, fed the dorsum and
//!    distal receivers only, over the whole trial so that its continuity holds). Per
//!    notch the mean and SD over the frames; over all notches the mean and SD of the
//!    per-notch means (each target counts once, as in Figure 4.18) and the pooled
//!    frames. With the simulator's truth, the true fingertip over the same frames checks
//!    the segmentation: in a hold it sits on the notch, so what is left is the notch's
//!    own digitisation error.
//!
//! The model fingertip is 4-2-3's: the distal bone turned about the model's DIP axis
//! from the middle receiver. The two models differ there by their DIP axis alone (the
//! PIP and MP axes do not enter), and both carry the middle receiver's soft-tissue
//! artefact; where the orthogonal DIP axis is close to the true one the artefact can
//! outweigh it (simulated subject B).
//!
//! The two-receiver IK takes the fingertip, like the DIP centre, from the fingertip
//! receiver (thesis chapter 5: only the PIP is solved), so its fingertip equals the
//! distal receiver's wherever it solves the frame; its rows say so, and would show a
//! tracker that dropped or failed frames.
//!
//! Why the thresholds (defaults of [`TargetOptions`]):
//! - radius 5 mm: well under half the 20 mm notch spacing, so a fingertip within it of
//!   one notch is at least 15 mm from every other and the assignment is never
//!   ambiguous; wide enough for a real fingertip (the nail's edge, thesis 4-1-1) that
//!   rests a few millimetres off the notch its pad presses, and for the simulator's
//!   0.05 mm noise many times over;
//! - speed 5 mm/s over 0.1 s on each side: the reach is a one-second raised-cosine
//!   move of about 20 mm (peak speed ~30 mm/s); over 0.1 s the noise of the
//!   displacement is 0.05 mm·√2 per axis, 0.7 mm/s (1.2 mm/s as a 3-D norm), a fifth
//!   of the threshold; a move shows above it within ~0.1 s of its start and end (the
//!   first 0.1 s of a raised cosine covers 2.4 % of it, 0.5 mm), so at most the
//!   hundredths of a millimetre before the fingertip comes to rest slip in. Requiring
//!   stillness on both sides keeps out the frames where the fingertip arrives or leaves;
//! - neighbours at most 0.5 s away: a longer gap (a dropout of the distal receiver)
//!   says nothing about the speed in between, so that side is not used; a frame needs
//!   at least one side.

use crate::capture::{Capture, TruthRecording};
use crate::kinematics::fk::fk_frame;
use crate::kinematics::ik::IkMethod;
use crate::kinematics::tracker::{Tracker, TrackerError};
use crate::math::{Point3, Vector3};
use crate::metrics::MeanSd;
use crate::model::FingerModel;
use crate::sample::{Frame, Joint, Segment, Station};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt::Write as _;

/// The name of the trial in which the fingertip touches the notches (FORMATS.md
/// `trials/targets.csv`; the simulator's `phalanx_synth::TARGETS_TRIAL`).
pub const TARGETS_TRIAL: &str = "targets";

/// The prefix of the notch labels in `landmarks.csv` (`target_0` … `target_120`).
pub(crate) const NOTCH_PREFIX: &str = "target_";

/// The segmentation's thresholds (module docs: why these).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TargetOptions {
    /// A holding fingertip is within this distance of its notch, mm.
    pub radius_mm: f64,
    /// A holding fingertip moves slower than this on both sides, mm/s.
    pub still_mm_s: f64,
    /// The time to each neighbour the speed is taken over, s.
    pub window_s: f64,
    /// A neighbour farther than this (a dropout) leaves that side unused, s.
    pub max_neighbour_s: f64,
}

impl Default for TargetOptions {
    fn default() -> Self {
        Self {
            radius_mm: 5.0,
            still_mm_s: 5.0,
            window_s: 0.1,
            max_neighbour_s: 0.5,
        }
    }
}

/// Why the target evaluation could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TargetError {
    /// The session maps no stylus station, so the notches cannot be located.
    #[error("session.json maps no stylus station: the target notches cannot be located")]
    NoStylusStation,
    /// The model maps no distal station, so the fingertip cannot be placed.
    #[error("the model has no distal station: the fingertip cannot be placed")]
    NoDistalStation,
    /// A notch's recording has no frame with the stylus.
    #[error(
        "landmarks.csv: {label} has no frame with the stylus (station {stylus}); digitise it again"
    )]
    NotchWithoutStylus {
        /// The notch label.
        label: String,
        /// The stylus station.
        stylus: Station,
    },
    /// A threshold that is not a positive finite number.
    #[error("target option {name} = {value} must be a positive number")]
    BadOption {
        /// Which option.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A two-receiver tracker could not be set up.
    #[error("two-receiver IK ({method}): {source}")]
    Tracker {
        /// The method.
        method: IkMethod,
        /// Why.
        source: TrackerError,
    },
}

/// One value per fingertip source compared with the notches.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sources<T> {
    /// The fingertip fixed in the distal receiver (the `tip` landmark's offset).
    pub distal_receiver: T,
    /// The user-axis model fingertip from the receivers (DIP twist).
    pub user_model: T,
    /// The orthogonal-axis model fingertip from the receivers.
    pub orthogonal_model: T,
    /// The two-receiver IK's fingertip, `user-axis` on the user model.
    pub ik_user_axis: T,
    /// The two-receiver IK's fingertip, the thesis method on the orthogonal model.
    pub ik_thesis: T,
}

impl<T> Sources<T> {
    fn map<U>(&self, f: impl Fn(&T) -> U) -> Sources<U> {
        Sources {
            distal_receiver: f(&self.distal_receiver),
            user_model: f(&self.user_model),
            orthogonal_model: f(&self.orthogonal_model),
            ik_user_axis: f(&self.ik_user_axis),
            ik_thesis: f(&self.ik_thesis),
        }
    }

    fn as_array(&self) -> [&T; 5] {
        [
            &self.distal_receiver,
            &self.user_model,
            &self.orthogonal_model,
            &self.ik_user_axis,
            &self.ik_thesis,
        ]
    }
}

/// One notch: where it is, how long the fingertip held on it, and the distances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NotchFigures {
    /// The label, `target_N`.
    pub label: String,
    /// `N`, mm along the target.
    pub notch_mm: u32,
    /// The notch in the world (mean stylus tip), mm.
    pub position_mm: Point3,
    /// Stylus frames averaged.
    pub stylus_frames: usize,
    /// RMS distance of those frames' tips from the mean, mm.
    pub stylus_spread_mm: f64,
    /// Frames found holding on the notch (step 2).
    pub frames_held: usize,
    /// Of those, the frames in which every source is defined (the figures' `n`).
    pub frames_used: usize,
    /// Device time of the first and the last holding frame, s.
    pub hold_s: Option<[f64; 2]>,
    /// Distance to the notch per source, mm; `None` without a frame.
    pub distance_mm: Sources<Option<MeanSd>>,
    /// Mean error vector (fingertip − notch) per source, world, mm: Figure 4.17's
    /// distribution reduced to its centre (which way each fingertip is off).
    pub bias_mm: Sources<Option<Vector3>>,
    /// The true fingertip's distance to the notch over the same frames, when known.
    pub truth_mm: Option<MeanSd>,
}

/// One source over all notches.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OverNotches {
    /// Mean and SD of the per-notch means (`n` = notches with frames): Figure 4.18's.
    pub of_notch_means: MeanSd,
    /// Mean and SD over every frame used.
    pub pooled: MeanSd,
}

/// The thesis's 4-2-4 evaluation of one session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetEvaluation {
    /// The trial evaluated.
    pub trial: String,
    /// The thresholds used.
    pub options: TargetOptions,
    /// Frames in the trial.
    pub trial_frames: usize,
    /// Trial frames without the distal receiver (skipped).
    pub frames_without_distal: usize,
    /// Per notch, in the order of `N`.
    pub notches: Vec<NotchFigures>,
    /// Per source, over all notches.
    pub all: Sources<OverNotches>,
    /// The true fingertip over all notches, when known.
    pub truth: Option<OverNotches>,
    /// Trial frames the two-receiver IK solved, `user-axis` on the user model.
    pub ik_tracked_user_axis: usize,
    /// Trial frames the two-receiver IK solved, the thesis method on the orthogonal model.
    pub ik_tracked_thesis: usize,
}

/// The notch labels of a capture, `(N, label)`, sorted by `N`: the landmarks named
/// `target_N` with `N` a whole number.
pub(crate) fn notch_labels(capture: &Capture) -> Vec<(u32, String)> {
    let mut v: Vec<(u32, String)> = capture
        .landmarks
        .iter()
        .filter_map(|l| {
            let n = l.label.strip_prefix(NOTCH_PREFIX)?.parse::<u32>().ok()?;
            Some((n, l.label.clone()))
        })
        .collect();
    v.sort();
    v.dedup_by(|a, b| a.1 == b.1);
    v
}

/// Locates a notch (step 1): the mean world stylus tip over its frames, and the RMS
/// spread about it.
fn locate_notch(
    frames: &[Frame],
    stylus: Station,
    tip_in_stylus: &Vector3,
    correction: Option<&crate::pivot::StylusCorrection>,
) -> Option<(Point3, usize, f64)> {
    let tips: Vec<Point3> = frames
        .iter()
        .filter_map(|f| {
            let pose = f.pose(stylus)?;
            Some(correction.map_or_else(
                || pose.transform_point(&Point3::from(*tip_in_stylus)),
                |c| c.tip(pose, tip_in_stylus),
            ))
        })
        .collect();
    if tips.is_empty() {
        return None;
    }
    let mean = Point3::from(tips.iter().map(|p| p.coords).sum::<Vector3>() / tips.len() as f64);
    let ms = tips.iter().map(|p| (p - mean).norm_squared()).sum::<f64>() / tips.len() as f64;
    Some((mean, tips.len(), ms.sqrt()))
}

/// Whether each fingertip sample is still (step 2): its speed to the nearest sample at
/// least `window_s` before and after, where one is within `max_neighbour_s`, under the
/// threshold on every side available, and at least one side available.
fn still(tips: &[(f64, Point3)], o: &TargetOptions) -> Vec<bool> {
    let speed = |i: usize, j: usize| {
        let (ti, pi) = tips[i];
        let (tj, pj) = tips[j];
        let dt = (ti - tj).abs();
        (dt <= o.max_neighbour_s && dt > 0.0).then(|| (pi - pj).norm() / dt)
    };
    (0..tips.len())
        .map(|i| {
            let t = tips[i].0;
            let before = (0..i).rev().find(|&j| t - tips[j].0 >= o.window_s);
            let after = (i + 1..tips.len()).find(|&j| tips[j].0 - t >= o.window_s);
            let sides: Vec<f64> = [before, after]
                .into_iter()
                .flatten()
                .filter_map(|j| speed(i, j))
                .collect();
            !sides.is_empty() && sides.iter().all(|&v| v < o.still_mm_s)
        })
        .collect()
}

fn check_options(o: &TargetOptions) -> Result<(), TargetError> {
    for (name, value) in [
        ("radius_mm", o.radius_mm),
        ("still_mm_s", o.still_mm_s),
        ("window_s", o.window_s),
        ("max_neighbour_s", o.max_neighbour_s),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(TargetError::BadOption { name, value });
        }
    }
    Ok(())
}

/// The two-receiver IK's fingertip per frame counter, over the whole trial fed in order
/// with the dorsum and distal receivers only.
fn ik_tips(
    model: &FingerModel,
    method: IkMethod,
    frames: &[Frame],
) -> Result<(HashMap<u64, Point3>, usize), TargetError> {
    let mut tracker =
        Tracker::new(model, method).map_err(|source| TargetError::Tracker { method, source })?;
    let keep: Vec<Station> = [Segment::Dorsum, Segment::Distal]
        .into_iter()
        .filter_map(|s| model.stations.station(s))
        .collect();
    let mut tips = HashMap::new();
    for f in frames {
        let mut two = f.clone();
        two.samples.retain(|s| keep.contains(&s.station));
        if let Some(t) = tracker.feed(&two).tracked() {
            tips.insert(t.frame, t.joints().tip);
        }
    }
    Ok((tips, tracker.stats().tracked))
}

fn over(per_notch: &[Option<MeanSd>], pooled: &[f64]) -> OverNotches {
    let means: Vec<f64> = per_notch.iter().flatten().map(|m| m.mean).collect();
    OverNotches {
        of_notch_means: MeanSd::of(&means),
        pooled: MeanSd::of(pooled),
    }
}

/// The fingertip-versus-notch evaluation (thesis 4-2-4; module docs for the method).
///
/// `None` when the capture has no `targets` trial or no `target_N` landmark: the
/// session simply did not record the task. `truth` is the simulator's recordings; the
/// one named like the trial gives the true fingertip.
pub fn evaluate_targets(
    capture: &Capture,
    user: &FingerModel,
    orthogonal: &FingerModel,
    truth: Option<&[TruthRecording]>,
    options: &TargetOptions,
) -> Result<Option<TargetEvaluation>, TargetError> {
    check_options(options)?;
    let Some(trial) = capture.trial(TARGETS_TRIAL) else {
        return Ok(None);
    };
    let labels = notch_labels(capture);
    if labels.is_empty() {
        return Ok(None);
    }
    let stylus = capture
        .meta
        .stations
        .station(Segment::Stylus)
        .ok_or(TargetError::NoStylusStation)?;
    let distal = user
        .stations
        .station(Segment::Distal)
        .ok_or(TargetError::NoDistalStation)?;
    let tip_q = user.quality.pivot.tip_in_sensor_mm;
    let mut notches = Vec::new();
    for (n, label) in &labels {
        let frames = capture
            .landmark(label)
            .map_or(&[][..], |l| l.frames.as_slice());
        let correction = user.quality.stylus_correction.as_ref();
        let (position, count, spread) = locate_notch(frames, stylus, &tip_q, correction)
            .ok_or_else(|| TargetError::NotchWithoutStylus {
                label: label.clone(),
                stylus,
            })?;
        notches.push((*n, label.clone(), position, count, spread));
    }

    // Step 2: the distal receiver's fingertip, still and near a notch.
    let frames = &trial.frames;
    let with_distal: Vec<(&Frame, Point3)> = frames
        .iter()
        .filter(|f| f.pose(distal).is_some())
        .filter_map(|f| Some((f, fk_frame(user, f).tip?)))
        .collect();
    let tips: Vec<(f64, Point3)> = with_distal.iter().map(|(f, p)| (f.t_s, *p)).collect();
    let is_still = still(&tips, options);
    let mut held: Vec<Vec<&Frame>> = vec![Vec::new(); notches.len()];
    for ((f, tip), s) in with_distal.iter().zip(is_still) {
        if !s {
            continue;
        }
        let nearest = notches
            .iter()
            .enumerate()
            .map(|(k, n)| (k, (tip - n.2).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((k, d)) = nearest
            && d <= options.radius_mm
            && let Some(h) = held.get_mut(k)
        {
            h.push(*f);
        }
    }

    // Step 3.
    let (ik_user, tracked_user) = ik_tips(user, IkMethod::UserAxis, frames)?;
    let (ik_thesis, tracked_thesis) = ik_tips(orthogonal, IkMethod::Thesis, frames)?;
    let true_tips: Option<HashMap<u64, Point3>> = truth
        .and_then(|t| t.iter().find(|r| r.name == trial.name))
        .map(|r| {
            r.joints
                .iter()
                .filter(|s| s.joint == Joint::Tip)
                .map(|s| (s.frame, s.position))
                .collect()
        });
    let mut pooled: Sources<Vec<f64>> = Sources {
        distal_receiver: Vec::new(),
        user_model: Vec::new(),
        orthogonal_model: Vec::new(),
        ik_user_axis: Vec::new(),
        ik_thesis: Vec::new(),
    };
    let mut pooled_truth = Vec::new();
    let mut figures = Vec::new();
    for ((n, label, position, stylus_frames, stylus_spread_mm), frames_held) in
        notches.into_iter().zip(held)
    {
        let mut e: Sources<Vec<Vector3>> = Sources {
            distal_receiver: Vec::new(),
            user_model: Vec::new(),
            orthogonal_model: Vec::new(),
            ik_user_axis: Vec::new(),
            ik_thesis: Vec::new(),
        };
        let mut truth_d = Vec::new();
        for f in &frames_held {
            let (fu, fo) = (fk_frame(user, f), fk_frame(orthogonal, f));
            let (Some(tip), Some(mu), Some(mo), Some(iu), Some(it)) = (
                fu.tip,
                fu.model_tip,
                fo.model_tip,
                ik_user.get(&f.frame),
                ik_thesis.get(&f.frame),
            ) else {
                continue;
            };
            e.distal_receiver.push(tip - position);
            e.user_model.push(mu - position);
            e.orthogonal_model.push(mo - position);
            e.ik_user_axis.push(iu - position);
            e.ik_thesis.push(it - position);
            if let Some(t) = true_tips.as_ref().and_then(|m| m.get(&f.frame)) {
                truth_d.push((t - position).norm());
            }
        }
        let d = e.map(|v| v.iter().map(Vector3::norm).collect::<Vec<f64>>());
        let bias_mm =
            e.map(|v| (!v.is_empty()).then(|| v.iter().sum::<Vector3>() / v.len() as f64));
        let frames_used = d.distal_receiver.len();
        let stat = |v: &Vec<f64>| (!v.is_empty()).then(|| MeanSd::of(v));
        let distance_mm = d.map(stat);
        pooled.distal_receiver.extend(&d.distal_receiver);
        pooled.user_model.extend(&d.user_model);
        pooled.orthogonal_model.extend(&d.orthogonal_model);
        pooled.ik_user_axis.extend(&d.ik_user_axis);
        pooled.ik_thesis.extend(&d.ik_thesis);
        pooled_truth.extend(&truth_d);
        figures.push(NotchFigures {
            label,
            notch_mm: n,
            position_mm: position,
            stylus_frames,
            stylus_spread_mm,
            frames_held: frames_held.len(),
            frames_used,
            hold_s: frames_held
                .first()
                .zip(frames_held.last())
                .map(|(a, b)| [a.t_s, b.t_s]),
            distance_mm,
            bias_mm,
            truth_mm: true_tips.as_ref().and_then(|_| stat(&truth_d)),
        });
    }
    let per = |pick: fn(&Sources<Option<MeanSd>>) -> Option<MeanSd>| -> Vec<Option<MeanSd>> {
        figures.iter().map(|f| pick(&f.distance_mm)).collect()
    };
    let all = Sources {
        distal_receiver: over(&per(|s| s.distal_receiver), &pooled.distal_receiver),
        user_model: over(&per(|s| s.user_model), &pooled.user_model),
        orthogonal_model: over(&per(|s| s.orthogonal_model), &pooled.orthogonal_model),
        ik_user_axis: over(&per(|s| s.ik_user_axis), &pooled.ik_user_axis),
        ik_thesis: over(&per(|s| s.ik_thesis), &pooled.ik_thesis),
    };
    let truth_over = true_tips.as_ref().map(|_| {
        let per: Vec<Option<MeanSd>> = figures.iter().map(|f| f.truth_mm).collect();
        over(&per, &pooled_truth)
    });
    Ok(Some(TargetEvaluation {
        trial: trial.name.clone(),
        options: *options,
        trial_frames: frames.len(),
        frames_without_distal: frames.len() - with_distal.len(),
        notches: figures,
        all,
        truth: truth_over,
        ik_tracked_user_axis: tracked_user,
        ik_tracked_thesis: tracked_thesis,
    }))
}

fn cell(m: Option<MeanSd>) -> String {
    m.map_or_else(|| "-".to_owned(), |m| m.to_string())
}

impl TargetEvaluation {
    /// The thesis-style table (Figure 4.18 as numbers): per notch and over all notches,
    /// the mean (SD) distance of each fingertip to the notch.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let w = &mut s;
        let _ = writeln!(
            w,
            "Fingertip vs target positions (thesis 4-2-4; thesis user axis 2.6 (0.9) vs orthogonal 4.7 (1.7) mm)"
        );
        let _ = writeln!(
            w,
            "  distance to the notch AVE (STD) [mm] over the frames holding on it (within {} mm, under {} mm/s)",
            self.options.radius_mm, self.options.still_mm_s
        );
        let truth = self.truth.is_some();
        let _ = write!(
            w,
            "  {:<11}  {:>9}  {:<15}  {:<15}  {:<16}  {:<15}  {:<15}",
            "notch",
            "frames",
            "distal receiver",
            "user axis model",
            "orthogonal model",
            "IK user-axis",
            "IK thesis"
        );
        let _ = writeln!(w, "{}", if truth { "  true tip" } else { "" });
        for n in &self.notches {
            let d = &n.distance_mm;
            let _ = write!(
                w,
                "  {:<11}  {:>9}  {:<15}  {:<15}  {:<16}  {:<15}  {:<15}",
                n.label,
                format!("{}/{}", n.frames_used, n.frames_held),
                cell(d.distal_receiver),
                cell(d.user_model),
                cell(d.orthogonal_model),
                cell(d.ik_user_axis),
                cell(d.ik_thesis),
            );
            let _ = writeln!(
                w,
                "{}",
                if truth {
                    format!("  {}", cell(n.truth_mm))
                } else {
                    String::new()
                }
            );
        }
        let a = self.all.map(|o| o.of_notch_means);
        let held = self.notches.iter().filter(|n| n.frames_used > 0).count();
        let _ = write!(
            w,
            "  {:<11}  {:>9}  {:<15}  {:<15}  {:<16}  {:<15}  {:<15}",
            "all targets",
            format!("{held}/{}", self.notches.len()),
            a.distal_receiver.to_string(),
            a.user_model.to_string(),
            a.orthogonal_model.to_string(),
            a.ik_user_axis.to_string(),
            a.ik_thesis.to_string(),
        );
        let _ = writeln!(
            w,
            "{}",
            self.truth
                .map_or_else(String::new, |t| format!("  {}", t.of_notch_means))
        );
        let missing: Vec<&str> = self
            .notches
            .iter()
            .filter(|n| n.frames_used == 0)
            .map(|n| n.label.as_str())
            .collect();
        if !missing.is_empty() {
            let _ = writeln!(w, "  no holding frames on: {}", missing.join(", "));
        }
        let _ = writeln!(
            w,
            "  ({} trial frames, {} without the distal receiver; IK solved {} user-axis, {} thesis; all targets = mean (SD) of the notch means)",
            self.trial_frames,
            self.frames_without_distal,
            self.ik_tracked_user_axis,
            self.ik_tracked_thesis
        );
        s
    }

    /// The per-source figures over all notches as `[distal, user, orthogonal, IK
    /// user-axis, IK thesis]`.
    pub fn over_all(&self) -> [OverNotches; 5] {
        self.all.as_array().map(|o| *o)
    }
}

#[cfg(test)]
mod tests {
    use super::{TargetOptions, still};
    use crate::math::Point3;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const HOLD_S: f64 = 1.5;
    const MOVE_S: f64 = 1.0;
    const STEP_MM: f64 = 20.0;

    /// The simulator's task on a line: hold 1.5 s, then a one-second raised cosine of
    /// 20 mm to the next notch, five times over: the fingertip along x at `t`.
    fn x_at(t: f64) -> f64 {
        let period = HOLD_S + MOVE_S;
        let k = (t / period).floor();
        let within = t - k * period;
        let u = ((within - HOLD_S) / MOVE_S).clamp(0.0, 1.0);
        STEP_MM * (k + 0.5 - 0.5 * (std::f64::consts::PI * u).cos())
    }

    fn in_move(t: f64, margin: f64) -> bool {
        let within = t % (HOLD_S + MOVE_S);
        within > HOLD_S + margin && within < HOLD_S + MOVE_S - margin
    }

    fn in_hold(t: f64, margin: f64) -> bool {
        let within = t % (HOLD_S + MOVE_S);
        within > margin && within < HOLD_S - margin
    }

    proptest! {
        /// Whatever the rate, the subsampling and the dropouts: a sample with neighbours
        /// inside its hold is still, one in the middle of a move is not.
        #[test]
        fn holds_are_still_and_moves_are_not(
            rate_hz in 60.0f64..480.0,
            keep in 1usize..8,
            drop_p in 0.0f64..0.2,
            seed in any::<u64>(),
        ) {
            let o = TargetOptions::default();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let n = (5.0 * (HOLD_S + MOVE_S) * rate_hz) as usize;
            let tips: Vec<(f64, Point3)> = (0..n)
                .step_by(keep)
                .filter(|_| rng.random::<f64>() >= drop_p)
                .map(|i| {
                    let t = i as f64 / rate_hz;
                    (t, Point3::new(x_at(t), 0.0, 0.0))
                })
                .collect();
            let gap = tips
                .windows(2)
                .map(|w| w[1].0 - w[0].0)
                .fold(0.0f64, f64::max);
            prop_assume!(o.window_s + gap < o.max_neighbour_s);
            let flags = still(&tips, &o);
            for ((t, _), s) in tips.iter().zip(flags) {
                let has_both = tips.first().is_some_and(|f| t - f.0 >= o.window_s + gap)
                    && tips.last().is_some_and(|l| l.0 - t >= o.window_s + gap);
                if in_hold(*t, o.window_s + gap) && has_both {
                    prop_assert!(s, "t {t}: a hold sample not still");
                }
                if in_move(*t, 0.3) {
                    prop_assert!(!s, "t {t}: a moving sample still");
                }
            }
        }
    }
}

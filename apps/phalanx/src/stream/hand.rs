//! `phalanx stream --model HANDMODEL`: a hand model streams every digit placed from
//! the dorsum and its distal receiver ([`HandTracker`], METHODS §18), its segments as
//! `DIGIT.SEGMENT` devices (`phalanx_igtl::hand`); `--sim` then serves a simulated hand
//! (`phalanx_synth::hand::HandLive`) moving freely with the model's six receivers on.

use anyhow::Context as _;
use phalanx_core::digit::Digit;
use phalanx_core::hand::{HandJointSample, HandModel, HandTracker};
use phalanx_core::hand_capture::joint_name;
use phalanx_core::kinematics::segments::{SegmentFrames, segments_ik};
use phalanx_core::sample::{Frame, Segment, Station};
use phalanx_synth::hand::{Carrier, HandActivity, HandLive, HandSubject};
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The hand's live kinematics.
pub struct HandKinematics {
    model: HandModel,
    tracker: HandTracker,
}

impl HandKinematics {
    /// The tracker of every digit of the model.
    pub fn new(model: HandModel) -> anyhow::Result<Self> {
        let tracker = HandTracker::new(&model)?;
        Ok(Self { model, tracker })
    }

    /// Every digit placed in the frame: its segment frames ([`segments_ik`] on its
    /// chain) and its four points.
    pub fn frame(&mut self, frame: &Frame) -> (Vec<(Digit, SegmentFrames)>, Vec<HandJointSample>) {
        let out = self.tracker.feed(frame);
        let mut digits = Vec::new();
        for (digit, outcome) in &out.digits {
            let (Some(t), Some(m)) = (outcome.tracked(), self.model.digit(*digit)) else {
                continue;
            };
            let pose = |s: Segment| {
                m.chain
                    .stations
                    .station(s)
                    .and_then(|s| frame.pose(s))
                    .copied()
            };
            if let (Some(dorsum), Some(distal)) = (pose(Segment::Dorsum), pose(Segment::Distal)) {
                digits.push((*digit, segments_ik(&m.chain, &dorsum, &distal, &t.solution)));
            }
        }
        (digits, out.joint_samples())
    }
}

/// A hand's `joints.csv` streamed to `<name>.partial`, one flush a frame, renamed
/// into place by [`HandJointsWriter::finish`] (rows as `phalanx_session::hand`
/// writes them).
pub struct HandJointsWriter {
    path: PathBuf,
    partial: PathBuf,
    file: std::io::BufWriter<std::fs::File>,
}

impl HandJointsWriter {
    /// Starts the file.
    pub fn create(path: &Path) -> anyhow::Result<Self> {
        let partial = phalanx_session::partial_path(path);
        let file = std::fs::File::create(&partial)
            .with_context(|| format!("{}: cannot create", partial.display()))?;
        let mut file = std::io::BufWriter::new(file);
        writeln!(file, "{}", phalanx_session::hand::HAND_JOINTS_HEADER)
            .with_context(|| format!("{}: cannot write", partial.display()))?;
        Ok(Self {
            path: path.to_owned(),
            partial,
            file,
        })
    }

    /// Appends one frame's rows and flushes.
    pub fn write_frame(&mut self, rows: &[HandJointSample]) -> anyhow::Result<()> {
        for s in rows {
            let p = &s.position;
            if let Some(v) = [s.t_s, p.x, p.y, p.z].into_iter().find(|v| !v.is_finite()) {
                anyhow::bail!(
                    "{}: frame {}: {} is {v}, not a finite number",
                    self.partial.display(),
                    s.frame,
                    joint_name(s.digit, s.joint)
                );
            }
            writeln!(
                self.file,
                "{},{:.6},{},{:.6},{:.6},{:.6}",
                s.frame,
                s.t_s,
                joint_name(s.digit, s.joint),
                p.x,
                p.y,
                p.z
            )
            .with_context(|| format!("{}: cannot write", self.partial.display()))?;
        }
        self.file
            .flush()
            .with_context(|| format!("{}: cannot write", self.partial.display()))
    }

    /// Syncs the file and renames it into place; returns its path.
    pub fn finish(self) -> anyhow::Result<PathBuf> {
        let file = self
            .file
            .into_inner()
            .map_err(|e| anyhow::anyhow!("{}: cannot write: {}", self.partial.display(), e))?;
        file.sync_all()
            .with_context(|| format!("{}: cannot sync", self.partial.display()))?;
        std::fs::rename(&self.partial, &self.path)
            .with_context(|| format!("{}: cannot rename into place", self.path.display()))?;
        Ok(self.path)
    }
}

/// A simulated hand for `--sim SUBJECT`: `phalanx simulate --digits …`'s subject of
/// that id and seed (`HandSubject::random`), moving freely, with the model's stations
/// on it (the dorsum and every digit's distal receiver). Returns the stations plugged
/// in and the hand.
pub fn simulated_hand(model: &HandModel, subject: &str, seed: u64) -> (Vec<Station>, HandLive) {
    let st = &model.stations;
    let mut map = vec![(st.dorsum, Carrier::Dorsum)];
    map.extend(st.distal.iter().map(|&(d, s)| (s, Carrier::Digit(d, 2))));
    map.sort_by_key(|&(s, _)| s);
    let plugged: Vec<Station> = map.iter().map(|&(s, _)| s).collect();
    let config = phalanx_synth::SimConfig {
        seed,
        hand: model.hand,
        ..phalanx_synth::SimConfig::default()
    };
    let mut live = HandLive::new(HandSubject::random(subject, seed), &config, &plugged);
    live.set_map(map);
    live.set_activity(HandActivity::FreeMotion);
    (plugged, live)
}

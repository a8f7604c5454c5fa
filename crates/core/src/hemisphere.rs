//! The hemisphere of operation (LIBERTY.md "Hemisphere"; Liberty manual rev. H, p. 12
//! and p. 33): what the device reports for a receiver outside its hemisphere, and how
//! to undo it.
//!
//! The transmitter's field is symmetric under inversion, so the device cannot tell a
//! receiver at `p` from one at `−p`: it reports the solution in the hemisphere whose
//! zenith is `h` (`p · h ≥ 0`). The orientation has no such ambiguity (manual p. 12).
//! A receiver that crosses the boundary plane therefore appears to jump to its mirror
//! image `−p` while its orientation runs on smoothly; [`fold`] is that mapping, used by
//! the simulator, and [`MirrorRepair`] finds such stretches in a stream of samples and
//! restores the continuous side.
//!
//! Which of the two continuous trajectories is the true one cannot be told from one
//! receiver's samples: both fold to the same output. [`MirrorRepair`] therefore only
//! finds the crossings and keeps the trajectory continuous (its first sample's side, a
//! convention); the side itself is decided afterwards for the whole recording by
//! [`SideEvidence`] (METHODS §13): from the other receivers (the distance between two
//! receivers of one limb is plausible on one side and about twice their distance from
//! the transmitter on the other), from the receivers that never crossed, and from the
//! hemisphere the device was set to when the recording states it. Where nothing
//! decides, the stretch is left as the device reported it and flagged
//! [`AMBIGUOUS_FLAG`].

// `!(x <= limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::math::{Rotation3, Vector3};
use crate::pose::{Pose, angle_between};
use crate::sample::{Frame, MAX_STATION, Station};

/// What a Liberty whose hemisphere zenith is `zenith` reports for a receiver truly at
/// `position`: the position itself inside the hemisphere (`p · h ≥ 0`), its mirror image
/// `−p` outside. A zero zenith is hemisphere tracking (manual p. 33): nothing is folded.
///
/// ```
/// use phalanx_core::hemisphere::fold;
/// use phalanx_core::math::Vector3;
/// let h = Vector3::new(1.0, 0.0, 0.0);
/// assert_eq!(fold(&Vector3::new(200.0, 30.0, -5.0), &h), Vector3::new(200.0, 30.0, -5.0));
/// assert_eq!(fold(&Vector3::new(-2.0, 30.0, -5.0), &h), Vector3::new(2.0, -30.0, 5.0));
/// ```
pub fn fold(position: &Vector3, zenith: &Vector3) -> Vector3 {
    if position.dot(zenith) < 0.0 {
        -position
    } else {
        *position
    }
}

/// [`fold`] applied to a pose: the position folded, the orientation untouched.
pub fn fold_pose(pose: &Pose, zenith: &Vector3) -> Pose {
    Pose::new(pose.rotation, fold(&pose.translation, zenith))
}

/// What makes two consecutive samples of one receiver continuous.
///
/// A sample continues the receiver's trajectory when it lies within
/// `slack_mm + max_speed_mm_per_s · Δt` of the last accepted position (`Δt` at least
/// `min_interval_s`, so host clocks that stamp a burst of device frames with the same
/// time still allow one frame's motion). The mirror image of a receiver at distance `r`
/// from the transmitter is `2r` away, hundreds of millimetres in any usable workspace,
/// so the gate only has to sit well above real motion and well below that: a sample is
/// restored only when its mirror image continues the trajectory, its own position does
/// not, and its orientation runs on smoothly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MirrorOptions {
    /// Noise, filter lag and skin motion allowed on top of the motion, mm.
    pub slack_mm: f64,
    /// The fastest a receiver is taken to move, mm/s: 3 m/s, above a hand's fastest
    /// reaching and tapping motions (peak hand speeds of 1-2 m/s; Flash & Hogan 1985,
    /// J Neurosci 5:1688). Faster motion is not repaired, it is only held back and
    /// passed on unchanged ([`MirrorOptions::settle_samples`]).
    pub max_speed_mm_per_s: f64,
    /// The fastest a receiver is taken to turn, degrees per second (a flicking wrist
    /// peaks near 1000°/s), plus `slack_deg`: a jump of the position whose orientation
    /// also jumps is not a hemisphere crossing.
    pub max_turn_deg_per_s: f64,
    /// Orientation noise allowed on top of the turn, degrees.
    pub slack_deg: f64,
    /// The least time step assumed between two samples, s (one frame at 240 Hz).
    pub min_interval_s: f64,
    /// A run of samples that continue neither side, once it holds this many distinct
    /// samples (a repeat of the sample before is not a new one) and spans
    /// [`MirrorOptions::settle_s`], is taken as the receiver's new place (it really moved
    /// that fast, or came back after a long gap): the run is passed on unchanged and the
    /// trajectory goes on from it.
    pub settle_samples: usize,
    /// The least time a run must span to be taken as a new place, s: longer than the
    /// device's switch between sides, which its position filter draws out over a few
    /// frames (8 frames, 67 ms, at 120 Hz in the real recording `data/real`).
    pub settle_s: f64,
}

impl Default for MirrorOptions {
    fn default() -> Self {
        Self {
            slack_mm: 5.0,
            max_speed_mm_per_s: 3000.0,
            max_turn_deg_per_s: 1000.0,
            slack_deg: 2.0,
            min_interval_s: 1.0 / 240.0,
            settle_samples: 12,
            settle_s: 0.15,
        }
    }
}

/// How close to the line through the transmitter and the last good position a sample must
/// lie, during a switch, to be taken for the filter's blend of the two sides (2°).
const BLEND_ANGLE_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;

/// What becomes of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Decision {
    /// Passed on as it is.
    Keep,
    /// Its position is negated (restored to the continuous side) and it is marked `m`.
    Restore,
    /// Dropped: it was reported while the device switched sides, when its position
    /// filter (on by default, LIBERTY.md) blends the two solutions into a point on the
    /// line through the transmitter that is neither.
    Drop,
}

/// The answer to one [`MirrorRepair::feed`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fed {
    /// The samples held back before this one (the oldest first, all of them), now
    /// decided, and what becomes of them.
    pub held: Option<(usize, Decision)>,
    /// What becomes of this sample; `None` while it is held back too.
    pub current: Option<Decision>,
}

/// Counts of one receiver's repair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MirrorCounts {
    /// Samples restored to the continuous side.
    pub restored: u64,
    /// Mirrored stretches found (each a run of restored samples, ended by a crossing back
    /// or the end of the recording).
    pub stretches: u64,
    /// Samples dropped while the device switched sides.
    pub dropped: u64,
    /// Runs of samples that continued neither side and were taken as the receiver's new
    /// place ([`MirrorOptions::settle_samples`]): motion faster than the gate, or a gap.
    pub resettled: u64,
    /// Samples left as the device reported them, flagged [`AMBIGUOUS_FLAG`], because
    /// nothing in the recording decides their side ([`SideEvidence::decide`]).
    pub ambiguous: u64,
}

#[derive(Debug, Clone, Copy)]
struct Anchor {
    t_s: f64,
    position: Vector3,
    rotation: Rotation3,
}

/// Finds and undoes hemisphere mirrors in one receiver's samples, in time order.
///
/// Causal and bounded: each sample is decided from the samples before it, except while
/// a run of samples that continue neither side is held back (at most
/// [`MirrorOptions::settle_samples`]); the caller keeps those in order and applies the
/// decision [`Fed::held`] hands back later (or [`MirrorRepair::finish`] at the end).
///
/// ```
/// use phalanx_core::hemisphere::{Decision, MirrorOptions, MirrorRepair};
/// use phalanx_core::math::{Rotation3, Vector3};
/// let mut repair = MirrorRepair::new(MirrorOptions::default());
/// let r = Rotation3::identity();
/// let at = |y: f64| Vector3::new(250.0, y, 0.0);
/// assert_eq!(repair.feed(0.0, &at(1.0), &r).current, Some(Decision::Keep));
/// // The device reports the mirror image: restored.
/// assert_eq!(repair.feed(0.004, &-at(1.2), &r).current, Some(Decision::Restore));
/// assert_eq!(repair.feed(0.008, &-at(1.4), &r).current, Some(Decision::Restore));
/// // Back on the set side.
/// assert_eq!(repair.feed(0.012, &at(1.6), &r).current, Some(Decision::Keep));
/// assert_eq!(repair.counts().restored, 2);
/// assert_eq!(repair.counts().stretches, 1);
/// ```
#[derive(Debug, Clone)]
pub struct MirrorRepair {
    options: MirrorOptions,
    anchor: Option<Anchor>,
    /// −1 while the device reports the mirror side.
    side: f64,
    /// The held run's length and last sample.
    held: Option<(usize, Anchor)>,
    /// Distinct samples in the held run and the time it began.
    held_distinct: (usize, f64),
    /// The last sample fed, as reported (to tell a repeat).
    last_fed: Option<(Vector3, Rotation3)>,
    counts: MirrorCounts,
    /// The continuous run the samples decided now belong to: a new one begins at each
    /// resettle, whose side relative to the run before is not known.
    chain: u32,
}

impl MirrorRepair {
    /// A repair that has seen nothing yet.
    pub fn new(options: MirrorOptions) -> Self {
        Self {
            options,
            anchor: None,
            side: 1.0,
            held: None,
            held_distinct: (0, 0.0),
            last_fed: None,
            counts: MirrorCounts::default(),
            chain: 0,
        }
    }

    /// The continuous run (0, 1, … in order) that every sample decided by the last
    /// [`MirrorRepair::feed`], [`MirrorRepair::release`] or [`MirrorRepair::finish`]
    /// belongs to. A run's samples are continuous with each other on the sides the
    /// decisions give; a new run begins where the receiver was taken at a new place
    /// ([`MirrorOptions::settle_samples`]), and its side is decided on its own.
    pub fn chain(&self) -> u32 {
        self.chain
    }

    /// The counts so far.
    pub fn counts(&self) -> MirrorCounts {
        self.counts
    }

    /// Whether the device is reporting the mirror side now.
    pub fn mirrored(&self) -> bool {
        self.side < 0.0
    }

    fn gate_mm(&self, dt_s: f64) -> f64 {
        let o = &self.options;
        o.slack_mm + o.max_speed_mm_per_s * dt_s.max(o.min_interval_s)
    }

    fn turn_ok(&self, dt_s: f64, from: &Rotation3, to: &Rotation3) -> bool {
        let o = &self.options;
        let limit = o.slack_deg + o.max_turn_deg_per_s * dt_s.max(o.min_interval_s);
        angle_between(from, to).to_degrees() <= limit
    }

    fn decision(side: f64) -> Decision {
        if side < 0.0 {
            Decision::Restore
        } else {
            Decision::Keep
        }
    }

    fn accept(&mut self, t_s: f64, restored: Vector3, rotation: &Rotation3) -> Decision {
        self.anchor = Some(Anchor {
            t_s,
            position: restored,
            rotation: *rotation,
        });
        let d = Self::decision(self.side);
        if d == Decision::Restore {
            self.counts.restored += 1;
        }
        d
    }

    fn switch_side(&mut self) {
        self.side = -self.side;
        if self.side < 0.0 {
            self.counts.stretches += 1;
        }
    }

    /// Decides one sample (time in seconds, reported position in mm, orientation).
    pub fn feed(&mut self, t_s: f64, position: &Vector3, rotation: &Rotation3) -> Fed {
        // Compared exactly: a repeat is the same numbers again.
        #[allow(clippy::float_cmp)]
        let repeat = self
            .last_fed
            .is_some_and(|(p, r)| p == *position && r == *rotation);
        self.last_fed = Some((*position, *rotation));
        let Some(anchor) = self.anchor else {
            return Fed {
                held: None,
                current: Some(self.accept(t_s, *position, rotation)),
            };
        };
        let dt = t_s - anchor.t_s;
        let gate = self.gate_mm(dt);
        let same = position * self.side;
        let d_same = (same - anchor.position).norm();
        let d_other = (same + anchor.position).norm();
        // The mirror image continues the trajectory, the reported position does not
        // (by far: the two are 2r apart), and the orientation runs on.
        let crossed = d_other <= gate
            && d_other * 4.0 < d_same
            && self.turn_ok(dt, &anchor.rotation, rotation);
        let continues = d_same <= gate;
        // While a switch is under way (samples already held), a sample on the line from
        // the transmitter through the last good position but short of it is still the
        // filter's blend `c·p`, `|c| < 1`: it belongs to the switch too.
        let restored = if crossed { -same } else { same };
        let blend = self.held.is_some()
            && anchor.position.norm() - restored.norm() > self.options.slack_mm
            && restored.angle(&anchor.position) < BLEND_ANGLE_RAD;
        if (crossed || continues) && !blend {
            let held = self.held.take().map(|(n, _)| {
                // A run held while the side changed is the device switching over: its
                // samples are the position filter's blend of the two solutions.
                if crossed {
                    self.counts.dropped += n as u64;
                    (n, Decision::Drop)
                } else {
                    (n, Self::decision(self.side))
                }
            });
            if crossed {
                self.switch_side();
            }
            let restored = position * self.side;
            if let Some((_, Decision::Restore)) = held {
                self.counts.restored += held.map_or(0, |(n, _)| n as u64);
            }
            return Fed {
                held,
                current: Some(self.accept(t_s, restored, rotation)),
            };
        }
        // Neither side continues: hold the sample back until the trajectory decides.
        let here = Anchor {
            t_s,
            position: same,
            rotation: *rotation,
        };
        let n = self.held.map_or(1, |(n, _)| n + 1);
        if n == 1 {
            self.held_distinct = (0, t_s);
        }
        self.held_distinct.0 += usize::from(!repeat || n == 1);
        let (distinct, since) = self.held_distinct;
        if distinct >= self.options.settle_samples.max(1) && t_s - since >= self.options.settle_s {
            // The receiver is somewhere new: go on from there, on the current side.
            self.held = None;
            self.counts.resettled += 1;
            self.chain += 1;
            let d = Self::decision(self.side);
            if d == Decision::Restore {
                self.counts.restored += n as u64;
            }
            self.anchor = Some(here);
            return Fed {
                held: Some((n - 1, d)),
                current: Some(d),
            }
            .without_empty_held();
        }
        self.held = Some((n, here));
        Fed {
            held: None,
            current: None,
        }
    }

    /// Decides the samples still held back at the end of the recording: they stay on the
    /// current side.
    pub fn finish(&mut self) -> Option<(usize, Decision)> {
        self.release()
    }

    /// Decides the samples held back now, on the current side, and goes on from the last
    /// of them (a caller that cannot hold them any longer).
    pub fn release(&mut self) -> Option<(usize, Decision)> {
        let (n, last) = self.held.take()?;
        let d = Self::decision(self.side);
        if d == Decision::Restore {
            self.counts.restored += n as u64;
        }
        self.anchor = Some(last);
        Some((n, d))
    }
}

impl Fed {
    fn without_empty_held(mut self) -> Self {
        if self.held.is_some_and(|(n, _)| n == 0) {
            self.held = None;
        }
        self
    }
}

/// The flag of a sample whose hemisphere side nothing in the recording decides: left as
/// the device reported it (FORMATS.md, recordings' `flags`). Written first among a
/// sample's flags so that a reader keeping one letter keeps this one.
pub const AMBIGUOUS_FLAG: char = 'h';

/// A receiver's continuous run: its station and [`MirrorRepair::chain`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ChainKey {
    /// The receiver.
    pub station: Station,
    /// The run, 0 first.
    pub chain: u32,
}

/// What one continuous run holds, as [`MirrorRepair`] decided it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ChainTally {
    /// Samples kept or restored (dropped ones are not counted).
    pub samples: u64,
    /// Of them, restored (their reported position negated).
    pub restored: u64,
    /// Crossings of the hemisphere boundary inside the run (the decision changing
    /// between consecutive samples).
    pub crossings: u64,
    /// The first and last frame numbers of the run.
    pub frames: (u64, u64),
    /// Reported positions on the wrong side of a stated hemisphere zenith (by more than
    /// the repair's slack): the statement does not describe this recording.
    pub outside_stated: u64,
    last: Option<Decision>,
}

/// How two runs of different receivers sat relative to each other, over the frames
/// holding both.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairTally {
    /// Frames holding both.
    pub shared: u64,
    /// Frames where the two are at least [`CLEAR_RATIO`] times nearer each other on the
    /// same side (`|a − b|`) than with one mirrored (`|a + b|`).
    pub same: u64,
    /// Frames where it is the other way round.
    pub opposite: u64,
    /// Sum of `|a − b|`, mm.
    pub sum_same_mm: f64,
    /// Sum of `|a + b|`, mm.
    pub sum_opposite_mm: f64,
}

/// A frame votes for one relative side of two receivers only when that side puts them
/// at least this many times nearer each other than the other. `|a − b|² + |a + b|² =
/// 2(|a|² + |b|²)`: two receivers `s` apart at about `r` from the transmitter are `s`
/// or about `2r` apart, so the vote is clear whenever the receivers are nearer each
/// other than to the transmitter, as receivers of one limb or one hand are.
pub const CLEAR_RATIO: f64 = 2.0;

/// The share of the shared frames that must vote for one relative side (and the least
/// number of shared frames) for the distance between two receivers to decide it.
pub const DISTANCE_AGREEMENT: f64 = 0.9;
/// Least frames two runs must share for their distance to decide anything.
pub const MIN_SHARED_FRAMES: u64 = 20;
/// With a stated hemisphere and nothing else, the side chosen must keep at least this
/// share of the runs' samples inside it (twice as many inside as outside): the device is
/// set for the workspace (LIBERTY.md "Hemisphere"), so a receiver spends most of its
/// time inside the set hemisphere, but a near even split says nothing.
pub const HEMISPHERE_MAJORITY: f64 = 2.0 / 3.0;

/// The side of one run, relative to the continuous trajectory [`MirrorRepair`] gave it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// As the repair decided it.
    AsTracked,
    /// The whole run mirrored: kept samples restored and restored ones kept.
    Opposite,
    /// Not decided: every sample left as the device reported it, flagged
    /// [`AMBIGUOUS_FLAG`].
    Ambiguous,
}

impl Side {
    /// What becomes of a sample the repair decided `d`, and whether it is flagged
    /// [`AMBIGUOUS_FLAG`].
    pub fn apply(self, d: Decision) -> (Decision, bool) {
        match (self, d) {
            (Side::AsTracked, d) | (Side::Opposite, d @ Decision::Drop) => (d, false),
            (Side::Opposite, Decision::Keep) => (Decision::Restore, false),
            (Side::Opposite, Decision::Restore) => (Decision::Keep, false),
            (Side::Ambiguous, _) => (Decision::Keep, true),
        }
    }
}

/// What decided a run's side.
#[derive(Debug, Clone, PartialEq)]
pub enum SideReason {
    /// The run never crossed the boundary: it is where the device reports it.
    NoCrossing,
    /// Its distance to another receiver's run, whose side was decided first.
    Distance {
        /// The other run.
        to: ChainKey,
        /// Mean distance between the two on the sides chosen, mm.
        chosen_mm: f64,
        /// Mean distance with this run on the other side, mm.
        other_mm: f64,
        /// Frames voting for the chosen relative side, and frames shared.
        votes: (u64, u64),
    },
    /// The stated hemisphere: the side that keeps most of the samples of these runs
    /// (linked by their distances) inside it.
    Hemisphere {
        /// Samples inside and outside the set hemisphere on the side chosen.
        inside: u64,
        /// See `inside`.
        outside: u64,
    },
    /// Undecided: the distances to the other receivers disagree with each other.
    Conflict,
    /// Undecided: no other receiver decides it and the hemisphere either is not stated
    /// or is no clear majority.
    Nothing {
        /// Whether the hemisphere was stated (and fits the recording).
        hemisphere_stated: bool,
        /// Samples inside and outside the set hemisphere on the better side.
        inside: u64,
        /// See `inside`.
        outside: u64,
    },
}

/// The decision for one run.
#[derive(Debug, Clone, PartialEq)]
pub struct SideVerdict {
    /// The run.
    pub key: ChainKey,
    /// Its side.
    pub side: Side,
    /// Why.
    pub reason: SideReason,
    /// What it holds.
    pub tally: ChainTally,
}

impl std::fmt::Display for SideVerdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let t = &self.tally;
        write!(
            f,
            "station {} (frames {}-{}, {} crossings): ",
            self.key.station, t.frames.0, t.frames.1, t.crossings
        )?;
        match &self.reason {
            SideReason::NoCrossing => write!(f, "never crossed; where the device reports it"),
            SideReason::Distance {
                to,
                chosen_mm,
                other_mm,
                votes,
            } => write!(
                f,
                "side from its distance to station {}: {chosen_mm:.0} mm on average, {other_mm:.0} mm on the other side ({} of {} shared frames agree){}",
                to.station,
                votes.0,
                votes.1,
                if self.side == Side::Opposite {
                    "; the side the repair first took was the mirror"
                } else {
                    ""
                }
            ),
            SideReason::Hemisphere { inside, outside } => write!(
                f,
                "side from the stated hemisphere: {inside} samples inside it, {outside} outside{}",
                if self.side == Side::Opposite {
                    "; the side the repair first took was the mirror"
                } else {
                    ""
                }
            ),
            SideReason::Conflict => write!(
                f,
                "AMBIGUOUS: the distances to the other receivers disagree on its side; left as the device reported it (flag {AMBIGUOUS_FLAG})"
            ),
            SideReason::Nothing {
                hemisphere_stated,
                inside,
                outside,
            } => {
                write!(f, "AMBIGUOUS: no other receiver decides its side")?;
                if *hemisphere_stated {
                    write!(
                        f,
                        ", and the stated hemisphere holds only {inside} of its {} samples on the better side",
                        inside + outside
                    )?;
                } else {
                    write!(f, " and the hemisphere the device was set to is not stated")?;
                }
                write!(
                    f,
                    "; left as the device reported it (flag {AMBIGUOUS_FLAG})"
                )
            }
        }
    }
}

/// Gathers, frame by frame, what decides the side of every run of a recording, then
/// decides ([`SideEvidence::decide`], METHODS §13). Memory grows with the number of
/// runs and pairs of runs, not with the recording.
#[derive(Debug, Clone, Default)]
pub struct SideEvidence {
    zenith: Option<(Vector3, f64)>,
    chains: std::collections::BTreeMap<ChainKey, ChainTally>,
    pairs: std::collections::BTreeMap<(ChainKey, ChainKey), PairTally>,
    scratch: Vec<(ChainKey, Vector3)>,
}

impl SideEvidence {
    /// No evidence yet. `zenith` is the hemisphere the device was set to, when the
    /// recording states it (a zero vector, hemisphere tracking, states nothing here);
    /// `slack_mm` how far across it a reported position may lie and still fit it.
    pub fn new(zenith: Option<Vector3>, slack_mm: f64) -> Self {
        Self {
            zenith: zenith
                .and_then(|z| z.try_normalize(1e-12))
                .map(|z| (z, slack_mm)),
            ..Self::default()
        }
    }

    /// One frame: every sample's run, its reported position (mm) and what the repair
    /// decided for it, in station order.
    pub fn frame(&mut self, frame: u64, samples: &[(ChainKey, Vector3, Decision)]) {
        self.scratch.clear();
        for &(key, reported, d) in samples {
            if d == Decision::Drop {
                continue;
            }
            let t = self.chains.entry(key).or_insert_with(|| ChainTally {
                frames: (frame, frame),
                ..ChainTally::default()
            });
            t.samples += 1;
            t.frames.1 = frame;
            if d == Decision::Restore {
                t.restored += 1;
            }
            if t.last.is_some_and(|l| l != d) {
                t.crossings += 1;
            }
            t.last = Some(d);
            if let Some((z, slack)) = self.zenith
                && reported.dot(&z) < -slack
            {
                t.outside_stated += 1;
            }
            let tracked = if d == Decision::Restore {
                -reported
            } else {
                reported
            };
            self.scratch.push((key, tracked));
        }
        for i in 0..self.scratch.len() {
            for j in i + 1..self.scratch.len() {
                let (ka, a) = self.scratch[i];
                let (kb, b) = self.scratch[j];
                if ka.station == kb.station {
                    continue;
                }
                let (d_same, d_opp) = ((a - b).norm(), (a + b).norm());
                let p = self.pairs.entry((ka.min(kb), ka.max(kb))).or_default();
                p.shared += 1;
                p.sum_same_mm += d_same;
                p.sum_opposite_mm += d_opp;
                if d_same * CLEAR_RATIO <= d_opp {
                    p.same += 1;
                } else if d_opp * CLEAR_RATIO <= d_same {
                    p.opposite += 1;
                }
            }
        }
    }

    /// The tally of one run, if it holds any sample.
    pub fn chain(&self, key: ChainKey) -> Option<&ChainTally> {
        self.chains.get(&key)
    }

    /// Decides every run's side (METHODS §13), runs in order.
    ///
    /// 1. A run that never crossed the boundary is where the device reports it.
    /// 2. Two runs of different receivers that share enough frames, nearly all of which
    ///    put them clearly nearer each other on one relative side ([`CLEAR_RATIO`],
    ///    [`DISTANCE_AGREEMENT`]), are on that relative side: the runs so linked form
    ///    groups, each run's side following from a run decided before it.
    /// 3. A group holding no run of rule 1 takes the side that keeps most of its
    ///    samples inside the stated hemisphere, if that is a clear majority
    ///    ([`HEMISPHERE_MAJORITY`]) and the recording fits the statement.
    /// 4. Anything else, and a group whose links contradict each other, is ambiguous.
    #[allow(clippy::too_many_lines)]
    pub fn decide(&self) -> Vec<SideVerdict> {
        use std::collections::BTreeMap;
        let keys: Vec<ChainKey> = self.chains.keys().copied().collect();
        let index: BTreeMap<ChainKey, usize> =
            keys.iter().enumerate().map(|(i, k)| (*k, i)).collect();
        let tally = |i: usize| self.chains[&keys[i]];
        let fixed = |i: usize| tally(i).crossings == 0;
        // Links: (other, relative sign, the pair's figures).
        let mut links: Vec<Vec<(usize, f64, PairTally)>> = vec![Vec::new(); keys.len()];
        for (&(a, b), p) in &self.pairs {
            let (Some(&ia), Some(&ib)) = (index.get(&a), index.get(&b)) else {
                continue;
            };
            if (fixed(ia) && fixed(ib)) || p.shared < MIN_SHARED_FRAMES {
                continue;
            }
            let need = DISTANCE_AGREEMENT * p.shared as f64;
            let rel = if p.same as f64 >= need {
                1.0
            } else if p.opposite as f64 >= need {
                -1.0
            } else {
                continue;
            };
            links[ia].push((ib, rel, *p));
            links[ib].push((ia, rel, *p));
        }
        // The sign of each run: +1 as tracked, -1 mirrored; a fixed run's sign makes it
        // as reported (its samples are all kept, or all restored after a resettle).
        let own_sign = |i: usize| {
            if tally(i).restored > 0 && tally(i).restored == tally(i).samples {
                -1.0
            } else {
                1.0
            }
        };
        let stated = self.zenith.is_some()
            && self.chains.values().map(|t| t.outside_stated).sum::<u64>() * 100
                <= self.chains.values().map(|t| t.samples).sum::<u64>();
        let mut sign: Vec<Option<f64>> = vec![None; keys.len()];
        let mut reason: Vec<Option<SideReason>> = vec![None; keys.len()];
        let mut group: Vec<Option<usize>> = vec![None; keys.len()];
        let mut verdicts_side: Vec<Side> = vec![Side::AsTracked; keys.len()];
        for start in 0..keys.len() {
            if group[start].is_some() {
                continue;
            }
            // The group: every run linked to `start`.
            let mut members = vec![start];
            group[start] = Some(start);
            let mut k = 0;
            while k < members.len() {
                let i = members[k];
                for &(j, _, _) in &links[i] {
                    if group[j].is_none() {
                        group[j] = Some(start);
                        members.push(j);
                    }
                }
                k += 1;
            }
            members.sort_unstable();
            // Signs from the fixed runs outward (breadth first), else from the first run.
            let roots: Vec<usize> = members.iter().copied().filter(|&i| fixed(i)).collect();
            let anchored = !roots.is_empty();
            let mut queue: std::collections::VecDeque<usize> = std::collections::VecDeque::new();
            if anchored {
                for &r in &roots {
                    sign[r] = Some(own_sign(r));
                    reason[r] = Some(SideReason::NoCrossing);
                    queue.push_back(r);
                }
            } else {
                sign[members[0]] = Some(1.0);
                queue.push_back(members[0]);
            }
            let mut conflict = false;
            while let Some(i) = queue.pop_front() {
                let si = sign[i].unwrap_or(1.0);
                for &(j, rel, p) in &links[i] {
                    let want = si * rel;
                    match sign[j] {
                        Some(sj) => {
                            // Two fixed runs are not linked; any other disagreement is.
                            #[allow(clippy::float_cmp)]
                            if sj != want {
                                conflict = true;
                            }
                        }
                        None => {
                            sign[j] = Some(want);
                            let (chosen, other) = if rel > 0.0 {
                                (p.sum_same_mm, p.sum_opposite_mm)
                            } else {
                                (p.sum_opposite_mm, p.sum_same_mm)
                            };
                            let n = p.shared.max(1) as f64;
                            reason[j] = Some(SideReason::Distance {
                                to: keys[i],
                                chosen_mm: chosen / n,
                                other_mm: other / n,
                                votes: (if rel > 0.0 { p.same } else { p.opposite }, p.shared),
                            });
                            queue.push_back(j);
                        }
                    }
                }
            }
            if conflict {
                for &i in &members {
                    if !fixed(i) {
                        reason[i] = Some(SideReason::Conflict);
                        verdicts_side[i] = Side::Ambiguous;
                    }
                }
                continue;
            }
            if !anchored {
                // Samples outside the set hemisphere with the group as signed now.
                let outside: u64 = members
                    .iter()
                    .map(|&i| {
                        let t = tally(i);
                        if sign[i].unwrap_or(1.0) > 0.0 {
                            t.restored
                        } else {
                            t.samples - t.restored
                        }
                    })
                    .sum();
                let total: u64 = members.iter().map(|&i| tally(i).samples).sum();
                let (flip, out) = if outside * 2 > total {
                    (true, total - outside)
                } else {
                    (false, outside)
                };
                let inside = total - out;
                let clear = stated && inside as f64 >= HEMISPHERE_MAJORITY * total as f64;
                for &i in &members {
                    if clear {
                        if flip {
                            sign[i] = sign[i].map(|s| -s);
                        }
                        if !matches!(reason[i], Some(SideReason::Distance { .. })) {
                            reason[i] = Some(SideReason::Hemisphere {
                                inside,
                                outside: out,
                            });
                        }
                    } else {
                        reason[i] = Some(SideReason::Nothing {
                            hemisphere_stated: stated,
                            inside,
                            outside: out,
                        });
                        verdicts_side[i] = Side::Ambiguous;
                    }
                }
            }
            for &i in &members {
                if verdicts_side[i] != Side::Ambiguous {
                    verdicts_side[i] = if sign[i].unwrap_or(1.0) > 0.0 {
                        Side::AsTracked
                    } else {
                        Side::Opposite
                    };
                }
            }
        }
        keys.iter()
            .enumerate()
            .map(|(i, &key)| SideVerdict {
                key,
                side: verdicts_side[i],
                reason: reason[i].clone().unwrap_or(SideReason::NoCrossing),
                tally: tally(i),
            })
            .collect()
    }
}

/// The whole repair of one recording held in memory.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MirrorReport {
    /// Per station (index 0 is station 1), the counts.
    pub per_station: Vec<(Station, MirrorCounts)>,
    /// `(frame, station)` of every restored sample, in order.
    pub restored: Vec<(u64, Station)>,
    /// The side of every continuous run and what decided it.
    pub sides: Vec<SideVerdict>,
}

impl MirrorReport {
    /// Samples restored, over all stations.
    pub fn restored_samples(&self) -> u64 {
        self.per_station.iter().map(|(_, c)| c.restored).sum()
    }

    /// Samples dropped while a device switched sides, over all stations.
    pub fn dropped_samples(&self) -> u64 {
        self.per_station.iter().map(|(_, c)| c.dropped).sum()
    }

    /// Samples left as reported because their side is ambiguous, over all stations.
    pub fn ambiguous_samples(&self) -> u64 {
        self.per_station.iter().map(|(_, c)| c.ambiguous).sum()
    }
}

/// Repairs every receiver of a recording in memory: each receiver's crossings found
/// ([`MirrorRepair`]), the side of each continuous run decided from the whole recording
/// ([`SideEvidence::decide`]; `zenith` the hemisphere the device was set to, if known),
/// mirrored positions negated back (marked `m` where they carry no device letter),
/// samples reported while the device switched sides removed, and runs whose side is
/// ambiguous left as reported and marked [`AMBIGUOUS_FLAG`]. The recording's own order
/// is the time order.
pub fn repair_frames(
    frames: &mut Vec<Frame>,
    options: MirrorOptions,
    zenith: Option<Vector3>,
) -> MirrorReport {
    let slots = usize::from(MAX_STATION) + 1;
    let mut repairs: Vec<Option<MirrorRepair>> = vec![None; slots];
    // Held samples, per station: (frame index, station) in order.
    let mut held: Vec<Vec<(usize, Station)>> = vec![Vec::new(); slots];
    // (frame index, station) -> (decision, run).
    let mut decided: std::collections::BTreeMap<(usize, Station), (Decision, u32)> =
        std::collections::BTreeMap::new();
    let settle = |decided: &mut std::collections::BTreeMap<(usize, Station), (Decision, u32)>,
                  list: &mut Vec<(usize, Station)>,
                  count: usize,
                  d: Decision,
                  chain: u32| {
        for key in list.drain(..count.min(list.len())) {
            decided.insert(key, (d, chain));
        }
    };
    for (fi, frame) in frames.iter().enumerate() {
        for s in &frame.samples {
            let k = usize::from(s.station);
            let Some(slot) = repairs.get_mut(k) else {
                continue;
            };
            let repair = slot.get_or_insert_with(|| MirrorRepair::new(options));
            let fed = repair.feed(frame.t_s, &s.pose.translation, &s.pose.rotation);
            let chain = repair.chain();
            if let Some((n, d)) = fed.held {
                settle(&mut decided, &mut held[k], n, d, chain);
            }
            match fed.current {
                Some(d) => {
                    decided.insert((fi, s.station), (d, chain));
                }
                None => held[k].push((fi, s.station)),
            }
        }
    }
    let mut counts: Vec<(Station, MirrorCounts)> = Vec::new();
    for (k, slot) in repairs.iter_mut().enumerate() {
        if let Some(repair) = slot {
            if let Some((n, d)) = repair.finish() {
                settle(&mut decided, &mut held[k], n, d, repair.chain());
            }
            let mut c = repair.counts();
            (c.restored, c.stretches) = (0, 0);
            // `k` indexes stations 0..=16.
            #[allow(clippy::cast_possible_truncation)]
            counts.push((k as Station, c));
        }
    }
    let mut evidence = SideEvidence::new(zenith, options.slack_mm);
    let mut samples = Vec::new();
    for (fi, frame) in frames.iter().enumerate() {
        samples.clear();
        for s in &frame.samples {
            if let Some(&(d, chain)) = decided.get(&(fi, s.station)) {
                let key = ChainKey {
                    station: s.station,
                    chain,
                };
                samples.push((key, s.pose.translation, d));
            }
        }
        evidence.frame(frame.frame, &samples);
    }
    let sides = evidence.decide();
    let side_of = |key: ChainKey| {
        sides
            .iter()
            .find(|v| v.key == key)
            .map_or(Side::AsTracked, |v| v.side)
    };
    let mut restored = Vec::new();
    let mut last_restored: Vec<bool> = vec![false; slots];
    for (fi, frame) in frames.iter_mut().enumerate() {
        let number = frame.frame;
        frame.samples.retain_mut(|s| {
            let Some(&(d, chain)) = decided.get(&(fi, s.station)) else {
                return true;
            };
            let (d, ambiguous) = side_of(ChainKey {
                station: s.station,
                chain,
            })
            .apply(d);
            let c = counts.iter_mut().find(|(st, _)| *st == s.station);
            let k = usize::from(s.station);
            match d {
                Decision::Drop => return false,
                Decision::Restore => {
                    s.pose.translation = -s.pose.translation;
                    s.flag = s.flag.or(Some('m'));
                    restored.push((number, s.station));
                    if let Some((_, c)) = c {
                        c.restored += 1;
                        c.stretches += u64::from(!last_restored[k]);
                    }
                }
                Decision::Keep => {
                    if ambiguous {
                        s.flag = Some(AMBIGUOUS_FLAG);
                        if let Some((_, c)) = c {
                            c.ambiguous += 1;
                        }
                    }
                }
            }
            last_restored[k] = d == Decision::Restore;
            true
        });
    }
    frames.retain(|f| !f.samples.is_empty());
    restored.sort_unstable();
    MirrorReport {
        per_station: counts,
        restored,
        sides,
    }
}

/// Per station (in order), the samples of `frames` flagged [`AMBIGUOUS_FLAG`]: a
/// hemisphere side nothing decided, left as reported. Only `stations` are counted when
/// given. An analysis must refuse them: half of such a run is on the wrong side.
pub fn ambiguous_samples(frames: &[Frame], stations: Option<&[Station]>) -> Vec<(Station, u64)> {
    let mut counts = [0u64; MAX_STATION as usize + 1];
    for f in frames {
        for s in &f.samples {
            if s.flag == Some(AMBIGUOUS_FLAG) && stations.is_none_or(|l| l.contains(&s.station)) {
                counts[usize::from(s.station)] += 1;
            }
        }
    }
    counts
        .iter()
        .enumerate()
        .filter(|&(_, &n)| n > 0)
        // `k` indexes stations 0..=16.
        .map(|(k, &n)| {
            #[allow(clippy::cast_possible_truncation)]
            let k = k as Station;
            (k, n)
        })
        .collect()
}

/// [`fold_frames`] applied to every recording of a capture session (the simulator's
/// hemisphere); returns how many samples were folded.
pub fn fold_capture(capture: &mut crate::capture::Capture, zenith: &Vector3) -> usize {
    let mut folded = fold_frames(&mut capture.stylus_pivot, zenith)
        + fold_frames(&mut capture.reference, zenith)
        + fold_frames(&mut capture.grasp, zenith);
    for l in &mut capture.landmarks {
        folded += fold_frames(&mut l.frames, zenith);
    }
    for t in &mut capture.trials {
        folded += fold_frames(&mut t.frames, zenith);
    }
    folded
}

/// [`fold`] applied to every sample of a recording (what a device with that zenith would
/// have reported for it); returns how many samples were folded.
pub fn fold_frames(frames: &mut [Frame], zenith: &Vector3) -> usize {
    let mut folded = 0;
    for f in frames {
        for s in &mut f.samples {
            if s.pose.translation.dot(zenith) < 0.0 {
                s.pose.translation = -s.pose.translation;
                folded += 1;
            }
        }
    }
    folded
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::Euler;

    /// A receiver sweeping across the plane y = 0 and back, 240 Hz, orientation turning
    /// slowly: folded with zenith −y, the device mirrors the stretch where y > 0 (29 %
    /// of the 10 s: where sin(0.8 t) > 3/4).
    fn sweep(n: usize) -> Vec<Frame> {
        (0..n)
            .map(|i| {
                let t = i as f64 / 240.0;
                let y = -45.0 + 60.0 * (t * 0.8).sin();
                let pose = Pose::from_liberty(
                    Vector3::new(260.0 + 5.0 * t, y, 40.0),
                    Euler::from_deg(30.0 * t, 10.0, -5.0),
                );
                let mut f = Frame::new(i as u64, t);
                f.insert(1, pose, None);
                f
            })
            .collect()
    }

    #[test]
    fn a_folded_sweep_is_restored_exactly() {
        let truth = sweep(2400);
        let mut folded = truth.clone();
        let h = Vector3::new(0.0, -1.0, 0.0);
        let n = fold_frames(&mut folded, &h);
        assert!(n > 300, "{n}");
        let report = repair_frames(&mut folded, MirrorOptions::default(), Some(h));
        assert_eq!(report.restored_samples(), n as u64);
        assert_eq!(report.dropped_samples(), 0);
        assert_eq!(folded.len(), truth.len());
        for (a, b) in folded.iter().zip(&truth) {
            let (sa, sb) = (&a.samples[0], &b.samples[0]);
            assert_eq!(sa.pose.translation, sb.pose.translation);
            assert_eq!(sa.flag == Some('m'), sb.pose.translation.dot(&h) < 0.0);
        }
    }

    /// One receiver alone: without the hemisphere nothing tells its side, and half in,
    /// half out, neither does the hemisphere. Left as reported, flagged.
    #[test]
    fn a_lone_receiver_without_a_stated_hemisphere_is_ambiguous() {
        let truth = sweep(2400);
        let h = Vector3::new(0.0, -1.0, 0.0);
        let mut folded = truth.clone();
        fold_frames(&mut folded, &h);
        let reported = folded.clone();
        let report = repair_frames(&mut folded, MirrorOptions::default(), None);
        assert_eq!(report.restored_samples(), 0);
        assert_eq!(report.ambiguous_samples(), 2400);
        assert!(matches!(
            report.sides[0].reason,
            SideReason::Nothing {
                hemisphere_stated: false,
                ..
            }
        ));
        for (a, b) in folded.iter().zip(&reported) {
            assert_eq!(a.samples[0].pose, b.samples[0].pose);
            assert_eq!(a.samples[0].flag, Some(AMBIGUOUS_FLAG));
        }
        // Half out: y = 60 sin(0.8 t) is outside half of the time.
        let even: Vec<Frame> = sweep(2400)
            .into_iter()
            .map(|mut f| {
                f.samples[0].pose.translation.y += 45.0;
                f
            })
            .collect();
        let mut folded = even;
        fold_frames(&mut folded, &h);
        let report = repair_frames(&mut folded, MirrorOptions::default(), Some(h));
        assert!(
            matches!(
                report.sides[0].reason,
                SideReason::Nothing {
                    hemisphere_stated: true,
                    ..
                }
            ),
            "{}",
            report.sides[0]
        );
    }

    #[test]
    fn an_unfolded_sweep_is_untouched() {
        let truth = sweep(2400);
        let mut same = truth.clone();
        let report = repair_frames(&mut same, MirrorOptions::default(), None);
        assert_eq!(report.restored_samples(), 0);
        assert_eq!(same, truth);
    }

    #[test]
    fn a_jump_of_position_and_orientation_together_is_not_a_crossing() {
        let mut repair = MirrorRepair::new(MirrorOptions::default());
        let r0 = Rotation3::identity();
        let r1 = Euler::from_deg(90.0, 0.0, 0.0).to_rotation();
        let p = Vector3::new(250.0, 10.0, 0.0);
        assert_eq!(repair.feed(0.0, &p, &r0).current, Some(Decision::Keep));
        assert_eq!(repair.feed(0.004, &-p, &r1).current, None);
        assert_eq!(repair.counts().restored, 0);
    }

    #[test]
    fn the_filter_blend_during_a_switch_is_dropped() {
        // The device's filter ramps from p to −p over a few frames.
        let mut repair = MirrorRepair::new(MirrorOptions::default());
        let r = Rotation3::identity();
        let p = Vector3::new(0.5, -800.0, -70.0);
        let mut t = 0.0;
        let mut step = |c: f64, repair: &mut MirrorRepair| {
            t += 1.0 / 120.0;
            repair.feed(t, &(p * c), &r)
        };
        assert_eq!(step(1.0, &mut repair).current, Some(Decision::Keep));
        assert_eq!(step(1.0, &mut repair).current, Some(Decision::Keep));
        // The blend passes through the transmitter and creeps up to the other side:
        // 0.99 of the way is still 8 mm short, part of the switch.
        for c in [0.01, -0.02, -0.6, -0.99] {
            assert_eq!(step(c, &mut repair).current, None);
        }
        let fed = step(-0.999, &mut repair);
        assert_eq!(fed.held, Some((4, Decision::Drop)));
        assert_eq!(fed.current, Some(Decision::Restore));
        assert_eq!(step(-1.0, &mut repair).current, Some(Decision::Restore));
        let c = repair.counts();
        assert_eq!((c.restored, c.dropped, c.stretches), (2, 4, 1));
    }

    #[test]
    fn fast_motion_beyond_the_gate_is_passed_on_unchanged() {
        let mut repair = MirrorRepair::new(MirrorOptions::default());
        let r = Rotation3::identity();
        let mut kept = 0;
        // 8 m/s for 0.2 s, far beyond the gate, then slow.
        for i in 0..200 {
            let t = f64::from(i) / 240.0;
            let x = 250.0 + 8000.0 * t.min(0.2);
            let fed = repair.feed(t, &Vector3::new(x, 5.0, 0.0), &r);
            kept += fed.held.map_or(0, |(n, _)| n) + usize::from(fed.current.is_some());
            assert!(fed.held.is_none_or(|(_, d)| d == Decision::Keep));
            assert!(fed.current.is_none_or(|d| d == Decision::Keep));
        }
        kept += repair.finish().map_or(0, |(n, _)| n);
        assert_eq!(kept, 200);
        assert_eq!(repair.counts().restored, 0);
    }
}

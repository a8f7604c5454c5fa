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
//! receiver's samples: both fold to the same output. The repair keeps the side of the
//! receiver's first sample, as the manual requires when hemisphere tracking is turned
//! on ("the sensor … must be initially located in the currently set hemisphere",
//! p. 33): set the hemisphere for the place the recording starts.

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
        }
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

/// The whole repair of one recording held in memory.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MirrorReport {
    /// Per station (index 0 is station 1), the counts.
    pub per_station: Vec<(Station, MirrorCounts)>,
    /// `(frame, station)` of every restored sample, in order.
    pub restored: Vec<(u64, Station)>,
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
}

/// Repairs every receiver of a recording in memory: mirrored positions negated back
/// (their samples marked `m` where they carry no device letter), samples reported while
/// the device switched sides removed. The recording's own order is the time order.
pub fn repair_frames(frames: &mut Vec<Frame>, options: MirrorOptions) -> MirrorReport {
    let mut repairs: Vec<Option<MirrorRepair>> = vec![None; usize::from(MAX_STATION) + 1];
    // Held samples, per station: (frame index, sample index) in order.
    let mut held: Vec<Vec<(usize, Station)>> = vec![Vec::new(); usize::from(MAX_STATION) + 1];
    let mut decisions: Vec<(usize, Station, Decision)> = Vec::new();
    let apply = |list: &mut Vec<(usize, Station)>,
                 count: usize,
                 d: Decision,
                 out: &mut Vec<(usize, Station, Decision)>| {
        for (fi, st) in list.drain(..count.min(list.len())) {
            out.push((fi, st, d));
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
            if let Some((n, d)) = fed.held {
                apply(&mut held[k], n, d, &mut decisions);
            }
            match fed.current {
                Some(d) => decisions.push((fi, s.station, d)),
                None => held[k].push((fi, s.station)),
            }
        }
    }
    let mut per_station = Vec::new();
    for (k, slot) in repairs.iter_mut().enumerate() {
        if let Some(repair) = slot {
            if let Some((n, d)) = repair.finish() {
                apply(&mut held[k], n, d, &mut decisions);
            }
            // `k` indexes stations 0..=16.
            #[allow(clippy::cast_possible_truncation)]
            per_station.push((k as Station, repair.counts()));
        }
    }
    let mut restored = Vec::new();
    for &(fi, st, d) in &decisions {
        let frame = &mut frames[fi];
        match d {
            Decision::Keep => {}
            Decision::Restore => {
                if let Some(s) = frame.samples.iter_mut().find(|s| s.station == st) {
                    s.pose.translation = -s.pose.translation;
                    s.flag = s.flag.or(Some('m'));
                    restored.push((frame.frame, st));
                }
            }
            Decision::Drop => frame.samples.retain(|s| s.station != st),
        }
    }
    frames.retain(|f| !f.samples.is_empty());
    restored.sort_unstable();
    MirrorReport {
        per_station,
        restored,
    }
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
    /// slowly: folded with zenith −y, the device mirrors the stretch where y > 0.
    fn sweep(n: usize) -> Vec<Frame> {
        (0..n)
            .map(|i| {
                let t = i as f64 / 240.0;
                let y = -20.0 + 60.0 * (t * 0.8).sin();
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
        let report = repair_frames(&mut folded, MirrorOptions::default());
        assert_eq!(report.restored_samples(), n as u64);
        assert_eq!(report.dropped_samples(), 0);
        assert_eq!(folded.len(), truth.len());
        for (a, b) in folded.iter().zip(&truth) {
            let (sa, sb) = (&a.samples[0], &b.samples[0]);
            assert_eq!(sa.pose.translation, sb.pose.translation);
            assert_eq!(sa.flag == Some('m'), sb.pose.translation.dot(&h) < 0.0);
        }
    }

    #[test]
    fn an_unfolded_sweep_is_untouched() {
        let truth = sweep(2400);
        let mut same = truth.clone();
        let report = repair_frames(&mut same, MirrorOptions::default());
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

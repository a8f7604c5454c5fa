//! Data records grouped into checked frames, and the plausibility of receiver motion.
//!
//! The Liberty's binary records carry no checksum, so the structure checks of
//! [`crate::record::Decoder`] cannot see a byte flipped inside a record. What can:
//! the frame counter and the timestamp run on one clock (a record whose pair
//! disagrees with the stream's is damaged), the stations of one frame come in
//! ascending order once each (a damaged station byte duplicates or disorders
//! one), frame counters only increase, and a receiver on a hand cannot move
//! metres or spin half a turn between two frames.
//!
//! Nothing is believed on its own word: the clock is adopted only once two
//! records agree on it (the first records wait for that), and a station's first
//! pose (or the first after a jump) only once the next one is plausible from it.

use crate::record::DataRecord;
use phalanx_core::math::Vector3;
use phalanx_core::pose::{Pose, angle_between};
use phalanx_core::sample::{MAX_STATION, Station};

/// One frame's records, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckedFrame {
    /// The frame counter, unwrapped past 2³².
    pub frame: u64,
    /// The timestamp of the frame's records, ms (wrapping at 2³²), if in the output list.
    pub timestamp_ms: Option<u32>,
    /// The records, ascending by station, at most one per station.
    pub records: Vec<DataRecord>,
}

/// Counters of an [`Assembler`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AssemblerStats {
    /// Frames passed on.
    pub frames: u64,
    /// Frames missing between two frames passed on (frame-counter gaps).
    pub dropped_frames: u64,
    /// Records refused: no frame count, clock disagreement, duplicate or disordered
    /// station, or a frame counter going backwards.
    pub rejected_records: u64,
    /// Records waiting for a second record to confirm the clock.
    pub unconfirmed: u64,
}

/// The most records held while the clock is not yet confirmed.
const MAX_UNCONFIRMED: usize = 64;

/// How far a record's timestamp may sit from the frame counter's clock, ms.
const CLOCK_TOLERANCE_MS: i64 = 2;
/// How far the two clocks may drift apart between two records, as a share of
/// the time between them: a unit whose frames are not quite 1/rate apart (a
/// host-paced simulator, say) still agrees with itself, while a frame counter
/// damaged by one frame (4.2 ms at 240 Hz) does not.
const CLOCK_DRIFT: f64 = 0.05;
/// Consecutive records agreeing on a new clock offset before it is adopted
/// (after `Q`, or a clock that drifted).
const CLOCK_RELEARN: u32 = 3;

/// Groups data records into frames by frame counter, refusing damaged ones.
#[derive(Debug, Clone)]
pub struct Assembler {
    rate_hz: u32,
    current: Option<(u32, Vec<DataRecord>)>,
    epoch: u64,
    last_raw: Option<u32>,
    last_frame: Option<u64>,
    /// The clock offset of the last record that agreed, and its frame counter.
    offset: Option<(i64, u32)>,
    candidate: Option<(i64, u32)>,
    /// Records (and their clock offsets) before any two agreed on the clock.
    unconfirmed: Vec<(DataRecord, i64)>,
    stats: AssemblerStats,
}

impl Assembler {
    /// An assembler for a stream at this sampling rate.
    pub fn new(rate_hz: u32) -> Self {
        Self {
            rate_hz: rate_hz.max(1),
            current: None,
            epoch: 0,
            last_raw: None,
            last_frame: None,
            offset: None,
            candidate: None,
            unconfirmed: Vec::new(),
            stats: AssemblerStats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> AssemblerStats {
        AssemblerStats {
            unconfirmed: self.unconfirmed.len() as u64,
            ..self.stats
        }
    }

    fn offset_of(&self, frame: u32, ts: u32) -> i64 {
        let expected = u64::from(frame) * 1000 / u64::from(self.rate_hz);
        #[allow(clippy::cast_possible_truncation)]
        let offset = i64::from(ts.wrapping_sub(expected as u32).cast_signed());
        offset
    }

    /// Whether two clock offsets agree, the second `frames` after the first. The
    /// drift allowance stops at two seconds apart: a damaged frame counter is far
    /// from every other and must not earn a wide one.
    fn agree(&self, a: i64, b: i64, frames: u32) -> bool {
        // Forward only: a counter that went back (a reset, `Q`) is a new clock.
        let apart = if frames <= self.rate_hz * 2 {
            frames
        } else {
            0
        };
        let ms = f64::from(apart) * 1000.0 / f64::from(self.rate_hz);
        #[allow(clippy::cast_possible_truncation)]
        let drift = (ms * CLOCK_DRIFT) as i64;
        (a - b).abs() <= CLOCK_TOLERANCE_MS + drift
    }

    /// `Some(relearned)` when the timestamp agrees with the frame counter's clock.
    fn clock_agrees(&mut self, frame: u32, ts: u32) -> Option<bool> {
        let offset = self.offset_of(frame, ts);
        match self.offset {
            None => {
                self.offset = Some((offset, frame));
                Some(false)
            }
            Some((o, f)) if self.agree(offset, o, frame.wrapping_sub(f)) => {
                self.offset = Some((offset, frame));
                self.candidate = None;
                Some(false)
            }
            Some(_) => {
                let n = match self.candidate {
                    Some((c, n)) if (offset - c).abs() <= CLOCK_TOLERANCE_MS => n + 1,
                    _ => 1,
                };
                self.candidate = Some((offset, n));
                if n >= CLOCK_RELEARN {
                    self.offset = Some((offset, frame));
                    self.candidate = None;
                    Some(true)
                } else {
                    None
                }
            }
        }
    }

    /// Adds a record; the frames it completes (the previous frame when this
    /// record starts a new one; more when it confirms the clock of records held).
    pub fn push(&mut self, record: DataRecord) -> Vec<CheckedFrame> {
        let (Some(raw), Some(ts)) = (record.values.frame_count, record.values.timestamp_ms) else {
            return self.push_checked(record).into_iter().collect();
        };
        if self.offset.is_some() {
            return self.push_checked(record).into_iter().collect();
        }
        // No clock yet: it is the one two records agree on.
        let offset = self.offset_of(raw, ts);
        let Some(agreed) = self
            .unconfirmed
            .iter()
            .filter_map(|(r, o)| Some((*o, r.values.frame_count?)))
            .find(|(o, f)| self.agree(offset, *o, raw.wrapping_sub(*f)))
        else {
            if self.unconfirmed.len() >= MAX_UNCONFIRMED {
                self.unconfirmed.remove(0);
                self.stats.rejected_records += 1;
            }
            self.unconfirmed.push((record, offset));
            return Vec::new();
        };
        self.offset = Some(agreed);
        let mut done = Vec::new();
        for (r, _) in std::mem::take(&mut self.unconfirmed) {
            done.extend(self.push_checked(r));
        }
        done.extend(self.push_checked(record));
        done
    }

    fn push_checked(&mut self, record: DataRecord) -> Option<CheckedFrame> {
        let Some(raw) = record.values.frame_count else {
            self.stats.rejected_records += 1;
            return None;
        };
        if let Some(ts) = record.values.timestamp_ms {
            match self.clock_agrees(raw, ts) {
                None => {
                    self.stats.rejected_records += 1;
                    return None;
                }
                Some(true) => {
                    // A new clock (e.g. after `Q`): the frame counter restarts too.
                    let done = self.flush();
                    self.last_frame = None;
                    self.last_raw = None;
                    self.epoch = 0;
                    self.current = Some((raw, vec![record]));
                    return done;
                }
                Some(false) => {}
            }
        }
        match &mut self.current {
            Some((count, records)) if *count == raw => {
                records.push(record);
                None
            }
            _ => {
                let done = self.flush();
                self.current = Some((raw, vec![record]));
                done
            }
        }
    }

    /// Passes on the frame being gathered (when the stream pauses or ends).
    pub fn flush(&mut self) -> Option<CheckedFrame> {
        let (raw, records) = self.current.take()?;
        let n = records.len() as u64;
        // Unwrap the 32-bit counter.
        if let Some(last) = self.last_raw
            && raw < last
            && last - raw > u32::MAX / 2
        {
            self.epoch += 1;
        }
        let frame = (self.epoch << 32) | u64::from(raw);
        if self.last_frame.is_some_and(|last| frame <= last) {
            self.stats.rejected_records += n;
            return None;
        }
        let mut seen = [0u8; MAX_STATION as usize];
        for r in &records {
            if let Some(c) = seen.get_mut(usize::from(r.station.saturating_sub(1))) {
                *c = c.saturating_add(1);
            }
        }
        let mut kept: Vec<DataRecord> = Vec::with_capacity(records.len());
        for r in records {
            let unique = seen
                .get(usize::from(r.station.saturating_sub(1)))
                .is_some_and(|c| *c == 1);
            let ascending = kept.last().is_none_or(|k| k.station < r.station);
            if unique && ascending {
                kept.push(r);
            }
        }
        self.stats.rejected_records += n - kept.len() as u64;
        if kept.is_empty() {
            return None;
        }
        if let Some(last) = self.last_frame {
            self.stats.dropped_frames += frame - last - 1;
        }
        self.last_frame = Some(frame);
        self.last_raw = Some(raw);
        self.stats.frames += 1;
        Some(CheckedFrame {
            frame,
            timestamp_ms: kept[0].values.timestamp_ms,
            records: kept,
        })
    }
}

/// Bounds of receiver motion between two frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    /// Fastest believable receiver speed, mm/s.
    pub max_speed_mm_s: f64,
    /// Fastest believable turn, degrees per second.
    pub max_turn_deg_s: f64,
    /// Allowance on top of the speed bound (noise, distortion), mm.
    pub position_margin_mm: f64,
    /// Allowance on top of the turn bound, degrees.
    pub angle_margin_deg: f64,
}

impl Default for Plausibility {
    /// 5 m/s and 3000 °/s: beyond a hand's motion, far below what a damaged float gives.
    fn default() -> Self {
        Self {
            max_speed_mm_s: 5000.0,
            max_turn_deg_s: 3000.0,
            position_margin_mm: 5.0,
            angle_margin_deg: 5.0,
        }
    }
}

/// What [`MotionCheck::check`] says of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Believable from the last pose; it confirms the station's tentative poses.
    Plausible,
    /// The position jumped to (near) its mirror image: a hemisphere flip. The
    /// sample is real (the unit reports it so), and is kept; like `Plausible`
    /// it confirms the tentative poses before it.
    HemisphereFlip,
    /// Beyond the bounds: a damaged record.
    Implausible,
    /// Nothing believed to judge it by yet (the station's first pose, or one
    /// plausible from tentative ones but not yet enough of them): believed once
    /// the next poses are plausible from it.
    Tentative,
    /// It contradicts the station's tentative poses, which are refuted (they, or
    /// it, are damaged): it is tentative itself, and needs two plausible poses
    /// after it to be believed, so that two damaged records alike cannot outvote
    /// a sound one.
    Refutes,
}

/// Consecutive implausible samples of a station after which its motion is
/// judged afresh (a receiver that really moved, e.g. while out of range).
const RELEARN_AFTER: u32 = 3;

#[derive(Debug, Clone, Copy, Default)]
struct Track {
    last: Option<(u64, Pose)>,
    confirmed: bool,
    /// Plausible poses still needed before the tentative ones are believed.
    needed: u8,
    refused: u32,
}

impl Track {
    fn tentative(frame: u64, pose: Pose, needed: u8) -> Self {
        Self {
            last: Some((frame, pose)),
            confirmed: false,
            needed,
            refused: 0,
        }
    }
}

/// Per-station motion check.
#[derive(Debug, Clone)]
pub struct MotionCheck {
    bounds: Plausibility,
    rate_hz: f64,
    tracks: Vec<Track>,
}

impl MotionCheck {
    /// A check at this sampling rate.
    pub fn new(bounds: Plausibility, rate_hz: u32) -> Self {
        Self {
            bounds,
            rate_hz: f64::from(rate_hz.max(1)),
            tracks: vec![Track::default(); usize::from(MAX_STATION)],
        }
    }

    /// Forgets a station (its tentative poses were dropped unconfirmed).
    pub fn forget(&mut self, station: Station) {
        if let Some(t) = station
            .checked_sub(1)
            .and_then(|i| self.tracks.get_mut(usize::from(i)))
        {
            *t = Track::default();
        }
    }

    /// Whether a station's last pose is believed.
    pub fn confirmed(&self, station: Station) -> bool {
        station
            .checked_sub(1)
            .and_then(|i| self.tracks.get(usize::from(i)))
            .is_some_and(|t| t.confirmed)
    }

    /// Checks a station's pose (mm) at a frame against its last believed (or
    /// tentative) one.
    pub fn check(&mut self, station: Station, frame: u64, pose: &Pose) -> Verdict {
        let Some(track) = station
            .checked_sub(1)
            .and_then(|i| self.tracks.get_mut(usize::from(i)))
        else {
            return Verdict::Implausible;
        };
        let finite = pose.translation.iter().all(|x| x.is_finite())
            && pose.rotation.matrix().iter().all(|x| x.is_finite());
        if !finite {
            return Verdict::Implausible;
        }
        let Some((last_frame, last)) = track.last else {
            *track = Track::tentative(frame, *pose, 1);
            return Verdict::Tentative;
        };
        let dt = frame.saturating_sub(last_frame).max(1) as f64 / self.rate_hz;
        let reach = self.bounds.max_speed_mm_s * dt + self.bounds.position_margin_mm;
        let turn = self.bounds.max_turn_deg_s * dt + self.bounds.angle_margin_deg;
        let p: Vector3 = pose.translation;
        let moved = (p - last.translation).norm();
        let mirrored = (p + last.translation).norm();
        let turned = angle_between(&last.rotation, &pose.rotation).to_degrees();
        let verdict = if moved > reach && mirrored <= reach && turned <= turn {
            Verdict::HemisphereFlip
        } else if moved <= reach && turned <= turn {
            Verdict::Plausible
        } else {
            Verdict::Implausible
        };
        if !track.confirmed {
            if verdict == Verdict::Implausible {
                *track = Track::tentative(frame, *pose, 2);
                return Verdict::Refutes;
            }
            track.last = Some((frame, *pose));
            track.needed = track.needed.saturating_sub(1);
            if track.needed > 0 {
                return Verdict::Tentative;
            }
            track.confirmed = true;
            return verdict;
        }
        if verdict == Verdict::Implausible {
            track.refused += 1;
            if track.refused > RELEARN_AFTER {
                *track = Track::tentative(frame, *pose, 2);
                return Verdict::Tentative;
            }
            return Verdict::Implausible;
        }
        track.last = Some((frame, *pose));
        track.refused = 0;
        verdict
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Values;
    use phalanx_core::pose::Euler;

    fn rec(station: Station, frame: u32) -> DataRecord {
        DataRecord {
            station,
            command: b'C',
            flag: None,
            values: Values {
                frame_count: Some(frame),
                timestamp_ms: Some(u32::try_from(u64::from(frame) * 1000 / 240).unwrap() + 7),
                ..Values::default()
            },
        }
    }

    fn run(records: Vec<DataRecord>) -> (Vec<CheckedFrame>, AssemblerStats) {
        let mut a = Assembler::new(240);
        let mut out: Vec<CheckedFrame> = records.into_iter().flat_map(|r| a.push(r)).collect();
        out.extend(a.flush());
        (out, a.stats())
    }

    #[test]
    fn groups_frames_and_counts_gaps() {
        let (frames, stats) = run(vec![rec(1, 10), rec(2, 10), rec(1, 11), rec(2, 14)]);
        assert_eq!(frames.len(), 3);
        assert_eq!(frames[2].frame, 14);
        assert_eq!(stats.dropped_frames, 2);
        assert_eq!(stats.rejected_records, 0);
    }

    #[test]
    fn a_damaged_station_byte_loses_both_copies_not_a_frame() {
        // Station 1's byte damaged into 3: both "3"s go, 2 and 4 stay.
        let (frames, stats) = run(vec![rec(3, 5), rec(2, 5), rec(3, 5), rec(4, 5)]);
        let stations: Vec<Station> = frames[0].records.iter().map(|r| r.station).collect();
        assert_eq!(stations, vec![2, 4]);
        assert_eq!(stats.rejected_records, 2);
    }

    #[test]
    fn a_damaged_frame_counter_disagrees_with_the_timestamp() {
        let mut bad = rec(2, 5);
        bad.values.frame_count = Some(5 ^ 0x100);
        let (frames, stats) = run(vec![rec(1, 5), bad, rec(3, 5), rec(1, 6)]);
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[0].records.len(), 2);
        assert_eq!(stats.rejected_records, 1);
        assert_eq!(stats.dropped_frames, 0);
    }

    #[test]
    fn a_clock_that_drifts_a_little_agrees_with_itself_but_a_frame_off_does_not() {
        // Frames 4.3 ms apart by the timestamp, 4.17 ms by the counter at 240 Hz
        // (a host-paced unit): 3 % drift, every record kept.
        let mut records: Vec<DataRecord> = (0..500).map(|f| rec(1, f)).collect();
        for (f, r) in records.iter_mut().enumerate() {
            r.values.timestamp_ms = Some(u32::try_from(f * 43 / 10).unwrap());
        }
        let (frames, stats) = run(records.clone());
        assert_eq!((frames.len(), stats.rejected_records), (500, 0));
        // One frame counter damaged by one frame: refused.
        records[200].values.frame_count = Some(201);
        let (frames, stats) = run(records);
        assert_eq!((frames.len(), stats.rejected_records), (499, 1));
    }

    #[test]
    fn a_reset_clock_is_adopted_after_a_few_records() {
        let mut records: Vec<DataRecord> = (100..103).map(|f| rec(1, f)).collect();
        records.extend((0..5).map(|f| rec(1, f)));
        for r in &mut records[3..] {
            r.values.timestamp_ms = r.values.timestamp_ms.map(|t| t - 7);
        }
        let (frames, stats) = run(records);
        assert_eq!(stats.rejected_records, 2);
        assert_eq!(frames.last().unwrap().frame, 4);
    }

    #[test]
    fn motion_check_tells_flips_from_damage() {
        let mut m = MotionCheck::new(Plausibility::default(), 240);
        let pose = |x: f64, az: f64| {
            Pose::from_liberty(Vector3::new(x, 20.0, 30.0), Euler::from_deg(az, 0.0, 0.0))
        };
        assert_eq!(m.check(1, 0, &pose(300.0, 0.0)), Verdict::Tentative);
        assert_eq!(m.check(1, 1, &pose(301.0, 1.0)), Verdict::Plausible);
        let mirror = Pose::from_liberty(
            Vector3::new(-301.0, -20.0, -30.0),
            Euler::from_deg(1.0, 0.0, 0.0),
        );
        assert_eq!(m.check(1, 2, &mirror), Verdict::HemisphereFlip);
        assert_eq!(m.check(2, 0, &pose(300.0, 0.0)), Verdict::Tentative);
        assert_eq!(m.check(2, 1, &pose(301.0, 0.0)), Verdict::Plausible);
        assert_eq!(m.check(2, 2, &pose(300.0 * 1.5, 0.0)), Verdict::Implausible);
        assert_eq!(m.check(2, 3, &pose(300.0, 90.0)), Verdict::Implausible);
        assert_eq!(m.check(2, 4, &pose(302.0, 0.5)), Verdict::Plausible);
        // A first pose the next one contradicts is refuted; that one needs two
        // plausible poses after it.
        assert_eq!(m.check(3, 0, &pose(900.0, 0.0)), Verdict::Tentative);
        assert_eq!(m.check(3, 1, &pose(300.0, 0.0)), Verdict::Refutes);
        assert_eq!(m.check(3, 2, &pose(301.0, 0.0)), Verdict::Tentative);
        assert_eq!(m.check(3, 3, &pose(302.0, 0.0)), Verdict::Plausible);
    }
}

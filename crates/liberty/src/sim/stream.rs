//! Output: the sampling clock (240 or 120 Hz, or as fast as the link allows),
//! continuous output (`C`, p. 62) and single records (`P`, p. 63), what each
//! record reports (tip offsets p. 37, alignment p. 24, boresight p. 26,
//! source mounting frame p. 31, hemisphere p. 33, direction cosines p. 10)
//! and the injected faults.

use super::{Fault, Pacing, SimulatedLiberty};
use crate::ascii;
use crate::protocol::{self, Format, Rate};
use crate::record::{self, DataRecord, Values};
use crate::transport::{Transport, TransportError};
use phalanx_core::math::{UnitQuaternion, Vector3};
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, MAX_STATION, Station};
use rand::Rng;
use std::sync::PoisonError;
use std::time::{Duration, Instant};

/// The sampling clock: which period is due and the frame count and time stamp it reports.
#[derive(Debug, Clone)]
pub(super) struct Clock {
    pub(super) pacing: Pacing,
    pub(super) epoch: Instant,
    /// Periods counted before the last rate change.
    pub(super) base: u64,
    /// Milliseconds elapsed before the last rate change.
    pub(super) base_ms: u64,
    pub(super) rate_hz: u32,
    pub(super) fast_count: u64,
    pub(super) frame_zero: u64,
    pub(super) time_zero_ms: u64,
}

impl Clock {
    pub(super) fn new(pacing: Pacing, rate: Rate) -> Self {
        Self {
            pacing,
            epoch: Instant::now(),
            base: 0,
            base_ms: 0,
            rate_hz: rate.hz(),
            fast_count: 0,
            frame_zero: 0,
            time_zero_ms: 0,
        }
    }

    /// Sampling periods since power-on.
    pub(super) fn count(&self, now: Instant) -> u64 {
        match self.pacing {
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            Pacing::RealTime => {
                self.base
                    + (now.saturating_duration_since(self.epoch).as_secs_f64()
                        * f64::from(self.rate_hz)) as u64
            }
            Pacing::AsFastAsLinkAllows => self.fast_count,
        }
    }

    pub(super) fn next_due(&self, count: u64) -> Instant {
        let periods = (count + 1).saturating_sub(self.base);
        self.epoch + Duration::from_secs_f64(periods as f64 / f64::from(self.rate_hz))
    }

    pub(super) fn ms_at(&self, count: u64) -> u64 {
        self.base_ms + count.saturating_sub(self.base) * 1000 / u64::from(self.rate_hz)
    }

    pub(super) fn set_rate(&mut self, rate: Rate) {
        let now = Instant::now();
        let count = self.count(now);
        self.base_ms = self.ms_at(count);
        self.base = count;
        self.epoch = now;
        self.rate_hz = rate.hz();
    }

    pub(super) fn reset(&mut self, frames: bool, time: bool) {
        let count = self.count(Instant::now());
        if frames {
            self.frame_zero = count;
        }
        if time {
            self.time_zero_ms = self.ms_at(count);
        }
    }

    #[allow(clippy::cast_possible_truncation)]
    pub(super) fn frame_count(&self, count: u64) -> u32 {
        count.wrapping_sub(self.frame_zero) as u32
    }

    #[allow(clippy::cast_possible_truncation)]
    pub(super) fn timestamp_ms(&self, count: u64) -> u32 {
        self.ms_at(count).wrapping_sub(self.time_zero_ms) as u32
    }
}

impl SimulatedLiberty {
    pub(super) fn stream(&mut self, transport: &mut dyn Transport) -> Result<(), TransportError> {
        match self.config.pacing {
            Pacing::RealTime => {
                // Every period gets its frame; a simulator more than a second late (a
                // stalled host) skips ahead as a unit's buffer would.
                let count = self.clock.count(Instant::now());
                let mut next = self.last_emitted.map_or(count, |l| l + 1);
                if count.saturating_sub(next) > u64::from(self.clock.rate_hz) {
                    let skipped = count - next;
                    self.pull(skipped);
                    self.report.frames_not_sent += skipped;
                    next = count;
                }
                while next <= count && self.continuous {
                    self.emit(transport, b'C', next, 1)?;
                    next += 1;
                }
            }
            Pacing::AsFastAsLinkAllows => {
                for _ in 0..32 {
                    if !self.continuous {
                        break;
                    }
                    let count = self.clock.fast_count;
                    if self.emit(transport, b'C', count, 1)? {
                        self.clock.fast_count += 1;
                    }
                }
            }
        }
        Ok(())
    }

    #[allow(clippy::needless_pass_by_value)]
    pub(super) fn apply_fault(&mut self, fault: Fault) -> bool {
        let idx = |s: Station| usize::from(s.clamp(1, MAX_STATION) - 1);
        match fault {
            Fault::Garbage(n) => self.pending_garbage += n,
            Fault::DropStation { station, frames } => self.drop_station[idx(station)] = frames,
            Fault::HemisphereFlip { station, frames } => self.flip_station[idx(station)] = frames,
            Fault::Distortion {
                station,
                level,
                frames,
            } => self.distortion[idx(station)] = (level.min(2), frames),
            Fault::Silent(d) => self.silent_until = Some(Instant::now() + d),
            Fault::Corrupt(p) => self.corrupt = p.clamp(0.0, 1.0),
            Fault::Disconnect => return true,
        }
        false
    }

    pub(super) fn send(
        &mut self,
        transport: &mut dyn Transport,
        bytes: &[u8],
    ) -> Result<bool, TransportError> {
        let mut out;
        let bytes = if self.corrupt > 0.0 {
            out = Vec::with_capacity(bytes.len() + 8);
            for &b in bytes {
                if self.rng.random_bool(self.corrupt) {
                    match self.rng.random_range(0..3) {
                        0 => {
                            out.push(self.rng.random());
                            out.push(b);
                        }
                        1 => out.push(b ^ self.rng.random_range(1..=255u8)),
                        _ => {}
                    }
                } else {
                    out.push(b);
                }
            }
            &out[..]
        } else {
            bytes
        };
        match transport.write_all(bytes) {
            Ok(()) => {
                self.report.bytes += bytes.len() as u64;
                Ok(true)
            }
            // A full link drops output, as a unit streaming to nobody does.
            Err(TransportError::Io { source, .. })
                if source.kind() == std::io::ErrorKind::TimedOut =>
            {
                Ok(false)
            }
            Err(e) => Err(e),
        }
    }

    /// Pulls the frame for this output: `periods` source frames (a live subject
    /// moves on in real time), the last one kept.
    pub(super) fn pull(&mut self, periods: u64) -> Option<Frame> {
        if let Some(f) = self.held.take() {
            self.last_frame = Some(f);
            return self.last_frame.clone();
        }
        if !self.ended {
            let mut source = self.source.lock().unwrap_or_else(PoisonError::into_inner);
            for _ in 0..periods.clamp(1, 240) {
                if let Some(f) = source.next_frame() {
                    self.last_frame = Some(f);
                } else {
                    self.ended = true;
                    break;
                }
            }
        }
        self.last_frame.clone()
    }

    pub(super) fn emit(
        &mut self,
        transport: &mut dyn Transport,
        command: u8,
        count: u64,
        periods: u64,
    ) -> Result<bool, TransportError> {
        let ended_before = self.ended;
        let frame = if command == b'P' {
            // A single record shows the current pose without moving the source on,
            // so that a driver's start-up `P` costs a replay no frame.
            if self.last_frame.is_none() && self.held.is_none() {
                self.held = self.pull(1);
                self.held.clone()
            } else {
                self.held.clone().or_else(|| self.last_frame.clone())
            }
        } else {
            self.pull(periods)
        };
        if self.ended && !ended_before && command == b'C' {
            // A recording played out: stop streaming, keep answering commands.
            self.continuous = false;
            return Ok(false);
        }
        self.last_emitted = Some(count);
        if self.pending_garbage > 0 {
            let garbage: Vec<u8> = (0..std::mem::take(&mut self.pending_garbage))
                .map(|_| self.rng.random())
                .collect();
            self.send(transport, &garbage)?;
        }
        let Some(frame) = frame else {
            return Ok(false);
        };
        let frame_count = self.clock.frame_count(count);
        let timestamp = self.clock.timestamp_ms(count);
        let active = self.detected & self.state.enabled;
        let mut out = Vec::new();
        for station in 1..=MAX_STATION {
            let i = usize::from(station - 1);
            if active & (1 << i) == 0 {
                continue;
            }
            let Some(sample) = frame.sample(station) else {
                continue;
            };
            self.last_true[i] = Some(sample.pose);
            if self.drop_station[i] > 0 {
                self.drop_station[i] -= 1;
                continue;
            }
            let flip = self.flip_station[i] > 0;
            self.flip_station[i] = self.flip_station[i].saturating_sub(1);
            let distortion = match &mut self.distortion[i] {
                (level, n) if *n > 0 => {
                    *n -= 1;
                    *level
                }
                _ => self.config.distortion.min(2),
            };
            let values = self.values(i, &sample.pose, flip, frame_count, timestamp, distortion);
            let rec = DataRecord {
                station,
                command,
                flag: sample
                    .flag
                    .filter(|c| u8::try_from(*c).is_ok_and(protocol::is_runtime_letter)),
                values,
            };
            let list = &self.state.stations[i].list;
            match self.state.format {
                Format::Binary => out.extend(record::encode_data(&rec, list)),
                Format::Ascii => out.extend(ascii::encode_record(&rec, list).into_bytes()),
            }
        }
        self.report.frames += 1;
        if !self.send(transport, &out)? {
            self.report.frames_not_sent += 1;
        }
        Ok(true)
    }

    #[allow(clippy::cast_possible_truncation)]
    pub(super) fn values(
        &mut self,
        i: usize,
        true_pose: &Pose,
        flip: bool,
        frame_count: u32,
        timestamp: u32,
        distortion: u8,
    ) -> Values {
        let s = &self.state.stations[i];
        let mut r = true_pose.rotation;
        let mut p = true_pose.translation
            + r * (Vector3::from(s.tip_offset) * self.state.units.mm_per_unit());
        if let Some((ra, o)) = s.alignment_frame {
            p = ra.inverse() * (p - o);
            r = ra.inverse() * r;
        }
        if let Some(b) = s.boresight {
            r = b * r;
        }
        let [az, el, roll] = self.state.mounting;
        r = Euler::from_deg(az, el, roll).to_rotation().inverse() * r;
        // The field cannot tell p from -p: report the solution in the hemisphere,
        // or, tracking (a zero zenith), the one nearest the last reported.
        let zenith = Vector3::from(s.hemisphere);
        let reference = if zenith == Vector3::zeros() {
            self.last_reported[i].unwrap_or_else(Vector3::x)
        } else {
            zenith
        };
        if p.dot(&reference) < 0.0 {
            p = -p;
        }
        self.last_reported[i] = Some(p);
        if flip {
            p = -p;
        }
        let p = p / self.state.units.mm_per_unit();
        let e = Euler::from_rotation(&r).to_deg();
        let q = UnitQuaternion::from_rotation_matrix(&r);
        let m = r.matrix();
        Values {
            position: Some([p.x as f32, p.y as f32, p.z as f32]),
            euler_deg: Some([e[0] as f32, e[1] as f32, e[2] as f32]),
            // The sensor's x, y, z axes in turn: the columns of R (p. 10).
            direction_cosines: Some(std::array::from_fn(|k| m[(k % 3, k / 3)] as f32)),
            quaternion: Some([q.w as f32, q.i as f32, q.j as f32, q.k as f32]),
            timestamp_ms: Some(timestamp),
            frame_count: Some(frame_count),
            stylus: Some(0),
            distortion: Some(i32::from(distortion)),
            external_sync: Some(0),
        }
    }
}

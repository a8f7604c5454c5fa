//! One device frame of the finger as OpenIGTLink messages (FORMATS.md): a `TRANSFORM`
//! per finger segment known in the frame (`dorsum`, `proximal`, `middle`, `distal`:
//! the segment's frame, origin at its proximal joint, mm) and per raw receiver
//! (`station_N`: the receiver's pose as the device reports it), all stamped with the
//! device's clock.

use crate::message::Timestamp;
use crate::server::FrameMessages;
use phalanx_core::kinematics::segments::SegmentFrames;
use phalanx_core::pose::Pose;
use phalanx_core::sample::Frame;
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// Device time to OpenIGTLink time stamps: the host's clock is read once, at the first
/// frame; every stamp after it is that instant plus the device's own time since, so the
/// stamps keep the device clock's spacing (no host jitter) and a client can tell which
/// device frame a message belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeviceClock {
    /// Seconds since 1970 at device time 0, once known.
    epoch_s: Option<f64>,
}

impl DeviceClock {
    /// A clock whose epoch is fixed: device time 0 is `epoch_s` seconds since 1970.
    pub fn with_epoch(epoch_s: f64) -> Self {
        Self {
            epoch_s: Some(epoch_s),
        }
    }

    /// Seconds since 1970 at device time 0 (`None` before the first frame).
    pub fn epoch_s(&self) -> Option<f64> {
        self.epoch_s
    }

    /// The stamp of device time `t_s`; the first call fixes the epoch from the host clock.
    pub fn stamp(&mut self, t_s: f64) -> Timestamp {
        let epoch = *self.epoch_s.get_or_insert_with(|| {
            let now = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64());
            now - t_s
        });
        Timestamp::from_secs(epoch + t_s)
    }
}

/// The device name of a raw receiver.
pub fn station_name(station: u8) -> String {
    format!("station_{station}")
}

/// The messages of one device frame: the known segments, then every receiver of the
/// frame. `born` is when the frame arrived from the device.
pub fn frame_messages(
    clock: &mut DeviceClock,
    born: Instant,
    frame: &Frame,
    segments: &SegmentFrames,
) -> FrameMessages {
    named_frame_messages(
        clock,
        born,
        frame,
        segments
            .known()
            .map(|(segment, pose)| (segment.name(), pose)),
    )
}

/// The messages of one device frame: a `TRANSFORM` per named pose, then every
/// receiver of the frame (`station_N`).
pub fn named_frame_messages<'a, S: AsRef<str>>(
    clock: &mut DeviceClock,
    born: Instant,
    frame: &Frame,
    poses: impl IntoIterator<Item = (S, &'a Pose)>,
) -> FrameMessages {
    let stamp = clock.stamp(frame.t_s);
    let mut out = FrameMessages::new(born);
    for (name, pose) in poses {
        out.push_transform(name.as_ref(), stamp, &pose.rotation, &pose.translation);
    }
    for s in &frame.samples {
        out.push_transform(
            &station_name(s.station),
            stamp,
            &s.pose.rotation,
            &s.pose.translation,
        );
    }
    out
}

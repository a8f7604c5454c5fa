//! A Liberty on a port: its samples grouped into frames and streamed, with the
//! driver's figures in the status bar.

use super::{Clock, DeviceCommand, DeviceEvent, DeviceStats, Exit};
use phalanx_core::sample::{Frame, Sample};
use phalanx_liberty::driver::{Driver, DriverEvent, Link};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError};
use std::time::{Duration, Instant};

/// How often the status bar hears from a Liberty.
const STATS_EVERY: Duration = Duration::from_millis(500);

/// Streams a running Liberty: its samples grouped into frames (a frame is
/// complete when a sample of a later frame arrives, since the unit sends a
/// frame's stations back to back), sent without waiting: a full channel loses the
/// frame, as the unit does not wait either.
pub(super) fn run_liberty(
    mut driver: Driver,
    name: &str,
    link: Link,
    rate_hz: f64,
    clock: &mut Clock,
    events: &SyncSender<DeviceEvent>,
    commands: &Receiver<DeviceCommand>,
) -> Exit {
    let mut stats = DeviceStats {
        name: name.to_owned(),
        link: format!("{link}, streaming"),
        ..DeviceStats::default()
    };
    let mut consumer_dropped = 0u64;
    let mut current: Option<Frame> = None;
    let mut last_stats = Instant::now();
    loop {
        loop {
            match commands.try_recv() {
                // A real hand does what it likes, and its receivers are where they are.
                Ok(
                    DeviceCommand::Activity(_)
                    | DeviceCommand::Simulate { .. }
                    | DeviceCommand::SimulateHand { .. }
                    | DeviceCommand::HandActivity(_),
                ) => {}
                Ok(DeviceCommand::Switch(to)) => {
                    driver.stop();
                    return Exit::Switch(to);
                }
                Ok(DeviceCommand::Stop) | Err(TryRecvError::Disconnected) => {
                    driver.stop();
                    return Exit::Stop;
                }
                Err(TryRecvError::Empty) => break,
            }
        }
        match driver.events().recv_timeout(Duration::from_millis(20)) {
            Ok(DriverEvent::Sample(s)) => {
                if current.as_ref().is_some_and(|f| f.frame != s.frame)
                    && let Some(done) = current.take()
                    && !push(
                        events,
                        clock.stamp(done, rate_hz),
                        &mut stats,
                        &mut consumer_dropped,
                    )
                {
                    driver.stop();
                    return Exit::Stop;
                }
                add(&mut current, &s);
            }
            Ok(DriverEvent::Distortion { station, level, .. }) => {
                if let Some(slot) = stats.distortion.iter_mut().find(|(s, _)| *s == station) {
                    slot.1 = level;
                } else {
                    stats.distortion.push((station, level));
                    stats.distortion.sort_unstable();
                }
            }
            Ok(DriverEvent::Silent { since_last_byte }) => {
                stats.link = format!("{link}, silent for {} ms", since_last_byte.as_millis());
            }
            Ok(DriverEvent::Resumed) => stats.link = format!("{link}, streaming"),
            Ok(DriverEvent::Disconnected { reason, .. }) => {
                // Everything received before the disconnect was delivered: the
                // last frame is complete as far as it will ever be.
                if let Some(done) = current.take() {
                    push(
                        events,
                        clock.stamp(done, rate_hz),
                        &mut stats,
                        &mut consumer_dropped,
                    );
                }
                return failed(
                    events,
                    &mut stats,
                    &driver,
                    consumer_dropped,
                    link,
                    format!("{name}: disconnected ({reason})"),
                );
            }
            Ok(_) | Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                // The reader thread ended without a word: treat as a disconnect.
                return failed(
                    events,
                    &mut stats,
                    &driver,
                    consumer_dropped,
                    link,
                    format!("{name}: the Liberty driver stopped"),
                );
            }
        }
        if last_stats.elapsed() >= STATS_EVERY {
            last_stats = Instant::now();
            update(&mut stats, &driver, consumer_dropped);
            if events.send(DeviceEvent::Stats(stats.clone())).is_err() {
                driver.stop();
                return Exit::Stop;
            }
        }
    }
}

/// Reports a Liberty that stopped streaming.
fn failed(
    events: &SyncSender<DeviceEvent>,
    stats: &mut DeviceStats,
    driver: &Driver,
    consumer_dropped: u64,
    link: Link,
    message: String,
) -> Exit {
    update(stats, driver, consumer_dropped);
    stats.rate_hz = 0.0;
    stats.link = format!("{link}, disconnected");
    let _ = events.send(DeviceEvent::Stats(stats.clone()));
    if events.send(DeviceEvent::Failed(message)).is_err() {
        return Exit::Stop;
    }
    Exit::Failed
}

/// Sends a frame without waiting; `false` when the session has gone.
fn push(
    events: &SyncSender<DeviceEvent>,
    frame: Frame,
    stats: &mut DeviceStats,
    consumer_dropped: &mut u64,
) -> bool {
    stats.frames += 1;
    match events.try_send(DeviceEvent::Frame(frame, None)) {
        Ok(()) => true,
        Err(TrySendError::Full(_)) => {
            *consumer_dropped += 1;
            true
        }
        Err(TrySendError::Disconnected(_)) => false,
    }
}

/// The driver's figures into the status bar's: frames the unit's counter says
/// are missing plus the frames the session could not take.
fn update(stats: &mut DeviceStats, driver: &Driver, consumer_dropped: u64) {
    let s = driver.stats();
    stats.rate_hz = s.rate_hz;
    stats.dropped = s.dropped_frames + consumer_dropped;
    stats.resyncs = s.resyncs;
}

fn add(current: &mut Option<Frame>, s: &Sample) {
    current
        .get_or_insert_with(|| Frame::new(s.frame, s.t_s))
        .insert(s.station, s.pose, s.flag);
}

//! The simulated Liberty: the simulated subject (`phalanx_synth`) paced at the
//! device's rate, remade for another hand or other stations.

use super::{Clock, DeviceCommand, DeviceEvent, DeviceInfo, DeviceKind, DeviceStats, Exit};
use phalanx_core::capture::DeviceSettings;
use phalanx_core::sample::{Frame, Hand, Station, StationMap};
use phalanx_synth::hand::{HandLive, HandSubject};
use phalanx_synth::{LiveSubject, SimConfig, Subject};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError};
use std::time::{Duration, Instant};

/// The simulated subject and what it was made from, so that it can be remade
/// for another hand or other stations.
pub(super) struct Simulated {
    hand: LiveSubject,
    /// The whole hand, once a hand session asked for it: it streams instead.
    whole: Option<HandLive>,
    subject: String,
    seed: u64,
    speed: f64,
}

/// The simulated subject's grasp starts on the metronome's first beat: the
/// studio's metronome starts with the grasp recording (see `Metronome`).
const SIMULATED_GRASP_LEAD_S: f64 = 0.0;

impl Simulated {
    pub(super) fn new(
        subject: &str,
        seed: u64,
        speed: f64,
        hand: Hand,
        stations: StationMap,
    ) -> Self {
        let config = SimConfig {
            seed,
            hand,
            stations,
            ..SimConfig::default()
        };
        let live = LiveSubject::new(Subject::from_id(subject, seed), config)
            .with_grasp_lead(SIMULATED_GRASP_LEAD_S);
        Self {
            hand: live,
            whole: None,
            subject: subject.to_owned(),
            seed,
            speed,
        }
    }

    pub(super) fn info(&self) -> DeviceInfo {
        DeviceInfo {
            kind: DeviceKind::Simulated,
            name: "simulated".into(),
            rate_hz: self.hand.config().rate_hz,
            stations: self.hand.config().stations.clone(),
            truth: Some(self.hand.truth()),
            hand: Some(self.hand.config().hand),
            settings: Some(DeviceSettings {
                link: "simulated".to_owned(),
                rate_hz: Some(self.hand.config().rate_hz),
                ..DeviceSettings::default()
            }),
        }
    }
}

/// The stations of the simulated unit of a hand session (a 16-station Liberty).
pub const SIMULATED_HAND_STATIONS: u8 = 16;

impl Simulated {
    /// The whole hand of this subject and seed (`phalanx simulate --digits`'s),
    /// made at its first use; its receivers then carry `map`.
    fn simulate_hand(&mut self, hand: Hand, map: Vec<(Station, phalanx_synth::hand::Carrier)>) {
        if self.whole.as_ref().is_none_or(|w| w.config().hand != hand) {
            let config = SimConfig {
                seed: self.seed,
                hand,
                ..SimConfig::default()
            };
            let stations: Vec<Station> = (1..=SIMULATED_HAND_STATIONS).collect();
            let mut live = HandLive::new(
                HandSubject::random(&self.subject, self.seed),
                &config,
                &stations,
            );
            // The hand's clock starts where the finger's is, so that frames run on.
            while live.time_s() < self.hand.time_s() {
                live.next_frame();
            }
            self.whole = Some(live);
        }
        if let Some(w) = self.whole.as_mut() {
            w.set_map(map);
        }
    }

    /// The next frame and, for the single finger, its true joints.
    fn next(&mut self) -> (Frame, Option<phalanx_core::capture::JointPositions>) {
        if let Some(w) = self.whole.as_mut() {
            (w.next_frame(), None)
        } else {
            let frame = self.hand.next_frame();
            (frame, Some(self.hand.true_joints()))
        }
    }
}

pub(super) fn run_simulated(
    mut sim: Simulated,
    clock: &mut Clock,
    events: &SyncSender<DeviceEvent>,
    commands: &Receiver<DeviceCommand>,
) -> Exit {
    let speed = sim.speed;
    let paced = speed.is_finite() && speed > 0.0;
    let mut rate_hz = sim.hand.config().rate_hz;
    let mut stats = DeviceStats {
        name: "simulated".into(),
        link: "simulated, in process".into(),
        ..DeviceStats::default()
    };
    // Pacing restarts from `start` whenever the subject is remade.
    let mut start = Instant::now();
    let mut paced_frames = 0u64;
    let mut window_start = start;
    let mut window_frames = 0u64;
    loop {
        loop {
            match commands.try_recv() {
                Ok(DeviceCommand::Activity(a)) => sim.hand.set_activity(a),
                Ok(DeviceCommand::SimulateHand { hand, map }) => sim.simulate_hand(hand, map),
                Ok(DeviceCommand::HandActivity(a)) => {
                    if let Some(w) = sim.whole.as_mut() {
                        w.set_activity(a);
                    }
                }
                Ok(DeviceCommand::Simulate { hand, stations }) => {
                    sim = Simulated::new(&sim.subject, sim.seed, speed, hand, stations);
                    rate_hz = sim.hand.config().rate_hz;
                    clock.new_device();
                    start = Instant::now();
                    paced_frames = 0;
                    if events
                        .send(DeviceEvent::Opened(Box::new(sim.info())))
                        .is_err()
                    {
                        return Exit::Stop;
                    }
                }
                Ok(DeviceCommand::Switch(to)) => return Exit::Switch(to),
                Ok(DeviceCommand::Stop) | Err(TryRecvError::Disconnected) => return Exit::Stop,
                Err(TryRecvError::Empty) => break,
            }
        }
        let (frame, truth) = sim.next();
        let frame = clock.stamp(frame, rate_hz);
        stats.frames += 1;
        paced_frames += 1;
        window_frames += 1;
        let event = DeviceEvent::Frame(frame, truth);
        if paced {
            match events.try_send(event) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) => stats.dropped += 1,
                Err(TrySendError::Disconnected(_)) => return Exit::Stop,
            }
        } else if events.send(event).is_err() {
            return Exit::Stop;
        }
        let now = Instant::now();
        let elapsed = now.duration_since(window_start);
        if elapsed >= Duration::from_millis(500) {
            // Device frames per wall second, divided by the speed-up: the rate
            // the device would show in real time.
            let per_s = window_frames as f64 / elapsed.as_secs_f64();
            stats.rate_hz = if paced { per_s / speed } else { per_s };
            window_start = now;
            window_frames = 0;
            if events.send(DeviceEvent::Stats(stats.clone())).is_err() {
                return Exit::Stop;
            }
        }
        if paced {
            // Deadline pacing from the start, so sleep jitter does not accumulate.
            let period = Duration::from_secs_f64(1.0 / (rate_hz * speed));
            let due = start + period.mul_f64(paced_frames as f64);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
    }
}

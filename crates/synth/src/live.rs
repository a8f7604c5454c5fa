//! The frame-by-frame generator: a subject that follows instructions, seen by a Liberty.
//! `simulate_session` records from it, the simulated device and the studio stream from it.

use super::SimConfig;
use super::motion::{
    FreeMotion, GraspProgram, PivotSwing, Wave, blend_pose, hand_offset, ramp, stylus_pose,
};
use super::realism::{DeviceError, Mount};
use super::rng::{Draw, rng_for};
use super::subject::{ChainGeometry, JointAngles, SegmentMotions, Subject};
use phalanx_core::capture::{JointAxes, JointPositions, Truth};
use phalanx_core::math::{Matrix3, Point3, Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Hand, Segment};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// What the subject (and the experimenter with the stylus) is doing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Activity {
    /// Hand resting at the reference posture (drifting slowly), stylus parked on the table.
    Rest,
    /// The experimenter swings the stylus about its tip resting in a dimple (thesis 3-1-1).
    StylusPivot,
    /// The static reference posture: hand flat, finger stretched, held still (thesis 2-2-3).
    Reference,
    /// The stylus tip rests on a landmark (`tip`, `dip`, `pip`, `mp`) while the hand holds the
    /// reference posture, swaying a little. An unknown label leaves the stylus parked.
    Landmark(String),
    /// Grasps on the two-second beat (thesis 3-2-2): a hold, then the configured number of
    /// cycles, then holding open.
    Grasp,
    /// Free, surgery-like movement of hand and finger with only the `dorsum` and `distal`
    /// receivers on (thesis chapter 5).
    TwoReceiverTrial,
}

/// How long the subject takes to move from one activity into the next.
pub const TRANSITION_S: f64 = 0.5;
/// Time per notch of the target task: one second moving, the rest on the notch.
pub const REACH_S: f64 = 2.5;
/// Holding open before the first grasp.
pub(crate) const GRASP_LEAD_S: f64 = 1.0;

/// The true state of the (right-hand) chain at one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueState {
    /// The hand frame `H` in the world: the reference placement moved by drift, sway or the
    /// trial's movement.
    pub hand_in_world: Pose,
    /// The joint angles.
    pub angles: JointAngles,
    /// The stylus receiver's true pose, world frame.
    pub stylus: Pose,
}

/// The reflection that turns the simulated right hand into a left hand: through the
/// sagittal plane of the reference posture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mirror {
    /// `I − 2 n nᵀ`, `n` the sagittal plane's normal.
    pub matrix: Matrix3,
    /// A point of the plane (the reference MP centre).
    pub origin: Point3,
}

impl Mirror {
    /// The reflection through the plane with unit normal `normal` through `origin`.
    pub fn new(normal: &Vector3, origin: Point3) -> Self {
        let n = normal.normalize();
        Self {
            matrix: Matrix3::identity() - 2.0 * n * n.transpose(),
            origin,
        }
    }

    /// The mirror image of a point.
    pub fn point(&self, p: &Point3) -> Point3 {
        self.origin + self.matrix * (p - self.origin)
    }

    /// The mirror image of a receiver pose: the image of every point fixed to it at `q` is
    /// fixed to the image pose at `matrix · q`, and the image rotation is proper.
    pub fn pose(&self, pose: &Pose) -> Pose {
        let r = self.matrix * pose.rotation.matrix() * self.matrix;
        Pose::new(
            Rotation3::from_matrix_unchecked(r),
            self.point(&Point3::from(pose.translation)).coords,
        )
    }

    /// The mirror image of a joint axis, still positive in flexion (an axial vector).
    pub fn axis(&self, a: &Vector3) -> Vector3 {
        -(self.matrix * a)
    }

    /// The mirror image of every joint position.
    pub fn joints(&self, j: &JointPositions) -> JointPositions {
        JointPositions {
            mp: self.point(&j.mp),
            pip: self.point(&j.pip),
            dip: self.point(&j.dip),
            tip: self.point(&j.tip),
        }
    }
}

/// What is blended across a change of activity.
#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    /// Motion of `H` relative to its reference placement, in `H`.
    hand_offset: Pose,
    angles: JointAngles,
    /// World pose of the stylus receiver.
    stylus: Pose,
}

/// A simulated subject streaming Liberty frames at `rate_hz`, doing what it is told.
///
/// ```
/// use phalanx_synth::{Activity, LiveSubject, SimConfig, Subject};
/// let mut live = LiveSubject::new(Subject::preset("A").unwrap(), SimConfig::default());
/// live.set_activity(Activity::Grasp);
/// let frames: Vec<_> = (0..240).map(|_| live.next_frame()).collect();
/// assert_eq!(frames.len(), 240);
/// assert!((frames[239].t_s - 239.0 / 240.0).abs() < 1e-12);
/// ```
#[derive(Debug, Clone)]
pub struct LiveSubject {
    subject: Subject,
    config: SimConfig,
    geometry: ChainGeometry,
    hand_reference: Pose,
    mirror: Option<Mirror>,
    noise: ChaCha8Rng,
    drift_rot: Wave,
    drift_shift: Wave,
    sway_rot: Wave,
    sway_shift: Wave,
    trial_rot: Wave,
    trial_shift: Wave,
    trial_angles: FreeMotion,
    wrist: Point3,
    pivot: PivotSwing,
    pivot_point: Point3,
    parked: Pose,
    grasp: GraspProgram,
    activity: Activity,
    /// The evaluation task of thesis 4-2-3 (not an [`Activity`]: only sessions record it):
    /// the fingertip touches these notches in turn.
    reaching: Option<Vec<u32>>,
    started_s: f64,
    from: State,
    frame: u64,
    last: State,
    last_joints: JointPositions,
    /// The set-up's systematic error and field distortion, when on.
    device_error: Option<DeviceError>,
    /// The non-repeatable part of the artefact: per sliding receiver (proximal, middle,
    /// distal), a wave for its slide and one for its turn, each of RMS 1.
    artefact_waves: [Wave; 6],
}

impl LiveSubject {
    /// A subject at rest, frame counter at 0. Out-of-range settings are made safe (see
    /// [`SimConfig::sanitized`]); use [`SimConfig::validate`] to reject them instead.
    pub fn new(subject: Subject, config: SimConfig) -> Self {
        let config = config.sanitized();
        let geometry = subject.geometry();
        let hand_reference = subject.hand_in_world();
        let mirror = (config.hand == Hand::Left).then(|| {
            Mirror::new(
                &(hand_reference.rotation * Vector3::y()),
                subject.mp_in_world_mm,
            )
        });
        let mut motion = rng_for(config.seed, 0x6d6f);
        let deg = 1f64.to_radians();
        let drift_rot = Wave::new(
            &mut motion,
            &[(0.3 * deg, 0.02, 0.06), (0.15 * deg, 0.08, 0.15)],
        );
        let drift_shift = Wave::new(&mut motion, &[(0.8, 0.02, 0.06), (0.3, 0.08, 0.15)]);
        let sway_rot = Wave::new(&mut motion, &[(0.25 * deg, 0.2, 0.5)]);
        let sway_shift = Wave::new(&mut motion, &[(0.4, 0.2, 0.5)]);
        let trial_rot = Wave::new(
            &mut motion,
            &[(12.0 * deg, 0.05, 0.15), (4.0 * deg, 0.2, 0.4)],
        );
        let trial_shift = Wave::new(&mut motion, &[(20.0, 0.05, 0.15), (6.0, 0.2, 0.4)]);
        let trial_angles = FreeMotion::new(&mut motion, subject.grasp.dip_ratio);
        let pivot = PivotSwing::new(&mut motion);
        let grasp = GraspProgram::new(
            config.seed,
            &subject.grasp,
            config.grasp_cycles,
            config.hyperextension,
            GRASP_LEAD_S,
        );
        let pivot_point = hand_reference.transform_point(&Point3::new(20.0, 110.0, -14.0));
        let park_tip = hand_reference.transform_point(&Point3::new(-10.0, 150.0, -12.0));
        let parked = stylus_pose(
            &subject.stylus_tip_in_sensor_mm,
            &park_tip,
            std::f64::consts::FRAC_PI_2,
            subject.finger_azimuth_deg.to_radians() + std::f64::consts::PI,
            0.0,
        );
        let noise = rng_for(config.seed, 0x6e6f);
        let stations: Vec<u8> = config.stations.iter().map(|(_, s)| s).collect();
        let device_error = DeviceError::new(
            config.tracker_error.as_ref(),
            config.distortion.as_ref(),
            &stations,
            config.seed,
        );
        // Its own stream, so the motions and the noise above stay what they were. Two
        // sinusoids of amplitude 1/√3 per component: an RMS of 1 for the vector; periods
        // of 2-5 s, so each grasp of the two-second beat gets a different artefact.
        let mut variation = rng_for(config.seed, 0x7661);
        let a = 1.0 / 3f64.sqrt();
        let artefact_waves =
            std::array::from_fn(|_| Wave::new(&mut variation, &[(a, 0.2, 0.5), (a, 0.2, 0.5)]));
        let mut live = Self {
            subject,
            config,
            geometry,
            hand_reference,
            mirror,
            noise,
            drift_rot,
            drift_shift,
            sway_rot,
            sway_shift,
            trial_rot,
            trial_shift,
            trial_angles,
            wrist: Point3::new(-75.0, 0.0, 5.0),
            pivot,
            pivot_point,
            parked,
            grasp,
            activity: Activity::Rest,
            reaching: None,
            started_s: 0.0,
            from: State {
                hand_offset: Pose::identity(),
                angles: JointAngles::default(),
                stylus: parked,
            },
            frame: 0,
            last: State {
                hand_offset: Pose::identity(),
                angles: JointAngles::default(),
                stylus: parked,
            },
            last_joints: JointPositions {
                mp: Point3::origin(),
                pip: Point3::origin(),
                dip: Point3::origin(),
                tip: Point3::origin(),
            },
            device_error,
            artefact_waves,
        };
        live.from = live.target(0.0, 0.0);
        live.last = live.from;
        live.last_joints = live.joints_in_world(&live.last);
        live
    }

    /// The same subject holding open for `lead_s` before the first grasp (the default is one
    /// second, what recorded sessions start with). A subject following a metronome that
    /// starts with the recording flexes on the first beat: a lead of zero.
    #[must_use]
    pub fn with_grasp_lead(mut self, lead_s: f64) -> Self {
        self.grasp = self.grasp.with_lead(lead_s);
        self
    }

    /// The subject being simulated.
    pub fn subject(&self) -> &Subject {
        &self.subject
    }

    /// The (sanitised) configuration in use.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The chain's fixed geometry in the hand frame.
    pub fn geometry(&self) -> &ChainGeometry {
        &self.geometry
    }

    /// The left-hand reflection, if this is a left hand.
    pub fn mirror(&self) -> Option<&Mirror> {
        self.mirror.as_ref()
    }

    /// What the subject is doing.
    pub fn activity(&self) -> &Activity {
        &self.activity
    }

    /// The frame counter of the next frame.
    pub fn frame_counter(&self) -> u64 {
        self.frame
    }

    /// Device time of the next frame, seconds.
    pub fn time_s(&self) -> f64 {
        self.frame as f64 / self.config.rate_hz
    }

    /// Seconds since the current activity began (at the next frame).
    pub fn activity_time_s(&self) -> f64 {
        self.time_s() - self.started_s
    }

    /// The end of the grasp program (hold, cycles), seconds from the start of `Grasp`.
    pub fn grasp_end_s(&self) -> f64 {
        self.grasp.end_s()
    }

    /// Tells the subject to do something else. The subject moves over smoothly in
    /// [`TRANSITION_S`]; setting the current activity again restarts it.
    pub fn set_activity(&mut self, activity: Activity) {
        let t = self.time_s();
        self.from = self.state(t);
        self.activity = activity;
        self.reaching = None;
        self.started_s = t;
    }

    /// Starts the target task (thesis 4-2-3): the hand rests still at its reference placement
    /// and the fingertip touches the notches `target_N` in the order given, [`REACH_S`] each:
    /// a one-second move, then holding on the notch. [`LiveSubject::activity`] reads `Rest`.
    pub fn reach_targets(&mut self, notches: Vec<u32>) {
        self.set_activity(Activity::Rest);
        self.reaching = Some(notches);
    }

    /// The next frame: every mapped station (only `dorsum` and `distal` in the two-receiver
    /// trial), with noise, soft-tissue artefact and dropouts as configured.
    pub fn next_frame(&mut self) -> Frame {
        let t = self.time_s();
        let state = self.state(t);
        let motions = self.subject.segment_motions(&self.geometry, &state.angles);
        let hand = self.hand_reference.compose(&state.hand_offset);
        let mut frame = Frame::new(self.frame, t);
        let two_receiver = self.activity == Activity::TwoReceiverTrial;
        let stations: Vec<(Segment, u8)> = self.config.stations.iter().collect();
        for (segment, station) in stations {
            if two_receiver && !matches!(segment, Segment::Dorsum | Segment::Distal) {
                continue;
            }
            let pose = match segment {
                Segment::Stylus => state.stylus,
                other => hand.compose(&self.receiver_in_hand(other, &motions, &state.angles, t)),
            };
            let noisy = self.add_noise(&pose);
            let out = self.mirror.as_ref().map_or(noisy, |m| m.pose(&noisy));
            // The device's own error is a function of the pose it sees, so it comes after
            // the mirror (a left hand is a left hand to the transmitter).
            let out = self
                .device_error
                .as_ref()
                .map_or(out, |e| e.apply(station, &out));
            frame.insert(station, out, None);
        }
        self.drop_out(&mut frame);
        self.last = state;
        self.last_joints = self.joints_in_world(&state);
        self.frame += 1;
        frame
    }

    /// The true joint centres and fingertip at the last frame (before the first frame: now),
    /// world frame, mirrored for a left hand.
    pub fn true_joints(&self) -> JointPositions {
        self.last_joints
    }

    /// The true state of the right-hand chain at the last frame. For a left hand the data
    /// are its image under [`LiveSubject::mirror`].
    pub fn true_state(&self) -> TrueState {
        TrueState {
            hand_in_world: self.hand_reference.compose(&self.last.hand_offset),
            angles: self.last.angles,
            stylus: self.last.stylus,
        }
    }

    /// The ground truth of `truth.json`: the reference posture in the world frame (mirrored
    /// for a left hand), MP's pure flexion axis, bone lengths, and the stylus tip.
    pub fn truth(&self) -> Truth {
        let h = &self.hand_reference;
        let c = &self.geometry.centres;
        let reference = JointPositions {
            mp: h.transform_point(&c.mp),
            pip: h.transform_point(&c.pip),
            dip: h.transform_point(&c.dip),
            tip: h.transform_point(&c.tip),
        };
        let a = &self.geometry.axes;
        let axes = JointAxes {
            mp: h.transform_vector(&a.mp),
            pip: h.transform_vector(&a.pip),
            dip: h.transform_vector(&a.dip),
        };
        let q = self.subject.stylus_tip_in_sensor_mm;
        match &self.mirror {
            None => Truth {
                reference,
                axes,
                lengths_mm: self.subject.lengths_mm,
                stylus_tip_in_sensor_mm: q,
            },
            Some(m) => Truth {
                reference: m.joints(&reference),
                axes: JointAxes {
                    mp: m.axis(&axes.mp),
                    pip: m.axis(&axes.pip),
                    dip: m.axis(&axes.dip),
                },
                lengths_mm: self.subject.lengths_mm,
                stylus_tip_in_sensor_mm: m.matrix * q,
            },
        }
    }

    /// A receiver's true pose in `H`: its mount carried by its segment, then the skin's
    /// slide (with its non-repeatable part at `t_s`, when configured).
    fn receiver_in_hand(
        &self,
        segment: Segment,
        motions: &SegmentMotions,
        angles: &JointAngles,
        t_s: f64,
    ) -> Pose {
        let r = &self.subject.receivers;
        let peak = &self.subject.grasp;
        let variation = self.config.artefact_variation;
        let sta = |soft: &super::subject::SoftTissue, flexion_rad: f64, full_deg: f64, k: usize| {
            let f = self.config.soft_tissue * flexion_rad / full_deg.to_radians();
            let (mut shift, mut tilt) = (soft.shift_mm, soft.tilt_deg);
            if variation > 0.0 {
                shift += self.artefact_waves[2 * k].at(t_s) * (variation * shift.norm());
                tilt += self.artefact_waves[2 * k + 1].at(t_s) * (variation * tilt.norm());
            }
            Pose::new(Rotation3::new(tilt.map(f64::to_radians) * f), shift * f)
        };
        match segment {
            Segment::Proximal => motions.proximal.compose(&r.proximal).compose(&sta(
                &self.subject.soft_tissue_proximal,
                angles.mp_rad + angles.pip_rad,
                peak.mp_peak_deg + peak.pip_peak_deg,
                0,
            )),
            Segment::Middle => motions.middle.compose(&r.middle).compose(&sta(
                &self.subject.soft_tissue_middle,
                angles.pip_rad + angles.dip_rad,
                peak.pip_peak_deg * (1.0 + peak.dip_ratio),
                1,
            )),
            Segment::Distal => {
                let on_nail = motions.distal.compose(&r.distal);
                match self.config.distal_mount {
                    Mount::Nail => on_nail,
                    Mount::Skin => on_nail.compose(&sta(
                        &self.subject.soft_tissue_distal,
                        angles.dip_rad,
                        peak.pip_peak_deg * peak.dip_ratio,
                        2,
                    )),
                }
            }
            Segment::Dorsum | Segment::Stylus => r.dorsum,
        }
    }

    fn joints_in_world(&self, state: &State) -> JointPositions {
        let motions = self.subject.segment_motions(&self.geometry, &state.angles);
        let hand = self.hand_reference.compose(&state.hand_offset);
        let j = Subject::joints_in_hand(&self.geometry, &motions);
        let world = JointPositions {
            mp: hand.transform_point(&j.mp),
            pip: hand.transform_point(&j.pip),
            dip: hand.transform_point(&j.dip),
            tip: hand.transform_point(&j.tip),
        };
        self.mirror.as_ref().map_or(world, |m| m.joints(&world))
    }

    fn add_noise(&mut self, pose: &Pose) -> Pose {
        add_white_noise(&mut self.noise, &self.config, pose)
    }

    fn drop_out(&mut self, frame: &mut Frame) {
        drop_one_row(&mut self.noise, self.config.dropout_prob, frame);
    }

    /// The state at `t_s`: the current activity's target, blended in from where the subject
    /// was when it was told.
    fn state(&self, t_s: f64) -> State {
        let tau = t_s - self.started_s;
        let target = self.target(t_s, tau);
        let s = ramp(tau / TRANSITION_S);
        State {
            hand_offset: blend_pose(&self.from.hand_offset, &target.hand_offset, s),
            angles: self.from.angles.lerp(&target.angles, s),
            stylus: blend_pose(&self.from.stylus, &target.stylus, s),
        }
    }

    /// Where the current activity wants hand, finger and stylus at `t_s` (`tau_s` into it).
    fn target(&self, t_s: f64, tau_s: f64) -> State {
        let drift = if self.config.drift { 1.0 } else { 0.0 };
        let drift_offset = || {
            hand_offset(
                &Point3::origin(),
                &(self.drift_rot.at(t_s) * drift),
                &(self.drift_shift.at(t_s) * drift),
            )
        };
        let rest = JointAngles::default();
        if let Some(notches) = &self.reaching {
            return State {
                hand_offset: Pose::identity(),
                angles: self.reach_angles(notches, tau_s),
                stylus: self.parked,
            };
        }
        match &self.activity {
            Activity::Rest | Activity::Grasp => State {
                hand_offset: drift_offset(),
                angles: if self.activity == Activity::Grasp {
                    self.grasp.at(tau_s)
                } else {
                    rest
                },
                stylus: self.parked,
            },
            Activity::Reference => State {
                hand_offset: Pose::identity(),
                angles: rest,
                stylus: self.parked,
            },
            Activity::StylusPivot => {
                let (tilt, heading, spin) = self.pivot.at(tau_s);
                State {
                    hand_offset: drift_offset(),
                    angles: rest,
                    stylus: stylus_pose(
                        &self.subject.stylus_tip_in_sensor_mm,
                        &self.pivot_point,
                        tilt,
                        heading,
                        spin,
                    ),
                }
            }
            Activity::Landmark(label) => {
                let sway = hand_offset(
                    &Point3::origin(),
                    &(self.sway_rot.at(t_s) * drift),
                    &(self.sway_shift.at(t_s) * drift),
                );
                let hand_offset = drift_offset().compose(&sway);
                let wobble = 0.2f64.to_radians() * drift * (TAU * 0.7 * t_s).sin();
                let angles = JointAngles {
                    mp_rad: wobble,
                    pip_rad: 0.5 * wobble,
                    dip_rad: 0.3 * wobble,
                };
                let stylus = self.landmark_in_world(label, &hand_offset, &angles).map_or(
                    self.parked,
                    |tip| {
                        let (tilt, heading, spin) = self.landmark_hold(label, tau_s);
                        stylus_pose(
                            &self.subject.stylus_tip_in_sensor_mm,
                            &tip,
                            tilt,
                            heading,
                            spin,
                        )
                    },
                );
                State {
                    hand_offset,
                    angles,
                    stylus,
                }
            }
            Activity::TwoReceiverTrial => {
                let come_in = ramp(tau_s / 2.0);
                let moved = hand_offset(
                    &self.wrist,
                    &(self.trial_rot.at(tau_s) * come_in),
                    &(self.trial_shift.at(tau_s) * come_in),
                );
                State {
                    hand_offset: drift_offset().compose(&moved),
                    angles: self.trial_angles.at(tau_s),
                    stylus: self.parked,
                }
            }
        }
    }

    /// The finger posture that puts the fingertip on notch `n` (mm between thumb and index
    /// in the thesis's target, 20-120): the narrower, the more flexed.
    fn notch_posture(&self, n: u32) -> JointAngles {
        let f = ((120.0 - f64::from(n)) / 100.0).clamp(0.0, 1.0);
        let pip = 15.0 + 55.0 * f;
        JointAngles::from_deg(10.0 + 40.0 * f, pip, self.subject.grasp.dip_ratio * pip)
    }

    /// Notch `n` of the evaluation target, world frame (right-hand space): where the
    /// fingertip is in [`Self::notch_posture`] with the hand at its reference placement.
    fn notch(&self, n: u32) -> Point3 {
        let motions = self
            .subject
            .segment_motions(&self.geometry, &self.notch_posture(n));
        let tip = Subject::joints_in_hand(&self.geometry, &motions).tip;
        self.hand_reference.transform_point(&tip)
    }

    fn reach_angles(&self, notches: &[u32], tau_s: f64) -> JointAngles {
        let step = (tau_s / REACH_S).floor().max(0.0);
        let within = tau_s - step * REACH_S;
        // `step` is a non-negative whole number; past the last notch the finger stays there.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let k = step as usize;
        let posture = |k: usize| {
            notches
                .get(k.min(notches.len().saturating_sub(1)))
                .map_or(JointAngles::default(), |&n| self.notch_posture(n))
        };
        if k >= notches.len() {
            return posture(k);
        }
        let before = if k == 0 {
            JointAngles::default()
        } else {
            posture(k - 1)
        };
        before.lerp(&posture(k), ramp(within / 1.0))
    }

    /// A landmark's true position in the world (right-hand space), carried by its segment.
    fn landmark_in_world(
        &self,
        label: &str,
        hand_offset: &Pose,
        angles: &JointAngles,
    ) -> Option<Point3> {
        let l = &self.geometry.landmarks;
        let motions = self.subject.segment_motions(&self.geometry, angles);
        let in_hand = match label {
            "mp" => l.mp,
            "pip" => motions.proximal.transform_point(&l.pip),
            "dip" => motions.middle.transform_point(&l.dip),
            "tip" => motions.distal.transform_point(&l.tip),
            other => {
                let n = other.strip_prefix("target_")?.parse::<u32>().ok()?;
                return Some(self.notch(n));
            }
        };
        Some(
            self.hand_reference
                .compose(hand_offset)
                .transform_point(&in_hand),
        )
    }

    /// How the experimenter holds the stylus on a landmark: about 35° from vertical, from a
    /// side that depends on the label, with a slight wobble of the hand that holds it.
    fn landmark_hold(&self, label: &str, tau_s: f64) -> (f64, f64, f64) {
        let hash = label.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        });
        let mut rng = rng_for(self.config.seed ^ hash, 0x6c6d);
        let heading = self.subject.finger_azimuth_deg.to_radians() + rng.uniform(-1.2, 1.2);
        let tilt = rng.uniform(28.0, 42.0).to_radians();
        let spin = rng.uniform(-1.0, 1.0);
        let w = (TAU * 0.9 * tau_s).sin() * 2f64.to_radians();
        (tilt + w, heading + 0.5 * w, spin)
    }
}

/// White noise of the configured size on a pose: position `noise_pos_mm` and a
/// rotation vector of `noise_rot_deg` per axis (one simulator's draws, in this order:
/// shared by the single-finger and the whole-hand simulators).
pub(crate) fn add_white_noise(noise: &mut ChaCha8Rng, config: &SimConfig, pose: &Pose) -> Pose {
    let sd_mm = config.noise_pos_mm;
    let sd_rad = config.noise_rot_deg.to_radians();
    let dt = Vector3::new(noise.normal(), noise.normal(), noise.normal()) * sd_mm;
    let dw = Vector3::new(noise.normal(), noise.normal(), noise.normal()) * sd_rad;
    Pose::new(pose.rotation * Rotation3::new(dw), pose.translation + dt)
}

/// Each station row is lost with `dropout_prob`, one row at most per frame, so a frame
/// is never lost whole.
pub(crate) fn drop_one_row(noise: &mut ChaCha8Rng, dropout_prob: f64, frame: &mut Frame) {
    let n = frame.samples.len();
    let u = noise.uniform(0.0, 1.0);
    let which = noise.uniform(0.0, n as f64);
    if n >= 2 && u < dropout_prob * n as f64 {
        // `which` lies in [0, n): its floor is a valid index.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let i = (which.floor() as usize).min(n - 1);
        frame.samples.remove(i);
    }
}

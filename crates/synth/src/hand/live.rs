//! The frame-by-frame generator of a whole hand: one dorsum, five digits, the stylus,
//! seen by one Liberty whose stations are assigned to receivers as a pass needs.

use super::anatomy::{HandSubject, ThumbAngles, thumb_grasp_range};
use crate::SimConfig;
use crate::live::{Mirror, REACH_S, TRANSITION_S};
use crate::motion::{
    FreeMotion, GraspProgram, PivotSwing, Wave, blend_pose, hand_offset, ramp, stylus_pose,
};
use crate::realism::{DeviceError, Mount};
use crate::rng::{Draw, rng_for};
use crate::subject::{ChainGeometry, JointAngles, SoftTissue, Subject};
use phalanx_core::digit::Digit;
use phalanx_core::math::{Matrix3, Point3, Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Hand, Station};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::TAU;

/// Which receiver a station carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Carrier {
    /// The dorsum receiver.
    Dorsum,
    /// The stylus.
    Stylus,
    /// A digit's receiver on chain segment 0, 1 or 2 (a finger's proximal, middle,
    /// distal phalanx; the thumb's metacarpal, proximal, distal).
    Digit(Digit, usize),
}

/// What the stations carry on a hand whose staying receivers are `stations` while the
/// digits `on` wear the roaming `pairs` (one pair each, in order): the map
/// [`HandLive::set_map`] takes.
pub fn carriers(
    stations: &phalanx_core::hand::HandStations,
    pairs: &[[phalanx_core::sample::Station; 2]],
    on: &[Digit],
) -> Vec<(phalanx_core::sample::Station, Carrier)> {
    let mut m = vec![(stations.dorsum, Carrier::Dorsum)];
    m.extend(
        stations
            .distal
            .iter()
            .map(|&(d, s)| (s, Carrier::Digit(d, 2))),
    );
    m.extend(stations.stylus.map(|s| (s, Carrier::Stylus)));
    for (pair, &d) in pairs.iter().zip(on) {
        m.push((pair[0], Carrier::Digit(d, 0)));
        m.push((pair[1], Carrier::Digit(d, 1)));
    }
    m
}

/// What the hand (and the experimenter with the stylus) is doing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum HandActivity {
    /// At the reference posture, drifting slowly; the stylus parked.
    Rest,
    /// The stylus swung about its tip in a dimple.
    StylusPivot,
    /// The reference posture held still: hand flat, digits stretched.
    Reference,
    /// The stylus on one of a digit's landmarks.
    Landmark(Digit, String),
    /// Ten grasps of one digit at the two-second tempo (the thumb: flexion-extension,
    /// MP and IP mostly).
    Grasp(Digit),
    /// The thumb circling, five circles each way at [`CIRCLE_S`] a circle.
    Circumduction,
    /// The thumb tip touching these fingertips in turn, [`REACH_S`] each.
    Opposition(Vec<Digit>),
    /// Free motion of the whole hand and every digit.
    FreeMotion,
}

/// The thumb's circumduction: seconds a circle.
pub const CIRCLE_S: f64 = 4.0;
/// Circles each way.
pub const CIRCLES: usize = 5;
/// Holding open before the first grasp.
const GRASP_LEAD_S: f64 = 1.0;

/// Angles of one digit, radians: a finger's `[mp, 0, pip, dip]`, the thumb's
/// `[cmc fe, cmc aa, mp, ip]`.
pub type DigitAngles = [f64; 4];

#[derive(Debug, Clone, Copy, PartialEq)]
struct State {
    hand_offset: Pose,
    angles: [DigitAngles; 5],
    stylus: Pose,
}

fn slot(d: Digit) -> usize {
    Digit::ALL.iter().position(|&x| x == d).unwrap_or(0)
}

fn finger_angles(a: &DigitAngles) -> JointAngles {
    JointAngles {
        mp_rad: a[0],
        pip_rad: a[2],
        dip_rad: a[3],
    }
}

fn thumb_angles(a: &DigitAngles) -> ThumbAngles {
    ThumbAngles {
        fe: a[0],
        aa: a[1],
        mp: a[2],
        ip: a[3],
    }
}

fn lerp_angles(a: &[DigitAngles; 5], b: &[DigitAngles; 5], s: f64) -> [DigitAngles; 5] {
    std::array::from_fn(|d| std::array::from_fn(|k| a[d][k] + (b[d][k] - a[d][k]) * s))
}

/// A simulated hand streaming Liberty frames, doing what it is told.
#[derive(Debug, Clone)]
pub struct HandLive {
    subject: HandSubject,
    config: SimConfig,
    geometries: Vec<ChainGeometry>,
    hand_reference: Pose,
    mirror: Option<Mirror>,
    noise: ChaCha8Rng,
    drift_rot: Wave,
    drift_shift: Wave,
    sway_rot: Wave,
    sway_shift: Wave,
    trial_rot: Wave,
    trial_shift: Wave,
    free: Vec<FreeMotion>,
    thumb_free: [Wave; 2],
    wrist: Point3,
    pivot: PivotSwing,
    pivot_point: Point3,
    parked: Pose,
    grasps: Vec<GraspProgram>,
    opposition: Vec<(Digit, [DigitAngles; 5], f64)>,
    activity: HandActivity,
    started_s: f64,
    from: State,
    frame: u64,
    last: State,
    map: Vec<(Station, Carrier)>,
    device_error: Option<DeviceError>,
    artefact_waves: Vec<Wave>,
}

impl HandLive {
    /// A hand at rest, frame counter 0; `stations` every station the session uses
    /// (each keeps its own systematic error as it roams). The configuration's station
    /// map is not used: [`HandLive::set_map`] says which station carries what.
    pub fn new(subject: HandSubject, config: &SimConfig, stations: &[Station]) -> Self {
        let config = config.clone().sanitized();
        let geometries = subject
            .fingers
            .iter()
            .map(|f| f.subject.geometry())
            .collect();
        let hand_reference = subject.hand_in_world();
        let mirror = (config.hand == Hand::Left).then(|| {
            Mirror::new(
                &(hand_reference.rotation * Vector3::y()),
                subject.origin_in_world_mm,
            )
        });
        let mut motion = rng_for(config.seed, 0x686d);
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
        let free = subject
            .fingers
            .iter()
            .map(|f| FreeMotion::new(&mut motion, f.subject.grasp.dip_ratio))
            .collect();
        let thumb_free = [
            Wave::new(&mut motion, &[(1.0, 0.12, 0.3), (0.35, 0.4, 0.8)]),
            Wave::new(&mut motion, &[(1.0, 0.12, 0.3), (0.35, 0.4, 0.8)]),
        ];
        let pivot = PivotSwing::new(&mut motion);
        let mut grasps: Vec<GraspProgram> = vec![GraspProgram::new(
            config.seed ^ 0x7468,
            &thumb_grasp_range(&subject.thumb.grasp),
            config.grasp_cycles,
            false,
            GRASP_LEAD_S,
        )];
        for (k, f) in subject.fingers.iter().enumerate() {
            grasps.push(GraspProgram::new(
                config.seed ^ (0x6772 + k as u64),
                &f.subject.grasp,
                config.grasp_cycles,
                config.hyperextension,
                GRASP_LEAD_S,
            ));
        }
        let pivot_point = hand_reference.transform_point(&Point3::new(40.0, 130.0, -14.0));
        let park_tip = hand_reference.transform_point(&Point3::new(-10.0, 170.0, -12.0));
        let parked = stylus_pose(
            &subject.stylus_tip_in_sensor_mm,
            &park_tip,
            std::f64::consts::FRAC_PI_2,
            subject.azimuth_deg.to_radians() + std::f64::consts::PI,
            0.0,
        );
        let device_error = DeviceError::new(
            config.tracker_error.as_ref(),
            config.distortion.as_ref(),
            stations,
            config.seed,
        );
        let mut variation = rng_for(config.seed, 0x7662);
        let a = 1.0 / 3f64.sqrt();
        let artefact_waves = (0..30)
            .map(|_| Wave::new(&mut variation, &[(a, 0.2, 0.5), (a, 0.2, 0.5)]))
            .collect();
        let rest = State {
            hand_offset: Pose::identity(),
            angles: [[0.0; 4]; 5],
            stylus: parked,
        };
        let mut live = Self {
            subject,
            config,
            geometries,
            hand_reference,
            mirror,
            noise: rng_for(0, 0x686e),
            drift_rot,
            drift_shift,
            sway_rot,
            sway_shift,
            trial_rot,
            trial_shift,
            free,
            thumb_free,
            wrist: Point3::new(-120.0, -15.0, 5.0),
            pivot,
            pivot_point,
            parked,
            grasps,
            opposition: Vec::new(),
            activity: HandActivity::Rest,
            started_s: 0.0,
            from: rest,
            frame: 0,
            last: rest,
            map: Vec::new(),
            device_error,
            artefact_waves,
        };
        live.noise = rng_for(live.config.seed, 0x686e);
        // The opposition postures depend on the anatomy only: solved once.
        live.opposition = Digit::ALL[1..]
            .iter()
            .map(|&d| {
                let (angles, gap) = live.solve_opposition(d);
                (d, angles, gap)
            })
            .collect();
        live
    }

    /// The hand being simulated.
    pub fn subject(&self) -> &HandSubject {
        &self.subject
    }

    /// The (sanitised) configuration in use.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The left-hand reflection, if a left hand.
    pub fn mirror(&self) -> Option<&Mirror> {
        self.mirror.as_ref()
    }

    /// `H` in the world at the reference posture (right-hand space).
    pub fn hand_reference(&self) -> &Pose {
        &self.hand_reference
    }

    /// Which station carries which receiver from the next frame on.
    pub fn set_map(&mut self, map: Vec<(Station, Carrier)>) {
        self.map = map;
    }

    /// The end of the grasp program, seconds from the start of a `Grasp`.
    pub fn grasp_end_s(&self) -> f64 {
        self.grasps[0].end_s()
    }

    /// Device time of the next frame, seconds.
    pub fn time_s(&self) -> f64 {
        self.frame as f64 / self.config.rate_hz
    }

    /// How far apart the thumb tip and each fingertip stay in the opposition posture
    /// (0 when the solver put them together), mm.
    pub fn opposition_gaps_mm(&self) -> Vec<(Digit, f64)> {
        self.opposition.iter().map(|&(d, _, g)| (d, g)).collect()
    }

    /// Tells the hand to do something else (over [`TRANSITION_S`]).
    pub fn set_activity(&mut self, activity: HandActivity) {
        let t = self.time_s();
        self.from = self.state(t);
        self.activity = activity;
        self.started_s = t;
    }

    /// The next frame: every mapped station, with noise, artefact, the device's
    /// error and dropouts as configured.
    pub fn next_frame(&mut self) -> Frame {
        let t = self.time_s();
        let state = self.state(t);
        let hand = self.hand_reference.compose(&state.hand_offset);
        let mut frame = Frame::new(self.frame, t);
        let map = self.map.clone();
        for (station, carrier) in map {
            let pose = match carrier {
                Carrier::Stylus => state.stylus,
                Carrier::Dorsum => hand.compose(&self.subject.dorsum),
                Carrier::Digit(d, k) => hand.compose(&self.receiver_in_hand(d, k, &state, t)),
            };
            let noisy = self.add_noise(&pose);
            let out = self.mirror.as_ref().map_or(noisy, |m| m.pose(&noisy));
            let out = self
                .device_error
                .as_ref()
                .map_or(out, |e| e.apply(station, &out));
            frame.insert(station, out, None);
        }
        self.drop_out(&mut frame);
        self.last = state;
        self.frame += 1;
        frame
    }

    /// The true points (`mp`/`cmc` … `tip`) of a digit at the last frame, world frame,
    /// mirrored for a left hand.
    pub fn true_points(&self, digit: Digit) -> [Point3; 4] {
        self.points_in_world(digit, &self.last)
    }

    fn points_in_world(&self, digit: Digit, state: &State) -> [Point3; 4] {
        let hand = self.hand_reference.compose(&state.hand_offset);
        let in_hand = self.points_in_hand(digit, &state.angles[slot(digit)]);
        let world = in_hand.map(|p| hand.transform_point(&p));
        match &self.mirror {
            Some(m) => world.map(|p| m.point(&p)),
            None => world,
        }
    }

    /// A digit's four points in `H` at these angles.
    pub fn points_in_hand(&self, digit: Digit, a: &DigitAngles) -> [Point3; 4] {
        if digit.is_thumb() {
            return self.subject.thumb.points(&thumb_angles(a));
        }
        let k = slot(digit) - 1;
        let f = &self.subject.fingers[k];
        let g = &self.geometries[k];
        let m = f.subject.segment_motions(g, &finger_angles(a));
        let j = Subject::joints_in_hand(g, &m);
        [j.mp, j.pip, j.dip, j.tip].map(|p| f.frame.transform_point(&p))
    }

    /// The artefact's rigid slip, `drive_rad` of `full_deg`, with its non-repeatable part.
    fn slip(
        &self,
        soft: &SoftTissue,
        drive_rad: f64,
        full_deg: f64,
        wave: usize,
        t_s: f64,
    ) -> Pose {
        let f = self.config.soft_tissue * drive_rad / full_deg.to_radians();
        let (mut shift, mut tilt) = (soft.shift_mm, soft.tilt_deg);
        let v = self.config.artefact_variation;
        if v > 0.0 {
            shift += self.artefact_waves[2 * wave].at(t_s) * (v * shift.norm());
            tilt += self.artefact_waves[2 * wave + 1].at(t_s) * (v * tilt.norm());
        }
        Pose::new(Rotation3::new(tilt.map(f64::to_radians) * f), shift * f)
    }

    fn receiver_in_hand(&self, digit: Digit, k: usize, state: &State, t_s: f64) -> Pose {
        let a = &state.angles[slot(digit)];
        let wave = slot(digit) * 3 + k;
        let skin = self.config.distal_mount == Mount::Skin;
        if digit.is_thumb() {
            let th = &self.subject.thumb;
            let ta = thumb_angles(a);
            let (m, _) = th.motions(&ta);
            let seg = [m.proximal, m.middle, m.distal][k];
            let full = th.artefact_full_deg();
            let drive = [ta.fe + ta.mp, ta.mp + ta.ip, ta.ip][k];
            let on = seg.compose(&th.receivers[k]);
            return if k < 2 || skin {
                on.compose(&self.slip(&th.soft_tissue[k], drive, full[k], wave, t_s))
            } else {
                on
            };
        }
        let i = slot(digit) - 1;
        let f = &self.subject.fingers[i];
        let ja = finger_angles(a);
        let m = f.subject.segment_motions(&self.geometries[i], &ja);
        let r = &f.subject.receivers;
        let seg = [m.proximal, m.middle, m.distal][k];
        let receiver = [r.proximal, r.middle, r.distal][k];
        let soft = [
            &f.subject.soft_tissue_proximal,
            &f.subject.soft_tissue_middle,
            &f.subject.soft_tissue_distal,
        ][k];
        let full = f.subject.artefact_full_flexion_deg();
        let drive = [ja.mp_rad + ja.pip_rad, ja.pip_rad + ja.dip_rad, ja.dip_rad][k];
        let on = seg.compose(&receiver);
        let on = if k < 2 || skin {
            on.compose(&self.slip(soft, drive, full[k], wave, t_s))
        } else {
            on
        };
        f.frame.compose(&on)
    }

    fn add_noise(&mut self, pose: &Pose) -> Pose {
        crate::live::add_white_noise(&mut self.noise, &self.config, pose)
    }

    fn drop_out(&mut self, frame: &mut Frame) {
        crate::live::drop_one_row(&mut self.noise, self.config.dropout_prob, frame);
    }

    fn state(&self, t_s: f64) -> State {
        let tau = t_s - self.started_s;
        let target = self.target(t_s, tau);
        let s = ramp(tau / TRANSITION_S);
        State {
            hand_offset: blend_pose(&self.from.hand_offset, &target.hand_offset, s),
            angles: lerp_angles(&self.from.angles, &target.angles, s),
            stylus: blend_pose(&self.from.stylus, &target.stylus, s),
        }
    }

    fn drift(&self, t_s: f64) -> Pose {
        let d = if self.config.drift { 1.0 } else { 0.0 };
        hand_offset(
            &Point3::origin(),
            &(self.drift_rot.at(t_s) * d),
            &(self.drift_shift.at(t_s) * d),
        )
    }

    fn target(&self, t_s: f64, tau_s: f64) -> State {
        let rest = [[0.0; 4]; 5];
        let still = |angles| State {
            hand_offset: self.drift(t_s),
            angles,
            stylus: self.parked,
        };
        match &self.activity {
            HandActivity::Rest => still(rest),
            HandActivity::Reference => State {
                hand_offset: Pose::identity(),
                angles: rest,
                stylus: self.parked,
            },
            HandActivity::StylusPivot => {
                let (tilt, heading, spin) = self.pivot.at(tau_s);
                State {
                    stylus: stylus_pose(
                        &self.subject.stylus_tip_in_sensor_mm,
                        &self.pivot_point,
                        tilt,
                        heading,
                        spin,
                    ),
                    ..still(rest)
                }
            }
            HandActivity::Grasp(d) => {
                let mut angles = rest;
                let g = self.grasps[slot(*d)].at(tau_s);
                angles[slot(*d)] = if d.is_thumb() {
                    [g.dip_rad, 0.0, g.mp_rad, g.pip_rad]
                } else {
                    [g.mp_rad, 0.0, g.pip_rad, g.dip_rad]
                };
                still(angles)
            }
            HandActivity::Circumduction => {
                let c = &self.subject.thumb.circumduction;
                let omega = TAU / CIRCLE_S;
                let half = CIRCLES as f64 * CIRCLE_S;
                let phi = if tau_s < half {
                    omega * tau_s
                } else {
                    omega * (2.0 * half - tau_s)
                };
                let grow = ramp(tau_s / 1.0);
                let w = 5f64.to_radians() * (TAU * 0.3 * tau_s).sin();
                let mut angles = rest;
                angles[0] = [
                    (c.fe_centre_deg + grow * c.fe_amplitude_deg * phi.cos()).to_radians(),
                    (c.aa_centre_deg + grow * c.aa_amplitude_deg * phi.sin()).to_radians(),
                    10f64.to_radians() + w,
                    12f64.to_radians() + w,
                ];
                still(angles)
            }
            HandActivity::Opposition(fingers) => still(self.reach(fingers, tau_s)),
            HandActivity::FreeMotion => {
                let come_in = ramp(tau_s / 2.0);
                let moved = hand_offset(
                    &self.wrist,
                    &(self.trial_rot.at(tau_s) * come_in),
                    &(self.trial_shift.at(tau_s) * come_in),
                );
                let mut angles = rest;
                for (k, f) in self.free.iter().enumerate() {
                    let a = f.at(tau_s);
                    angles[k + 1] = [a.mp_rad, 0.0, a.pip_rad, a.dip_rad];
                }
                let (w, v) = (self.thumb_free[0].at(tau_s), self.thumb_free[1].at(tau_s));
                angles[0] = [
                    (12.0 + 20.0 * w.x).to_radians(),
                    (12.0 + 12.0 * w.y).to_radians(),
                    (20.0 + 15.0 * w.z).to_radians(),
                    (25.0 + 20.0 * v.x).to_radians(),
                ];
                let a = lerp_angles(&rest, &angles, come_in);
                State {
                    hand_offset: self.drift(t_s).compose(&moved),
                    angles: a,
                    stylus: self.parked,
                }
            }
            HandActivity::Landmark(d, label) => {
                let on = if self.config.drift { 1.0 } else { 0.0 };
                let sway = hand_offset(
                    &Point3::origin(),
                    &(self.sway_rot.at(t_s) * on),
                    &(self.sway_shift.at(t_s) * on),
                );
                let hand_offset = self.drift(t_s).compose(&sway);
                let wobble = 0.2f64.to_radians() * on * (TAU * 0.7 * t_s).sin();
                let mut angles = rest;
                angles[slot(*d)] = [wobble, 0.0, 0.5 * wobble, 0.3 * wobble];
                let stylus =
                    self.landmark_in_hand(*d, label, &angles[slot(*d)])
                        .map_or(self.parked, |p| {
                            let tip = self
                                .hand_reference
                                .compose(&hand_offset)
                                .transform_point(&p);
                            let (tilt, heading, spin) = self.landmark_hold(*d, label, tau_s);
                            stylus_pose(
                                &self.subject.stylus_tip_in_sensor_mm,
                                &tip,
                                tilt,
                                heading,
                                spin,
                            )
                        });
                State {
                    hand_offset,
                    angles,
                    stylus,
                }
            }
        }
    }

    /// The opposition postures of `fingers` in turn, [`REACH_S`] each: a one-second
    /// move, then holding; past the last, holding it.
    fn reach(&self, fingers: &[Digit], tau_s: f64) -> [DigitAngles; 5] {
        let rest = [[0.0; 4]; 5];
        let posture = |k: usize| {
            fingers
                .get(k.min(fingers.len().saturating_sub(1)))
                .and_then(|d| self.opposition.iter().find(|o| o.0 == *d))
                .map_or(rest, |o| o.1)
        };
        let step = (tau_s / REACH_S).floor().max(0.0);
        // A non-negative whole number.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let k = step as usize;
        if k >= fingers.len() {
            return posture(k);
        }
        let before = if k == 0 { rest } else { posture(k - 1) };
        lerp_angles(&before, &posture(k), ramp((tau_s - step * REACH_S) / 1.0))
    }

    /// The posture in which the thumb tip touches a finger's tip: the thumb's four
    /// angles and the finger's MP and PIP (DIP at its grasp ratio of PIP) by damped
    /// Gauss-Newton from a loose opposition posture, a weak pull towards that posture
    /// choosing among the many that touch; and the distance left, mm.
    fn solve_opposition(&self, finger: Digit) -> ([DigitAngles; 5], f64) {
        let i = slot(finger);
        let ratio = self.subject.fingers[i - 1].subject.grasp.dip_ratio;
        let prior = [0.6, 0.5, 0.35, 0.35, 0.9, 0.9];
        let lo = [-0.6, -0.3, -0.2, -0.3, 0.0, 0.0];
        let hi = [1.3, 1.0, 1.05, 1.55, 1.6, 1.75];
        let pose = |x: &[f64; 6]| {
            let mut a = [[0.0; 4]; 5];
            a[0] = [x[0], x[1], x[2], x[3]];
            a[i] = [x[4], 0.0, x[5], ratio * x[5]];
            a
        };
        let gap = |x: &[f64; 6]| {
            let a = pose(x);
            self.points_in_hand(Digit::Thumb, &a[0])[3] - self.points_in_hand(finger, &a[i])[3]
        };
        // A weight of 1 mm per 0.5 rad off the prior.
        let w = 2.0;
        let mut x = prior;
        for _ in 0..100 {
            let r0 = gap(&x);
            let mut jt = nalgebra::SMatrix::<f64, 6, 3>::zeros();
            for k in 0..6 {
                let mut xk = x;
                xk[k] += 1e-6;
                let dr = (gap(&xk) - r0) / 1e-6;
                for c in 0..3 {
                    jt[(k, c)] = dr[c];
                }
            }
            let mut a = jt * jt.transpose();
            let mut b = -(jt * r0);
            for k in 0..6 {
                a[(k, k)] += w * w + 1e-3;
                b[k] -= w * w * (x[k] - prior[k]);
            }
            let Some(step) = a.lu().solve(&b) else { break };
            for k in 0..6 {
                x[k] = (x[k] + step[k]).clamp(lo[k], hi[k]);
            }
            if step.norm() < 1e-10 {
                break;
            }
        }
        // The prior's pull leaves a small gap: close it with the thumb alone.
        for _ in 0..50 {
            let r0 = gap(&x);
            let mut jt = nalgebra::SMatrix::<f64, 4, 3>::zeros();
            for k in 0..4 {
                let mut xk = x;
                xk[k] += 1e-6;
                let dr = (gap(&xk) - r0) / 1e-6;
                for c in 0..3 {
                    jt[(k, c)] = dr[c];
                }
            }
            let mut a = jt * jt.transpose();
            for k in 0..4 {
                a[(k, k)] += 1e-4;
            }
            let Some(step) = a.lu().solve(&(-(jt * r0))) else {
                break;
            };
            for k in 0..4 {
                x[k] = (x[k] + step[k]).clamp(lo[k], hi[k]);
            }
            if r0.norm() < 1e-9 {
                break;
            }
        }
        (pose(&x), gap(&x).norm())
    }

    /// A landmark of a digit in `H` at these angles.
    fn landmark_in_hand(&self, digit: Digit, label: &str, a: &DigitAngles) -> Option<Point3> {
        if digit.is_thumb() {
            let th = &self.subject.thumb;
            let (m, fe) = th.motions(&thumb_angles(a));
            let l = &th.landmarks;
            return match label {
                "cmc" => Some(fe.transform_point(&l[0])),
                "mp" => Some(m.proximal.transform_point(&l[1])),
                "ip" => Some(m.middle.transform_point(&l[2])),
                "tip" => Some(m.distal.transform_point(&l[3])),
                _ => None,
            };
        }
        let i = slot(digit) - 1;
        let f = &self.subject.fingers[i];
        let g = &self.geometries[i];
        let m = f.subject.segment_motions(g, &finger_angles(a));
        let l = &g.landmarks;
        let p = match label {
            "mp" => l.mp,
            "pip" => m.proximal.transform_point(&l.pip),
            "dip" => m.middle.transform_point(&l.dip),
            "tip" => m.distal.transform_point(&l.tip),
            _ => return None,
        };
        Some(f.frame.transform_point(&p))
    }

    /// How the experimenter holds the stylus on a landmark (as for the single finger).
    fn landmark_hold(&self, digit: Digit, label: &str, tau_s: f64) -> (f64, f64, f64) {
        let hash = digit
            .name()
            .bytes()
            .chain(label.bytes())
            .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
            });
        let mut rng = rng_for(self.config.seed ^ hash, 0x6c6d);
        let heading = self.subject.azimuth_deg.to_radians() + rng.uniform(-1.2, 1.2);
        let tilt = rng.uniform(28.0, 42.0).to_radians();
        let spin = rng.uniform(-1.0, 1.0);
        let w = (TAU * 0.9 * tau_s).sin() * 2f64.to_radians();
        (tilt + w, heading + 0.5 * w, spin)
    }

    /// A vector of `H` at the reference posture in the world, mirrored for a left hand
    /// as an axis (still positive into flexion).
    pub fn axis_in_world(&self, v: &Vector3) -> Vector3 {
        let w = self.hand_reference.transform_vector(v);
        self.mirror.as_ref().map_or(w, |m| m.axis(&w))
    }

    /// A point of `H` at the reference posture in the world, mirrored for a left hand.
    pub fn point_in_world(&self, p: &Point3) -> Point3 {
        let w = self.hand_reference.transform_point(p);
        self.mirror.as_ref().map_or(w, |m| m.point(&w))
    }

    /// A vector of `H` in the world without the axial sign flip, mirrored as a
    /// displacement (for directions such as the stylus tip's).
    pub fn mirror_matrix(&self) -> Matrix3 {
        self.mirror
            .as_ref()
            .map_or_else(Matrix3::identity, |m| m.matrix)
    }
}

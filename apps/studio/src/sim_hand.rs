//! A small simulated hand: the studio's simulated device until
//! `phalanx_core::synth` lands, behind the same two calls the studio makes of
//! it (`set_activity`, `next_frame`), so that swapping it out touches only
//! [`crate::device`].
//!
//! The finger is a hinge chain (MP, PIP, DIP about one axis) lying along +x
//! on a table, the Liberty's +z pointing down (so the back of the hand faces
//! −z). Receivers are taped on the dorsal side of every segment at fixed,
//! slightly tilted orientations; positions carry a uniform noise of
//! ±`noise_mm` per axis and angles ±`noise_deg`. The subject follows the
//! protocol's activities exactly, which makes its truth known to compare with.

use phalanx_core::capture::{JointAxes, JointPositions, SegmentLengths, Truth};
use phalanx_core::math::{Point3, Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Segment, StationMap};

/// What the simulated subject is doing (the protocol tells it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Activity {
    /// Hand flat and still, stylus parked.
    Rest,
    /// Stylus tip in the pivot dimple, swung in a cone.
    StylusPivot,
    /// Reference posture: hand flat, finger stretched, still.
    Reference,
    /// Stylus tip on a dorsal landmark (`tip`, `dip`, `pip`, `mp`).
    Landmark(String),
    /// Grasping at the two-second tempo.
    Grasp,
    /// Free finger motion with only the dorsum and distal receivers on.
    TwoReceiverTrial,
}

const MP: Vector3 = Vector3::new(300.0, 20.0, 0.0);
const LENGTHS: [f64; 3] = [45.0, 26.0, 21.0];
const SKIN_MM: f64 = 9.0;
const STYLUS_TIP: Vector3 = Vector3::new(0.0, 0.0, 140.0);
const DIMPLE: Vector3 = Vector3::new(220.0, 140.0, 0.0);

/// The simulated hand and stylus.
#[derive(Debug, Clone)]
pub struct SimHand {
    stations: StationMap,
    rate_hz: f64,
    frame: u64,
    activity: Activity,
    activity_since: u64,
    noise: u64,
    /// Position noise, ± mm per axis (uniform).
    pub noise_mm: f64,
    /// Angle noise, ± degrees per angle (uniform).
    pub noise_deg: f64,
    /// The receiver mounting rotations (receiver frame in segment frame).
    mounts: [Rotation3; 4],
}

impl SimHand {
    /// A hand at rest; `seed` varies the noise.
    pub fn new(seed: u64, rate_hz: f64) -> Self {
        let m = |x: f64, y: f64, z: f64| {
            Rotation3::from_euler_angles(x.to_radians(), y.to_radians(), z.to_radians())
        };
        Self {
            stations: StationMap::standard(),
            rate_hz,
            frame: 0,
            activity: Activity::Rest,
            activity_since: 0,
            noise: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            noise_mm: 0.05,
            noise_deg: 0.02,
            mounts: [
                m(4.0, -3.0, 8.0),
                m(-6.0, 5.0, -4.0),
                m(3.0, 7.0, 2.0),
                m(-5.0, -2.0, 6.0),
            ],
        }
    }

    /// The station roles the hand streams (the standard five).
    pub fn stations(&self) -> &StationMap {
        &self.stations
    }

    /// Changes what the subject does; grasp cycles start at this frame.
    pub fn set_activity(&mut self, activity: Activity) {
        if activity != self.activity {
            self.activity = activity;
            self.activity_since = self.frame;
        }
    }

    fn uniform(&mut self, a: f64) -> f64 {
        self.noise ^= self.noise << 13;
        self.noise ^= self.noise >> 7;
        self.noise ^= self.noise << 17;
        ((self.noise >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * a
    }

    fn t_activity(&self) -> f64 {
        (self.frame - self.activity_since) as f64 / self.rate_hz
    }

    /// The flexion angles (MP, PIP, DIP), radians, at the current frame.
    fn flexion(&self) -> [f64; 3] {
        let t = self.t_activity();
        match self.activity {
            Activity::Grasp => {
                let s = 0.5 * (1.0 - (std::f64::consts::TAU * t / 2.0).cos());
                [
                    55f64.to_radians() * s,
                    75f64.to_radians() * s,
                    45f64.to_radians() * s,
                ]
            }
            Activity::TwoReceiverTrial => {
                let s = 0.5 * (1.0 - (std::f64::consts::TAU * t / 3.1).cos());
                let u = 0.5 * (1.0 - (std::f64::consts::TAU * t / 4.3).cos());
                [
                    40f64.to_radians() * s,
                    70f64.to_radians() * (0.6 * s + 0.4 * u),
                    40f64.to_radians() * u,
                ]
            }
            _ => [0.0; 3],
        }
    }

    /// The flexion axis of every joint: −y (positive rotation bends +x towards +z, palmar).
    fn axis() -> Vector3 {
        -Vector3::y()
    }

    /// Segment poses (origin at the proximal joint, x along the bone) and joint positions.
    fn chain(&self) -> ([Pose; 4], JointPositions) {
        let [a, b, c] = self.flexion();
        let axis = Self::axis();
        let r1 = Rotation3::from_scaled_axis(axis * a);
        let r2 = r1 * Rotation3::from_scaled_axis(axis * b);
        let r3 = r2 * Rotation3::from_scaled_axis(axis * c);
        let mp = Point3::from(MP);
        let pip = mp + r1 * Vector3::x() * LENGTHS[0];
        let dip = pip + r2 * Vector3::x() * LENGTHS[1];
        let tip = dip + r3 * Vector3::x() * LENGTHS[2];
        let dorsum = Pose::new(Rotation3::identity(), MP - Vector3::x() * 50.0);
        let segs = [
            dorsum,
            Pose::new(r1, mp.coords),
            Pose::new(r2, pip.coords),
            Pose::new(r3, dip.coords),
        ];
        (segs, JointPositions { mp, pip, dip, tip })
    }

    /// The true joint positions at the current frame.
    pub fn true_joints(&self) -> JointPositions {
        self.chain().1
    }

    /// The truth of the reference posture (the extended finger).
    pub fn truth(&self) -> Truth {
        let mut extended = self.clone();
        extended.activity = Activity::Reference;
        let (_, reference) = extended.chain();
        Truth {
            reference,
            axes: JointAxes {
                mp: Self::axis(),
                pip: Self::axis(),
                dip: Self::axis(),
            },
            lengths_mm: SegmentLengths {
                proximal: LENGTHS[0],
                middle: LENGTHS[1],
                distal: LENGTHS[2],
            },
            stylus_tip_in_sensor_mm: STYLUS_TIP,
        }
    }

    fn landmark(&self, label: &str) -> Point3 {
        let j = self.true_joints();
        let up = -Vector3::z() * SKIN_MM;
        match label {
            "tip" => j.tip,
            "dip" => j.dip + up,
            "pip" => j.pip + up,
            _ => j.mp + up,
        }
    }

    fn stylus(&mut self) -> Pose {
        let t = self.t_activity();
        let (tip, tilt, heading) = match &self.activity {
            Activity::StylusPivot => (
                Point3::from(DIMPLE),
                (25.0 + 8.0 * (t * 0.9).sin()).to_radians(),
                t * std::f64::consts::TAU / 3.0,
            ),
            Activity::Landmark(label) => (self.landmark(label), 20f64.to_radians(), 2.0),
            _ => {
                return Pose::new(Rotation3::identity(), Vector3::new(150.0, 160.0, -160.0));
            }
        };
        // The stylus body leans away from the tip by `tilt`, turning with `heading`.
        let lean = Vector3::new(heading.cos(), heading.sin(), 0.0);
        let r = Rotation3::from_scaled_axis(lean * tilt);
        let tremor = Vector3::new(self.uniform(0.05), self.uniform(0.05), self.uniform(0.05));
        Pose::new(r, tip.coords + tremor - r * STYLUS_TIP)
    }

    fn noisy(&mut self, pose: Pose) -> Pose {
        let d = self.noise_deg.to_radians();
        let n = self.noise_mm;
        let dr = Rotation3::from_euler_angles(self.uniform(d), self.uniform(d), self.uniform(d));
        let dt = Vector3::new(self.uniform(n), self.uniform(n), self.uniform(n));
        Pose::new(pose.rotation * dr, pose.translation + dt)
    }

    /// The next device frame: every station the activity has on.
    pub fn next_frame(&mut self) -> Frame {
        let (segs, _) = self.chain();
        let mut frame = Frame::new(self.frame, self.frame as f64 / self.rate_hz);
        let on_bone = |seg: &Pose, along: f64| {
            seg.transform_point(&Point3::new(along, 0.0, 0.0)) - Vector3::z() * SKIN_MM
        };
        let places = [
            on_bone(&segs[0], 10.0),
            on_bone(&segs[1], LENGTHS[0] * 0.5),
            on_bone(&segs[2], LENGTHS[1] * 0.5),
            on_bone(&segs[3], LENGTHS[2] * 0.45),
        ];
        let roles = [
            Segment::Dorsum,
            Segment::Proximal,
            Segment::Middle,
            Segment::Distal,
        ];
        for (k, seg) in roles.into_iter().enumerate() {
            let two_receiver = self.activity == Activity::TwoReceiverTrial;
            if two_receiver && matches!(seg, Segment::Proximal | Segment::Middle) {
                continue;
            }
            let Some(st) = self.stations.station(seg) else {
                continue;
            };
            let pose = Pose::new(segs[k].rotation * self.mounts[k], places[k].coords);
            let pose = self.noisy(pose);
            frame.insert(st, pose, None);
        }
        if let Some(st) = self.stations.station(Segment::Stylus) {
            let pose = self.stylus();
            let pose = self.noisy(pose);
            frame.insert(st, pose, None);
        }
        self.frame += 1;
        frame
    }
}

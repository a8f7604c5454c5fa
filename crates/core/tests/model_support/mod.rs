//! A hand-made hinge-chain session with known answers, independent of the simulator
//! (shared by the model tests and the `model_build` bench).

#![allow(
    clippy::unwrap_used,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    dead_code,
    missing_docs
)]

use phalanx_core::capture::{Capture, LandmarkRecording, SessionMeta};
use phalanx_core::math::{Point3, Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_core::sample::{Frame, Hand, StationMap};
use phalanx_testkit::about;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

pub struct Chain {
    pub mp: Point3,
    pub pip: Point3,
    pub dip: Point3,
    pub tip: Point3,
    pub a_mp: Vector3,
    pub a_pip: Vector3,
    pub a_dip: Vector3,
    /// Receiver poses (dorsum, proximal, middle, distal) at the reference posture.
    pub receivers: [Pose; 4],
}

pub fn chain(tilt_deg: f64) -> Chain {
    let tilt = |deg: f64| {
        Rotation3::from_axis_angle(&Vector3::x_axis(), deg.to_radians())
            * Rotation3::from_axis_angle(&Vector3::z_axis(), (0.5 * deg).to_radians())
            * Vector3::y()
    };
    let mp = Point3::new(120.0, 10.0, 20.0);
    let pip = mp + Vector3::new(41.0, 0.0, -1.5);
    let dip = pip + Vector3::new(25.0, 0.0, -1.0);
    let tip = dip + Vector3::new(21.0, 0.0, 3.0);
    let r = |x: f64, y: f64, z: f64| Rotation3::new(Vector3::new(x, y, z));
    Chain {
        mp,
        pip,
        dip,
        tip,
        a_mp: tilt(0.3 * tilt_deg),
        a_pip: tilt(tilt_deg),
        a_dip: tilt(-0.8 * tilt_deg),
        receivers: [
            Pose::new(
                r(0.1, -0.05, 0.3),
                mp.coords + Vector3::new(-40.0, 2.0, 12.0),
            ),
            Pose::new(r(-0.2, 0.1, 0.0), mp.coords + Vector3::new(20.0, -1.0, 9.0)),
            Pose::new(
                r(0.05, 0.2, -0.4),
                pip.coords + Vector3::new(12.0, 1.0, 8.0),
            ),
            Pose::new(r(0.3, 0.0, 0.1), dip.coords + Vector3::new(10.0, 0.0, 7.0)),
        ],
    }
}

/// Segment transforms (world, from the reference posture) for joint angles.
fn segments(ch: &Chain, hand: &Pose, angles: [f64; 3]) -> [Pose; 4] {
    let d = *hand;
    let p = d * about(&ch.mp, &ch.a_mp, angles[0]);
    let m = p * about(&ch.pip, &ch.a_pip, angles[1]);
    let t = m * about(&ch.dip, &ch.a_dip, angles[2]);
    [d, p, m, t]
}

struct Noise {
    rng: ChaCha8Rng,
    mm: f64,
    rad: f64,
}

impl Noise {
    fn pose(&mut self, p: Pose) -> Pose {
        let n = Normal::new(0.0, 1.0).unwrap();
        let mut v = || {
            Vector3::new(
                n.sample(&mut self.rng),
                n.sample(&mut self.rng),
                n.sample(&mut self.rng),
            )
        };
        let dt = v() * self.mm;
        let dr = Rotation3::new(v() * self.rad);
        Pose::new(dr * p.rotation, p.translation + dt)
    }
}

fn frame(i: u64, rate: f64, poses: &[(u8, Pose)], noise: &mut Noise) -> Frame {
    let mut f = Frame::new(i, i as f64 / rate);
    for &(s, p) in poses {
        f.insert(s, noise.pose(p), None);
    }
    f
}

pub fn session(ch: &Chain, hand: Hand, cycles: usize, noise_mm: f64, noise_deg: f64) -> Capture {
    let rate = 120.0;
    let mut noise = Noise {
        rng: ChaCha8Rng::seed_from_u64(7),
        mm: noise_mm,
        rad: noise_deg.to_radians(),
    };
    let q = Vector3::new(1.5, -0.5, -140.0);
    let stylus_at = |point: &Point3, r: Rotation3| Pose::new(r, point.coords - r * q);
    let rec = |segs: &[Pose; 4]| -> Vec<(u8, Pose)> {
        (0..4)
            .map(|k| (k as u8 + 1, segs[k] * ch.receivers[k]))
            .collect()
    };
    let rest = segments(ch, &Pose::identity(), [0.0; 3]);
    // Stylus pivot: the hand at rest, the stylus swinging about a point on the table.
    let pivot = Point3::new(300.0, -80.0, 0.0);
    let stylus_pivot: Vec<Frame> = (0..600u64)
        .map(|i| {
            let s = i as f64 / 600.0 * std::f64::consts::TAU * 3.0;
            let r = Rotation3::new(Vector3::new(0.6 * s.cos(), 0.6 * s.sin(), 0.3 * s));
            let mut poses = rec(&rest);
            poses.push((5, stylus_at(&pivot, r)));
            frame(i, rate, &poses, &mut noise)
        })
        .collect();
    let reference: Vec<Frame> = (0..120u64)
        .map(|i| frame(i, rate, &rec(&rest), &mut noise))
        .collect();
    let dorsal = Vector3::new(0.0, 0.0, 8.0);
    let labels = [
        ("tip", ch.tip),
        ("dip", ch.dip + dorsal * 0.7),
        ("pip", ch.pip + dorsal * 0.85),
        ("mp", ch.mp + dorsal),
    ];
    let mut counter = 0u64;
    let landmarks = labels
        .iter()
        .map(|(label, point)| {
            let frames = (0..60)
                .map(|k| {
                    // The hand sways a little while the stylus rests on the landmark.
                    let sway = Pose::new(
                        Rotation3::new(Vector3::new(0.0, 0.0, 0.002 * f64::from(k))),
                        Vector3::new(0.01 * f64::from(k), 0.0, 0.0),
                    );
                    let segs = segments(ch, &sway, [0.0; 3]);
                    let mut poses = rec(&segs);
                    let r = Rotation3::new(Vector3::new(0.4, -0.2, 0.1));
                    poses.push((5, sway * stylus_at(point, r)));
                    counter += 1;
                    frame(counter, rate, &poses, &mut noise)
                })
                .collect();
            LandmarkRecording {
                label: (*label).to_owned(),
                frames,
            }
        })
        .collect();
    let period = 2.0;
    let total = 1.0 + period * cycles as f64;
    let n = (total * rate) as u64;
    let grasp = (0..n)
        .map(|i| {
            let t = i as f64 / rate - 0.5;
            let phase = if t < 0.0 || t > period * cycles as f64 {
                0.0
            } else {
                0.5 * (1.0 - (std::f64::consts::TAU * t / period).cos())
            };
            let hand_pose = Pose::new(
                Rotation3::new(Vector3::new(
                    0.05 * (0.7 * t).sin(),
                    0.03 * (0.5 * t).cos(),
                    0.02 * t,
                )),
                Vector3::new(3.0 * (0.3 * t).sin(), 2.0 * t.cos(), 1.0),
            );
            let angles = [
                phase * 60f64.to_radians(),
                phase * 85f64.to_radians() - 5f64.to_radians() * (1.0 - phase),
                phase * 55f64.to_radians(),
            ];
            frame(i, rate, &rec(&segments(ch, &hand_pose, angles)), &mut noise)
        })
        .collect();
    Capture {
        meta: SessionMeta {
            subject: "H".into(),
            hand,
            finger: "index".into(),
            rate_hz: rate,
            stations: StationMap::standard(),
            created: "2026-12-13T10:00:00Z".into(),
            device: "handmade".into(),
            device_settings: None,
        },
        stylus_pivot,
        reference,
        landmarks,
        grasp,
        trials: Vec::new(),
    }
}

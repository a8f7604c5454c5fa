//! A known finger chain for the IK tests and bench: hinge PIP and DIP about tilted
//! axes, an MP that flexes and abducts about axes of its own (not the IK's), and a
//! receiver taped on every segment. From it: receiver poses for any posture, the
//! true joints, and the `FingerModel` a perfect model builder would produce.
#![allow(dead_code)]

use phalanx_core::capture::{JointAxes, JointPositions, SegmentLengths};
use phalanx_core::math::{Point3, Rotation3, Vector3};
use phalanx_core::model::{
    AxesKind, AxisMethod, FingerModel, JointInReceivers, JointPositionsOf, JointQuality,
    LandmarkQuality, ModelJoints, ModelQuality, PerJoint, PerReceiver, SagittalPlane,
};
use phalanx_core::pivot::{LandmarkFit, PivotFit};
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, Hand, Segment, StationMap};
use phalanx_testkit::about;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// The posture of the chain: MP flexion and abduction, PIP, DIP, radians.
#[derive(Debug, Clone, Copy, Default)]
pub struct Posture {
    pub mp_flex: f64,
    pub mp_abd: f64,
    pub pip: f64,
    pub dip: f64,
}

impl Posture {
    pub fn deg(mp_flex: f64, mp_abd: f64, pip: f64, dip: f64) -> Self {
        Self {
            mp_flex: mp_flex.to_radians(),
            mp_abd: mp_abd.to_radians(),
            pip: pip.to_radians(),
            dip: dip.to_radians(),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Chain {
    pub hand: Hand,
    pub reference: JointPositions,
    pub axes: JointAxes,
    /// The MP's abduction axis, fixed in the dorsum.
    pub mp_abd_axis: Vector3,
    pub lengths: SegmentLengths,
    /// Reference receiver poses: dorsum, proximal, middle, distal.
    pub receivers: [Pose; 4],
    /// The sagittal normal (world), oriented as flexion.
    pub sagittal_normal: Vector3,
}

fn unit(v: Vector3) -> Vector3 {
    v.normalize()
}

impl Chain {
    /// A finger along +X from the MP, palm towards −Z, flexion about +Y.
    /// `pip_tilt_deg` and `dip_tilt_deg` turn those axes away from orthogonal (half
    /// about the bone, half about the dorsal normal); a left hand mirrors the tilts.
    pub fn new(hand: Hand, pip_tilt_deg: f64, dip_tilt_deg: f64) -> Self {
        let side = if hand == Hand::Right { 1.0 } else { -1.0 };
        let c_mp = Point3::new(100.0, 20.0 * side, 30.0);
        let (lp, lm, ld) = (41.0, 24.5, 21.0);
        let x = Vector3::x();
        let c_pip = c_mp + x * lp;
        let c_dip = c_pip + x * lm;
        let tip = c_dip + x * ld + Vector3::z() * 1.5;
        let tilt = |deg: f64| {
            let t = (deg * side).to_radians() / std::f64::consts::SQRT_2;
            unit(
                Rotation3::from_axis_angle(&Vector3::x_axis(), t)
                    * Rotation3::from_axis_angle(&Vector3::z_axis(), t)
                    * Vector3::y(),
            )
        };
        let axes = JointAxes {
            mp: tilt(3.0),
            pip: tilt(pip_tilt_deg),
            dip: tilt(dip_tilt_deg),
        };
        let mount = |p: Point3, az: f64, el: f64, roll: f64| {
            Pose::from_liberty(p.coords, Euler::from_deg(az * side, el, roll * side))
        };
        let receivers = [
            mount(c_mp - x * 45.0 + Vector3::z() * 12.0, 10.0, -5.0, 170.0),
            mount(c_pip - x * 20.0 + Vector3::z() * 9.0, -20.0, 8.0, 175.0),
            mount(c_dip - x * 12.0 + Vector3::z() * 8.0, 15.0, -12.0, -170.0),
            mount(tip - x * 9.0 + Vector3::z() * 6.0, 5.0, 20.0, 160.0),
        ];
        Self {
            hand,
            reference: JointPositions {
                mp: c_mp,
                pip: c_pip,
                dip: c_dip,
                tip,
            },
            axes,
            // The proximal bone's dorsal-palmar direction at the reference, fixed in the
            // dorsum (as the simulator's MP has it).
            mp_abd_axis: unit(x.cross(&Vector3::y())),
            lengths: SegmentLengths {
                proximal: lp,
                middle: lm,
                distal: (tip - c_dip).norm(),
            },
            receivers,
            sagittal_normal: Vector3::y(),
        }
    }

    /// Segment motions since the reference (world, applied after `dorsum_motion`):
    /// proximal, middle, distal.
    fn motions(&self, q: &Posture) -> [Pose; 3] {
        let r = &self.reference;
        let mp = about(&r.mp, &self.mp_abd_axis, q.mp_abd) * about(&r.mp, &self.axes.mp, q.mp_flex);
        let pip = mp * about(&r.pip, &self.axes.pip, q.pip);
        let dip = pip * about(&r.dip, &self.axes.dip, q.dip);
        [mp, pip, dip]
    }

    /// The four receivers' poses at a posture, with the hand moved by `dorsum_motion`.
    pub fn receiver_poses(&self, q: &Posture, dorsum_motion: &Pose) -> [Pose; 4] {
        let [p, m, d] = self.motions(q);
        let [rd, rp, rm, rt] = self.receivers;
        [
            *dorsum_motion * rd,
            *dorsum_motion * p * rp,
            *dorsum_motion * m * rm,
            *dorsum_motion * d * rt,
        ]
    }

    /// The true joints at a posture.
    pub fn joints(&self, q: &Posture, dorsum_motion: &Pose) -> JointPositions {
        let [p, m, d] = self.motions(q);
        let r = &self.reference;
        JointPositions {
            mp: dorsum_motion.transform_point(&r.mp),
            pip: dorsum_motion.transform_point(&p.transform_point(&r.pip)),
            dip: dorsum_motion.transform_point(&m.transform_point(&r.dip)),
            tip: dorsum_motion.transform_point(&d.transform_point(&r.tip)),
        }
    }

    /// The model of this chain, with its own axes (`User`) or the sagittal normal (`Orthogonal`).
    pub fn model(&self, kind: AxesKind) -> FingerModel {
        let r = &self.reference;
        let axes = match kind {
            AxesKind::User => self.axes,
            AxesKind::Orthogonal => JointAxes {
                mp: self.sagittal_normal,
                pip: self.sagittal_normal,
                dip: self.sagittal_normal,
            },
        };
        let [rd, rp, rm, rt] = self.receivers;
        let joint = |parent: &Pose, child: &Pose, c: &Point3, a: &Vector3| JointInReceivers {
            centre_in_parent_mm: parent.inverse_transform_point(c),
            centre_in_child_mm: child.inverse_transform_point(c),
            axis_in_parent: parent.inverse_transform_vector(a),
            axis_in_child: child.inverse_transform_vector(a),
        };
        // Segment frames (METHODS §2): x along the bone towards its proximal end,
        // y the sagittal normal, z = x × y. The left hand's y points the other way,
        // as an abduction direction would.
        let y_sign = if self.hand == Hand::Right { 1.0 } else { -1.0 };
        let seg = |receiver: &Pose, proximal_end: &Point3, distal_end: &Point3| {
            let x = unit(proximal_end - distal_end);
            let n = self.sagittal_normal * y_sign;
            let y = unit(n - x * x.dot(&n));
            let z = x.cross(&y);
            let r_w = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
            receiver.rotation.inverse() * r_w
        };
        let metacarpal_base = r.mp - Vector3::x() * 60.0;
        FingerModel {
            subject: "chain".into(),
            hand: self.hand,
            finger: "index".into(),
            axes_kind: kind,
            stations: StationMap::new([
                (Segment::Dorsum, 1),
                (Segment::Proximal, 2),
                (Segment::Middle, 3),
                (Segment::Distal, 4),
            ])
            .unwrap(),
            reference: *r,
            axes,
            lengths_mm: self.lengths,
            reference_receivers: PerReceiver {
                dorsum: rd,
                proximal: rp,
                middle: rm,
                distal: rt,
            },
            segment_in_receiver: PerReceiver {
                dorsum: seg(&rd, &metacarpal_base, &r.mp),
                proximal: seg(&rp, &r.mp, &r.pip),
                middle: seg(&rm, &r.pip, &r.dip),
                distal: seg(&rt, &r.dip, &r.tip),
            },
            joints: ModelJoints {
                mp: joint(&rd, &rp, &r.mp, &axes.mp),
                pip: joint(&rp, &rm, &r.pip, &axes.pip),
                dip: joint(&rm, &rt, &r.dip, &axes.dip),
            },
            tip_in_distal_mm: rt.inverse_transform_point(&r.tip),
            quality: no_quality(),
        }
    }
}

/// A grasp: `cycles` flexion-extension cycles over `n` frames, dipping into
/// over-extension at each opening by `hyper` (0 = none, 1 = full), while the hand
/// turns and drifts a little; the MP abducts by up to `abd_deg` as it flexes.
pub fn grasp(n: usize, cycles: f64, hyper: f64, abd_deg: f64) -> Vec<(Posture, Pose)> {
    (0..n)
        .map(|i| {
            let t = i as f64 / n as f64;
            let phase = (std::f64::consts::TAU * cycles * t).cos();
            // phase 1 → open (over-extended by `hyper`), −1 → closed.
            let s = 0.5 * (1.0 - phase);
            let h = hyper * (0.5 * (1.0 + phase)).powi(2);
            let q = Posture::deg(
                65.0 * s - 18.0 * h,
                abd_deg * (s - 0.3 * h),
                95.0 * s - 22.0 * h,
                65.0 * s - 16.0 * h,
            );
            let hand = Pose::new(
                Rotation3::from_euler_angles(0.1 * t, -0.05 * t, 0.2 * (3.0 * t).sin()),
                Vector3::new(15.0 * t, -8.0 * t, 5.0 * (2.0 * t).sin()),
            );
            (q, hand)
        })
        .collect()
}

/// Frames of the dorsum and distal receivers (stations 1 and 4) at the given postures,
/// with Gaussian noise of `sd_mm` on positions and `sd_deg` on orientations.
pub fn two_receiver_frames(
    chain: &Chain,
    path: &[(Posture, Pose)],
    sd_mm: f64,
    sd_deg: f64,
    seed: u64,
) -> Vec<Frame> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pos = Normal::new(0.0, sd_mm.max(1e-300)).unwrap();
    let ang = Normal::new(0.0, sd_deg.to_radians().max(1e-300)).unwrap();
    path.iter()
        .enumerate()
        .map(|(i, (q, hand))| {
            let poses = chain.receiver_poses(q, hand);
            let mut frame = Frame::new(i as u64, i as f64 / 240.0);
            for (station, pose) in [(1u8, poses[0]), (4u8, poses[3])] {
                let mut noisy = pose;
                if sd_mm > 0.0 {
                    noisy.translation += Vector3::from_fn(|_, _| pos.sample(&mut rng));
                }
                if sd_deg > 0.0 {
                    let w = Vector3::from_fn(|_, _| ang.sample(&mut rng));
                    noisy.rotation = Rotation3::new(w) * noisy.rotation;
                }
                frame.insert(station, noisy, None);
            }
            frame
        })
        .collect()
}

/// The quality block of a model that no session was measured for: every figure zero.
fn no_quality() -> ModelQuality {
    let landmark = LandmarkQuality {
        carrier: Segment::Distal,
        fit: LandmarkFit {
            in_receiver_mm: Point3::origin(),
            spread_mm: 0.0,
            frames: 0,
        },
        world: Point3::origin(),
        plane_distance_mm: 0.0,
    };
    let joint = JointQuality {
        cycles: Vec::new(),
        range_deg: 0.0,
        score_residual_rms_mm: 0.0,
        singular_values: [0.0; 6],
        sara_axis: Vector3::y(),
        thesis_axis: None,
        thesis_axis_error: None,
        sara_thesis_angle_deg: None,
        axis_method_used: AxisMethod::Sara,
        cycle_centre_to_sara_axis_mm: Vec::new(),
        cycle_centre_to_thesis_axis_mm: None,
        cycle_residual_rms_mm: Vec::new(),
        tilt_from_plane_normal_deg: 0.0,
        drift: None,
        residual_noise_floor_mm: None,
        reference_axis_from_hinge_deg: None,
    };
    ModelQuality {
        axis_method: AxisMethod::Sara,
        pivot: PivotFit {
            tip_in_sensor_mm: Vector3::zeros(),
            pivot_world: Point3::origin(),
            rms_mm: 0.0,
            mean_mm: 0.0,
            sd_mm: 0.0,
            frames_used: 0,
            frames_rejected: 0,
            swing_deg: 0.0,
            sphere: None,
            sphere_disagreement_mm: None,
            noise_floor_mm: None,
        },
        landmarks: JointPositionsOf {
            mp: landmark,
            pip: landmark,
            dip: landmark,
            tip: landmark,
        },
        sagittal_plane: SagittalPlane {
            point: Point3::origin(),
            normal: Vector3::y(),
            line_direction: Vector3::x(),
            line_rms_mm: 0.0,
        },
        joints: PerJoint {
            mp: joint.clone(),
            pip: joint.clone(),
            dip: joint,
        },
        reference_frames: 0,
        reference_sway_deg: 0.0,
        selection: None,
        length_warnings: Vec::new(),
        stylus_correction: None,
    }
}

//! A simulated subject: every true parameter of one index finger, its receivers and the stylus.
//!
//! Geometry lives in the *hand frame* `H` of the reference posture (right hand): origin at
//! the MP joint centre, `x` distal along the finger's sagittal line (horizontal), `z`
//! dorsal (straight up, i.e. the world's −Z: the transmitter's +Z points down), `y = z × x`
//! (radial for a right hand). The sagittal plane of METHODS §7 is `H`'s `x`-`z` plane: it
//! contains the world Z axis and every joint centre and dorsal landmark.

use super::rng::{Draw, rng_for};
use phalanx_core::capture::{JointAxes, JointPositions, SegmentLengths};
use phalanx_core::math::{Matrix3, Point3, Rotation3, Vector3};
use phalanx_core::model::PerReceiver;
use phalanx_core::pose::Pose;
use serde::{Deserialize, Serialize};

/// The MP flexion at which [`Subject::mp_abduction_deg`] is reached.
pub const MP_ABDUCTION_REFERENCE_DEG: f64 = 70.0;

/// How a hinge axis departs from orthogonal-to-the-bone (the sagittal plane's normal `y`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisTilt {
    /// How far the axis is turned away from `y`, degrees (2-15 in the thesis's subjects).
    pub angle_deg: f64,
    /// About which direction it is turned, degrees in the plane normal to `y`: 0 turns it
    /// about the bone (the axis dips dorsal on one side, so flexion swings the segment
    /// sideways), 90 about the dorsal direction (the axis is no longer square to the bone).
    pub direction_deg: f64,
}

/// The soft-tissue artefact of one receiver: how far it slides on its bone at full flexion
/// (it grows linearly with the flexion of the two joints that bend the skin under it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct SoftTissue {
    /// Slide of the receiver in its own frame at full flexion, mm (0.3-1.0 drawn).
    pub shift_mm: Vector3,
    /// Rotation vector of the receiver in its own frame at full flexion, degrees (0.3-1.0 drawn).
    pub tilt_deg: Vector3,
}

/// The subject's grasp: the angles reached at both ends of a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspRange {
    /// MP flexion at full grasp, degrees (up to about 70).
    pub mp_peak_deg: f64,
    /// PIP flexion at full grasp, degrees (about 90).
    pub pip_peak_deg: f64,
    /// DIP flexion as a fraction of PIP flexion (about 2/3).
    pub dip_ratio: f64,
    /// MP, PIP, DIP angles at the open end without hyperextension, degrees (a few, ≥ 0).
    pub open_deg: [f64; 3],
    /// MP, PIP, DIP angles at the open end when the subject over-extends, degrees (≤ 0).
    pub hyperextension_deg: [f64; 3],
}

/// All true parameters of one simulated subject.
///
/// Points and poses are in the hand frame `H` of the reference posture (module docs);
/// [`Subject::hand_in_world`] places `H` in the transmitter frame. Built as a right hand:
/// the simulator mirrors it for a left hand.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Subject {
    /// Identifier written into `session.json` (`A`-`E` for the presets).
    pub id: String,
    /// Bone lengths: MP→PIP, PIP→DIP, DIP→fingertip (thesis Table 4.1).
    pub lengths_mm: SegmentLengths,
    /// Inclination of the proximal, middle and distal bones below the horizontal at the
    /// reference posture, degrees (a flat hand's finger is nearly, not exactly, straight).
    pub bone_pitch_deg: [f64; 3],
    /// MP pure-flexion axis, PIP axis and DIP axis tilts.
    pub axis_tilt: [AxisTilt; 3],
    /// MP abduction coupled to flexion, degrees at 70° flexion; it grows with the square of
    /// flexion, positive towards radial (about the proximal bone's dorsal direction).
    pub mp_abduction_deg: f64,
    /// Depth of the `mp`, `pip`, `dip` skin landmarks dorsal of their joint centres, mm.
    pub landmark_depth_mm: [f64; 3],
    /// Each hand receiver's pose in `H` at the reference posture: where it is taped
    /// (a skin offset dorsal of the bone) and how it is turned (tens of degrees).
    pub receivers: PerReceiver<Pose>,
    /// Soft-tissue artefact of the proximal receiver.
    pub soft_tissue_proximal: SoftTissue,
    /// Soft-tissue artefact of the middle receiver.
    pub soft_tissue_middle: SoftTissue,
    /// Soft-tissue artefact of the fingertip receiver when it is taped to the skin rather
    /// than the nail ([`super::Mount::Skin`]), at full DIP flexion; unused on the nail.
    #[serde(default)]
    pub soft_tissue_distal: SoftTissue,
    /// The stylus tip in the stylus receiver's frame, mm (100-140 mm from the receiver).
    pub stylus_tip_in_sensor_mm: Vector3,
    /// The MP joint centre at the reference posture, world frame, mm.
    pub mp_in_world_mm: Point3,
    /// The finger's heading in the horizontal plane, degrees from pointing straight at the
    /// transmitter (world −X), positive towards world +Y.
    pub finger_azimuth_deg: f64,
    /// The grasp this subject makes.
    pub grasp: GraspRange,
}

/// The finger's fixed geometry in `H`, derived from a [`Subject`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainGeometry {
    /// Joint centres and fingertip at the reference posture.
    pub centres: JointPositions,
    /// MP pure-flexion axis, PIP and DIP axes at the reference posture, unit, positive = flexion.
    pub axes: JointAxes,
    /// The MP abduction axis (the proximal bone's dorsal direction), fixed in the dorsum.
    pub abduction_axis: Vector3,
    /// The dorsal skin landmarks (`tip` is the fingertip itself, the nail's distal edge).
    pub landmarks: JointPositions,
    /// Unit directions of the proximal, middle and distal bones at the reference posture.
    pub bone_directions: [Vector3; 3],
}

/// Joint angles of the chain, radians; positive is flexion.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointAngles {
    /// MP flexion about its pure flexion axis (abduction follows from it).
    pub mp_rad: f64,
    /// PIP flexion.
    pub pip_rad: f64,
    /// DIP flexion.
    pub dip_rad: f64,
}

impl JointAngles {
    /// Angles from degrees.
    pub fn from_deg(mp: f64, pip: f64, dip: f64) -> Self {
        Self {
            mp_rad: mp.to_radians(),
            pip_rad: pip.to_radians(),
            dip_rad: dip.to_radians(),
        }
    }

    /// `[mp, pip, dip]` in degrees.
    pub fn to_deg(&self) -> [f64; 3] {
        [
            self.mp_rad.to_degrees(),
            self.pip_rad.to_degrees(),
            self.dip_rad.to_degrees(),
        ]
    }

    /// `a + (b − a)·s`.
    #[must_use]
    pub fn lerp(&self, other: &Self, s: f64) -> Self {
        Self {
            mp_rad: self.mp_rad + (other.mp_rad - self.mp_rad) * s,
            pip_rad: self.pip_rad + (other.pip_rad - self.pip_rad) * s,
            dip_rad: self.dip_rad + (other.dip_rad - self.dip_rad) * s,
        }
    }
}

/// Where each segment has moved to: the rigid motion in `H` that takes a point of the
/// segment at the reference posture to where it is now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentMotions {
    /// The proximal phalanx (turned about the MP centre).
    pub proximal: Pose,
    /// The middle phalanx.
    pub middle: Pose,
    /// The distal phalanx.
    pub distal: Pose,
}

/// A rotation `r` about a fixed point `c`: `p ↦ c + r (p − c)`.
pub fn rotation_about(c: &Point3, r: Rotation3) -> Pose {
    Pose::new(r, c.coords - r * c.coords)
}

/// The unit direction of a bone inclined `pitch` below the horizontal, in `H`.
fn bone_direction(pitch_deg: f64) -> Vector3 {
    let (s, c) = pitch_deg.to_radians().sin_cos();
    Vector3::new(c, 0.0, -s)
}

/// The dorsal direction square to a bone in the sagittal plane.
fn dorsal_of(bone: &Vector3) -> Vector3 {
    bone.cross(&Vector3::y())
}

/// `y` turned by a tilt, in the frame of the bone it is square to.
fn tilted_axis(bone: &Vector3, tilt: &AxisTilt) -> Vector3 {
    let (s, c) = tilt.direction_deg.to_radians().sin_cos();
    let about = (bone * c + dorsal_of(bone) * s).normalize();
    Rotation3::new(about * tilt.angle_deg.to_radians()) * Vector3::y()
}

/// The receiver frame a segment would give an untwisted receiver: `x` along the bone
/// towards its proximal end, `y` the sagittal normal, `z = x × y` palmar (METHODS §2).
fn segment_frame(bone: &Vector3) -> Rotation3 {
    let x = -bone;
    let y = Vector3::y();
    let z = x.cross(&y);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
}

/// The five thesis subjects: Table 4.1's middle and proximal lengths, a distal length,
/// and the axis tilts (B, D, E clearly tilted; A and C nearly orthogonal, thesis 4-2-3).
struct Preset {
    id: &'static str,
    middle: f64,
    proximal: f64,
    distal: f64,
    tilts: [(f64, f64); 3],
}

const PRESETS: [Preset; 5] = [
    Preset {
        id: "A",
        middle: 24.1,
        proximal: 38.3,
        distal: 19.0,
        tilts: [(3.0, 95.0), (2.5, 20.0), (2.0, 140.0)],
    },
    Preset {
        id: "B",
        middle: 26.2,
        proximal: 43.3,
        distal: 21.5,
        tilts: [(6.0, 70.0), (12.0, 10.0), (10.0, 250.0)],
    },
    Preset {
        id: "C",
        middle: 25.0,
        proximal: 40.2,
        distal: 20.0,
        tilts: [(3.0, 100.0), (3.0, 200.0), (2.5, 320.0)],
    },
    Preset {
        id: "D",
        middle: 24.5,
        proximal: 40.9,
        distal: 19.5,
        tilts: [(5.0, 80.0), (7.0, 30.0), (6.0, 150.0)],
    },
    Preset {
        id: "E",
        middle: 26.5,
        proximal: 41.5,
        distal: 21.0,
        tilts: [(6.0, 60.0), (9.0, 195.0), (8.0, 110.0)],
    },
];

/// The id names of the presets.
pub const PRESET_IDS: [&str; 5] = ["A", "B", "C", "D", "E"];

impl Subject {
    /// One of the five thesis subjects `A`-`E` (thesis Table 4.1), or `None`.
    ///
    /// Lengths and axis tilts are fixed; the rest (receiver placement, landmarks' depth,
    /// grasp range, …) is drawn once from a seed fixed per preset, so a preset is the same
    /// subject everywhere.
    ///
    /// ```
    /// use phalanx_synth::Subject;
    /// let b = Subject::preset("B").unwrap();
    /// assert_eq!(b.lengths_mm.proximal, 43.3);
    /// assert!(b.axis_tilt[1].angle_deg >= 5.0);
    /// assert!(Subject::preset("Z").is_none());
    /// ```
    pub fn preset(id: &str) -> Option<Subject> {
        let (index, p) = PRESETS.iter().enumerate().find(|(_, p)| p.id == id)?;
        let mut subject = Subject::random(0x7068_616c_616e_0000 + index as u64);
        p.id.clone_into(&mut subject.id);
        subject.lengths_mm = SegmentLengths {
            proximal: p.proximal,
            middle: p.middle,
            distal: p.distal,
        };
        for (tilt, &(angle_deg, direction_deg)) in subject.axis_tilt.iter_mut().zip(&p.tilts) {
            *tilt = AxisTilt {
                angle_deg,
                direction_deg,
            };
        }
        // The receivers were drawn for the random lengths: put them back on their bones.
        subject.receivers = place_receivers(&subject, 0x7068_616c_616e_0000 + index as u64);
        Some(subject)
    }

    /// A random subject within the thesis's ranges, deterministic from the seed: proximal
    /// 38-44 mm, middle 24-27 mm, distal 18-22 mm, axis tilts 2-15° about spread directions.
    ///
    /// ```
    /// use phalanx_synth::Subject;
    /// assert_eq!(Subject::random(7), Subject::random(7));
    /// assert_ne!(Subject::random(7), Subject::random(8));
    /// ```
    pub fn random(seed: u64) -> Subject {
        let mut rng = rng_for(seed, 0x5b);
        let lengths_mm = SegmentLengths {
            proximal: rng.uniform(38.0, 44.0),
            middle: rng.uniform(24.0, 27.0),
            distal: rng.uniform(18.0, 22.0),
        };
        let bone_pitch_deg = [
            rng.uniform(1.0, 5.0),
            rng.uniform(2.0, 7.0),
            rng.uniform(3.0, 9.0),
        ];
        let first_direction = rng.uniform(0.0, 360.0);
        let axis_tilt = std::array::from_fn(|k| AxisTilt {
            angle_deg: rng.uniform(2.0, 15.0),
            direction_deg: (first_direction + 120.0 * k as f64 + rng.uniform(-30.0, 30.0))
                .rem_euclid(360.0),
        });
        let mp_abduction_deg = rng.uniform(1.5, 3.5) * rng.sign();
        let landmark_depth_mm = [
            rng.uniform(6.0, 9.0),
            rng.uniform(4.0, 6.0),
            rng.uniform(3.0, 4.5),
        ];
        let mut soft = || SoftTissue {
            shift_mm: rng.unit_vector() * rng.uniform(0.3, 1.0),
            tilt_deg: rng.unit_vector() * rng.uniform(0.3, 1.0),
        };
        let soft_tissue_proximal = soft();
        let soft_tissue_middle = soft();
        // Drawn from a stream of its own, so that the draws above (and every session made
        // before skin-mounted fingertip receivers existed) stay the same.
        let soft_tissue_distal = {
            let mut own = rng_for(seed, 0xd157);
            SoftTissue {
                shift_mm: own.unit_vector() * own.uniform(0.3, 1.0),
                tilt_deg: own.unit_vector() * own.uniform(0.3, 1.0),
            }
        };
        // The stylus axis runs along the receiver's −x, give or take how it was glued on.
        let stylus_axis =
            Rotation3::new(rng.unit_vector() * rng.uniform(0.0, 20.0f64).to_radians())
                * -Vector3::x();
        let stylus_tip_in_sensor_mm = stylus_axis * rng.uniform(100.0, 140.0);
        let mp_in_world_mm = Point3::new(
            rng.uniform(230.0, 300.0),
            rng.uniform(-40.0, 40.0),
            rng.uniform(20.0, 60.0),
        );
        let finger_azimuth_deg = rng.uniform(-15.0, 15.0);
        let grasp = GraspRange {
            mp_peak_deg: rng.uniform(58.0, 72.0),
            pip_peak_deg: rng.uniform(84.0, 98.0),
            dip_ratio: rng.uniform(0.58, 0.74),
            open_deg: [
                rng.uniform(0.0, 4.0),
                rng.uniform(0.0, 4.0),
                rng.uniform(0.0, 4.0),
            ],
            hyperextension_deg: [
                rng.uniform(-20.0, -10.0),
                rng.uniform(-8.0, -3.0),
                rng.uniform(-12.0, -5.0),
            ],
        };
        let mut subject = Subject {
            id: format!("random-{seed}"),
            lengths_mm,
            bone_pitch_deg,
            axis_tilt,
            mp_abduction_deg,
            landmark_depth_mm,
            receivers: PerReceiver {
                dorsum: Pose::identity(),
                proximal: Pose::identity(),
                middle: Pose::identity(),
                distal: Pose::identity(),
            },
            soft_tissue_proximal,
            soft_tissue_middle,
            soft_tissue_distal,
            stylus_tip_in_sensor_mm,
            mp_in_world_mm,
            finger_azimuth_deg,
            grasp,
        };
        subject.receivers = place_receivers(&subject, seed);
        subject
    }

    /// A preset for `A`-`E`, otherwise a random subject from `seed` carrying `id`.
    ///
    /// ```
    /// use phalanx_synth::Subject;
    /// assert_eq!(Subject::from_id("C", 1), Subject::preset("C").unwrap());
    /// assert_eq!(Subject::from_id("pilot", 3).id, "pilot");
    /// ```
    pub fn from_id(id: &str, seed: u64) -> Subject {
        Subject::preset(id).unwrap_or_else(|| {
            let mut subject = Subject::random(seed);
            id.clone_into(&mut subject.id);
            subject
        })
    }

    /// This subject as hard as a real hand (the [`super::Realism::Thesis`] preset), with
    /// everything else (lengths, receivers, grasp, placement) kept:
    ///
    /// - every joint axis tilted 10-25° from orthogonal to its bone (the subject's own
    ///   2-15° mapped linearly onto 10-25°, about the same direction, so the presets keep
    ///   their order: A and C stay the least tilted, as thesis 4-2-3 found them). Thesis
    ///   4-2-3's own figure asks for it: the orthogonal model's fingertip error at maximal
    ///   flexion, 5.4 mm on average, is what a DIP axis off by about 15° gives a 20 mm
    ///   distal phalanx flexed 60° (`2 sin(θ/2) · l · sin τ` = 20 · sin 15° ≈ 5.2 mm);
    /// - each sliding receiver's soft-tissue artefact rescaled to 1.5-3 mm of slide and
    ///   1.5-3° of turn per 90° of the flexion that drives it (the subject's own 0.3-1
    ///   mapped linearly, directions kept), so at a full grasp the proximal receiver,
    ///   driven by MP + PIP (about 150°), slides 2.5-5 mm. Why that size: flexing a joint
    ///   by 90° lengthens the dorsal skin over it by its depth times the angle
    ///   (6-9 mm × π/2 ≈ 9-14 mm at the MP and PIP), shared by the skin of the two
    ///   phalanges; a receiver taped mid-phalanx follows 10-30 % of that. Skin-marker
    ///   joint angles against CT over full extension to full flexion (Metcalf et al. 2020,
    ///   Ann Biomed Eng 48:1551, Table 2: RMSE 3.8° PIP, 3.3° DIP, regression slopes 0.98
    ///   and 0.89) put the turn of two skin-mounted segments at a few degrees per 90°.
    ///
    /// ```
    /// use phalanx_synth::Subject;
    /// let b = Subject::preset("B").unwrap().realistic();
    /// assert!(b.axis_tilt.iter().all(|t| (10.0..=25.0).contains(&t.angle_deg)));
    /// assert_eq!(b.lengths_mm.proximal, 43.3);
    /// ```
    #[must_use]
    pub fn realistic(mut self) -> Subject {
        for tilt in &mut self.axis_tilt {
            tilt.angle_deg = (10.0 + (tilt.angle_deg - 2.0) * 15.0 / 13.0).clamp(10.0, 25.0);
        }
        let full_deg = self.artefact_full_flexion_deg();
        let rescale = |v: Vector3, full_deg: f64| {
            let m = v.norm();
            if m <= 0.0 {
                return v;
            }
            let per_90 = 1.5 + ((m - 0.3) / 0.7).clamp(0.0, 1.0) * 1.5;
            v * (per_90 * full_deg / 90.0 / m)
        };
        for (soft, full) in [
            (&mut self.soft_tissue_proximal, full_deg[0]),
            (&mut self.soft_tissue_middle, full_deg[1]),
            (&mut self.soft_tissue_distal, full_deg[2]),
        ] {
            soft.shift_mm = rescale(soft.shift_mm, full);
            soft.tilt_deg = rescale(soft.tilt_deg, full);
        }
        self
    }

    /// The flexion at full grasp that drives each sliding receiver's artefact, degrees:
    /// MP + PIP under the proximal receiver, PIP + DIP under the middle one, DIP under a
    /// skin-mounted fingertip receiver.
    pub fn artefact_full_flexion_deg(&self) -> [f64; 3] {
        let g = &self.grasp;
        [
            g.mp_peak_deg + g.pip_peak_deg,
            g.pip_peak_deg * (1.0 + g.dip_ratio),
            g.pip_peak_deg * g.dip_ratio,
        ]
    }

    /// The pose of the hand frame `H` in the world at the reference posture.
    pub fn hand_in_world(&self) -> Pose {
        let (s, c) = self.finger_azimuth_deg.to_radians().sin_cos();
        let x = Vector3::new(-c, s, 0.0);
        let z = Vector3::new(0.0, 0.0, -1.0);
        let y = z.cross(&x);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Pose::new(r, self.mp_in_world_mm.coords)
    }

    /// The MP abduction that comes with an MP flexion, radians.
    pub fn mp_abduction_rad(&self, mp_flexion_rad: f64) -> f64 {
        let f = mp_flexion_rad / MP_ABDUCTION_REFERENCE_DEG.to_radians();
        self.mp_abduction_deg.to_radians() * f * f
    }

    /// The fixed geometry of the chain in `H`.
    pub fn geometry(&self) -> ChainGeometry {
        let dirs = self.bone_pitch_deg.map(bone_direction);
        let l = &self.lengths_mm;
        let mp = Point3::origin();
        let pip = mp + dirs[0] * l.proximal;
        let dip = pip + dirs[1] * l.middle;
        let tip = dip + dirs[2] * l.distal;
        let axes = JointAxes {
            mp: tilted_axis(&dirs[0], &self.axis_tilt[0]),
            pip: tilted_axis(&dirs[1], &self.axis_tilt[1]),
            dip: tilted_axis(&dirs[2], &self.axis_tilt[2]),
        };
        // The crease over a joint lies dorsal of it, square to the mean of its two bones.
        let crease = |a: &Vector3, b: &Vector3| dorsal_of(&(a + b).normalize());
        let [d_mp, d_pip, d_dip] = self.landmark_depth_mm;
        let landmarks = JointPositions {
            mp: mp + dorsal_of(&dirs[0]) * d_mp,
            pip: pip + crease(&dirs[0], &dirs[1]) * d_pip,
            dip: dip + crease(&dirs[1], &dirs[2]) * d_dip,
            tip,
        };
        ChainGeometry {
            centres: JointPositions { mp, pip, dip, tip },
            axes,
            abduction_axis: dorsal_of(&dirs[0]),
            landmarks,
            bone_directions: dirs,
        }
    }

    /// Forward kinematics of the true chain in `H`: dorsum → MP (flexion about its pure
    /// axis, then the coupled abduction) → PIP → DIP, each about its joint centre.
    pub fn segment_motions(
        &self,
        geometry: &ChainGeometry,
        angles: &JointAngles,
    ) -> SegmentMotions {
        let c = &geometry.centres;
        let flex = Rotation3::new(geometry.axes.mp * angles.mp_rad);
        let abduct = Rotation3::new(geometry.abduction_axis * self.mp_abduction_rad(angles.mp_rad));
        let proximal = rotation_about(&c.mp, abduct * flex);
        let middle = proximal.compose(&rotation_about(
            &c.pip,
            Rotation3::new(geometry.axes.pip * angles.pip_rad),
        ));
        let distal = middle.compose(&rotation_about(
            &c.dip,
            Rotation3::new(geometry.axes.dip * angles.dip_rad),
        ));
        SegmentMotions {
            proximal,
            middle,
            distal,
        }
    }

    /// Joint centres and fingertip in `H` after the given motions.
    pub fn joints_in_hand(geometry: &ChainGeometry, motions: &SegmentMotions) -> JointPositions {
        let c = &geometry.centres;
        JointPositions {
            mp: c.mp,
            pip: motions.proximal.transform_point(&c.pip),
            dip: motions.middle.transform_point(&c.dip),
            tip: motions.distal.transform_point(&c.tip),
        }
    }
}

/// Tapes the four hand receivers on: mid-bone, a skin offset dorsal of the bone and a little
/// to one side, turned by 10-45° about a random axis from the untwisted segment frame.
pub(crate) fn place_receivers(subject: &Subject, seed: u64) -> PerReceiver<Pose> {
    let mut rng = rng_for(seed, 0x7ec);
    let g = subject.geometry();
    let c = &g.centres;
    let dirs = g.bone_directions;
    let mut turn = || Rotation3::new(rng.unit_vector() * rng.uniform(10.0, 45.0f64).to_radians());
    let turns = [turn(), turn(), turn(), turn()];
    let mut place = |from: &Point3, bone: &Vector3, along: (f64, f64), depth: (f64, f64), turn| {
        let p = from
            + bone * rng.uniform(along.0, along.1)
            + dorsal_of(bone) * rng.uniform(depth.0, depth.1)
            + Vector3::y() * rng.uniform(-3.0, 3.0);
        Pose::new(segment_frame(bone) * turn, p.coords)
    };
    let hand_dir = Vector3::x();
    let l = &subject.lengths_mm;
    PerReceiver {
        dorsum: place(&c.mp, &hand_dir, (-55.0, -35.0), (12.0, 18.0), turns[0]),
        proximal: place(
            &c.mp,
            &dirs[0],
            (0.35 * l.proximal, 0.6 * l.proximal),
            (7.0, 10.0),
            turns[1],
        ),
        middle: place(
            &c.pip,
            &dirs[1],
            (0.35 * l.middle, 0.6 * l.middle),
            (6.0, 8.0),
            turns[2],
        ),
        distal: place(
            &c.dip,
            &dirs[2],
            (0.4 * l.distal, 0.6 * l.distal),
            (5.0, 7.0),
            turns[3],
        ),
    }
}

//! The anatomy of a simulated whole hand: five digits laid out on one dorsum.
//!
//! Geometry lives in the hand frame `H` of the reference posture (right hand), as for
//! the single finger (`subject` module): `x` distal, `z` dorsal (the world's −Z),
//! `y = z × x` radial; the origin is the index finger's MP centre. Each finger is a
//! single-finger [`Subject`] in a frame of its own (origin at its MP, `x` along its
//! heading), placed in `H` by [`Finger::frame`]; the thumb is a chain of its own
//! with the two-axis CMC saddle (HAND.md).

use crate::rng::{Draw, rng_for};
use crate::subject::{AxisTilt, GraspRange, SegmentMotions, SoftTissue, Subject, rotation_about};
use phalanx_core::capture::SegmentLengths;
use phalanx_core::digit::Digit;
use phalanx_core::math::{Matrix3, Point3, Rotation3, Vector3};
use phalanx_core::pose::Pose;

/// Bone lengths of one digit (Buryanov & Kotiuk 2010, mean and SD, mm): metacarpal,
/// proximal, middle, distal phalanx; the thumb has no middle phalanx (`(0, 0)`).
pub fn bone_length_table(digit: Digit) -> [(f64, f64); 4] {
    match digit {
        Digit::Thumb => [(46.2, 3.9), (31.6, 3.1), (0.0, 0.0), (21.7, 1.6)],
        Digit::Index => [(68.1, 6.3), (39.8, 4.9), (22.4, 2.5), (15.8, 2.3)],
        Digit::Middle => [(64.6, 5.4), (44.6, 3.8), (26.3, 3.0), (17.4, 1.9)],
        Digit::Ring => [(58.0, 5.1), (41.4, 3.9), (25.7, 3.3), (17.3, 2.2)],
        Digit::Little => [(53.7, 4.4), (32.7, 2.8), (18.1, 2.5), (16.0, 2.5)],
    }
}

/// The SD of the hand-size factor shared by every bone of a subject.
pub const HAND_SIZE_SD: f64 = 0.06;
/// The SD of each bone's own variation on top of the hand size (HAND.md: 5-8 %).
pub const BONE_SD: f64 = 0.065;

/// One finger on the hand.
#[derive(Debug, Clone, PartialEq)]
pub struct Finger {
    /// Which finger (never the thumb).
    pub digit: Digit,
    /// Its chain, receivers, landmarks and grasp, in its own frame `F` (origin at its
    /// MP centre, `x` along its heading, `z` dorsal). Its `receivers.dorsum` is unused
    /// (the hand has one dorsum receiver, [`HandSubject::dorsum`]).
    pub subject: Subject,
    /// `F` in `H`.
    pub frame: Pose,
    /// Its metacarpal's length, mm (base to MP centre).
    pub metacarpal_mm: f64,
    /// Its metacarpal's base in `H`.
    pub metacarpal_base: Point3,
}

/// Where the thumb's circumduction circles, degrees about the CMC's two axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circumduction {
    /// Centre of the flexion-extension angle.
    pub fe_centre_deg: f64,
    /// Its amplitude.
    pub fe_amplitude_deg: f64,
    /// Centre of the abduction-adduction angle.
    pub aa_centre_deg: f64,
    /// Its amplitude.
    pub aa_amplitude_deg: f64,
}

/// The thumb's grasp: ten flexion-extension cycles, MP and IP mostly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThumbGrasp {
    /// MP flexion at full grasp, degrees (of its 60° range).
    pub mp_peak_deg: f64,
    /// IP flexion at full grasp, degrees (of its 88° range).
    pub ip_peak_deg: f64,
    /// The CMC's flexion as a fraction of the IP's: the CMC moving as it will.
    pub cmc_share: f64,
}

/// The thumb: metacarpal, proximal and distal phalanges on a two-axis CMC saddle.
///
/// CMC (HAND.md; Cerveri et al. 2008, Chang & Pollard 2008): the metacarpal turns
/// about a flexion-extension axis fixed in the dorsum, then about an
/// abduction-adduction axis fixed in the metacarpal (carried by the first), the two
/// axes 3-6 mm apart along their common perpendicular and 80-87° to each other. MP
/// and IP are tilted hinges like a finger's. Every point and axis in `H` at the
/// reference posture.
#[derive(Debug, Clone, PartialEq)]
pub struct Thumb {
    /// Metacarpal (CMC point to MP centre), proximal, distal (IP centre to the tip,
    /// pad included), mm.
    pub lengths_mm: SegmentLengths,
    /// The flexion-extension axis, unit, fixed in the dorsum, positive into flexion
    /// (the metacarpal swinging ulnarly across the palm).
    pub fe_axis: Vector3,
    /// Its foot on the common perpendicular.
    pub fe_point: Point3,
    /// The abduction-adduction axis, unit, fixed in the metacarpal, positive into
    /// palmar abduction.
    pub aa_axis: Vector3,
    /// Its foot on the common perpendicular (3-6 mm distal of `fe_point`).
    pub aa_point: Point3,
    /// `cmc` (the common perpendicular's midpoint), `mp`, `ip`, `tip`.
    pub centres: [Point3; 4],
    /// The MP and IP hinge axes, unit, positive into flexion.
    pub hinge_axes: [Vector3; 2],
    /// Unit directions of the metacarpal, proximal and distal bones.
    pub bone_directions: [Vector3; 3],
    /// The dorsal (nail-side) direction square to each bone.
    pub dorsal: [Vector3; 3],
    /// The dorsal skin landmarks `cmc`, `mp`, `ip`, and `tip` (the digit's end).
    pub landmarks: [Point3; 4],
    /// The metacarpal, proximal and distal receivers at the reference posture.
    pub receivers: [Pose; 3],
    /// Soft-tissue artefact of the three receivers at their full driving motion
    /// ([`Thumb::artefact_full_deg`]); the distal one only on the skin.
    pub soft_tissue: [SoftTissue; 3],
    /// The thumb's grasp.
    pub grasp: ThumbGrasp,
    /// Its circumduction.
    pub circumduction: Circumduction,
}

/// The thumb's joint angles, radians, positive into flexion (and palmar abduction).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ThumbAngles {
    /// CMC flexion-extension.
    pub fe: f64,
    /// CMC abduction-adduction.
    pub aa: f64,
    /// MP flexion.
    pub mp: f64,
    /// IP flexion.
    pub ip: f64,
}

impl Thumb {
    /// The motions of the metacarpal, proximal and distal segments in `H`, and the
    /// motion that carries the CMC point (the flexion-extension turn alone).
    pub fn motions(&self, a: &ThumbAngles) -> (SegmentMotions, Pose) {
        let fe = rotation_about(&self.fe_point, Rotation3::new(self.fe_axis * a.fe));
        let aa = rotation_about(&self.aa_point, Rotation3::new(self.aa_axis * a.aa));
        let metacarpal = fe.compose(&aa);
        let proximal = metacarpal.compose(&rotation_about(
            &self.centres[1],
            Rotation3::new(self.hinge_axes[0] * a.mp),
        ));
        let distal = proximal.compose(&rotation_about(
            &self.centres[2],
            Rotation3::new(self.hinge_axes[1] * a.ip),
        ));
        (
            SegmentMotions {
                proximal: metacarpal,
                middle: proximal,
                distal,
            },
            fe,
        )
    }

    /// `cmc`, `mp`, `ip`, `tip` in `H` at these angles.
    pub fn points(&self, a: &ThumbAngles) -> [Point3; 4] {
        let (m, fe) = self.motions(a);
        let c = &self.centres;
        [
            fe.transform_point(&c[0]),
            m.proximal.transform_point(&c[1]),
            m.middle.transform_point(&c[2]),
            m.distal.transform_point(&c[3]),
        ]
    }

    /// The motion that drives each receiver's artefact at full scale, degrees: CMC
    /// flexion + MP under the metacarpal receiver, MP + IP under the proximal one, IP
    /// under a skin-mounted distal one.
    pub fn artefact_full_deg(&self) -> [f64; 3] {
        let g = &self.grasp;
        [
            self.circumduction.fe_amplitude_deg + g.mp_peak_deg,
            g.mp_peak_deg + g.ip_peak_deg,
            g.ip_peak_deg,
        ]
    }
}

/// Every true parameter of one simulated hand.
#[derive(Debug, Clone, PartialEq)]
pub struct HandSubject {
    /// Identifier written into `session.json`.
    pub id: String,
    /// The hand-size factor every bone shares (1 = the table's means).
    pub hand_size: f64,
    /// Index, middle, ring, little.
    pub fingers: Vec<Finger>,
    /// The thumb.
    pub thumb: Thumb,
    /// The dorsum receiver in `H` (over the second and third metacarpals).
    pub dorsum: Pose,
    /// The stylus tip in the stylus receiver's frame, mm.
    pub stylus_tip_in_sensor_mm: Vector3,
    /// The index MP centre (`H`'s origin) at the reference posture, world frame, mm.
    pub origin_in_world_mm: Point3,
    /// The hand's heading, degrees from pointing at the transmitter, towards world +Y.
    pub azimuth_deg: f64,
}

/// A normal deviate clamped to ±2 SD.
fn clamped_normal(rng: &mut impl Draw) -> f64 {
    rng.normal().clamp(-2.0, 2.0)
}

/// The receiver frame an untwisted receiver on a bone has: `x` towards the bone's
/// proximal end, `y` its flexion axis, `z = x × y` palmar (METHODS §2).
fn bone_frame(bone: &Vector3, dorsal: &Vector3) -> Rotation3 {
    let x = -bone;
    let y = dorsal.cross(bone).normalize();
    let z = x.cross(&y);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
}

/// A unit vector turned by `angle_deg` from `axis` about a random direction square to it.
fn tilted(rng: &mut impl Draw, axis: &Vector3, angle_deg: f64) -> Vector3 {
    let helper = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = axis.cross(&helper).normalize();
    let v = axis.cross(&u);
    let phi = rng.uniform(0.0, std::f64::consts::TAU);
    let about = u * phi.cos() + v * phi.sin();
    Rotation3::new(about * angle_deg.to_radians()) * axis
}

/// `v` without its component along unit `d`, normalised.
fn square_to(v: &Vector3, d: &Vector3) -> Vector3 {
    (v - d * v.dot(d)).normalize()
}

impl HandSubject {
    /// A random hand, deterministic from the seed: one hand-size factor (SD
    /// [`HAND_SIZE_SD`]) and each bone's own variation (SD [`BONE_SD`]) on the table's
    /// means ([`bone_length_table`], both clamped at 2 SD), 4-6 mm of pad on each
    /// distal phalanx; metacarpal bases across the carpus and MP joints across the
    /// knuckles; each finger's axes, landmarks, receivers and grasp drawn as a single
    /// finger's ([`Subject::random`], DIP ≈ 0.7 × PIP); the thumb's two-axis CMC.
    pub fn random(id: &str, seed: u64) -> HandSubject {
        let mut rng = rng_for(seed, 0x6861_6e64);
        let s = 1.0 + HAND_SIZE_SD * clamped_normal(&mut rng);
        let mut bone =
            |mean_sd: (f64, f64)| mean_sd.0 * s * (1.0 + BONE_SD * clamped_normal(&mut rng));
        let mut lengths = [[0.0; 4]; 5];
        for (k, digit) in Digit::ALL.into_iter().enumerate() {
            let table = bone_length_table(digit);
            for b in 0..4 {
                lengths[k][b] = if table[b].0 > 0.0 {
                    bone(table[b])
                } else {
                    0.0
                };
            }
        }
        let mut pads = [0.0; 5];
        for p in &mut pads {
            *p = rng.uniform(4.0, 6.0);
        }
        // The MP heads side by side across the knuckles (the index's at the origin,
        // a knuckle's width of about 19 mm apart, the middle's most distal, the
        // little finger's well proximal and a little palmar), each metacarpal running
        // back from its head to its base along a direction fanning out from the
        // carpus, so the bases converge there; and each finger's own heading.
        let heads = [
            Vector3::zeros(),
            Vector3::new(2.0, -19.0, 1.5),
            Vector3::new(-3.0, -37.0, 0.0),
            Vector3::new(-13.0, -53.0, -3.0),
        ];
        let meta_heading = [3.0, -3.0, -13.0, -25.0];
        let meta_pitch = [0.0, 0.0, 2.0, 5.0];
        let finger_heading = [2.0, 0.0, -3.0, -7.0];
        let jitter = |rng: &mut rand_chacha::ChaCha8Rng, sd: f64| sd * clamped_normal(rng);
        let mut mp_in_carpus = Vec::new();
        let mut base_in_carpus = Vec::new();
        for k in 0..4 {
            let j = if k == 0 {
                Vector3::zeros()
            } else {
                Vector3::new(
                    jitter(&mut rng, 1.0),
                    jitter(&mut rng, 0.7),
                    jitter(&mut rng, 0.7),
                )
            };
            let head = heads[k] * s + j;
            let heading = (meta_heading[k] + jitter(&mut rng, 1.5)).to_radians();
            let pitch = (meta_pitch[k] + jitter(&mut rng, 1.0)).to_radians();
            let dir = Vector3::new(
                heading.cos() * pitch.cos(),
                heading.sin() * pitch.cos(),
                -pitch.sin(),
            );
            mp_in_carpus.push(head);
            base_in_carpus.push(head - dir * lengths[k + 1][0]);
        }
        let origin = mp_in_carpus[0];
        let mut fingers = Vec::new();
        for (k, digit) in Digit::ALL[1..].iter().copied().enumerate() {
            let mut subject = Subject::random(seed ^ (0x6669_6e67 + k as u64));
            subject.id = format!("{id}.{}", digit.name());
            let l = &lengths[k + 1];
            subject.lengths_mm = SegmentLengths {
                proximal: l[1],
                middle: l[2],
                distal: l[3] + pads[k + 1],
            };
            // DIP ≈ 0.7 × PIP in a grasp (HAND.md).
            subject.grasp.dip_ratio = rng.uniform(0.64, 0.76);
            subject.receivers =
                crate::subject::place_receivers(&subject, seed ^ (0x7265 + k as u64));
            let heading = (finger_heading[k] + jitter(&mut rng, 1.5)).to_radians();
            let frame = Pose::new(
                Rotation3::new(Vector3::z() * heading),
                mp_in_carpus[k] - origin,
            );
            fingers.push(Finger {
                digit,
                subject,
                frame,
                metacarpal_mm: l[0],
                metacarpal_base: Point3::from(base_in_carpus[k] - origin),
            });
        }
        let thumb = draw_thumb(
            &mut rng,
            &lengths[0],
            pads[0],
            s,
            &(base_in_carpus[0] - origin),
        );
        // The dorsum receiver over the second and third metacarpals, 35-55 mm
        // proximal of the index MP, 12-18 mm dorsal, turned 10-45°.
        let turn = Rotation3::new(rng.unit_vector() * rng.uniform(10.0, 45.0f64).to_radians());
        let dorsum = Pose::new(
            bone_frame(&Vector3::x(), &Vector3::z()) * turn,
            Vector3::new(
                rng.uniform(-55.0, -35.0),
                rng.uniform(-13.0, -7.0),
                rng.uniform(12.0, 18.0),
            ),
        );
        let stylus_axis =
            Rotation3::new(rng.unit_vector() * rng.uniform(0.0, 20.0f64).to_radians())
                * -Vector3::x();
        let stylus_tip_in_sensor_mm = stylus_axis * rng.uniform(100.0, 140.0);
        let origin_in_world_mm = Point3::new(
            rng.uniform(230.0, 290.0),
            rng.uniform(-40.0, 20.0),
            rng.uniform(20.0, 60.0),
        );
        HandSubject {
            id: id.to_owned(),
            hand_size: s,
            fingers,
            thumb,
            dorsum,
            stylus_tip_in_sensor_mm,
            origin_in_world_mm,
            azimuth_deg: rng.uniform(-15.0, 15.0),
        }
    }

    /// This hand as hard as a real one (the `thesis` preset) on every digit: each
    /// finger made [`Subject::realistic`] (axes tilted 10-25°, an artefact of 1.5-3 mm
    /// and 1.5-3° per 90° of its driving flexion), the thumb's MP and IP axes and its
    /// three receivers' artefact mapped the same way, its CMC axes kept.
    #[must_use]
    pub fn realistic(mut self) -> HandSubject {
        for f in &mut self.fingers {
            f.subject = f.subject.clone().realistic();
        }
        let t = &mut self.thumb;
        let full = t.artefact_full_deg();
        // The thumb's hinge tilts (2-15°, drawn like a finger's) mapped onto 10-25° as
        // `Subject::realistic` maps a finger's, about the same direction.
        for (k, axis) in t.hinge_axes.iter_mut().enumerate() {
            let base = t.dorsal[k + 1].cross(&t.bone_directions[k + 1]).normalize();
            let angle = base.angle(axis).to_degrees();
            let target = (10.0 + (angle - 2.0) * 15.0 / 13.0).clamp(10.0, 25.0);
            let about = base.cross(axis);
            if about.norm() > 1e-9 {
                *axis = Rotation3::new(about.normalize() * target.to_radians()) * base;
            }
        }
        for (soft, full_deg) in t.soft_tissue.iter_mut().zip(full) {
            for v in [&mut soft.shift_mm, &mut soft.tilt_deg] {
                let m = v.norm();
                if m > 0.0 {
                    let per_90 = 1.5 + ((m - 0.3) / 0.7).clamp(0.0, 1.0) * 1.5;
                    *v *= per_90 * full_deg / 90.0 / m;
                }
            }
        }
        self
    }

    /// The finger of a digit, if it is a finger.
    pub fn finger(&self, digit: Digit) -> Option<&Finger> {
        self.fingers.iter().find(|f| f.digit == digit)
    }

    /// `H` in the world at the reference posture.
    pub fn hand_in_world(&self) -> Pose {
        let (s, c) = self.azimuth_deg.to_radians().sin_cos();
        let x = Vector3::new(-c, s, 0.0);
        let z = Vector3::new(0.0, 0.0, -1.0);
        let y = z.cross(&x);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Pose::new(r, self.origin_in_world_mm.coords)
    }
}

/// The thumb: CMC at the base of the palm, radial and palmar of the index
/// metacarpal's base (`index_base` in `H`), its metacarpal pointing distal, radial
/// and a little palmar, the nail facing dorsal-radial.
fn draw_thumb(
    rng: &mut impl Draw,
    lengths: &[f64; 4],
    pad: f64,
    s: f64,
    index_base: &Vector3,
) -> Thumb {
    let lengths_mm = SegmentLengths {
        proximal: lengths[0],
        middle: lengths[1],
        distal: lengths[3] + pad,
    };
    let cmc = Point3::from(
        index_base
            + Vector3::new(
                rng.uniform(-7.0, -1.0),
                rng.uniform(13.0, 19.0),
                rng.uniform(-15.0, -9.0),
            ) * s,
    );
    let d_m = Vector3::new(0.85, rng.uniform(0.36, 0.48), rng.uniform(-0.25, -0.15)).normalize();
    let d_p = (d_m + Vector3::new(0.2, rng.uniform(-0.3, -0.2), 0.05)).normalize();
    let d_d = (d_p + Vector3::new(0.1, rng.uniform(-0.1, 0.0), 0.03)).normalize();
    let bone_directions = [d_m, d_p, d_d];
    let pronation = rng.uniform(40.0, 60.0f64).to_radians();
    let nail = Vector3::z() * pronation.cos() + Vector3::y() * pronation.sin();
    let dorsal = bone_directions.map(|d| square_to(&nail, &d));
    // CMC flexion-extension: about square to the palm (−z), tilted 5-15°, signed so
    // flexion swings the metacarpal ulnarly.
    let fe_tilt = rng.uniform(5.0, 15.0);
    let mut fe_axis = tilted(rng, &-Vector3::z(), fe_tilt);
    if fe_axis.cross(&d_m).dot(&-Vector3::y()) < 0.0 {
        fe_axis = -fe_axis;
    }
    // Abduction-adduction: square to the metacarpal and, but for 3-10°, to the
    // flexion axis (80-87°, Chang & Pollard 2008: 87°), signed for palmar abduction.
    let u = d_m.cross(&fe_axis).normalize();
    let skew = rng.uniform(3.0, 10.0f64).to_radians() * rng.sign();
    let mut aa_axis = (u * skew.cos() + fe_axis * skew.sin()).normalize();
    if aa_axis.cross(&d_m).dot(&-Vector3::z()) < 0.0 {
        aa_axis = -aa_axis;
    }
    // 3-6 mm apart along the common perpendicular, the abduction axis the distal one.
    let mut w = fe_axis.cross(&aa_axis).normalize();
    if w.dot(&d_m) < 0.0 {
        w = -w;
    }
    let separation = rng.uniform(3.0, 6.0);
    let fe_point = cmc - w * (0.5 * separation);
    let aa_point = cmc + w * (0.5 * separation);
    let mp = cmc + d_m * lengths_mm.proximal;
    let ip = mp + d_p * lengths_mm.middle;
    let tip = ip + d_d * lengths_mm.distal;
    let centres = [cmc, mp, ip, tip];
    let hinge = |rng: &mut dyn FnMut() -> (f64, f64), k: usize| {
        let base = dorsal[k].cross(&bone_directions[k]).normalize();
        let (angle, direction) = rng();
        let tilt = AxisTilt {
            angle_deg: angle,
            direction_deg: direction,
        };
        let (sn, cs) = tilt.direction_deg.to_radians().sin_cos();
        let about = (bone_directions[k] * cs + dorsal[k] * sn).normalize();
        Rotation3::new(about * tilt.angle_deg.to_radians()) * base
    };
    let mut draws = || (rng.uniform(2.0, 15.0), rng.uniform(0.0, 360.0));
    let hinge_axes = [hinge(&mut draws, 1), hinge(&mut draws, 2)];
    let crease = |a: &Vector3, b: &Vector3, n: &Vector3| square_to(n, &(a + b).normalize());
    let landmarks = [
        cmc + dorsal[0] * rng.uniform(8.0, 12.0),
        mp + crease(&d_m, &d_p, &nail) * rng.uniform(6.0, 9.0),
        ip + crease(&d_p, &d_d, &nail) * rng.uniform(4.0, 6.0),
        tip,
    ];
    let starts = [cmc, mp, ip];
    let along = [(0.4, 0.6), (0.35, 0.6), (0.4, 0.6)];
    let depth = [(6.0, 9.0), (6.0, 8.0), (5.0, 7.0)];
    let lens = [lengths_mm.proximal, lengths_mm.middle, lengths_mm.distal];
    let receivers = std::array::from_fn(|k| {
        let d = bone_directions[k];
        let side = d.cross(&dorsal[k]);
        let p = starts[k]
            + d * (lens[k] * rng.uniform(along[k].0, along[k].1))
            + dorsal[k] * rng.uniform(depth[k].0, depth[k].1)
            + side * rng.uniform(-3.0, 3.0);
        let turn = Rotation3::new(rng.unit_vector() * rng.uniform(10.0, 45.0f64).to_radians());
        Pose::new(bone_frame(&d, &dorsal[k]) * turn, p.coords)
    });
    let soft_tissue = std::array::from_fn(|_| SoftTissue {
        shift_mm: rng.unit_vector() * rng.uniform(0.3, 1.0),
        tilt_deg: rng.unit_vector() * rng.uniform(0.3, 1.0),
    });
    // Barakat 2013: MP 60°, IP 88° of range; Chang & Pollard 2008: CMC
    // flexion-extension about 76°, abduction-adduction about 43°.
    let grasp = ThumbGrasp {
        mp_peak_deg: rng.uniform(40.0, 55.0),
        ip_peak_deg: rng.uniform(60.0, 78.0),
        cmc_share: rng.uniform(0.15, 0.3),
    };
    let circumduction = Circumduction {
        fe_centre_deg: rng.uniform(8.0, 16.0),
        fe_amplitude_deg: 38.0 * rng.uniform(0.75, 0.95),
        aa_centre_deg: rng.uniform(8.0, 14.0),
        aa_amplitude_deg: 21.5 * rng.uniform(0.75, 0.95),
    };
    Thumb {
        lengths_mm,
        fe_axis,
        fe_point,
        aa_axis,
        aa_point,
        centres,
        hinge_axes,
        bone_directions,
        dorsal,
        landmarks,
        receivers,
        soft_tissue,
        grasp,
        circumduction,
    }
}

/// The thumb's grasp as a [`GraspRange`] for the grasp program: its `mp` is the
/// thumb's MP, its `pip` the IP, its `dip` the CMC's flexion (`cmc_share` × IP).
pub(crate) fn thumb_grasp_range(g: &ThumbGrasp) -> GraspRange {
    GraspRange {
        mp_peak_deg: g.mp_peak_deg,
        pip_peak_deg: g.ip_peak_deg,
        dip_ratio: g.cmc_share,
        open_deg: [2.0, 2.0, 0.0],
        hyperextension_deg: [-5.0, -8.0, 0.0],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmc_axes_are_skew_and_apart_as_designed() {
        for seed in 0..20 {
            let h = HandSubject::random("t", seed);
            let t = &h.thumb;
            let sep = (t.aa_point - t.fe_point).norm();
            assert!((3.0..=6.0).contains(&sep), "{sep}");
            let angle = t.fe_axis.dot(&t.aa_axis).abs().acos().to_degrees();
            assert!((80.0..=87.0 + 1e-9).contains(&angle), "{angle}");
            // The perpendicular is square to both axes.
            let w = t.aa_point - t.fe_point;
            assert!(w.dot(&t.fe_axis).abs() < 1e-9 && w.dot(&t.aa_axis).abs() < 1e-9);
            // Flexion swings the tip ulnarly, abduction palmarly.
            let flexed = t.points(&ThumbAngles {
                fe: 0.3,
                ..ThumbAngles::default()
            });
            assert!(flexed[3].y < t.centres[3].y);
            let abducted = t.points(&ThumbAngles {
                aa: 0.3,
                ..ThumbAngles::default()
            });
            assert!(abducted[3].z < t.centres[3].z);
        }
    }

    #[test]
    fn bones_follow_the_table_and_the_knuckles_line_up() {
        let n = 200;
        let mut sum = 0.0;
        for seed in 0..n {
            let h = HandSubject::random("t", seed);
            let middle = h.finger(Digit::Middle).unwrap();
            sum += middle.subject.lengths_mm.proximal;
            // MP joints across the knuckles, ulnar of the index in order, a knuckle's
            // width apart: at least 16 mm × the smallest hand size (0.88) less two
            // heads' sideways jitter at 2 SD (2 × 2 × 0.7 mm), 11.3 mm.
            let ys: Vec<f64> = h.fingers.iter().map(|f| f.frame.translation.y).collect();
            assert!(ys.windows(2).all(|w| w[1] < w[0] - 11.3), "{ys:?}");
            // The thumb's CMC lies proximal of every MP, at the base of the palm.
            assert!(h.thumb.centres[0].x < -40.0);
            assert!(h.thumb.centres[0].y > 0.0);
        }
        // The mean of 200 draws within 3 SE of the table's 44.6 mm (SD ≈ 9 % of it).
        let mean = sum / f64::from(u32::try_from(n).unwrap());
        let se = 44.6 * 0.09 / f64::from(u32::try_from(n).unwrap()).sqrt();
        assert!((mean - 44.6).abs() < 3.0 * se, "{mean}");
    }
}

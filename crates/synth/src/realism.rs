//! The error sources of a real set-up beyond white noise, and the `thesis` realism preset.
//!
//! Every source here is off in [`SimConfig::default`], so the sessions under `data/A-E`
//! are what they were; [`Realism::Thesis`] turns on the ones a real Liberty session has
//! (the justification of every number is in the table of the `synth` module docs).
//!
//! - [`TrackerError`]: the Liberty's *static accuracy* (manual rev. H, appendix E:
//!   "0.03 in. RMS for X, Y or Z position; 0.15° RMS for sensor orientation") as what it
//!   physically is, a systematic error: the residual of the device's field model and of
//!   each sensor's coil calibration. It is repeatable (the same pose reads the same
//!   wrong value every time) and a smooth function of the receiver's orientation and
//!   position relative to the transmitter, which is what the thesis's Fig. 3.2 shows
//!   for the stylus (near 0 at the start posture, growing through the circles, back to
//!   0 when the stylus is upright again). White noise at that level would average out
//!   over a hold and could not produce the thesis's figures; the Liberty's frame-to-frame
//!   jitter is far smaller (its resolution is 0.0012 mm and 0.0004°).
//! - [`FieldDistortion`]: metal near the transmitter or the hand bends the field: a
//!   smooth function of the position alone, shared by every receiver, usually larger
//!   than the static accuracy (the manual, §"set up ... away from large metal objects").
//! - The non-repeatable part of the soft-tissue artefact ([`SimConfig::artefact_variation`]):
//!   the skin under a taped receiver does not fold the same way in every grasp.
//! - Skin- instead of nail-mounted fingertip receivers ([`Mount`]).

use super::rng::{Draw, rng_for};
use nalgebra::{SMatrix, SVector};
use phalanx_core::math::{Rotation3, UnitQuaternion, Vector3};
use phalanx_core::pose::Pose;
use serde::{Deserialize, Serialize};

/// The Liberty's systematic error, at its published static accuracy.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackerError {
    /// RMS of the position error per axis (X, Y or Z) over all attitudes and the working
    /// volume, mm. The manual's 0.03 in. is 0.762 mm.
    pub position_rms_mm: f64,
    /// RMS of the orientation error per axis (a small rotation in the receiver's frame),
    /// degrees. The manual's 0.15°.
    pub orientation_rms_deg: f64,
    /// The part of the error's variance that every receiver shares (the source's field
    /// model: the same function of the pose for all), the rest being each sensor's own
    /// (its coil calibration). The manual does not split it; 0.5 says "both matter".
    pub shared_fraction: f64,
}

impl TrackerError {
    /// The Liberty's published static accuracy (manual rev. H, appendix E).
    pub const LIBERTY: TrackerError = TrackerError {
        position_rms_mm: 0.03 * 25.4,
        orientation_rms_deg: 0.15,
        shared_fraction: 0.5,
    };
}

/// A smooth distortion of the magnetic field by metal nearby: position and orientation
/// errors that depend on where the receiver is, the same for every receiver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FieldDistortion {
    /// RMS of the position error per axis over the working volume, mm.
    pub position_rms_mm: f64,
    /// RMS of the orientation error per axis over the working volume, degrees.
    pub orientation_rms_deg: f64,
}

/// How the fingertip receiver is attached.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mount {
    /// On the nail (thesis 3-1-2: "kinesiology tape was used to wrap the receivers onto
    /// the finger segments and nails"): rigid on the distal phalanx.
    #[default]
    Nail,
    /// On the skin of the distal phalanx: it slides with the DIP's flexion like the
    /// proximal and middle receivers do with theirs.
    Skin,
}

impl std::str::FromStr for Mount {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "nail" => Ok(Mount::Nail),
            "skin" => Ok(Mount::Skin),
            other => Err(format!("unknown mount {other:?} (expected nail or skin)")),
        }
    }
}

/// How hard the simulated session is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Realism {
    /// The simulator as `data/A-E` were made: white noise, a small artefact, no
    /// systematic error (easy data: good for checking a method's algebra).
    #[default]
    Basic,
    /// As hard as the thesis's own sessions: the Liberty's systematic error at its
    /// published accuracy, a soft-tissue artefact of 1.5-3 mm and 1.5-3° per 90° of
    /// flexion that varies by 5 % from grasp to grasp, joint axes tilted 10-25° from
    /// orthogonal to the bones, no metal nearby.
    Thesis,
}

impl Realism {
    /// `basic` or `thesis`.
    pub fn name(self) -> &'static str {
        match self {
            Realism::Basic => "basic",
            Realism::Thesis => "thesis",
        }
    }

    /// The subject `id` at this realism: a preset `A`-`E`, or a random subject of `seed`
    /// carrying `id` ([`super::Subject::from_id`]); at `thesis` its axes and artefact are
    /// made realistic ([`super::Subject::realistic`]).
    pub fn subject(self, id: &str, seed: u64) -> super::Subject {
        let subject = super::Subject::from_id(id, seed);
        match self {
            Realism::Basic => subject,
            Realism::Thesis => subject.realistic(),
        }
    }

    /// `base` with this realism's device and artefact settings.
    #[must_use]
    pub fn config(self, base: super::SimConfig) -> super::SimConfig {
        match self {
            Realism::Basic => base,
            Realism::Thesis => super::SimConfig {
                tracker_error: Some(TrackerError::LIBERTY),
                distortion: None,
                artefact_variation: THESIS_ARTEFACT_VARIATION,
                ..base
            },
        }
    }
}

impl std::str::FromStr for Realism {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "basic" => Ok(Realism::Basic),
            "thesis" => Ok(Realism::Thesis),
            other => Err(format!(
                "unknown realism {other:?} (expected basic or thesis)"
            )),
        }
    }
}

impl std::fmt::Display for Realism {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The grasp-to-grasp variation of the soft-tissue artefact in the `thesis` preset: 5 %
/// (the largest that keeps thesis 4-2-1's centre-to-axis figures, DIP 0.2 (0.1) and PIP
/// 0.3 (0.1) mm, inside one SD: at 10 % the DIP's comes out at 0.46 mm).
pub const THESIS_ARTEFACT_VARIATION: f64 = 0.05;

/// The range (from the transmitter) at which the position-dependent terms are centred, mm.
const RANGE_MM: f64 = 300.0;

/// The features of a receiver pose the systematic error is a combination of: the nine
/// entries of `R` (how the sensor's coils are turned in the transmitter's frame), the
/// direction to the source in the sensor's frame and its squares (the field a coil sees
/// depends on its angle to the source's dipole field), the direction of the receiver
/// from the source and its range. Smooth, bounded, and rich enough that an error made of
/// them changes by its own size over a quarter turn.
const POSE_FEATURES: usize = 22;

type PoseCoefficients = SMatrix<f64, 3, POSE_FEATURES>;

fn pose_features(rotation: &Rotation3, position: &Vector3) -> SVector<f64, POSE_FEATURES> {
    let r = rotation.matrix();
    let range = position.norm().max(1.0);
    let u = position / range;
    let v = r.transpose() * u;
    let mut f = SVector::<f64, POSE_FEATURES>::zeros();
    let mut k = 0;
    for i in 0..3 {
        for j in 0..3 {
            f[k] = r[(i, j)];
            k += 1;
        }
    }
    for i in 0..3 {
        f[k] = v[i];
        k += 1;
    }
    for i in 0..3 {
        for j in i..3 {
            f[k] = v[i] * v[j];
            k += 1;
        }
    }
    for i in 0..3 {
        f[k] = u[i];
        k += 1;
    }
    f[k] = (range - RANGE_MM) / RANGE_MM;
    f
}

/// Features of a position alone, for the field distortion: the offset from the working
/// volume's centre on a 150 mm scale, and its products (a smooth bend of the field).
const POSITION_FEATURES: usize = 9;
const DISTORTION_SCALE_MM: f64 = 150.0;

type PositionCoefficients = SMatrix<f64, 3, POSITION_FEATURES>;

fn position_features(position: &Vector3) -> SVector<f64, POSITION_FEATURES> {
    let q = (position - working_volume_centre()) / DISTORTION_SCALE_MM;
    let mut f = SVector::<f64, POSITION_FEATURES>::zeros();
    f[0] = q.x;
    f[1] = q.y;
    f[2] = q.z;
    let mut k = 3;
    for i in 0..3 {
        for j in i..3 {
            f[k] = q[i] * q[j];
            k += 1;
        }
    }
    f
}

/// The centre of the working volume of a hand on a table in front of the transmitter
/// (the simulator's MP centres lie 230-300 mm from it, 20-60 mm below it).
fn working_volume_centre() -> Vector3 {
    Vector3::new(275.0, 0.0, 50.0)
}

/// Samples over which an error function's RMS is set: orientations uniform over all
/// attitudes (the manual's "all-attitude"), positions uniform in a box of 250 × 300 ×
/// 200 mm around the working volume's centre.
const NORMALISATION_SAMPLES: usize = 2048;

fn normalisation_poses() -> Vec<(Rotation3, Vector3)> {
    let mut rng = rng_for(0x6e6f_726d, 0x01);
    let c = working_volume_centre();
    (0..NORMALISATION_SAMPLES)
        .map(|_| {
            let q =
                nalgebra::Quaternion::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
            let r = UnitQuaternion::from_quaternion(q).to_rotation_matrix();
            let p = c + Vector3::new(
                rng.uniform(-125.0, 125.0),
                rng.uniform(-150.0, 150.0),
                rng.uniform(-100.0, 100.0),
            );
            (r, p)
        })
        .collect()
}

/// Each row of `c` scaled so that its RMS over the features' Gram matrix `g` is `rms`.
fn normalise_rows<const F: usize>(
    mut c: SMatrix<f64, 3, F>,
    g: &SMatrix<f64, F, F>,
    rms: f64,
) -> SMatrix<f64, 3, F> {
    for i in 0..3 {
        let row = c.row(i).transpose();
        let now = (row.transpose() * g * row)[(0, 0)].max(0.0).sqrt();
        let scale = if now > 0.0 { rms / now } else { 0.0 };
        for j in 0..F {
            c[(i, j)] *= scale;
        }
    }
    c
}

fn random_rows<const F: usize>(rng: &mut impl Draw) -> SMatrix<f64, 3, F> {
    SMatrix::<f64, 3, F>::from_fn(|_, _| rng.normal())
}

/// The systematic error of every receiver of one set-up: a fixed smooth function of
/// each receiver's pose (and, with distortion, of its position), drawn once per seed.
#[derive(Debug, Clone)]
pub(crate) struct DeviceError {
    /// Per station: position (mm) and orientation (radians, receiver frame) coefficients.
    tracker: Vec<(u8, PoseCoefficients, PoseCoefficients)>,
    distortion: Option<(PositionCoefficients, PositionCoefficients)>,
}

impl DeviceError {
    /// The errors of the set-up `seed` for the given stations, or `None` when both
    /// sources are off (the reported pose is then the true one, bit for bit).
    pub(crate) fn new(
        tracker: Option<&TrackerError>,
        distortion: Option<&FieldDistortion>,
        stations: &[u8],
        seed: u64,
    ) -> Option<Self> {
        let tracker = tracker.filter(|t| t.position_rms_mm > 0.0 || t.orientation_rms_deg > 0.0);
        let distortion =
            distortion.filter(|d| d.position_rms_mm > 0.0 || d.orientation_rms_deg > 0.0);
        if tracker.is_none() && distortion.is_none() {
            return None;
        }
        let poses = normalisation_poses();
        let tracker = tracker.map_or_else(Vec::new, |t| {
            let mut gram = SMatrix::<f64, POSE_FEATURES, POSE_FEATURES>::zeros();
            for (r, p) in &poses {
                let f = pose_features(r, p);
                gram += f * f.transpose();
            }
            gram /= poses.len() as f64;
            let mut shared_rng = rng_for(seed, 0x7368);
            let shared_p: PoseCoefficients = random_rows(&mut shared_rng);
            let shared_o: PoseCoefficients = random_rows(&mut shared_rng);
            let (ws, wo) = (
                t.shared_fraction.clamp(0.0, 1.0).sqrt(),
                (1.0 - t.shared_fraction.clamp(0.0, 1.0)).sqrt(),
            );
            stations
                .iter()
                .map(|&station| {
                    let mut own =
                        rng_for(seed ^ u64::from(station).wrapping_mul(0x9e37_79b9), 0x6f77);
                    let own_p: PoseCoefficients = random_rows(&mut own);
                    let own_o: PoseCoefficients = random_rows(&mut own);
                    (
                        station,
                        normalise_rows(shared_p * ws + own_p * wo, &gram, t.position_rms_mm),
                        normalise_rows(
                            shared_o * ws + own_o * wo,
                            &gram,
                            t.orientation_rms_deg.to_radians(),
                        ),
                    )
                })
                .collect()
        });
        let distortion = distortion.map(|d| {
            let mut gram = SMatrix::<f64, POSITION_FEATURES, POSITION_FEATURES>::zeros();
            for (_, p) in &poses {
                let f = position_features(p);
                gram += f * f.transpose();
            }
            gram /= poses.len() as f64;
            let mut rng = rng_for(seed, 0x6d65);
            let p: PositionCoefficients = random_rows(&mut rng);
            let o: PositionCoefficients = random_rows(&mut rng);
            (
                normalise_rows(p, &gram, d.position_rms_mm),
                normalise_rows(o, &gram, d.orientation_rms_deg.to_radians()),
            )
        });
        Some(Self {
            tracker,
            distortion,
        })
    }

    /// What the device reports for a receiver on `station` truly at `pose`.
    pub(crate) fn apply(&self, station: u8, pose: &Pose) -> Pose {
        let mut dp = Vector3::zeros();
        let mut dw = Vector3::zeros();
        if let Some((_, p, o)) = self.tracker.iter().find(|(s, _, _)| *s == station) {
            let f = pose_features(&pose.rotation, &pose.translation);
            dp += p * f;
            dw += o * f;
        }
        if let Some((p, o)) = &self.distortion {
            let f = position_features(&pose.translation);
            dp += p * f;
            dw += o * f;
        }
        Pose::new(pose.rotation * Rotation3::new(dw), pose.translation + dp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error has the published RMS over all attitudes (and the volume), per axis,
    /// is repeatable, and is smooth: a small turn changes it by little.
    #[test]
    fn tracker_error_meets_the_published_rms_and_is_smooth() {
        let e = DeviceError::new(Some(&TrackerError::LIBERTY), None, &[1, 2], 7).unwrap();
        let mut rng = rng_for(99, 3);
        let n = 4000;
        let (mut sp, mut so) = (Vector3::zeros(), Vector3::zeros());
        let mut largest_step: f64 = 0.0;
        let c = working_volume_centre();
        for _ in 0..n {
            let q =
                nalgebra::Quaternion::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
            let r = UnitQuaternion::from_quaternion(q).to_rotation_matrix();
            let t = c + Vector3::new(
                rng.uniform(-125.0, 125.0),
                rng.uniform(-150.0, 150.0),
                rng.uniform(-100.0, 100.0),
            );
            let pose = Pose::new(r, t);
            let out = e.apply(1, &pose);
            let dp = out.translation - t;
            let dw = (r.inverse() * out.rotation).scaled_axis();
            sp += dp.component_mul(&dp);
            so += dw.component_mul(&dw);
            assert_eq!(out, e.apply(1, &pose), "repeatable");
            // One degree of turn moves the error by a small part of its RMS.
            let turned = Pose::new(r * Rotation3::new(Vector3::x() * 1f64.to_radians()), t);
            let step = (e.apply(1, &turned).translation - turned.translation - dp).norm();
            largest_step = largest_step.max(step);
        }
        for k in 0..3 {
            let p = (sp[k] / f64::from(n)).sqrt();
            let o = (so[k] / f64::from(n)).sqrt().to_degrees();
            // A fresh sample of 4000 poses: the RMS within a few percent of the target.
            assert!((p - 0.762).abs() < 0.06, "position axis {k}: {p}");
            assert!((o - 0.15).abs() < 0.012, "orientation axis {k}: {o}");
        }
        assert!(largest_step < 0.15, "{largest_step}");
        // Two receivers share part of their error, not all of it.
        let pose = Pose::new(Rotation3::new(Vector3::new(0.3, -0.2, 1.0)), c);
        let (a, b) = (e.apply(1, &pose), e.apply(2, &pose));
        assert!((a.translation - b.translation).norm() > 1e-3);
    }

    #[test]
    fn nothing_on_is_the_identity() {
        assert!(DeviceError::new(None, None, &[1], 1).is_none());
        let off = TrackerError {
            position_rms_mm: 0.0,
            orientation_rms_deg: 0.0,
            shared_fraction: 0.5,
        };
        assert!(DeviceError::new(Some(&off), None, &[1], 1).is_none());
    }

    #[test]
    fn distortion_is_the_same_for_every_receiver() {
        let d = FieldDistortion {
            position_rms_mm: 3.0,
            orientation_rms_deg: 1.0,
        };
        let e = DeviceError::new(None, Some(&d), &[1, 2], 3).unwrap();
        let pose = Pose::new(
            Rotation3::new(Vector3::new(0.1, 0.2, 0.3)),
            Vector3::new(300.0, 40.0, 10.0),
        );
        assert_eq!(e.apply(1, &pose), e.apply(2, &pose));
        assert!((e.apply(1, &pose).translation - pose.translation).norm() > 0.01);
    }

    #[test]
    fn realism_names_round_trip() {
        for r in [Realism::Basic, Realism::Thesis] {
            assert_eq!(r.name().parse::<Realism>().unwrap(), r);
        }
        assert!("hard".parse::<Realism>().is_err());
    }
}

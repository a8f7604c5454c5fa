//! Stylus pivot calibration and landmark digitisation (thesis 3-1-1, METHODS §3).
//!
//! The stylus tip rests on one point while the stylus swings. The tip `q` (stylus
//! receiver frame) and the pivot `p` (world) satisfy `t_i + R_i q = p` for every
//! frame: the linear system `[R_i  −I] [q; p] = −t_i`, solved by least squares.
//! Frames beyond three RMS are rejected and the solve repeated. Pratt's algebraic
//! sphere fit to the receiver positions (the thesis's own method) is a cross-check.

// `!(x > limit)` on purpose: a NaN figure must fail the check, not pass it.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::math::{Point3, Vector3};
use crate::pose::{Pose, mean_rotation, rotation_angle};
use crate::stats::{self, rms};
use nalgebra::{DMatrix, Matrix5, Matrix6, SymmetricEigen, Vector5, Vector6};
use serde::{Deserialize, Serialize};

/// Fewest frames a pivot calibration accepts.
pub const MIN_PIVOT_FRAMES: usize = 20;

/// Least tilt of the stylus (largest angle from its mean orientation) for a
/// well-conditioned pivot: below it the tip along the stylus is unobservable.
pub const MIN_SWING_DEG: f64 = 10.0;

/// Why a pivot calibration failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PivotError {
    /// Too few frames of the stylus.
    #[error(
        "stylus pivot: only {frames} frames of the stylus (need at least {needed}); record stylus_pivot.csv again"
    )]
    TooFewFrames {
        /// Frames found.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
    /// The stylus did not swing enough to locate its tip.
    #[error(
        "stylus pivot: the stylus tilted only {swing_deg:.1}° (need at least {needed_deg:.0}°); swing it in wide circles (about 45°) with the tip held still, and record stylus_pivot.csv again"
    )]
    DidNotSwing {
        /// Largest tilt from the mean orientation, degrees.
        swing_deg: f64,
        /// Required tilt, degrees.
        needed_deg: f64,
    },
    /// The least-squares system is singular.
    #[error(
        "stylus pivot: the system is singular (smallest singular value {smallest:.3e}); record stylus_pivot.csv again with a wider swing"
    )]
    Singular {
        /// The smallest singular value of the stacked system.
        smallest: f64,
    },
}

/// Pratt's algebraic sphere fit to the receiver positions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SphereFit {
    /// Sphere centre (the pivot), world frame, mm.
    pub centre: Point3,
    /// Sphere radius, mm (the receiver's distance from the tip).
    pub radius_mm: f64,
    /// RMS of the radial residuals, mm.
    pub rms_mm: f64,
}

/// The result of a pivot calibration, with its quality figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PivotFit {
    /// The stylus tip in the stylus receiver's frame, mm.
    pub tip_in_sensor_mm: Vector3,
    /// The pivot point in the world, mm.
    pub pivot_world: Point3,
    /// RMS of `|t_i + R_i q − p|` over the frames kept, mm.
    pub rms_mm: f64,
    /// Mean of `|t_i + R_i q − p|` over the frames kept, mm (the thesis reports the mean).
    pub mean_mm: f64,
    /// SD of `|t_i + R_i q − p|` over the frames kept, mm.
    pub sd_mm: f64,
    /// Frames used in the final solve.
    pub frames_used: usize,
    /// Frames rejected beyond three RMS.
    pub frames_rejected: usize,
    /// Largest tilt of the stylus from its mean orientation, degrees.
    pub swing_deg: f64,
    /// Pratt's sphere fit, when it is defined.
    pub sphere: Option<SphereFit>,
    /// `|q_sphere − q|`: the tip from the sphere centre against the least-squares tip, mm.
    pub sphere_disagreement_mm: Option<f64>,
    /// The white-noise part of the residual `t_i + R_i q − p`, mm (3-D RMS), from its
    /// second differences between consecutive frames (as
    /// [`crate::model::residual_noise_floor_mm`] does for a joint). What the residual
    /// holds beyond it, `√(rms² − floor²)`, is the tracker's systematic error as the
    /// stylus saw it: the tip is fixed, so nothing else can move it smoothly.
    #[serde(default)]
    pub noise_floor_mm: Option<f64>,
}

impl PivotFit {
    /// The part of the residual beyond the white noise, mm: the tracker's systematic
    /// error over the swing (0 when the residual is at the noise floor or it is unknown).
    pub fn systematic_mm(&self) -> f64 {
        self.noise_floor_mm
            .map_or(0.0, |n| (self.rms_mm * self.rms_mm - n * n).max(0.0).sqrt())
    }
}

/// Solves `[R_i −I][q; p] = −t_i` by normal equations over the given poses.
fn solve_pivot(poses: &[&Pose]) -> Result<(Vector3, Vector3), PivotError> {
    let mut ata = Matrix6::<f64>::zeros();
    let mut atb = Vector6::<f64>::zeros();
    for pose in poses {
        let r = pose.rotation.matrix();
        // Row block [R, −I]: AᵀA gets [RᵀR, −Rᵀ; −R, I] = [I, −Rᵀ; −R, I].
        let mut a = nalgebra::Matrix3x6::<f64>::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(r);
        a.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-nalgebra::Matrix3::identity()));
        ata += a.transpose() * a;
        atb += a.transpose() * (-pose.translation);
    }
    let eig = SymmetricEigen::new(ata);
    let (max, min) = eig
        .eigenvalues
        .iter()
        .fold((0.0f64, f64::INFINITY), |(hi, lo), &v| {
            (hi.max(v), lo.min(v))
        });
    if !(min > max * 1e-12) {
        return Err(PivotError::Singular {
            smallest: min.max(0.0).sqrt(),
        });
    }
    let mut x = Vector6::zeros();
    for k in 0..6 {
        let v = eig.eigenvectors.column(k);
        x += v * (v.dot(&atb) / eig.eigenvalues[k]);
    }
    Ok((
        Vector3::new(x[0], x[1], x[2]),
        Vector3::new(x[3], x[4], x[5]),
    ))
}

fn residuals(poses: &[&Pose], q: &Vector3, p: &Vector3) -> Vec<f64> {
    poses
        .iter()
        .map(|pose| (pose.translation + pose.rotation * q - p).norm())
        .collect()
}

/// Pivot calibration of the stylus from its poses while the tip rests on one point
/// (thesis 3-1-1, METHODS §3): least squares, rejection beyond 3 RMS, solve again.
///
/// ```
/// use phalanx_core::pivot::fit_pivot;
/// use phalanx_core::pose::Pose;
/// use phalanx_core::math::{Rotation3, Vector3};
/// let q = Vector3::new(0.0, 0.0, -140.0);
/// let p = Vector3::new(300.0, 20.0, -10.0);
/// let poses: Vec<Pose> = (0..60).map(|i| {
///     let a = i as f64 * 0.3;
///     let r = Rotation3::new(Vector3::new(0.5 * a.cos(), 0.5 * a.sin(), a));
///     Pose::new(r, p - r * q)
/// }).collect();
/// let fit = fit_pivot(&poses).unwrap();
/// assert!((fit.tip_in_sensor_mm - q).norm() < 1e-9);
/// ```
pub fn fit_pivot(poses: &[Pose]) -> Result<PivotFit, PivotError> {
    fit_pivot_with(poses, true)
}

/// [`fit_pivot`], with the rejection beyond 3 RMS (`reject`) or without it: every
/// frame in one least-squares solve, the answer other tools publish (scikit-surgery's
/// `pivot_calibration`, Yaniv 2015's algebraic one-step method).
pub fn fit_pivot_with(poses: &[Pose], reject: bool) -> Result<PivotFit, PivotError> {
    if poses.len() < MIN_PIVOT_FRAMES {
        return Err(PivotError::TooFewFrames {
            frames: poses.len(),
            needed: MIN_PIVOT_FRAMES,
        });
    }
    let rotations: Vec<_> = poses.iter().map(|p| p.rotation).collect();
    let swing_deg = mean_rotation(&rotations).map_or(0.0, |mean| {
        rotations
            .iter()
            .map(|r| rotation_angle(&mean.rotation_to(r)))
            .fold(0.0, f64::max)
            .to_degrees()
    });
    if !(swing_deg >= MIN_SWING_DEG) {
        return Err(PivotError::DidNotSwing {
            swing_deg,
            needed_deg: MIN_SWING_DEG,
        });
    }
    let all: Vec<&Pose> = poses.iter().collect();
    let (q0, p0) = solve_pivot(&all)?;
    let res0 = residuals(&all, &q0, &p0);
    let limit = 3.0 * rms(&res0);
    let kept: Vec<&Pose> = all
        .iter()
        .zip(&res0)
        .filter(|&(_, &r)| r <= limit)
        .map(|(p, _)| *p)
        .collect();
    let (q, p, kept) = if reject && kept.len() < all.len() && kept.len() >= MIN_PIVOT_FRAMES {
        let (q, p) = solve_pivot(&kept)?;
        (q, p, kept)
    } else {
        (q0, p0, all)
    };
    let res = residuals(&kept, &q, &p);
    let (mean_mm, sd_mm) = (stats::mean(&res), stats::sd_population(&res));
    let positions: Vec<Point3> = poses.iter().map(|p| Point3::from(p.translation)).collect();
    let sphere = pratt_sphere_fit(&positions);
    let sphere_disagreement_mm = sphere.map(|s| {
        let q_sphere = kept
            .iter()
            .map(|pose| pose.inverse_transform_point(&s.centre).coords)
            .sum::<Vector3>()
            / kept.len() as f64;
        (q_sphere - q).norm()
    });
    let residual = |pose: &Pose| pose.translation + pose.rotation * q - p;
    let second: Vec<f64> = poses
        .windows(3)
        .map(|w| (residual(&w[2]) - 2.0 * residual(&w[1]) + residual(&w[0])).norm_squared())
        .collect();
    let noise_floor_mm = (second.len() >= 10)
        .then(|| (second.iter().sum::<f64>() / second.len() as f64 / 6.0).sqrt());
    Ok(PivotFit {
        tip_in_sensor_mm: q,
        pivot_world: Point3::from(p),
        noise_floor_mm,
        rms_mm: rms(&res),
        mean_mm,
        sd_mm,
        frames_used: kept.len(),
        frames_rejected: poses.len() - kept.len(),
        swing_deg,
        sphere,
        sphere_disagreement_mm,
    })
}

/// The stylus's own systematic error, learnt from its pivot (METHODS §3).
///
/// During the pivot the tip does not move, so the residual `t_i + R_i q − p` is the
/// tracker's error at the stylus's pose, position error and orientation error times
/// the 100-140 mm lever of the tip together (thesis Fig. 3.2 shows it: near zero at the
/// start, growing through the circles). Over the swing it is a smooth function of the
/// stylus's orientation; fitted as a linear function of the nine entries of `R` (the
/// lowest-order smooth function of an orientation), it is subtracted from the tip
/// whenever the stylus digitises a landmark or a target notch in an orientation the
/// swing covered. It corrects the stylus only: the finger's receivers carry errors of
/// their own (and the part they share with the stylus is a function of their own,
/// different, orientations), which no pivot can see.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StylusCorrection {
    /// `C`: the tip's error, mm, per unit of each entry of `R` (row-major `R[i][j]` as column `3i + j`).
    pub coefficients: [[f64; 9]; 3],
    /// The entries of `R` at the swing's mean, where the correction is 0.
    pub mean_features: [f64; 9],
    /// The pivot residual's RMS before the correction, mm.
    pub rms_before_mm: f64,
    /// After it, mm.
    pub rms_after_mm: f64,
    /// The largest angle between the swing's mean orientation and any of its frames,
    /// degrees: beyond it the correction would extrapolate, and is not applied.
    pub swing_deg: f64,
    /// The swing's mean orientation.
    pub mean_rotation: crate::math::Rotation3,
}

fn rotation_features(r: &crate::math::Rotation3) -> [f64; 9] {
    let m = r.matrix();
    std::array::from_fn(|k| m[(k / 3, k % 3)])
}

impl StylusCorrection {
    /// Fits the correction to the pivot recording the calibration `fit` came from;
    /// `None` when the swing does not determine it.
    pub fn fit(poses: &[Pose], fit: &PivotFit) -> Option<Self> {
        if poses.len() < MIN_PIVOT_FRAMES {
            return None;
        }
        let q = fit.tip_in_sensor_mm;
        let p = fit.pivot_world.coords;
        let feats: Vec<[f64; 9]> = poses
            .iter()
            .map(|s| rotation_features(&s.rotation))
            .collect();
        let n = feats.len() as f64;
        let mean: [f64; 9] = std::array::from_fn(|k| feats.iter().map(|f| f[k]).sum::<f64>() / n);
        let mut gram = nalgebra::SMatrix::<f64, 9, 9>::zeros();
        let mut rhs = nalgebra::SMatrix::<f64, 9, 3>::zeros();
        for (s, f) in poses.iter().zip(&feats) {
            let x = nalgebra::SVector::<f64, 9>::from_fn(|k, _| f[k] - mean[k]);
            let d = s.translation + s.rotation * q - p;
            gram += x * x.transpose();
            rhs += x * d.transpose();
        }
        // A swing over a cone leaves some combinations of R's entries unexercised: a
        // truncated pseudo-inverse keeps the correction to what the swing shows.
        let eig = SymmetricEigen::new(gram);
        let top = eig.eigenvalues.max();
        if !(top > 0.0) {
            return None;
        }
        let mut c = nalgebra::SMatrix::<f64, 9, 3>::zeros();
        for k in 0..9 {
            let lambda = eig.eigenvalues[k];
            if lambda > top * 1e-6 {
                let v = eig.eigenvectors.column(k);
                c += v * (v.transpose() * rhs) / lambda;
            }
        }
        let coefficients: [[f64; 9]; 3] =
            std::array::from_fn(|i| std::array::from_fn(|k| c[(k, i)]));
        let rotations: Vec<_> = poses.iter().map(|s| s.rotation).collect();
        let mean_rotation = mean_rotation(&rotations)?;
        let swing_deg = rotations
            .iter()
            .map(|r| rotation_angle(&mean_rotation.rotation_to(r)))
            .fold(0.0, f64::max)
            .to_degrees();
        let mut correction = Self {
            coefficients,
            mean_features: mean,
            rms_before_mm: fit.rms_mm,
            rms_after_mm: 0.0,
            swing_deg,
            mean_rotation,
        };
        let after: Vec<f64> = poses
            .iter()
            .map(|s| (correction.tip(s, &q) - Point3::from(p)).norm())
            .collect();
        correction.rms_after_mm = rms(&after);
        Some(correction)
    }

    /// The tip's error at a stylus pose, mm (zero outside the swing's orientations).
    pub fn error_at(&self, pose: &Pose) -> Vector3 {
        let away = rotation_angle(&self.mean_rotation.rotation_to(&pose.rotation)).to_degrees();
        if away > self.swing_deg {
            return Vector3::zeros();
        }
        let f = rotation_features(&pose.rotation);
        Vector3::from_fn(|i, _| {
            (0..9)
                .map(|k| self.coefficients[i][k] * (f[k] - self.mean_features[k]))
                .sum()
        })
    }

    /// The corrected tip of a stylus at `pose`, world, mm.
    pub fn tip(&self, pose: &Pose, tip_in_stylus: &Vector3) -> Point3 {
        pose.transform_point(&Point3::from(*tip_in_stylus)) - self.error_at(pose)
    }
}

/// Pratt's algebraic sphere fit (Pratt 1987, the thesis's [1] of chapter 3):
/// minimise `Σ (A|x|² + B·x + C)²` subject to `|B|² − 4AC = 1`, solved as the
/// generalised eigenproblem through the SVD of the centred data matrix.
/// `None` when fewer than five points or the points are coplanar/degenerate.
pub fn pratt_sphere_fit(points: &[Point3]) -> Option<SphereFit> {
    if points.len() < 5 {
        return None;
    }
    // Centre and scale first: the algebraic fit is not translation-invariant numerically.
    let n = points.len() as f64;
    let mean = points.iter().map(|p| p.coords).sum::<Vector3>() / n;
    let scale = (points
        .iter()
        .map(|p| (p.coords - mean).norm_squared())
        .sum::<f64>()
        / n)
        .sqrt();
    if !(scale > 0.0) {
        return None;
    }
    let mut z = DMatrix::<f64>::zeros(points.len(), 5);
    for (i, p) in points.iter().enumerate() {
        let x = (p.coords - mean) / scale;
        z[(i, 0)] = x.norm_squared();
        z[(i, 1)] = x.x;
        z[(i, 2)] = x.y;
        z[(i, 3)] = x.z;
        z[(i, 4)] = 1.0;
    }
    let m: Matrix5<f64> = (z.transpose() * &z).fixed_view::<5, 5>(0, 0).into_owned();
    // Constraint matrix N for |B|² − 4AC, and its inverse.
    let mut n_inv = Matrix5::<f64>::zeros();
    n_inv[(0, 4)] = -0.5;
    n_inv[(4, 0)] = -0.5;
    n_inv[(1, 1)] = 1.0;
    n_inv[(2, 2)] = 1.0;
    n_inv[(3, 3)] = 1.0;
    // M c = η N c with M = Y² (Y symmetric PD) ⇔ (Y N⁻¹ Y) w = η w, c = Y⁻¹ w; the
    // objective cᵀMc = η under cᵀNc = 1, so the solution is the smallest positive η.
    let eig_m = SymmetricEigen::new(m);
    let max_eig = eig_m.eigenvalues.max();
    let mut y = Matrix5::<f64>::zeros();
    let mut y_inv = Matrix5::<f64>::zeros();
    for k in 0..5 {
        let lambda = eig_m.eigenvalues[k];
        let v = eig_m.eigenvectors.column(k);
        if !(lambda > max_eig * 1e-24) {
            // Exact data: the null eigenvector of M is the solution itself.
            return sphere_from_coefficients(&v.into_owned(), &mean, scale, points);
        }
        let s = lambda.sqrt();
        y += v * v.transpose() * s;
        y_inv += v * v.transpose() / s;
    }
    let q = y * n_inv * y;
    let eig_q = SymmetricEigen::new(q);
    let (best, _) = eig_q
        .eigenvalues
        .iter()
        .enumerate()
        .filter(|&(_, &v)| v > 0.0)
        .fold((None, f64::INFINITY), |(bi, bv), (i, &v)| {
            if v < bv { (Some(i), v) } else { (bi, bv) }
        });
    let c: Vector5<f64> = y_inv * eig_q.eigenvectors.column(best?);
    sphere_from_coefficients(&c, &mean, scale, points)
}

fn sphere_from_coefficients(
    c: &Vector5<f64>,
    mean: &Vector3,
    scale: f64,
    points: &[Point3],
) -> Option<SphereFit> {
    if c[0].abs() < 1e-300 {
        return None;
    }
    let b = Vector3::new(c[1], c[2], c[3]);
    let centre_unit = -b / (2.0 * c[0]);
    let r2 = centre_unit.norm_squared() - c[4] / c[0];
    if !(r2 > 0.0) {
        return None;
    }
    let centre = Point3::from(mean + centre_unit * scale);
    let radius_mm = r2.sqrt() * scale;
    let res: Vec<f64> = points
        .iter()
        .map(|p| (p - centre).norm() - radius_mm)
        .collect();
    Some(SphereFit {
        centre,
        radius_mm,
        rms_mm: rms(&res),
    })
}

/// One digitised landmark: the stylus tip, frame by frame, in the frame of the
/// receiver on the landmark's segment, averaged (FORMATS.md landmarks.csv).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LandmarkFit {
    /// The landmark in the carrier receiver's frame, mm.
    pub in_receiver_mm: Point3,
    /// RMS distance of the per-frame estimates from their mean, mm.
    pub spread_mm: f64,
    /// Frames in which both the stylus and the carrier were present.
    pub frames: usize,
}

/// Why a landmark could not be located.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LandmarkError {
    /// No frame holds both the stylus and the carrier receiver.
    #[error(
        "landmark {label}: no frame holds both the stylus (station {stylus}) and the {carrier} receiver (station {carrier_station}); digitise {label} again"
    )]
    NoFrames {
        /// The landmark label.
        label: String,
        /// The stylus station.
        stylus: u8,
        /// The carrier segment's name.
        carrier: String,
        /// The carrier station.
        carrier_station: u8,
    },
}

/// Locates a landmark from its stylus frames, in the frame of the receiver that
/// carries it (thesis 4-1-1; FORMATS.md: the hand may sway), with the stylus tip in
/// the world given by `tip` (`|s| s.transform_point(&tip_in_stylus)`, or for a
/// corrected stylus, [`StylusCorrection::tip`]).
pub fn locate_landmark_with(
    label: &str,
    frames: &[crate::sample::Frame],
    stylus: u8,
    carrier: crate::sample::Segment,
    carrier_station: u8,
    tip: &dyn Fn(&Pose) -> Point3,
) -> Result<LandmarkFit, LandmarkError> {
    let local: Vec<Vector3> = frames
        .iter()
        .filter_map(|f| {
            let s = f.pose(stylus)?;
            let c = f.pose(carrier_station)?;
            let p = tip(s);
            Some(c.inverse_transform_point(&p).coords)
        })
        .collect();
    if local.is_empty() {
        return Err(LandmarkError::NoFrames {
            label: label.to_owned(),
            stylus,
            carrier: carrier.name().to_owned(),
            carrier_station,
        });
    }
    let mean = local.iter().sum::<Vector3>() / local.len() as f64;
    let spread: Vec<f64> = local.iter().map(|v| (v - mean).norm()).collect();
    Ok(LandmarkFit {
        in_receiver_mm: Point3::from(mean),
        spread_mm: rms(&spread),
        frames: local.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rotation3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn swinging(q: Vector3, p: Vector3, n: usize, noise_mm: f64, seed: u64) -> Vec<Pose> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        (0..n)
            .map(|i| {
                let a = i as f64 * 0.05;
                let tilt = 0.7 * (a * 0.3).sin();
                let r = Rotation3::new(Vector3::new(tilt * a.cos(), tilt * a.sin(), 0.2 * a));
                let t = p - r * q
                    + Vector3::new(
                        normal.sample(&mut rng),
                        normal.sample(&mut rng),
                        normal.sample(&mut rng),
                    ) * noise_mm;
                Pose::new(r, t)
            })
            .collect()
    }

    #[test]
    fn exact_data_gives_exact_tip_and_sphere() {
        let q = Vector3::new(3.0, -2.0, 141.0);
        let p = Vector3::new(250.0, -40.0, 30.0);
        let fit = fit_pivot(&swinging(q, p, 400, 0.0, 1)).unwrap();
        assert!((fit.tip_in_sensor_mm - q).norm() < 1e-9);
        assert!((fit.pivot_world.coords - p).norm() < 1e-9);
        assert!(fit.rms_mm < 1e-9);
        let s = fit.sphere.unwrap();
        assert!((s.centre.coords - p).norm() < 1e-6, "{s:?}");
        assert!((s.radius_mm - q.norm()).abs() < 1e-6);
        assert!(fit.sphere_disagreement_mm.unwrap() < 1e-6);
    }

    #[test]
    fn noise_gives_rms_near_the_noise_and_outliers_are_rejected() {
        let q = Vector3::new(0.0, 0.0, -140.0);
        let p = Vector3::new(300.0, 0.0, 0.0);
        let mut poses = swinging(q, p, 1000, 0.1, 2);
        for pose in poses.iter_mut().step_by(97) {
            pose.translation += Vector3::new(8.0, 0.0, 0.0);
        }
        let fit = fit_pivot(&poses).unwrap();
        assert!(fit.frames_rejected >= 10, "{fit:?}");
        // Per-axis noise 0.1 mm: |residual| RMS is √3·0.1 less the 6 fitted parameters.
        assert!(fit.rms_mm < 0.2, "{fit:?}");
        assert!((fit.tip_in_sensor_mm - q).norm() < 0.05, "{fit:?}");
        assert!(fit.sphere_disagreement_mm.unwrap() < 1.0, "{fit:?}");
    }

    #[test]
    fn a_stylus_that_did_not_swing_is_an_error() {
        let r = Rotation3::new(Vector3::new(0.1, 0.2, 0.3));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let poses: Vec<Pose> = (0..100)
            .map(|_| {
                let jitter = Rotation3::new(Vector3::new(
                    rng.random_range(-0.01..0.01),
                    rng.random_range(-0.01..0.01),
                    0.0,
                ));
                let r = jitter * r;
                Pose::new(
                    r,
                    Vector3::new(1.0, 2.0, 3.0) - r * Vector3::new(0.0, 0.0, 140.0),
                )
            })
            .collect();
        match fit_pivot(&poses) {
            Err(PivotError::DidNotSwing { swing_deg, .. }) => assert!(swing_deg < 2.0),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            fit_pivot(&poses[..5]),
            Err(PivotError::TooFewFrames { frames: 5, .. })
        ));
    }

    #[test]
    fn pratt_fits_a_noisy_cap() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let centre = Point3::new(10.0, 20.0, 30.0);
        let pts: Vec<Point3> = (0..500)
            .map(|_| {
                let th: f64 = rng.random_range(0.0..0.8);
                let ph: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                let r = 140.0 + rng.random_range(-0.05..0.05);
                centre + Vector3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()) * r
            })
            .collect();
        let s = pratt_sphere_fit(&pts).unwrap();
        assert!((s.centre - centre).norm() < 0.5, "{s:?}");
        assert!((s.radius_mm - 140.0).abs() < 0.5);
        assert!(pratt_sphere_fit(&pts[..3]).is_none());
    }
}

//! The thumb's carpometacarpal (CMC) joint: two skew, non-orthogonal axes fitted from
//! the first metacarpal's motion relative to the dorsum (METHODS §17, HAND.md).
//!
//! The saddle of the trapezium is described by two axes that neither cross nor meet
//! at a right angle (Cerveri et al. 2008; Chang & Pollard 2008): flexion-extension
//! about an axis fixed in the dorsum frame, abduction-adduction about an axis fixed in
//! the metacarpal, a few millimetres apart. The metacarpal receiver's pose in the
//! dorsum receiver's frame is modelled as
//!
//! `T(t) = L₁(θ₁(t)) · T₀ · L₂(θ₂(t))`,
//!
//! `L₁` a rotation about the line `(c₁, a₁)` of the dorsum frame, `L₂` about the line
//! `(c₂, a₂)` of the metacarpal receiver's frame, `T₀` the metacarpal's pose at the
//! reference posture. [`fit_cmc`] finds both lines in three steps (METHODS §17):
//!
//! 1. the directions: `a₁ᵀ R(t) a₂` is the same at every frame, so for the right
//!    `a₁` the vectors `R(t)ᵀa₁` lie in a plane of normal `a₂` (the two-axis
//!    analogue of SARA); a grid search over `a₁`, then alternating plane fits;
//! 2. the angles of every frame from the directions, then the points `c₁`, `c₂` and
//!    `T₀`'s translation by linear least squares;
//! 3. Levenberg-Marquardt over both lines, `T₀` and the angles of every frame
//!    together (the angles eliminated by their Schur complement), each point along
//!    its axis fixed at the foot of the common perpendicular.
//!
//! The reported CMC centre is the midpoint of the two axes' common perpendicular at
//! the reference posture.

use crate::math::{Matrix3, Point3, Rotation3, Vector3};
use crate::pose::{Pose, rotation_vector};
use crate::sample::Hand;
use nalgebra::{DMatrix, SMatrix, SVector, SymmetricEigen, Unit};
use serde::{Deserialize, Serialize};

/// Global parameters of the refinement: `a₁` (2), `c₁` (2), `a₂` (2), `c₂` (2), `T₀`'s
/// rotation (3) and translation (3).
const NG: usize = 14;
type Mg = SMatrix<f64, NG, NG>;
type Vg = SVector<f64, NG>;
type Jg = SMatrix<f64, 6, NG>;
type Jt = SMatrix<f64, 6, 2>;

/// Settings of [`fit_cmc`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CmcOptions {
    /// How many millimetres of the metacarpal receiver's position one radian of its
    /// orientation is worth in the least squares. The default, 57.3 (1 mm per
    /// degree), is the ratio of the Liberty's white noise (0.05 mm to 0.05°).
    pub orientation_weight_mm_per_rad: f64,
    /// Levenberg-Marquardt iterations at most.
    pub max_iterations: usize,
    /// Frames needed at least.
    pub min_frames: usize,
    /// The smallest range of each angle the frames must cover, degrees: below it the
    /// axis is not determined.
    pub min_range_deg: f64,
    /// Frames fitted at most: more are thinned evenly (at 240 Hz neighbouring frames
    /// carry the same motion; the thinning keeps every part of it).
    pub max_frames: usize,
    /// How many times the best flexion direction's misfit the direction profile must
    /// rise to 10° away from it (`CmcQuality::flexion_valley_ratio`): below it the
    /// valley is flat, the flexion direction not determined, and the fit refuses. The
    /// default, 1.5, lies above the flat valleys of a wrong start (1.1-1.3) and below
    /// the flattest valley of a right fit over 80 simulated thumbs (3.9, `thesis`; 18.7
    /// at `basic`; 1.94 with the artefact doubled), METHODS §17.
    #[serde(default = "default_min_valley_ratio")]
    pub min_valley_ratio: f64,
}

fn default_min_valley_ratio() -> f64 {
    1.5
}

impl Default for CmcOptions {
    fn default() -> Self {
        Self {
            orientation_weight_mm_per_rad: 1.0f64.to_degrees(),
            max_iterations: 60,
            min_frames: 50,
            min_range_deg: 8.0,
            max_frames: 4000,
            min_valley_ratio: default_min_valley_ratio(),
        }
    }
}

/// What the fit needs to orient its axes: which way is flexion and which way the
/// bone runs (each axis's sign is otherwise arbitrary).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CmcHints {
    /// A direction, dorsum receiver's frame, that positive flexion turns about (the
    /// grasp's hinge axis of the metacarpal against the dorsum is one): the flexion
    /// axis is given the sign that makes it point within 90° of it.
    pub flexion_in_dorsum: Vector3,
    /// The metacarpal's direction from the CMC towards the MP at the reference,
    /// dorsum receiver's frame.
    pub bone_in_dorsum: Vector3,
    /// Which hand: the abduction axis is signed so that `a₁ × a₂` points along the
    /// bone on a right hand and against it on a left (mirror image), so that a
    /// positive angle is the same motion on both.
    pub hand: Hand,
}

/// A line: a point and a unit direction, in one receiver's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisInFrame {
    /// A point of the line, mm: the foot of the two axes' common perpendicular.
    pub point_mm: Point3,
    /// The unit direction, positive into the motion it names.
    pub direction: Vector3,
}

/// The fit's figures of merit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CmcQuality {
    /// Frames fitted.
    pub frames: usize,
    /// RMS of the metacarpal receiver's position misfit, mm.
    pub position_rms_mm: f64,
    /// RMS of its orientation misfit, degrees.
    pub orientation_rms_deg: f64,
    /// Range of the flexion angle over the frames, degrees.
    pub flexion_range_deg: f64,
    /// Range of the abduction angle over the frames, degrees.
    pub abduction_range_deg: f64,
    /// Levenberg-Marquardt iterations taken.
    pub iterations: usize,
    /// How far the refinement turned step 1's axes, degrees (flexion,
    /// abduction).
    pub closed_form_change_deg: [f64; 2],
    /// Standard error of each axis's direction from the fit's residual, degrees
    /// (flexion, abduction): what white noise of the residual's size alone would
    /// leave; a soft-tissue artefact adds a bias the residual does not show. `None`
    /// when the fit's normal equations could not be inverted (no standard error).
    pub direction_se_deg: Option<[f64; 2]>,
    /// Standard error of each axis's place across it, mm (flexion, abduction); `None`
    /// as `direction_se_deg`.
    pub place_se_mm: Option<[f64; 2]>,
    /// The direction profile's misfit 10° from the fitted flexion direction over its
    /// misfit there (the smallest of four directions): how sharply the rotations fix
    /// the flexion direction; the fit refuses below
    /// [`CmcOptions::min_valley_ratio`]. `None` in a file written before it was
    /// reported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flexion_valley_ratio: Option<f64>,
}

/// The thumb's CMC: two axes and their common perpendicular (HAND.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CmcModel {
    /// Flexion-extension, fixed in the dorsum receiver's frame.
    pub flexion_in_dorsum: AxisInFrame,
    /// Abduction-adduction, fixed in the metacarpal receiver's frame.
    pub abduction_in_metacarpal: AxisInFrame,
    /// The metacarpal receiver's pose in the dorsum receiver's frame at the reference
    /// posture, on the model (both angles 0).
    pub metacarpal_at_reference: Pose,
    /// The midpoint of the common perpendicular at the reference posture (the
    /// reported `cmc`), dorsum receiver's frame, mm.
    pub centre_in_dorsum_mm: Point3,
    /// The same in the metacarpal receiver's frame, mm.
    pub centre_in_metacarpal_mm: Point3,
    /// The length of the common perpendicular, mm.
    pub separation_mm: f64,
    /// The angle between the two axes as lines, degrees, 0-90 (90 = orthogonal).
    pub angle_between_deg: f64,
    /// The fit's quality.
    pub quality: CmcQuality,
}

impl CmcModel {
    /// The abduction axis in the dorsum receiver's frame at the reference posture.
    pub fn abduction_in_dorsum(&self) -> AxisInFrame {
        let t = &self.metacarpal_at_reference;
        AxisInFrame {
            point_mm: t.transform_point(&self.abduction_in_metacarpal.point_mm),
            direction: t.transform_vector(&self.abduction_in_metacarpal.direction),
        }
    }

    /// The metacarpal receiver's pose in the dorsum receiver's frame at the angles
    /// (radians, 0 at the reference): `L₁(θ₁) · T₀ · L₂(θ₂)`.
    pub fn metacarpal_pose(&self, flexion_rad: f64, abduction_rad: f64) -> Pose {
        let f = &self.flexion_in_dorsum;
        let a = &self.abduction_in_metacarpal;
        line_pose(&f.direction, &f.point_mm, flexion_rad)
            * self.metacarpal_at_reference
            * line_pose(&a.direction, &a.point_mm, abduction_rad)
    }

    /// The two angles (radians, 0 at the reference) that bring the model nearest a
    /// metacarpal pose in the dorsum frame (Gauss-Newton from `start`), and the misfit
    /// (position mm, orientation rad).
    pub fn angles(&self, metacarpal_in_dorsum: &Pose, start: [f64; 2]) -> ([f64; 2], f64, f64) {
        let g = Globals::from_model(self);
        let w = 1.0f64.to_degrees();
        let theta = solve_angles(&g, metacarpal_in_dorsum, start, w);
        let r = residual(&g, metacarpal_in_dorsum, theta, w);
        let pos = Vector3::new(r[3], r[4], r[5]).norm();
        let rot = Vector3::new(r[0], r[1], r[2]).norm() / w;
        (theta, pos, rot)
    }
}

/// Why the CMC could not be fitted: each says what to record again.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CmcError {
    /// Too few frames hold both the dorsum and the metacarpal receiver.
    #[error(
        "the CMC fit has {frames} frames with both the dorsum and the metacarpal receiver (needs {needed}); record circumduction.csv again"
    )]
    TooFewFrames {
        /// Frames found.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
    /// A pose holds a NaN or an infinity.
    #[error("the CMC fit's frame {index} is not finite")]
    NonFinite {
        /// The frame's index among those given.
        index: usize,
    },
    /// The motion does not turn the metacarpal about two axes.
    #[error(
        "the thumb's motion does not determine two CMC axes ({what}: {value:.3}); record circumduction.csv again, circling the thumb as widely as it goes"
    )]
    Undetermined {
        /// What is missing.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The points' least squares (the axes' places and `T₀`'s translation) has no
    /// solution for these directions and angles.
    #[error(
        "the thumb's motion does not place the CMC axes (their least squares is singular); record circumduction.csv again, circling the thumb as widely as it goes"
    )]
    Unplaced,
}

/// A rotation by `angle` about the line through `c` along the unit `a`.
fn line_pose(a: &Vector3, c: &Point3, angle: f64) -> Pose {
    let r = Rotation3::from_axis_angle(&Unit::new_unchecked(*a), angle);
    Pose::new(r, c.coords - r * c.coords)
}

/// Two unit vectors orthogonal to `a` and to each other.
fn basis(a: &Vector3) -> (Vector3, Vector3) {
    let helper = if a.x.abs() < 0.6 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = a.cross(&helper).normalize();
    (e1, a.cross(&e1))
}

/// The model's global state: both lines and `T₀`.
#[derive(Debug, Clone, Copy)]
struct Globals {
    a1: Vector3,
    c1: Point3,
    a2: Vector3,
    c2: Point3,
    t0: Pose,
}

impl Globals {
    fn from_model(m: &CmcModel) -> Self {
        Self {
            a1: m.flexion_in_dorsum.direction,
            c1: m.flexion_in_dorsum.point_mm,
            a2: m.abduction_in_metacarpal.direction,
            c2: m.abduction_in_metacarpal.point_mm,
            t0: m.metacarpal_at_reference,
        }
    }

    fn pose(&self, theta: [f64; 2]) -> Pose {
        line_pose(&self.a1, &self.c1, theta[0]) * self.t0 * line_pose(&self.a2, &self.c2, theta[1])
    }

    /// The state moved by a step of the 14 parameters (module constant `NG`).
    fn step(&self, d: &Vg) -> Self {
        let (e1, e2) = basis(&self.a1);
        let (g1, g2) = basis(&self.a2);
        let a1 = (self.a1 + d[0] * e1 + d[1] * e2).normalize();
        let a2 = (self.a2 + d[4] * g1 + d[5] * g2).normalize();
        let c1 = self.c1 + d[2] * e1 + d[3] * e2;
        let c2 = self.c2 + d[6] * g1 + d[7] * g2;
        let dr = Rotation3::new(Vector3::new(d[8], d[9], d[10]));
        let t0 = Pose::new(
            dr * self.t0.rotation,
            self.t0.translation + Vector3::new(d[11], d[12], d[13]),
        );
        Self { a1, c1, a2, c2, t0 }
    }
}

/// `[w · rotation misfit (3); position misfit (3)]` of one frame.
fn residual(g: &Globals, measured: &Pose, theta: [f64; 2], w: f64) -> SVector<f64, 6> {
    let m = g.pose(theta);
    let rot = rotation_vector(&(m.rotation.inverse() * measured.rotation)) * w;
    let pos = measured.translation - m.translation;
    SVector::<f64, 6>::new(rot.x, rot.y, rot.z, pos.x, pos.y, pos.z)
}

/// `[v]×`, the cross-product matrix of `v`.
fn skew(v: &Vector3) -> Matrix3 {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// SO(3)'s right Jacobian at the rotation vector `phi`:
/// `exp(φ + dφ) = exp(φ) · exp(J_r(φ) dφ)` to first order.
fn right_jacobian(phi: &Vector3) -> Matrix3 {
    let t2 = phi.norm_squared();
    let k = skew(phi);
    let (a, b) = if t2 < 1e-8 {
        // The series of (1 − cos θ)/θ² and (θ − sin θ)/θ³.
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t = t2.sqrt();
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    Matrix3::identity() - k * a + k * k * b
}

/// The inverse of SO(3)'s left Jacobian at the rotation vector `rho`:
/// `log(exp(δ) · exp(ρ)) = ρ + J_l⁻¹(ρ) δ` to first order.
fn left_jacobian_inverse(rho: &Vector3) -> Matrix3 {
    let t2 = rho.norm_squared();
    let k = skew(rho);
    let c = if t2 < 1e-8 {
        // The series of 1/θ² − (1 + cos θ)/(2θ sin θ).
        1.0 / 12.0 + t2 / 720.0
    } else {
        let t = t2.sqrt();
        1.0 / t2 - (1.0 + t.cos()) / (2.0 * t * t.sin())
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

/// The bases of both directions that [`Globals::step`] moves them along.
struct StepBases {
    a1: (Vector3, Vector3),
    a2: (Vector3, Vector3),
}

impl StepBases {
    fn of(g: &Globals) -> Self {
        Self {
            a1: basis(&g.a1),
            a2: basis(&g.a2),
        }
    }
}

/// One frame's [`residual`] and its Jacobians, analytic (METHODS §17): in the 14
/// global parameters of [`Globals::step`] (`bases` must be `StepBases::of(g)`) and in
/// the two angles (the globals' left zero unless `globals`).
///
/// With `M = R₁ R₀ R₂` the model's rotation and `M ← M exp([ε]×)` a perturbation in
/// the metacarpal's frame, the rotation misfit `ρ = log(Mᵀ R)` moves by
/// `−J_l⁻¹(ρ) ε`; each parameter's `ε` and its move of the model's position
/// `t₁ + R₁ (t₀ + R₀ t₂)` (`tᵢ = cᵢ − Rᵢ cᵢ`) are written out below.
fn frame_jacobians(
    g: &Globals,
    bases: &StepBases,
    measured: &Pose,
    theta: [f64; 2],
    w: f64,
    globals: bool,
) -> (SVector<f64, 6>, Jg, Jt) {
    let phi1 = g.a1 * theta[0];
    let phi2 = g.a2 * theta[1];
    let r1 = Rotation3::new(phi1);
    let r2 = Rotation3::new(phi2);
    let r0 = g.t0.rotation;
    let t2 = g.c2.coords - r2 * g.c2.coords;
    let x = g.t0.translation + r0 * t2;
    let t1 = g.c1.coords - r1 * g.c1.coords;
    let m_t = t1 + r1 * x;
    let r02 = r0 * r2;
    let m_r = r1 * r02;
    let rho = rotation_vector(&(m_r.inverse() * measured.rotation));
    let pos = measured.translation - m_t;
    let r = SVector::<f64, 6>::new(w * rho.x, w * rho.y, w * rho.z, pos.x, pos.y, pos.z);

    // Residual columns: rotation rows −w J_l⁻¹(ρ) ε, position rows −d(position).
    let a = left_jacobian_inverse(&rho) * (-w);
    let column = |eps: Vector3, d_pos: Vector3| -> SVector<f64, 6> {
        let rot = a * eps;
        SVector::<f64, 6>::new(rot.x, rot.y, rot.z, -d_pos.x, -d_pos.y, -d_pos.z)
    };
    let q = r02.inverse();
    let r1m = r1.matrix();
    let r10 = r1 * r0;
    let jr1 = right_jacobian(&phi1) * theta[0];
    let jr2 = right_jacobian(&phi2) * theta[1];
    let x_c1 = x - g.c1.coords;

    let mut jg = Jg::zeros();
    for (i, e) in [bases.a1.0, bases.a1.1]
        .iter()
        .enumerate()
        .filter(|_| globals)
    {
        // a₁ turned by e: R₁ ← R₁ exp([J_r(φ₁) θ₁ e]×).
        let u = jr1 * e;
        jg.set_column(i, &column(q * u, r1 * u.cross(&x_c1)));
        // c₁ moved by e.
        jg.set_column(2 + i, &column(Vector3::zeros(), e - r1m * e));
    }
    let r_c2 = r2 * g.c2.coords;
    for (i, e) in [bases.a2.0, bases.a2.1]
        .iter()
        .enumerate()
        .filter(|_| globals)
    {
        // a₂ turned by e: R₂ ← R₂ exp([J_r(φ₂) θ₂ e]×).
        let v = jr2 * e;
        jg.set_column(4 + i, &column(v, m_r * g.c2.coords.cross(&v)));
        // c₂ moved by e.
        jg.set_column(6 + i, &column(Vector3::zeros(), r10 * (e - r2 * e)));
    }
    let r0t2 = r0 * t2;
    for k in (0..3).filter(|_| globals) {
        let e = Vector3::ith(k, 1.0);
        // T₀ turned in the dorsum frame: R₀ ← exp([e]×) R₀.
        jg.set_column(8 + k, &column(q * e, r1 * e.cross(&r0t2)));
        // T₀ moved.
        jg.set_column(
            11 + k,
            &column(Vector3::zeros(), r1m.column(k).into_owned()),
        );
    }

    let mut jt = Jt::zeros();
    jt.set_column(
        0,
        &column(m_r.inverse() * g.a1, g.a1.cross(&(m_t - g.c1.coords))),
    );
    jt.set_column(1, &column(g.a2, -(r10 * g.a2.cross(&r_c2))));
    (r, jg, jt)
}

/// The angles of one frame for fixed lines (Gauss-Newton, a few steps).
fn solve_angles(g: &Globals, measured: &Pose, start: [f64; 2], w: f64) -> [f64; 2] {
    let bases = StepBases::of(g);
    let mut theta = start;
    for _ in 0..20 {
        let (r, _, j) = frame_jacobians(g, &bases, measured, theta, w, false);
        let a = j.transpose() * j + SMatrix::<f64, 2, 2>::identity() * 1e-12;
        let Some(inv) = a.try_inverse() else { break };
        let d = -(inv * (j.transpose() * r));
        theta[0] += d[0];
        theta[1] += d[1];
        if d.norm() < 1e-13 {
            break;
        }
    }
    theta
}

/// The signed angle from `u` to `v` about the unit `a`, both projected across `a`.
fn signed_angle_about(a: &Vector3, u: &Vector3, v: &Vector3) -> f64 {
    let up = u - a * a.dot(u);
    let vp = v - a * a.dot(v);
    a.dot(&up.cross(&vp)).atan2(up.dot(&vp))
}

/// The best plane through points: its unit normal, and the smallest and middle
/// eigenvalues of the points' scatter about their mean.
fn plane_fit(points: impl Iterator<Item = Vector3> + Clone) -> (Vector3, f64, f64) {
    let (mut sum, mut n) = (Vector3::zeros(), 0.0);
    for p in points.clone() {
        sum += p;
        n += 1.0;
    }
    let mean = sum / f64::max(n, 1.0);
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p - mean;
        cov += d * d.transpose();
    }
    cov /= f64::max(n, 1.0);
    let eig = SymmetricEigen::new(cov);
    let mut order = [0, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    (
        eig.eigenvectors.column(order[0]).into_owned(),
        eig.eigenvalues[order[0]].max(0.0),
        eig.eigenvalues[order[1]].max(0.0),
    )
}

/// For a flexion direction `a₁`: the abduction direction that fits best, and the
/// misfit. `R(t)ᵀa₁ = R(a₂, −θ₂) R₀ᵀ a₁` circles about `a₂`: a plane whose normal is
/// `a₂`.
fn profile_a1(rotations: &[Rotation3], a1: &Vector3) -> (Vector3, f64, f64) {
    plane_fit(rotations.iter().map(|r| r.inverse() * a1))
}

/// For an abduction direction `a₂`: the flexion direction, likewise (`R(t)a₂`
/// circles about `a₁`).
fn profile_a2(rotations: &[Rotation3], a2: &Vector3) -> (Vector3, f64, f64) {
    plane_fit(rotations.iter().map(|r| r * a2))
}

/// Step 1 (METHODS §17): the two directions from the relative rotations alone,
/// `(a₁, a₂)`: `a₁ᵀ R(t) a₂` is the same at every frame, so for the right `a₁` the
/// vectors `R(t)ᵀa₁` lie in a plane of normal `a₂`. A search over `a₁` on a grid of
/// the half sphere, then alternating plane fits (each lowers the same sum of squares
/// `Σ (a₁ᵀR(t)a₂ − c)²`) from each of the grid's [`START_VALLEYS`] deepest valleys at
/// least [`START_SEPARATION_DEG`] apart: the profile can have a second valley as deep
/// as the true one (a pair of nearly parallel directions whose angles wind round), so
/// each start is refined and the fit that explains the poses best is kept.
fn closed_form_directions(rotations: &[Rotation3]) -> Vec<(Vector3, Vector3)> {
    const GRID: usize = 800;
    // The grid on at most 400 of the rotations, evenly spread.
    let step = rotations.len().div_ceil(400).max(1);
    let coarse: Vec<Rotation3> = rotations.iter().step_by(step).copied().collect();
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let mut grid: Vec<(f64, Vector3)> = (0..GRID)
        .map(|k| {
            // A Fibonacci lattice of the upper half sphere (a₁ and −a₁ are one axis).
            let z = 1.0 - (k as f64 + 0.5) / GRID as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * k as f64;
            let a1 = Vector3::new(r * phi.cos(), r * phi.sin(), z);
            (profile_a1(&coarse, &a1).1, a1)
        })
        .collect();
    grid.sort_by(|a, b| a.0.total_cmp(&b.0));
    let apart = START_SEPARATION_DEG.to_radians().cos();
    let mut starts: Vec<Vector3> = Vec::with_capacity(START_VALLEYS);
    for (_, a1) in &grid {
        if starts.len() == START_VALLEYS {
            break;
        }
        if starts.iter().all(|s| s.dot(a1).abs() < apart) {
            starts.push(*a1);
        }
    }
    // Each start's alternation on the grid's rotations too: Levenberg-Marquardt on
    // the frames (`refine`) takes the directions from there.
    starts.iter().map(|a1| alternate(&coarse, *a1)).collect()
}

/// How many frames each start is refined on before the best is refined on all.
const START_FRAMES: usize = 400;

/// A start's refinement stops once a step lowers the cost by less than this part of
/// it: the starts only choose the valley (theirs differ many times over, METHODS
/// §17), and the chosen one's directions are refined again on all frames.
const START_GAIN: f64 = 1e-8;
/// A start is left once its projected final cost is above this many times the best
/// start's so far.
const ABANDON_FACTOR: f64 = 2.0;
/// The last refinement stops once a step lowers the cost by less than this part.
const FINAL_GAIN: f64 = 1e-12;

/// How many of the direction profile's valleys are refined.
const START_VALLEYS: usize = 3;
/// How far apart two valleys' directions are at least, degrees.
const START_SEPARATION_DEG: f64 = 20.0;

/// Alternating plane fits from `a1`: `a₂` from the `R(t)ᵀa₁`, `a₁` from the `R(t)a₂`.
fn alternate(rotations: &[Rotation3], mut a1: Vector3) -> (Vector3, Vector3) {
    let (mut a2, _, _) = profile_a1(rotations, &a1);
    for _ in 0..200 {
        let (next_a1, _, _) = profile_a2(rotations, &a2);
        let next_a1 = if next_a1.dot(&a1) < 0.0 {
            -next_a1
        } else {
            next_a1
        };
        let (next_a2, _, _) = profile_a1(rotations, &next_a1);
        let next_a2 = if next_a2.dot(&a2) < 0.0 {
            -next_a2
        } else {
            next_a2
        };
        let change = (next_a1 - a1).norm() + (next_a2 - a2).norm();
        a1 = next_a1;
        a2 = next_a2;
        if change < 1e-13 {
            break;
        }
    }
    (a1, a2)
}

/// The direction profile's rise 10° from `a1` (the smallest over four directions)
/// over its value at `a1`; undetermined when it is below `min_ratio` (the valley is
/// flat: one axis alone moved).
fn valley_ratio(rotations: &[Rotation3], a1: &Vector3, min_ratio: f64) -> Result<f64, CmcError> {
    let (_, f, spread) = profile_a1(rotations, a1);
    let (e1, e2) = basis(a1);
    let tilt = 10f64.to_radians();
    let around = [e1, -e1, e2, -e2]
        .iter()
        .map(|e| profile_a1(rotations, &(a1 * tilt.cos() + e * tilt.sin())).1)
        .fold(f64::INFINITY, f64::min);
    let ratio = around / f.max(f64::MIN_POSITIVE);
    if spread <= 0.0 || around <= min_ratio * f + 1e-14 {
        return Err(CmcError::Undetermined {
            what: "the misfit 10° from the best flexion direction over the best's",
            value: ratio,
        });
    }
    Ok(ratio)
}

/// The angles of a frame from the directions, `T₀`'s rotation taken as `r0`.
fn angles_from_directions(a1: &Vector3, a2: &Vector3, r0: &Rotation3, r: &Rotation3) -> [f64; 2] {
    let theta1 = signed_angle_about(a1, &(r0 * a2), &(r * a2));
    let rest = (Rotation3::from_axis_angle(&Unit::new_unchecked(*a1), theta1) * r0).inverse() * r;
    let theta2 = crate::joint::twist_angle(&rest, a2);
    [theta1, theta2]
}

/// Step 2 (METHODS §17): `T₀`'s translation and both lines' points by linear least
/// squares, the angles and `T₀`'s rotation given. `p(t) = R₁p₀ + R₁R₀(I − R₂)c₂ +
/// (I − R₁)c₁`. The slides of `c₁` along `a₁` and of `c₂` along `a₂` are the system's
/// null directions: the minimum-norm solution is taken.
fn linear_points(
    a1: &Vector3,
    a2: &Vector3,
    r0: &Rotation3,
    motions: &[Pose],
    angles: &[[f64; 2]],
) -> Option<(Vector3, Point3, Point3)> {
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    let mut atb = SVector::<f64, 9>::zeros();
    for (m, th) in motions.iter().zip(angles) {
        let r1 = Rotation3::from_axis_angle(&Unit::new_unchecked(*a1), th[0]);
        let r2 = Rotation3::from_axis_angle(&Unit::new_unchecked(*a2), th[1]);
        let mut row = SMatrix::<f64, 3, 9>::zeros();
        row.fixed_view_mut::<3, 3>(0, 0).copy_from(r1.matrix());
        row.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(Matrix3::identity() - r1.matrix()));
        row.fixed_view_mut::<3, 3>(0, 6)
            .copy_from(&(r1.matrix() * r0.matrix() * (Matrix3::identity() - r2.matrix())));
        ata += row.transpose() * row;
        atb += row.transpose() * m.translation;
    }
    let svd = ata.svd(true, true);
    let smax = svd.singular_values.max();
    let x = svd.solve(&atb, smax * 1e-12).ok()?;
    Some((
        Vector3::new(x[0], x[1], x[2]),
        Point3::new(x[3], x[4], x[5]),
        Point3::new(x[6], x[7], x[8]),
    ))
}

/// The feet of the common perpendicular of two lines `(p, u)`, `(q, v)`: the points
/// `p + s u`, `q + t v` nearest each other (for parallel lines, `p` and its foot).
fn common_perpendicular(p: &Point3, u: &Vector3, q: &Point3, v: &Vector3) -> (Point3, Point3) {
    let w = p - q;
    let (b, d, e) = (u.dot(v), u.dot(&w), v.dot(&w));
    let den = 1.0 - b * b;
    if den < 1e-12 {
        return (*p, q + v * e);
    }
    let s = (b * e - d) / den;
    let t = (e - b * d) / den;
    (p + u * s, q + v * t)
}

/// Fits the thumb's CMC from the metacarpal receiver's poses relative to the dorsum
/// receiver (`D⁻¹·M`, frames of the circumduction and of any other thumb motion),
/// `reference` the same at the reference posture (METHODS §17).
///
/// ```
/// use phalanx_core::math::{Point3, Vector3};
/// use phalanx_core::model::{CmcHints, CmcOptions, fit_cmc};
/// use phalanx_core::pose::Pose;
/// use phalanx_core::sample::Hand;
/// use nalgebra::{Rotation3, Unit};
/// // Two skew axes 4.6 mm apart at 87°, one fixed in the dorsum, one in the metacarpal.
/// let a1 = Vector3::new(0.0, 1.0, 0.1).normalize();
/// let c1 = Point3::new(10.0, 0.0, -5.0);
/// let a2 = Vector3::new(1.0, 0.05, 0.2).normalize();
/// let c2 = Point3::new(-20.0, 4.6, 3.0);
/// let t0 = Pose::new(Rotation3::new(Vector3::new(0.2, -0.1, 0.3)), Vector3::new(30.0, 5.0, 2.0));
/// let rot = |a: &Vector3, c: &Point3, th: f64| {
///     let r = Rotation3::from_axis_angle(&Unit::new_normalize(*a), th);
///     Pose::new(r, c.coords - r * c.coords)
/// };
/// let motions: Vec<Pose> = (0..400)
///     .map(|i| {
///         let s = f64::from(i) * 0.05;
///         rot(&a1, &c1, 0.5 * s.sin()) * t0 * rot(&a2, &c2, 0.35 * s.cos())
///     })
///     .collect();
/// let hints = CmcHints {
///     flexion_in_dorsum: a1,
///     bone_in_dorsum: a1.cross(&t0.transform_vector(&a2)),
///     hand: Hand::Right,
/// };
/// let fit = fit_cmc(&motions, &t0, &hints, &CmcOptions::default()).unwrap();
/// assert!((fit.flexion_in_dorsum.direction - a1).norm() < 1e-6);
/// assert!((fit.abduction_in_metacarpal.direction - a2).norm() < 1e-6);
/// ```
pub fn fit_cmc(
    motions: &[Pose],
    reference: &Pose,
    hints: &CmcHints,
    options: &CmcOptions,
) -> Result<CmcModel, CmcError> {
    let thinned: Vec<Pose>;
    let motions = if motions.len() > options.max_frames.max(8) {
        let step = motions.len().div_ceil(options.max_frames.max(8));
        thinned = motions.iter().step_by(step).copied().collect();
        &thinned[..]
    } else {
        motions
    };
    let n = motions.len();
    if n < options.min_frames.max(8) {
        return Err(CmcError::TooFewFrames {
            frames: n,
            needed: options.min_frames.max(8),
        });
    }
    for (index, m) in motions.iter().chain(std::iter::once(reference)).enumerate() {
        let finite = m.translation.iter().all(|c| c.is_finite())
            && m.rotation.matrix().iter().all(|c| c.is_finite());
        if !finite {
            return Err(CmcError::NonFinite { index });
        }
    }
    let w = options.orientation_weight_mm_per_rad;

    // Step 1: directions, one start per valley of their profile.
    let rotations: Vec<Rotation3> = motions.iter().map(|m| m.rotation).collect();
    // Each start refined on at most START_FRAMES of the frames, evenly spread (the
    // valleys differ by far more than the thinning's noise); the best then on all.
    let step = n.div_ceil(START_FRAMES).max(1);
    let sparse: Vec<Pose> = motions.iter().step_by(step).copied().collect();
    let mut best: Option<Solved> = None;
    let mut failed = None;
    for (a1, a2) in closed_form_directions(&rotations) {
        match refine(
            &sparse,
            reference,
            (a1, a2),
            options,
            START_GAIN,
            best.as_ref().map(|b| b.cost),
        ) {
            Ok(s) if best.as_ref().is_none_or(|b| s.cost < b.cost) => best = Some(s),
            Ok(_) => {}
            Err(e) => {
                failed.get_or_insert(e);
            }
        }
    }
    let best = match best {
        Some(b) if step > 1 => {
            let start = b.start;
            let mut full = refine(
                motions,
                reference,
                (b.g.a1, b.g.a2),
                options,
                FINAL_GAIN,
                None,
            )?;
            full.start = start;
            Some(full)
        }
        b => b,
    };
    let Some(Solved {
        mut g,
        mut angles,
        cost,
        iterations,
        last_normal,
        start: (a1, a2),
    }) = best
    else {
        // Every start failed (the grid always gives one): the first start's reason.
        return Err(failed.unwrap_or(CmcError::Unplaced));
    };
    let valley = valley_ratio(&rotations, &a1, options.min_valley_ratio)?;

    // Signs: flexion as the hint says, abduction by the hand (CmcHints::hand).
    if g.a1.dot(&hints.flexion_in_dorsum) < 0.0 {
        g.a1 = -g.a1;
        for a in &mut angles {
            a[0] = -a[0];
        }
    }
    let a2_ref = g.t0.rotation * g.a2;
    let along = g.a1.cross(&a2_ref).dot(&hints.bone_in_dorsum);
    let want = match hints.hand {
        Hand::Right => 1.0,
        Hand::Left => -1.0,
    };
    if along * want < 0.0 {
        g.a2 = -g.a2;
        for a in &mut angles {
            a[1] = -a[1];
        }
    }

    // Zero at the reference: T₀ ← L₁(θ₁ref) T₀ L₂(θ₂ref), every angle less θref.
    let theta_ref = solve_angles(&g, reference, [0.0, 0.0], w);
    g.t0 = g.pose(theta_ref);
    for a in &mut angles {
        a[0] -= theta_ref[0];
        a[1] -= theta_ref[1];
    }

    // Each point along its axis: the foot of the common perpendicular at the reference.
    let a2_ref = g.t0.rotation * g.a2;
    let c2_ref = g.t0.transform_point(&g.c2);
    let (f1, f2) = common_perpendicular(&g.c1, &g.a1, &c2_ref, &a2_ref);
    g.c1 = f1;
    g.c2 = g.t0.inverse_transform_point(&f2);
    let centre = Point3::from((f1.coords + f2.coords) / 2.0);

    // Quality: the misfit, and the standard errors from the last normal equations.
    let (mut sp, mut sr) = (0.0, 0.0);
    for (m, th) in motions.iter().zip(&angles) {
        let r = residual(&g, m, *th, w);
        sr += Vector3::new(r[0], r[1], r[2]).norm_squared() / (w * w);
        sp += Vector3::new(r[3], r[4], r[5]).norm_squared();
    }
    let dof = (6 * n).saturating_sub(2 * n + NG).max(1);
    let sigma2 = cost / dof as f64;
    let standard = last_normal.and_then(|normal| standard_errors(&normal, sigma2));
    let quality = CmcQuality {
        frames: n,
        position_rms_mm: (sp / n as f64).sqrt(),
        orientation_rms_deg: (sr / n as f64).sqrt().to_degrees(),
        flexion_range_deg: angle_range(0, &angles),
        abduction_range_deg: angle_range(1, &angles),
        iterations,
        closed_form_change_deg: [
            g.a1.dot(&a1).abs().min(1.0).acos().to_degrees(),
            g.a2.dot(&a2).abs().min(1.0).acos().to_degrees(),
        ],
        direction_se_deg: standard.map(|(direction, _)| direction.map(f64::to_degrees)),
        place_se_mm: standard.map(|(_, place)| place),
        flexion_valley_ratio: Some(valley),
    };
    Ok(CmcModel {
        flexion_in_dorsum: AxisInFrame {
            point_mm: g.c1,
            direction: g.a1,
        },
        abduction_in_metacarpal: AxisInFrame {
            point_mm: g.c2,
            direction: g.a2,
        },
        metacarpal_at_reference: g.t0,
        centre_in_dorsum_mm: centre,
        centre_in_metacarpal_mm: g.t0.inverse_transform_point(&centre),
        separation_mm: (f2 - f1).norm(),
        angle_between_deg: g.a1.dot(&a2_ref).abs().min(1.0).acos().to_degrees(),
        quality,
    })
}

/// One start's steps 2-3 (METHODS §17): the angles, the points, then
/// Levenberg-Marquardt over everything.
struct Solved {
    g: Globals,
    angles: Vec<[f64; 2]>,
    cost: f64,
    iterations: usize,
    last_normal: Option<Normal>,
    /// Step 1's directions this start refined.
    start: (Vector3, Vector3),
}

/// The range of one angle over the frames, degrees.
fn angle_range(k: usize, angles: &[[f64; 2]]) -> f64 {
    let (lo, hi) = angles
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), a| {
            (lo.min(a[k]), hi.max(a[k]))
        });
    (hi - lo).to_degrees()
}

fn refine(
    motions: &[Pose],
    reference: &Pose,
    (a1, a2): (Vector3, Vector3),
    options: &CmcOptions,
    min_gain: f64,
    beat: Option<f64>,
) -> Result<Solved, CmcError> {
    let w = options.orientation_weight_mm_per_rad;
    let n = motions.len();
    let rotations = motions.iter().map(|m| m.rotation);
    // Step 2: angles (T₀'s rotation is the reference's), then points and T₀'s translation.
    let r0 = reference.rotation;
    let mut angles: Vec<[f64; 2]> = rotations
        .map(|r| angles_from_directions(&a1, &a2, &r0, &r))
        .collect();
    for (k, what) in [(0, "flexion range, °"), (1, "abduction range, °")] {
        let r = angle_range(k, &angles);
        if r < options.min_range_deg {
            return Err(CmcError::Undetermined { what, value: r });
        }
    }
    let (p0, c1, c2) = linear_points(&a1, &a2, &r0, motions, &angles).ok_or(CmcError::Unplaced)?;
    let mut g = Globals {
        a1,
        c1,
        a2,
        c2,
        t0: Pose::new(r0, p0),
    };

    // Step 3: Levenberg-Marquardt over everything, the angles by Schur complement.
    let cost_of = |g: &Globals, angles: &[[f64; 2]]| -> f64 {
        motions
            .iter()
            .zip(angles)
            .map(|(m, th)| residual(g, m, *th, w).norm_squared())
            .sum()
    };
    let mut cost = cost_of(&g, &angles);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut last_normal = None;
    // The normal equations at the current state: a rejected step only raises λ, so
    // they are computed again only after a step is taken.
    let mut normal: Option<Normal> = None;
    let mut last_drop: Option<f64> = None;
    for _ in 0..options.max_iterations {
        iterations += 1;
        let current = normal.get_or_insert_with(|| normal_equations(&g, motions, &angles, w));
        let step = solve_step(current, lambda);
        let Some((dg, dth)) = step else {
            lambda *= 10.0;
            continue;
        };
        let trial = g.step(&dg);
        let trial_angles: Vec<[f64; 2]> = angles
            .iter()
            .zip(&dth)
            .map(|(a, d)| [a[0] + d[0], a[1] + d[1]])
            .collect();
        let trial_cost = cost_of(&trial, &trial_angles);
        if trial_cost < cost {
            let drop = cost - trial_cost;
            let gain = drop / cost.max(f64::MIN_POSITIVE);
            g = trial;
            angles = trial_angles;
            cost = trial_cost;
            last_normal = normal.take();
            // A start that cannot come near the best one's cost is left: its decrease
            // shrinking geometrically, by the ratio of its last two drops, the rest of
            // it is at most drop·q/(1 − q); left only while the projection stays
            // above twice the best's cost.
            if let (Some(beat), Some(prev)) = (beat, last_drop) {
                let q = drop / prev;
                if q < 1.0 && cost - drop * q / (1.0 - q) > ABANDON_FACTOR * beat {
                    break;
                }
            }
            last_drop = Some(drop);
            // The floor keeps the reduced system definite along its two gauge
            // directions (an angle's offset against T₀).
            lambda = (lambda * 0.3).max(1e-6);
            if gain < min_gain || dg.norm() < 1e-12 {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e8 {
                break;
            }
        }
        if cost < 1e-24 * n as f64 {
            break;
        }
    }
    // The last iteration's equations, whether its step was taken or not.
    if normal.is_some() {
        last_normal = normal;
    }

    Ok(Solved {
        g,
        angles,
        cost,
        iterations,
        last_normal,
        start: (a1, a2),
    })
}

/// The pieces of the normal equations: the global block, and per frame the coupling,
/// the angles' block and both gradients.
struct Normal {
    u: Mg,
    bg: Vg,
    frames: Vec<(SMatrix<f64, NG, 2>, SMatrix<f64, 2, 2>, SVector<f64, 2>)>,
}

fn normal_equations(g: &Globals, motions: &[Pose], angles: &[[f64; 2]], w: f64) -> Normal {
    let bases = StepBases::of(g);
    let mut u = Mg::zeros();
    let mut bg = Vg::zeros();
    let mut frames = Vec::with_capacity(motions.len());
    for (m, th) in motions.iter().zip(angles) {
        let (r, jg, jt) = frame_jacobians(g, &bases, m, *th, w, true);
        u += jg.transpose() * jg;
        bg += jg.transpose() * r;
        frames.push((jg.transpose() * jt, jt.transpose() * jt, jt.transpose() * r));
    }
    Normal { u, bg, frames }
}

/// One damped step: the globals' by the reduced system, then every frame's angles.
fn solve_step(n: &Normal, lambda: f64) -> Option<(Vg, Vec<[f64; 2]>)> {
    let mut s = n.u;
    let mut b = n.bg;
    for k in 0..NG {
        s[(k, k)] += lambda * n.u[(k, k)].max(1e-9);
    }
    let mut inv_v = Vec::with_capacity(n.frames.len());
    for (wt, v, bt) in &n.frames {
        let mut vd = *v;
        for k in 0..2 {
            vd[(k, k)] += lambda * v[(k, k)].max(1e-9);
        }
        let vi = vd.try_inverse()?;
        s -= wt * vi * wt.transpose();
        b -= wt * (vi * bt);
        inv_v.push(vi);
    }
    let dg = -(s.cholesky()?.solve(&b));
    let dth = n
        .frames
        .iter()
        .zip(&inv_v)
        .map(|((wt, _, bt), vi)| {
            let d = -(vi * (bt + wt.transpose() * dg));
            [d[0], d[1]]
        })
        .collect();
    Some((dg, dth))
}

/// Standard errors of the axes (direction rad, place mm) from the undamped reduced
/// normal equations and the residual variance per degree of freedom; `None` when the
/// reduced system cannot be inverted.
fn standard_errors(n: &Normal, sigma2: f64) -> Option<([f64; 2], [f64; 2])> {
    let mut s = n.u;
    for (wt, v, _) in &n.frames {
        if let Some(vi) = v.try_inverse() {
            s -= wt * vi * wt.transpose();
        }
    }
    // The reduced system is singular in the two gauge directions (an angle's offset
    // against T₀); the pseudo-inverse leaves them out, and they touch no axis.
    let dm = DMatrix::from_fn(NG, NG, |i, j| s[(i, j)]);
    let svd = dm.svd(true, true);
    let tol = svd.singular_values.max() * 1e-10;
    let cov = svd.pseudo_inverse(tol).ok()?;
    let pair = |k: usize| {
        (sigma2 * (cov[(k, k)] + cov[(k + 1, k + 1)]))
            .max(0.0)
            .sqrt()
    };
    Some(([pair(0), pair(4)], [pair(2), pair(6)]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// A thumb's CMC as Chang & Pollard 2008 measured it: axes 4.6 mm apart, 87°
    /// between them; the dorsum receiver's frame with the CMC some 45 mm from it.
    struct Truth {
        a1: Vector3,
        c1: Point3,
        a2: Vector3,
        c2: Point3,
        t0: Pose,
    }

    impl Truth {
        fn new() -> Self {
            let a1 = Vector3::new(0.3, 0.9, -0.2).normalize();
            let c1 = Point3::new(-40.0, 25.0, -15.0);
            // T₀: the metacarpal receiver 20 mm distal of the CMC, turned.
            let t0 = Pose::new(
                Rotation3::new(Vector3::new(0.3, -0.5, 0.8)),
                Vector3::new(-25.0, 40.0, -5.0),
            );
            // a₂ at the reference: 87° from a₁, the common perpendicular 4.6 mm long.
            let (e1, e2) = basis(&a1);
            let a2_ref = (a1 * 3.0f64.to_radians().sin()
                + (e1 * 0.8 + e2 * 0.6) * 3.0f64.to_radians().cos())
            .normalize();
            let n = a1.cross(&a2_ref).normalize();
            let c2_ref = c1 + n * 4.6 + a2_ref * 7.0;
            Self {
                a1,
                c1,
                a2: t0.inverse_transform_vector(&a2_ref),
                c2: t0.inverse_transform_point(&c2_ref),
                t0,
            }
        }

        fn pose(&self, th: [f64; 2]) -> Pose {
            line_pose(&self.a1, &self.c1, th[0]) * self.t0 * line_pose(&self.a2, &self.c2, th[1])
        }

        fn hints(&self) -> CmcHints {
            CmcHints {
                flexion_in_dorsum: self.a1,
                bone_in_dorsum: self.a1.cross(&(self.t0.rotation * self.a2)),
                hand: Hand::Right,
            }
        }

        /// The midpoint of the common perpendicular at the angles (the reference).
        fn centre(&self, th: [f64; 2]) -> Point3 {
            let t = self.pose(th);
            let (f1, f2) = common_perpendicular(
                &self.c1,
                &self.a1,
                &t.transform_point(&self.c2),
                &(t.rotation * self.a2),
            );
            Point3::from((f1.coords + f2.coords) / 2.0)
        }
    }

    /// Circumduction: flexion 30° and abduction 20° in quadrature (HAND.md's
    /// 76° and 43° ranges, circled inside them), `circles` each way, plus a slow
    /// drift of the circle's centre so that the two angles are not tied.
    fn circumduction(frames: usize, circles: f64) -> Vec<[f64; 2]> {
        (0..frames)
            .map(|i| {
                let s = i as f64 / frames as f64;
                let phase = std::f64::consts::TAU * circles * s;
                let dir = if s < 0.5 { 1.0 } else { -1.0 };
                [
                    30f64.to_radians() * (dir * phase).sin() + 0.1 * (3.0 * s).sin(),
                    20f64.to_radians() * phase.cos() - 0.05 * (2.0 * s).cos(),
                ]
            })
            .collect()
    }

    fn dir_error_deg(a: &Vector3, b: &Vector3) -> f64 {
        a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
    }

    fn line_distance(p: &Point3, c: &Point3, a: &Vector3) -> f64 {
        (p - c).cross(a).norm()
    }

    /// The fit's errors against the truth: direction (deg) and place (mm) of each axis,
    /// and the centre (mm).
    fn errors(fit: &CmcModel, truth: &Truth, th_ref: [f64; 2]) -> ([f64; 2], [f64; 2], f64) {
        let f = &fit.flexion_in_dorsum;
        let a = &fit.abduction_in_metacarpal;
        (
            [
                dir_error_deg(&f.direction, &truth.a1),
                dir_error_deg(&a.direction, &truth.a2),
            ],
            [
                line_distance(&f.point_mm, &truth.c1, &truth.a1),
                line_distance(&a.point_mm, &truth.c2, &truth.a2),
            ],
            (fit.centre_in_dorsum_mm - truth.centre(th_ref)).norm(),
        )
    }

    /// The analytic Jacobians against central differences of the residual, at a state
    /// away from the data (a misfit of a few millimetres and degrees) and at angles of
    /// 40° and −25°, where the SO(3) Jacobians are far from the identity.
    #[test]
    fn analytic_jacobians_match_central_differences() {
        const H: f64 = 1e-6;
        let t = Truth::new();
        let g = Globals {
            a1: t.a1,
            c1: t.c1,
            a2: t.a2,
            c2: t.c2,
            t0: t.t0,
        };
        let theta = [40f64.to_radians(), -25f64.to_radians()];
        let off = Pose::new(
            Rotation3::new(Vector3::new(0.03, -0.05, 0.02)),
            Vector3::new(2.0, -3.0, 1.5),
        );
        let measured = off * t.pose([0.6, -0.3]);
        let w = 1.0f64.to_degrees();
        let bases = StepBases::of(&g);
        let (r, jg, jt) = frame_jacobians(&g, &bases, &measured, theta, w, true);
        assert!((r - residual(&g, &measured, theta, w)).norm() < 1e-9);
        for k in 0..NG {
            let mut d = Vg::zeros();
            d[k] = H;
            let num = (residual(&g.step(&d), &measured, theta, w)
                - residual(&g.step(&(-d)), &measured, theta, w))
                / (2.0 * H);
            // Central differences at h = 1e-6 of residuals of order 10-100 are good to
            // about 1e-7 relative.
            let err = (num - jg.column(k)).norm();
            assert!(
                err < 1e-6 * (1.0 + num.norm()),
                "global {k}: {err:e} of {}",
                num.norm()
            );
        }
        for k in 0..2 {
            let (mut plus, mut minus) = (theta, theta);
            plus[k] += H;
            minus[k] -= H;
            let num =
                (residual(&g, &measured, plus, w) - residual(&g, &measured, minus, w)) / (2.0 * H);
            let err = (num - jt.column(k)).norm();
            assert!(
                err < 1e-6 * (1.0 + num.norm()),
                "angle {k}: {err:e} of {}",
                num.norm()
            );
        }
    }

    #[test]
    fn exact_two_axis_motion_recovers_both_axes() {
        let truth = Truth::new();
        let th_ref = [5f64.to_radians(), -3f64.to_radians()];
        let motions: Vec<Pose> = circumduction(600, 5.0)
            .into_iter()
            .map(|th| truth.pose(th))
            .collect();
        let fit = fit_cmc(
            &motions,
            &truth.pose(th_ref),
            &truth.hints(),
            &CmcOptions::default(),
        )
        .unwrap();
        let (dir, place, centre) = errors(&fit, &truth, th_ref);
        // Exact data: everything to rounding (1e-6 in degrees and mm).
        for e in dir.into_iter().chain(place) {
            assert!(e < 1e-6, "{dir:?} {place:?}");
        }
        assert!(centre < 1e-6, "{centre}");
        assert!(
            (fit.separation_mm - 4.6).abs() < 1e-6,
            "{}",
            fit.separation_mm
        );
        assert!((fit.angle_between_deg - 87.0).abs() < 1e-6);
        assert!(fit.quality.position_rms_mm < 1e-6);
        // The model reproduces the motion, zero at the reference.
        let back = fit.metacarpal_pose(0.0, 0.0);
        assert!((back.translation - truth.pose(th_ref).translation).norm() < 1e-6);
    }

    #[test]
    fn one_axis_alone_is_reported_undetermined() {
        let truth = Truth::new();
        let motions: Vec<Pose> = (0..300)
            .map(|i| truth.pose([0.5 * (f64::from(i) * 0.05).sin(), 0.0]))
            .collect();
        let err = fit_cmc(
            &motions,
            &truth.pose([0.0, 0.0]),
            &truth.hints(),
            &CmcOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(err, CmcError::Undetermined { .. }), "{err}");
    }

    /// The metacarpal and dorsum receivers in the world, with white noise on both and
    /// the metacarpal receiver sliding and turning on the skin with the angles.
    fn recorded(
        truth: &Truth,
        angles: &[[f64; 2]],
        noise: (f64, f64),
        slide_mm_per_rad: f64,
        turn_per_rad: f64,
        seed: u64,
    ) -> Vec<Pose> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pos = Normal::new(0.0, noise.0).unwrap();
        let rot = Normal::new(0.0, noise.1).unwrap();
        let mut jitter = |p: Pose| {
            let dr = Vector3::new(
                rot.sample(&mut rng),
                rot.sample(&mut rng),
                rot.sample(&mut rng),
            );
            let dp = Vector3::new(
                pos.sample(&mut rng),
                pos.sample(&mut rng),
                pos.sample(&mut rng),
            );
            Pose::new(Rotation3::new(dr) * p.rotation, p.translation + dp)
        };
        // The skin's slide along the metacarpal and its turn, per radian of each angle.
        let u = [
            Vector3::new(1.0, 0.2, 0.0).normalize(),
            Vector3::new(0.0, 0.3, 1.0).normalize(),
        ];
        let v = [
            Vector3::new(0.0, 1.0, 0.3).normalize(),
            Vector3::new(1.0, 0.0, 0.5).normalize(),
        ];
        angles
            .iter()
            .enumerate()
            .map(|(i, th)| {
                let s = i as f64 / angles.len() as f64;
                let dorsum = Pose::new(
                    Rotation3::new(Vector3::new(0.2 * s, -0.3, 0.1 + 0.4 * s)),
                    Vector3::new(150.0 + 20.0 * s, -30.0, 40.0 * s),
                );
                let skin = Pose::new(
                    Rotation3::new((v[0] * th[0] + v[1] * th[1]) * turn_per_rad),
                    (u[0] * th[0] + u[1] * th[1]) * slide_mm_per_rad,
                );
                let meta = dorsum * truth.pose(*th) * skin;
                jitter(meta).relative_to(&jitter(dorsum))
            })
            .collect()
    }

    #[test]
    fn white_noise_leaves_errors_within_the_fits_standard_errors() {
        let truth = Truth::new();
        let angles = circumduction(1500, 5.0);
        // The Liberty's white noise, 0.05 mm and 0.05° per axis, on both receivers.
        let motions = recorded(&truth, &angles, (0.05, 0.05f64.to_radians()), 0.0, 0.0, 7);
        let th_ref = [0.0, 0.0];
        let reference = truth.pose(th_ref);
        let fit = fit_cmc(&motions, &reference, &truth.hints(), &CmcOptions::default()).unwrap();
        let (dir, place, _) = errors(&fit, &truth, th_ref);
        let q = fit.quality;
        let (direction_se, place_se) = (q.direction_se_deg.unwrap(), q.place_se_mm.unwrap());
        // Each error against four of the fit's own standard errors (a 2-D error's
        // RMS is its SE; beyond 4 happens less than once in 3000 for Gaussian noise).
        for k in 0..2 {
            assert!(dir[k] < 4.0 * direction_se[k], "{dir:?} {direction_se:?}");
            assert!(place[k] < 4.0 * place_se[k], "{place:?} {place_se:?}");
        }
        // And the standard errors are those of white noise of this size: small.
        assert!(direction_se.iter().all(|&s| s < 0.5), "{q:?}");
        assert!(q.position_rms_mm < 0.3, "{q:?}");
    }

    #[test]
    fn skin_motion_of_the_thesis_preset_biases_the_axes_within_its_bound() {
        let truth = Truth::new();
        let angles = circumduction(1500, 5.0);
        // The `thesis` preset's soft-tissue artefact: 1.5-3 mm and 1.5-3° per 90° of the
        // driving flexion; the worst, 3 mm and 3°, per 90° of each CMC angle.
        let quarter = std::f64::consts::FRAC_PI_2;
        let slide = 3.0 / quarter;
        let turn = 3f64.to_radians() / quarter;
        let motions = recorded(
            &truth,
            &angles,
            (0.05, 0.05f64.to_radians()),
            slide,
            turn,
            11,
        );
        let th_ref = [0.0, 0.0];
        let fit = fit_cmc(
            &motions,
            &truth.pose(th_ref),
            &truth.hints(),
            &CmcOptions::default(),
        )
        .unwrap();
        let (dir, place, centre) = errors(&fit, &truth, th_ref);
        eprintln!("skin motion: direction {dir:?}°, place {place:?} mm, centre {centre} mm");
        let q = fit.quality;
        // The bound, to first order (METHODS §17): a turn of the receiver by k per
        // radian of the angles tilts the rotation axis it sees by up to k about each
        // of two directions, √2·k; a slide of s per radian is a rotation about a line
        // s away, and the turn moves the axis by k times the receiver's lever arm
        // (≤ 30 mm here) as well. Plus four standard errors of the noise.
        let lever = 30.0;
        let (direction_se, place_se) = (q.direction_se_deg.unwrap(), q.place_se_mm.unwrap());
        for k in 0..2 {
            let dir_bound = (2f64.sqrt() * turn).to_degrees() + 4.0 * direction_se[k];
            let place_bound = slide + lever * turn + 4.0 * place_se[k];
            assert!(dir[k] < dir_bound, "axis {k}: {dir:?} > {dir_bound}");
            assert!(
                place[k] < place_bound,
                "axis {k}: {place:?} > {place_bound}"
            );
        }
        assert!(centre < slide + lever * turn, "{centre}");
    }
}

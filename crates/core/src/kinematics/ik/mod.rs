//! Two-receiver inverse kinematics (thesis chapter 5, METHODS §9).
//!
//! During a task only the dorsum and fingertip (distal) receivers stay on. The MP
//! centre is fixed in the dorsum receiver's frame and the DIP centre and fingertip
//! in the distal receiver's frame; what is left is the PIP, which has to be found
//! from the bone lengths and the joint axes of the [`FingerModel`].
//!
//! Two implementations of [`InverseKinematics`]:
//! - [`ThesisTriangulation`]: algorithm 5.1 (with the corrected law of cosines), on
//!   axes orthogonal to the bones.
//! - [`UserAxisChain`]: the estimated axes; a closed-form circle-meets-sphere
//!   solution, refined over the whole chain (MP abduction, flexion and twist, PIP,
//!   DIP) by damped least squares, with joint limits and a per-frame residual.
//!
//! ```
//! use phalanx_core::kinematics::ik::IkMethod;
//! assert_eq!("user-axis".parse::<IkMethod>().unwrap(), IkMethod::UserAxis);
//! assert_eq!(IkMethod::default(), IkMethod::UserAxis);
//! assert_eq!(IkMethod::Thesis.name(), "thesis");
//! ```

mod thesis;
mod user_axis;

pub use thesis::ThesisTriangulation;
pub use user_axis::{ChainOptions, UserAxisChain};

use crate::capture::JointPositions;
use crate::math::{Point3, Vector3};
use crate::model::FingerModel;
use crate::pose::Pose;
use std::fmt;
use std::str::FromStr;

/// Which two-receiver IK to run (FORMATS.md: `--method thesis|user-axis`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum IkMethod {
    /// Algorithm 5.1 on orthogonal axes ([`ThesisTriangulation`]).
    Thesis,
    /// The model's estimated axes ([`UserAxisChain`]), the default.
    #[default]
    UserAxis,
}

impl IkMethod {
    /// Both methods, the thesis's first.
    pub const ALL: [IkMethod; 2] = [IkMethod::Thesis, IkMethod::UserAxis];

    /// The name on the command line: `thesis` or `user-axis`.
    pub fn name(self) -> &'static str {
        match self {
            IkMethod::Thesis => "thesis",
            IkMethod::UserAxis => "user-axis",
        }
    }
}

impl fmt::Display for IkMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not an IK method.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown IK method {0:?} (expected thesis or user-axis)")]
pub struct UnknownMethod(pub String);

impl FromStr for IkMethod {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        IkMethod::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMethod(s.to_owned()))
    }
}

/// Why an IK could not be set up or a frame could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum IkError {
    /// A model quantity the IK needs is not usable.
    #[error("model: {what} is {value} (needs a finite, positive value)")]
    InvalidModel {
        /// The quantity.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A part of the model the IK needs is not there.
    #[error("model: {what} is missing")]
    MissingModelPart {
        /// The part.
        what: &'static str,
    },
    /// A receiver pose holds a NaN or an infinity.
    #[error("the {receiver} receiver's pose is not finite")]
    NonFinitePose {
        /// `dorsum` or `distal`.
        receiver: &'static str,
    },
    /// The geometry of this frame does not determine the PIP.
    #[error("degenerate frame: {what} ({value_mm:.3} mm)")]
    Degenerate {
        /// What collapsed.
        what: &'static str,
        /// The length that is (near) zero.
        value_mm: f64,
    },
}

/// The posture class of algorithm 5.1 (thesis 5-1, figure 5.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Posture {
    /// MP, PIP and DIP bent the usual way (figure 5.2 a).
    Flexion,
    /// Bent backwards (figure 5.2 b).
    OverExtension,
    /// The MP-DIP distance reaches the sum of the bone lengths: no triangle.
    Stretched,
}

/// Joint angles of the chain, radians, 0 at the reference posture, positive = flexion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChainAngles {
    /// MP flexion about the model's MP axis.
    pub mp_flexion_rad: f64,
    /// MP abduction, about the proximal bone's dorsal-palmar direction at the
    /// reference (the proximal segment frame's `−z`, dorsal), fixed in the dorsum.
    pub mp_abduction_rad: f64,
    /// PIP flexion about the model's PIP axis.
    pub pip_rad: f64,
    /// DIP flexion about the model's DIP axis.
    pub dip_rad: f64,
    /// The proximal phalanx's turn about its own bone at the MP (after flexion and
    /// abduction): small, it absorbs the difference between the model's estimated MP
    /// axis and the joint's true motion.
    pub mp_twist_rad: f64,
}

impl ChainAngles {
    /// `[mp_flexion, mp_abduction, pip, dip, mp_twist]`.
    pub fn to_array(self) -> [f64; 5] {
        [
            self.mp_flexion_rad,
            self.mp_abduction_rad,
            self.pip_rad,
            self.dip_rad,
            self.mp_twist_rad,
        ]
    }

    /// From `[mp_flexion, mp_abduction, pip, dip, mp_twist]`.
    pub fn from_array(q: [f64; 5]) -> Self {
        Self {
            mp_flexion_rad: q[0],
            mp_abduction_rad: q[1],
            pip_rad: q[2],
            dip_rad: q[3],
            mp_twist_rad: q[4],
        }
    }
}

/// A closed interval of joint angle, radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleRange {
    /// Lower end (most extended), radians.
    pub min_rad: f64,
    /// Upper end (most flexed), radians.
    pub max_rad: f64,
}

impl AngleRange {
    /// A range from degrees.
    pub fn from_deg(min_deg: f64, max_deg: f64) -> Self {
        Self {
            min_rad: min_deg.to_radians(),
            max_rad: max_deg.to_radians(),
        }
    }

    /// How far `angle_rad` lies outside the range (0 inside).
    pub fn violation(&self, angle_rad: f64) -> f64 {
        (self.min_rad - angle_rad)
            .max(angle_rad - self.max_rad)
            .max(0.0)
    }

    /// The angle clamped into the range.
    pub fn clamp(&self, angle_rad: f64) -> f64 {
        angle_rad.clamp(self.min_rad, self.max_rad)
    }
}

/// Joint ranges of the index finger, relative to the reference posture (finger
/// stretched on the table). The defaults are generous anatomical ranges
/// (hyperextension included): they reject the mirror solution of the triangle, not
/// real motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// MP flexion.
    pub mp_flexion: AngleRange,
    /// MP abduction (either side).
    pub mp_abduction: AngleRange,
    /// PIP flexion.
    pub pip: AngleRange,
    /// DIP flexion.
    pub dip: AngleRange,
    /// MP twist about the proximal bone (either side).
    pub mp_twist: AngleRange,
}

impl Default for JointLimits {
    fn default() -> Self {
        Self {
            mp_flexion: AngleRange::from_deg(-50.0, 110.0),
            mp_abduction: AngleRange::from_deg(-40.0, 40.0),
            pip: AngleRange::from_deg(-40.0, 130.0),
            dip: AngleRange::from_deg(-45.0, 110.0),
            // The index MP barely rotates axially; what the chain needs here is the
            // few degrees by which an estimated axis misses a coupled joint.
            mp_twist: AngleRange::from_deg(-30.0, 30.0),
        }
    }
}

impl JointLimits {
    /// The ranges as `[mp_flexion, mp_abduction, pip, dip, mp_twist]`.
    pub fn to_array(&self) -> [AngleRange; 5] {
        [
            self.mp_flexion,
            self.mp_abduction,
            self.pip,
            self.dip,
            self.mp_twist,
        ]
    }
}

/// The IK's answer for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// MP (from the dorsum receiver), PIP (solved), DIP and tip (from the distal receiver), world, mm.
    pub joints: JointPositions,
    /// The chain's angles where the method solves them (`user-axis`); the thesis
    /// method fills PIP and DIP from its triangle and leaves the MP's at 0.
    pub angles: ChainAngles,
    /// Flexion, over-extension or stretched.
    pub posture: Posture,
    /// How far the geometry misses closing (circle misses sphere, or MP-DIP longer
    /// than both bones), mm; 0 when it closes.
    pub miss_mm: f64,
    /// The frame's quality figure, mm: for `user-axis`, the whole chain's misfit to
    /// the fingertip receiver's pose (position at the DIP, orientation weighted by
    /// [`ChainOptions::orientation_weight_mm_per_rad`]); for `thesis`, the distance of
    /// the MP from the plane the method assumes it lies in, combined with the miss.
    /// Grows when a receiver slips or the model does not fit.
    pub residual_mm: f64,
    /// Levenberg-Marquardt iterations the chain refinement took (0 for `thesis`).
    pub iterations: usize,
    /// `user-axis`: the running level (RMS over the last frames) of the kept root's
    /// rigid-proximal inconsistency, the noise scale the next frame's root choice
    /// weighs it by; `None` for `thesis`.
    pub consistency_level: Option<f64>,
    /// `user-axis`: the running level (RMS over the last frames) of the chain's
    /// residual, mm: the misfit the data carry (noise and model error), which sets
    /// how much the next frame's priors weigh against them (none on exact data);
    /// `None` for `thesis`.
    pub residual_level_mm: Option<f64>,
}

/// Two-receiver inverse kinematics: the joints from the dorsum and distal receivers.
///
/// Implementations are plain data built once from a [`FingerModel`]; `solve` is a
/// pure function of one frame's two poses and, for continuity, the previous
/// frame's solution.
pub trait InverseKinematics {
    /// Which method this is.
    fn method(&self) -> IkMethod;

    /// Solves one frame from the dorsum and distal receiver poses (world, mm).
    ///
    /// `previous` is the solution expected for this frame: the previous frame's, or
    /// (as the [`Tracker`](crate::kinematics::tracker::Tracker) passes it) its angles
    /// extrapolated from the last two frames. It picks between the two roots of the
    /// triangle where they are both plausible.
    fn solve(
        &self,
        dorsum: &Pose,
        distal: &Pose,
        previous: Option<&IkSolution>,
    ) -> Result<IkSolution, IkError>;
}

/// The IK of `method` for `model`, boxed behind the trait.
///
/// ```
/// use phalanx_core::kinematics::ik::{IkMethod, solver};
/// use phalanx_core::model::{AxesKind, BuildOptions, build_model};
/// use phalanx_core::sample::{Joint, Segment};
/// use phalanx_synth::{SimConfig, Subject, TWO_RECEIVER_TRIAL, simulate_session};
/// let session = simulate_session(&Subject::preset("B").unwrap(), &SimConfig::default());
/// let trial = session.capture.trial(TWO_RECEIVER_TRIAL).unwrap();
/// let truth = &session.truth_joints.iter().find(|r| r.name == TWO_RECEIVER_TRIAL).unwrap().joints;
/// // The user-axis chain on the estimated axes, the thesis's triangle on orthogonal ones
/// // (thesis 5-1, algorithm 5.1), each frame solved from the dorsum and distal receivers.
/// for (method, axes, bound_mm) in [
///     (IkMethod::UserAxis, AxesKind::User, 1.0),
///     (IkMethod::Thesis, AxesKind::Orthogonal, 3.0),
/// ] {
///     let options = BuildOptions { axes, ..BuildOptions::default() };
///     let model = build_model(&session.capture, &options).unwrap();
///     let ik = solver(method, &model)?;
///     let station = |s| model.stations.station(s).unwrap();
///     let (mut sum, mut n) = (0.0, 0);
///     let mut previous = None;
///     for frame in &trial.frames {
///         let dorsum = frame.pose(station(Segment::Dorsum)).unwrap();
///         let distal = frame.pose(station(Segment::Distal)).unwrap();
///         let solution = ik.solve(dorsum, distal, previous.as_ref())?;
///         let true_pip = truth
///             .iter()
///             .find(|s| s.frame == frame.frame && s.joint == Joint::Pip)
///             .unwrap()
///             .position;
///         sum += (solution.joints.pip - true_pip).norm();
///         n += 1;
///         previous = Some(solution);
///     }
///     // The bounds of tests/ik_truth.rs: user-axis PIP ≤ 1.0 mm mean, thesis ≤ 3.0 mm.
///     assert!(sum / f64::from(n) < bound_mm, "{method}: {}", sum / f64::from(n));
/// }
/// # Ok::<(), phalanx_core::kinematics::ik::IkError>(())
/// ```
pub fn solver(
    method: IkMethod,
    model: &FingerModel,
) -> Result<Box<dyn InverseKinematics + Send + Sync>, IkError> {
    Ok(match method {
        IkMethod::Thesis => Box::new(ThesisTriangulation::new(model)?),
        IkMethod::UserAxis => Box::new(UserAxisChain::new(model, ChainOptions::default())?),
    })
}

pub(crate) fn check_length(what: &'static str, value: f64) -> Result<f64, IkError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(IkError::InvalidModel { what, value })
    }
}

pub(crate) fn check_unit(what: &'static str, v: &Vector3) -> Result<Vector3, IkError> {
    let n = v.norm();
    if n.is_finite() && n > 1e-9 {
        Ok(v / n)
    } else {
        Err(IkError::InvalidModel { what, value: n })
    }
}

pub(crate) fn check_point(what: &'static str, p: &Point3) -> Result<Point3, IkError> {
    match p.coords.iter().find(|c| !c.is_finite()) {
        None => Ok(*p),
        // The coordinate that is not finite is the value reported.
        Some(&value) => Err(IkError::InvalidModel { what, value }),
    }
}

pub(crate) fn check_pose(receiver: &'static str, pose: &Pose) -> Result<(), IkError> {
    let finite = pose.translation.iter().all(|c| c.is_finite())
        && pose.rotation.matrix().iter().all(|c| c.is_finite());
    if finite {
        Ok(())
    } else {
        Err(IkError::NonFinitePose { receiver })
    }
}

/// `v` rotated by `angle_rad` about the unit axis `a` (Rodrigues).
pub(crate) fn rotate(a: &Vector3, angle_rad: f64, v: &Vector3) -> Vector3 {
    let (s, c) = angle_rad.sin_cos();
    v * c + a.cross(v) * s + a * (a.dot(v) * (1.0 - c))
}

//! Joint angles: flexion, abduction and axial rotation of the MP, PIP and DIP joints,
//! by the joint coordinate system (JCS) of the ISB recommendation for the hand
//! (Wu et al. 2005, J Biomech 38:981-992, section 5: the finger joints), computed from
//! the segment frames of [`crate::kinematics::segments`].
//!
//! # The convention
//!
//! For a joint between a proximal segment `P` and a distal segment `D` (MP: dorsum →
//! proximal phalanx, PIP: proximal → middle, DIP: middle → distal):
//!
//! - `e1`, fixed in `P`: the model's flexion axis of the joint (FORMATS.md's sign rule:
//!   a positive turn about it is flexion). ISB's `e1` is the proximal segment's `Z`,
//!   the flexion-extension axis; the model's estimated axis is that axis measured.
//! - `e3`, fixed in `D`: the long axis of `D`, pointing proximally (ISB's `Y` of the
//!   distal segment; the model's segment frame `x`), made square to `e1` at the
//!   reference posture.
//! - `e2 = e3 × e1`, floating: at the reference posture the palmar direction.
//!
//! The rotation of `D` relative to `P` is the Cardan sequence `e1, e2, e3`
//! (ISB's Z-X-Y for the fingers): flexion `α` about `e1`, then `β` about the floating
//! axis, then `γ` about `e3`. Reported, in degrees at the boundary:
//!
//! - **flexion** `= α`: positive in flexion, negative in hyperextension;
//! - **abduction** `= −β` for a right hand, `+β` for a left: positive towards the thumb
//!   (radial deviation of the index) for either hand;
//! - **rotation** `= +γ` for a right hand, `−γ` for a left: positive in pronation (the
//!   nail turning towards the thumb) for either hand.
//!
//! A left hand's frames are the mirror image of a right hand's with the flexion axis
//! kept positive in flexion; the hand-dependent signs above make a left hand's angles
//! equal to those of the right hand it mirrors (ISB's mirroring of left-side data).
//!
//! All three angles are 0 at the session's reference posture (hand flat, finger
//! stretched, thesis 2-2-3), where the two segments' JCS frames are taken aligned: the
//! neutral posture of the ISB recommendation. The JCS is a Cardan decomposition, so it
//! holds for any rotation short of ±90° of abduction (the gimbal lock, far outside the
//! finger's range).
//!
//! ```
//! use phalanx_core::kinematics::angles::cardan_e1_e2_e3;
//! use phalanx_core::math::{Rotation3, Vector3};
//! let m = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.7)
//!     * Rotation3::from_axis_angle(&Vector3::y_axis(), -0.1)
//!     * Rotation3::from_axis_angle(&Vector3::z_axis(), 0.2);
//! let [a, b, c] = cardan_e1_e2_e3(&m);
//! assert!((a - 0.7).abs() < 1e-12 && (b + 0.1).abs() < 1e-12 && (c - 0.2).abs() < 1e-12);
//! ```

use crate::capture::JointAxes;
use crate::kinematics::segments::{
    SegmentFrames, reference_segment_rotations, segments_fk, segments_ik,
};
use crate::kinematics::tracker::TrackedFrame;
use crate::math::{Matrix3, Rotation3, Vector3};
use crate::model::{FingerModel, PerReceiver};
use crate::pose::Pose;
use crate::sample::{Frame, Hand, Joint};
use std::fmt;
use std::str::FromStr;

/// The three joints with angles, in chain order.
pub const ANGLE_JOINTS: [Joint; 3] = [Joint::Mp, Joint::Pip, Joint::Dip];

/// One joint's angles in one frame, radians. `None`: the method does not estimate that
/// degree of freedom (a hinge's abduction from the two-receiver IK, say), never a zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JcsAngles {
    /// Flexion (positive) and hyperextension (negative) about `e1`.
    pub flexion_rad: Option<f64>,
    /// Abduction about the floating axis, positive towards the thumb.
    pub abduction_rad: Option<f64>,
    /// Axial rotation about the distal segment's long axis, positive in pronation.
    pub rotation_rad: Option<f64>,
}

impl JcsAngles {
    /// The angles in degrees, `[flexion, abduction, rotation]`.
    pub fn to_deg(&self) -> [Option<f64>; 3] {
        [self.flexion_rad, self.abduction_rad, self.rotation_rad].map(|a| a.map(f64::to_degrees))
    }

    /// Keeps only the degrees of freedom `estimated` marks, `[flexion, abduction, rotation]`.
    #[must_use]
    pub fn masked(self, estimated: [bool; 3]) -> Self {
        let keep = |a: Option<f64>, k: bool| a.filter(|_| k);
        Self {
            flexion_rad: keep(self.flexion_rad, estimated[0]),
            abduction_rad: keep(self.abduction_rad, estimated[1]),
            rotation_rad: keep(self.rotation_rad, estimated[2]),
        }
    }
}

/// The angles of the three joints in one frame (`None`: a segment of the joint is not
/// known in this frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FingerAngles {
    /// Metacarpophalangeal (dorsum → proximal phalanx).
    pub mp: Option<JcsAngles>,
    /// Proximal interphalangeal (proximal → middle phalanx).
    pub pip: Option<JcsAngles>,
    /// Distal interphalangeal (middle → distal phalanx).
    pub dip: Option<JcsAngles>,
}

impl FingerAngles {
    /// The angles of a joint (`tip` has none).
    pub fn get(&self, joint: Joint) -> Option<&JcsAngles> {
        match joint {
            Joint::Mp => self.mp.as_ref(),
            Joint::Pip => self.pip.as_ref(),
            Joint::Dip => self.dip.as_ref(),
            Joint::Tip => None,
        }
    }

    /// The flexion of each joint, degrees, `[mp, pip, dip]` (the studio's plot).
    pub fn flexion_deg(&self) -> [Option<f64>; 3] {
        ANGLE_JOINTS.map(|j| self.get(j).and_then(|a| a.flexion_rad).map(f64::to_degrees))
    }
}

/// Where the angles come from (`phalanx angles --method fk|ik`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum AngleMethod {
    /// Forward kinematics from every receiver: each segment's orientation is measured,
    /// so all three angles of every joint are estimated.
    #[default]
    Fk,
    /// The two-receiver IK (its default, the user-axis chain): the PIP and DIP are the
    /// model's hinges, so only their flexion is estimated; the MP's three angles follow
    /// from the dorsum receiver and the chain's proximal phalanx.
    Ik,
}

impl AngleMethod {
    /// `fk` or `ik`.
    pub fn name(self) -> &'static str {
        match self {
            AngleMethod::Fk => "fk",
            AngleMethod::Ik => "ik",
        }
    }

    /// Which of `[flexion, abduction, rotation]` the method estimates for a joint.
    pub fn estimates(self, joint: Joint) -> [bool; 3] {
        match (self, joint) {
            (_, Joint::Tip) => [false; 3],
            (AngleMethod::Fk, _) | (AngleMethod::Ik, Joint::Mp) => [true; 3],
            (AngleMethod::Ik, _) => [true, false, false],
        }
    }
}

impl fmt::Display for AngleMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for AngleMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "fk" => Ok(AngleMethod::Fk),
            "ik" => Ok(AngleMethod::Ik),
            other => Err(format!(
                "unknown angle method {other:?} (expected fk or ik)"
            )),
        }
    }
}

/// Why the joint coordinate systems of a model cannot be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AnglesError {
    /// A joint axis is not a usable direction, or lies along the distal bone.
    #[error(
        "model: the {joint} axis is not usable for a joint coordinate system ({why}); rebuild the model"
    )]
    BadAxis {
        /// The joint.
        joint: Joint,
        /// What is wrong with it.
        why: &'static str,
    },
}

/// The JCS of one joint: the frame `[e1, e2, e3]` at the reference posture, fixed in
/// the proximal and in the distal segment frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct JointFrame {
    in_parent: Rotation3,
    in_child: Rotation3,
}

impl JointFrame {
    /// `axis` (world, reference) and the two segment frames at the reference.
    fn new(
        joint: Joint,
        axis: &Vector3,
        parent_ref: &Rotation3,
        child_ref: &Rotation3,
    ) -> Result<Self, AnglesError> {
        let norm = axis.norm();
        if !(norm.is_finite() && norm > 1e-9) {
            return Err(AnglesError::BadAxis {
                joint,
                why: "zero or not finite",
            });
        }
        let e1 = axis / norm;
        // The distal segment frame's `x`: along its bone, towards the proximal end.
        let long = child_ref * Vector3::x();
        let e3 = long - e1 * e1.dot(&long);
        let Some(e3) = e3.try_normalize(1e-6) else {
            return Err(AnglesError::BadAxis {
                joint,
                why: "along the distal bone",
            });
        };
        let e2 = e3.cross(&e1);
        let jcs = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[e1, e2, e3]));
        Ok(Self {
            in_parent: parent_ref.inverse() * jcs,
            in_child: child_ref.inverse() * jcs,
        })
    }

    /// `[α, β, γ]` of the child relative to the parent, from their segment frames.
    fn angles(&self, parent: &Rotation3, child: &Rotation3) -> [f64; 3] {
        let a = parent * self.in_parent;
        let b = child * self.in_child;
        cardan_e1_e2_e3(&(a.inverse() * b))
    }
}

/// `[α, β, γ]` with `m = R_x(α) · R_y(β) · R_z(γ)`: the Cardan angles of the sequence
/// `e1` (fixed in the parent), `e2` (floating), `e3` (fixed in the child) of a JCS
/// (Grood and Suntay's construction; ISB's Z-X-Y for the fingers, here indexed in
/// the order of rotation).
pub fn cardan_e1_e2_e3(m: &Rotation3) -> [f64; 3] {
    let m = m.matrix();
    let beta = m[(0, 2)].clamp(-1.0, 1.0).asin();
    let alpha = (-m[(1, 2)]).atan2(m[(2, 2)]);
    let gamma = (-m[(0, 1)]).atan2(m[(0, 0)]);
    [alpha, beta, gamma]
}

/// The joint coordinate systems of a finger (MP, PIP, DIP): built once from a model,
/// then turns segment frames into joint angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointCoordinateSystems {
    mp: JointFrame,
    pip: JointFrame,
    dip: JointFrame,
    /// `+1` right hand, `−1` left.
    hand_sign: f64,
}

impl JointCoordinateSystems {
    /// The JCS of a model: its axes and its segment frames at the reference posture.
    pub fn new(model: &FingerModel) -> Result<Self, AnglesError> {
        Self::from_reference(model.hand, &model.axes, &reference_segment_rotations(model))
    }

    /// The JCS of any finger given its hand, its flexion axes at the reference posture
    /// (world) and its segment frames there (`x` along each bone towards its proximal
    /// end): what [`JointCoordinateSystems::new`] takes from a model, and what a check
    /// takes from the simulator's truth.
    pub fn from_reference(
        hand: Hand,
        axes: &JointAxes,
        segments: &PerReceiver<Rotation3>,
    ) -> Result<Self, AnglesError> {
        Ok(Self {
            mp: JointFrame::new(Joint::Mp, &axes.mp, &segments.dorsum, &segments.proximal)?,
            pip: JointFrame::new(Joint::Pip, &axes.pip, &segments.proximal, &segments.middle)?,
            dip: JointFrame::new(Joint::Dip, &axes.dip, &segments.middle, &segments.distal)?,
            hand_sign: match hand {
                Hand::Right => 1.0,
                Hand::Left => -1.0,
            },
        })
    }

    /// One joint's flexion, abduction and rotation from the world rotations of its
    /// proximal and distal segment frames (every degree of freedom filled in).
    pub fn joint(&self, joint: Joint, parent: &Rotation3, child: &Rotation3) -> Option<JcsAngles> {
        let frame = match joint {
            Joint::Mp => &self.mp,
            Joint::Pip => &self.pip,
            Joint::Dip => &self.dip,
            Joint::Tip => return None,
        };
        let [alpha, beta, gamma] = frame.angles(parent, child);
        let finite = [alpha, beta, gamma].iter().all(|x| x.is_finite());
        finite.then_some(JcsAngles {
            flexion_rad: Some(alpha),
            abduction_rad: Some(-self.hand_sign * beta),
            rotation_rad: Some(self.hand_sign * gamma),
        })
    }

    /// The angles of every joint whose two segments are known, every degree of freedom
    /// filled in.
    pub fn angles(&self, segments: &SegmentFrames) -> FingerAngles {
        let rot = |p: &Option<Pose>| p.map(|p| p.rotation);
        let (d, p, m, t) = (
            rot(&segments.dorsum),
            rot(&segments.proximal),
            rot(&segments.middle),
            rot(&segments.distal),
        );
        let pair = |joint, a: Option<Rotation3>, b: Option<Rotation3>| self.joint(joint, &a?, &b?);
        FingerAngles {
            mp: pair(Joint::Mp, d, p),
            pip: pair(Joint::Pip, p, m),
            dip: pair(Joint::Dip, m, t),
        }
    }

    /// The angles a method estimates: [`JointCoordinateSystems::angles`] with the
    /// degrees of freedom it does not estimate left empty.
    pub fn method_angles(&self, method: AngleMethod, segments: &SegmentFrames) -> FingerAngles {
        let all = self.angles(segments);
        let mask =
            |joint: Joint, a: Option<JcsAngles>| a.map(|a| a.masked(method.estimates(joint)));
        FingerAngles {
            mp: mask(Joint::Mp, all.mp),
            pip: mask(Joint::Pip, all.pip),
            dip: mask(Joint::Dip, all.dip),
        }
    }
}

/// The angles of one recording frame by forward kinematics (every receiver present).
pub fn fk_angles(jcs: &JointCoordinateSystems, model: &FingerModel, frame: &Frame) -> FingerAngles {
    jcs.method_angles(AngleMethod::Fk, &segments_fk(model, frame))
}

/// The angles of one frame tracked by the two-receiver IK, from the frame's dorsum and
/// distal receivers and the tracker's solution; `None` when the frame lacks either
/// receiver (the tracker would not have solved it).
pub fn ik_angles(
    jcs: &JointCoordinateSystems,
    model: &FingerModel,
    frame: &Frame,
    tracked: &TrackedFrame,
) -> Option<FingerAngles> {
    let pose = |s| frame.pose(model.stations.station(s)?).copied();
    let dorsum = pose(crate::sample::Segment::Dorsum)?;
    let distal = pose(crate::sample::Segment::Distal)?;
    let segments = segments_ik(model, &dorsum, &distal, &tracked.solution);
    Some(jcs.method_angles(AngleMethod::Ik, &segments))
}

//! Each digit's live figures, as the session thread computes them per frame:
//! what the shaded view draws (the joint centres, their axes, the segments'
//! radii from the bone lengths, whether the digit is out of tolerance), the
//! two-receiver IK's residual, and the **distortion witness**.
//!
//! The witness is what the model can tell of a disturbed field or a slipped
//! receiver without the unit's help: each joint centre is fixed in both of its
//! receivers' frames (`ModelJoints`, METHODS §7), so the centre placed by the
//! receiver on each side must agree. Their gap is the length of the link from
//! one receiver through the joint to the next, less the rigid part: noise and
//! skin motion keep it small; a receiver that slipped on the skin, or a field
//! bent by metal near one receiver, moves one placement and not the other, and
//! the gap grows. The unit's own distortion level (output item 11) is shown
//! beside it, per digit's stations.
//!
//! The gap's floor is derived from the model's own recordings: its spread in
//! the reference posture (the device's noise at rest) and its largest value in
//! the grasp (what skin motion does at the full range), [`WitnessFloor`]. A
//! gap beyond the floor for [`WITNESS_HOLD_S`] is shown.

use phalanx_core::capture::Capture;
use phalanx_core::kinematics::fk::{FkFrame, PlacedJoint, fk_frame};
use phalanx_core::math::{Point3, Vector3};
use phalanx_core::model::FingerModel;
use phalanx_core::sample::{Frame, Joint, Segment, Station};

/// The joints that lie between two receivers: MP (dorsum, proximal), PIP
/// (proximal, middle), DIP (middle, distal).
pub const WITNESS_JOINTS: [Joint; 3] = [Joint::Mp, Joint::Pip, Joint::Dip];

/// How long the gap must stay beyond its floor to be shown, s: a single
/// frame's spike (a dropped record, a reflection) is not a slipped receiver.
pub const WITNESS_HOLD_S: f64 = 0.25;

/// Standard deviations of the reference posture's spread added to the
/// grasp's largest gap: at 5 σ a Gaussian noise exceeds it once in 3.5 million
/// frames, four hours at 240 Hz.
const FLOOR_SIGMAS: f64 = 5.0;

/// One joint's floor, from the model's recordings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WitnessFloor {
    /// The joint.
    pub joint: Joint,
    /// The gap's mean in the reference posture, mm.
    pub reference_mean_mm: f64,
    /// Its standard deviation there (the noise at rest), mm.
    pub reference_sd_mm: f64,
    /// Its largest value over the grasp, mm (skin motion over the range).
    pub grasp_max_mm: f64,
    /// The floor: the larger of the reference mean and the grasp's largest,
    /// plus [`FLOOR_SIGMAS`] reference deviations, mm.
    pub floor_mm: f64,
}

/// The floors of a model's joints from the capture it was built on; a joint
/// whose receivers were not both recorded in the reference has none.
pub fn witness_floors(model: &FingerModel, capture: &Capture) -> Vec<WitnessFloor> {
    let gaps = |frames: &[Frame], joint: Joint| -> Vec<f64> {
        frames
            .iter()
            .filter_map(|f| fk_frame(model, f).joint(joint)?.disagreement_mm())
            .collect()
    };
    WITNESS_JOINTS
        .into_iter()
        .filter_map(|joint| {
            let reference = gaps(&capture.reference, joint);
            if reference.len() < 2 {
                return None;
            }
            let n = reference.len() as f64;
            let mean = reference.iter().sum::<f64>() / n;
            let sd = (reference.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let grasp_max = gaps(&capture.grasp, joint).into_iter().fold(mean, f64::max);
            Some(WitnessFloor {
                joint,
                reference_mean_mm: mean,
                reference_sd_mm: sd,
                grasp_max_mm: grasp_max,
                floor_mm: grasp_max + FLOOR_SIGMAS * sd,
            })
        })
        .collect()
}

/// One joint's witness at the latest frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WitnessJoint {
    /// Its floor.
    pub floor: WitnessFloor,
    /// The gap at the latest frame with both receivers, mm.
    pub gap_mm: Option<f64>,
    /// Since when (device time, s) the gap has stayed beyond the floor.
    pub beyond_since_t_s: Option<f64>,
    /// The gap has stayed beyond its floor for [`WITNESS_HOLD_S`]: shown.
    pub alarm: bool,
    /// The largest gap since the model (or the last trial's start), mm.
    pub peak_mm: f64,
}

impl WitnessJoint {
    fn new(floor: WitnessFloor) -> Self {
        Self {
            floor,
            gap_mm: None,
            beyond_since_t_s: None,
            alarm: false,
            peak_mm: 0.0,
        }
    }

    fn update(&mut self, gap_mm: Option<f64>, t_s: f64) {
        self.gap_mm = gap_mm;
        let Some(g) = gap_mm else {
            return;
        };
        self.peak_mm = self.peak_mm.max(g);
        if g > self.floor.floor_mm {
            let since = *self.beyond_since_t_s.get_or_insert(t_s);
            self.alarm = t_s - since >= WITNESS_HOLD_S;
        } else {
            self.beyond_since_t_s = None;
            self.alarm = false;
        }
    }
}

/// A digit's live figures.
#[derive(Debug, Clone, PartialEq)]
pub struct DigitLive {
    /// Its name (`index`, `thumb`, …).
    pub digit: String,
    /// Its joints' names, proximal to distal, the tip last.
    pub joint_names: Vec<&'static str>,
    /// Its joint centres at the latest frame (absent where no receiver places one).
    pub joints: Vec<Option<Point3>>,
    /// Each joint's axis at the latest frame, world, unit (the tip has none).
    pub axes: Vec<Option<Vector3>>,
    /// The segments' radius at each joint, mm, from the bone lengths.
    pub radii_mm: Vec<f64>,
    /// The stations of its receivers (the unit's distortion level is theirs).
    pub stations: Vec<Station>,
    /// The model of this digit is outside its tolerances (a simulated session's
    /// report against the truth).
    pub model_outside: bool,
    /// The two-receiver IK's residual at the latest tracked frame, mm, and its level.
    pub ik_residual_mm: Option<(f64, f64)>,
    /// The IK's alarm (a residual that stayed above its level).
    pub ik_alarm: bool,
    /// The distortion witness per joint between two receivers.
    pub witness: Vec<WitnessJoint>,
    /// The digit's direction (MP to tip) in the reference posture, in the
    /// dorsum receiver's frame: the hand's long axis, fixed in the dorsum.
    pub distal_in_dorsum: Option<Vector3>,
    /// That direction at the latest frame, world (the palm is drawn along it).
    pub distal_dir: Option<Vector3>,
    /// The sum of its bone lengths, mm (the palm is sized from it).
    pub length_mm: f64,
}

/// A finger's segment radii at MP, PIP, DIP and the tip as fractions of its
/// length (the three bones): about 0.115, 0.10, 0.085 and 0.075, the index
/// finger's widths over its length (Buryanov & Kotiuk 2010's lengths, a
/// finger about 18 mm wide at the PIP). A drawing's proportions, not a measure.
const FINGER_RADII: [f64; 4] = [0.115, 0.10, 0.085, 0.075];

impl DigitLive {
    /// The figures of a single-finger model's digit, before any frame.
    pub fn of_finger(model: &FingerModel, floors: Vec<WitnessFloor>, outside: bool) -> Self {
        let l = &model.lengths_mm;
        let length = l.proximal + l.middle + l.distal;
        Self {
            digit: model.finger.clone(),
            joint_names: Joint::ALL.iter().map(|j| j.name()).collect(),
            joints: vec![None; 4],
            axes: vec![None; 4],
            radii_mm: FINGER_RADII.iter().map(|f| f * length).collect(),
            stations: [
                Segment::Dorsum,
                Segment::Proximal,
                Segment::Middle,
                Segment::Distal,
            ]
            .into_iter()
            .filter_map(|s| model.stations.station(s))
            .collect(),
            model_outside: outside,
            ik_residual_mm: None,
            ik_alarm: false,
            witness: floors.into_iter().map(WitnessJoint::new).collect(),
            distal_in_dorsum: (model.reference.tip - model.reference.mp)
                .try_normalize(1e-9)
                .map(|d| model.reference_receivers.dorsum.rotation.inverse() * d),
            distal_dir: None,
            length_mm: length,
        }
    }

    /// Takes one frame's FK (joints placed from every receiver present): the
    /// witness's gaps, and each joint's axis from its parent receiver.
    pub fn update_fk(&mut self, model: &FingerModel, frame: &Frame, fk: &FkFrame) {
        for w in &mut self.witness {
            let gap = fk
                .joint(w.floor.joint)
                .and_then(PlacedJoint::disagreement_mm);
            w.update(gap, frame.t_s);
        }
        self.distal_dir = self.distal_in_dorsum.and_then(|d| {
            let pose = frame.pose(model.stations.station(Segment::Dorsum)?)?;
            Some(pose.rotation * d)
        });
        for (k, joint) in WITNESS_JOINTS.into_iter().enumerate() {
            let parent = match joint {
                Joint::Mp => Segment::Dorsum,
                Joint::Pip => Segment::Proximal,
                _ => Segment::Middle,
            };
            self.axes[k] = model.joint(joint).and_then(|j| {
                let pose = frame.pose(model.stations.station(parent)?)?;
                Some(pose.rotation * j.axis_in_parent)
            });
        }
    }

    /// A fresh trial: the peaks and alarms start again.
    pub fn reset(&mut self) {
        for w in &mut self.witness {
            *w = WitnessJoint::new(w.floor);
        }
        self.ik_residual_mm = None;
        self.ik_alarm = false;
    }

    /// Any of its witnesses shows a gap beyond its floor, or its IK is alarmed.
    pub fn live_alarm(&self) -> bool {
        self.ik_alarm || self.witness.iter().any(|w| w.alarm)
    }

    /// The unit's worst distortion level (output item 11) over its stations.
    pub fn unit_distortion(&self, reported: &[(Station, u8)]) -> Option<u8> {
        reported
            .iter()
            .filter(|(s, _)| self.stations.contains(s))
            .map(|(_, l)| *l)
            .max()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn floor() -> WitnessFloor {
        WitnessFloor {
            joint: Joint::Pip,
            reference_mean_mm: 0.3,
            reference_sd_mm: 0.1,
            grasp_max_mm: 1.5,
            floor_mm: 2.0,
        }
    }

    #[test]
    fn the_witness_shows_a_gap_only_once_it_has_held_beyond_the_floor() {
        let mut w = WitnessJoint::new(floor());
        w.update(Some(1.0), 0.0);
        assert!(!w.alarm && w.beyond_since_t_s.is_none());
        // A spike of one frame, then back: never shown.
        w.update(Some(3.0), 0.004);
        w.update(Some(1.0), 0.008);
        assert!(!w.alarm && w.beyond_since_t_s.is_none());
        // Beyond from 1 s on: shown once it has held WITNESS_HOLD_S.
        let mut t = 1.0;
        while t < 1.0 + WITNESS_HOLD_S - 0.01 {
            w.update(Some(3.0), t);
            assert!(!w.alarm, "shown too early at {t}");
            t += 1.0 / 240.0;
        }
        w.update(Some(3.0), 1.0 + WITNESS_HOLD_S);
        assert!(w.alarm);
        assert!((w.peak_mm - 3.0).abs() < 1e-12);
        // A frame without both receivers keeps the state; a gap back under clears it.
        w.update(None, 1.5);
        assert!(w.alarm);
        w.update(Some(1.0), 1.6);
        assert!(!w.alarm);
    }
}

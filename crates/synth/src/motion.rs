//! The motions the subject and the experimenter make: smooth waves for drift, sway and
//! free movement, the grasp on its two-second beat, and the stylus held in a cone or on a point.

use super::rng::{Draw, rng_for};
use super::subject::{GraspRange, JointAngles};
use phalanx_core::math::{Point3, Rotation3, UnitQuaternion, Vector3};
use phalanx_core::pose::Pose;
use std::f64::consts::{PI, TAU};

/// `½ − ½ cos(π u)` on `[0, 1]`, clamped: a ramp with zero speed at both ends.
pub(crate) fn ramp(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    0.5 - 0.5 * (PI * u).cos()
}

/// A sum of sinusoids per component: smooth, bounded, with no preferred instant.
#[derive(Debug, Clone)]
pub(crate) struct Wave {
    /// `(amplitude, frequency_hz, phase_rad)` per term, per component.
    terms: [Vec<(f64, f64, f64)>; 3],
}

impl Wave {
    /// A wave whose components each sum the given bands `(amplitude, f_lo_hz, f_hi_hz)`
    /// with random frequencies and phases.
    pub(crate) fn new(rng: &mut impl Draw, bands: &[(f64, f64, f64)]) -> Self {
        let mut component = || {
            bands
                .iter()
                .map(|&(a, lo, hi)| (a, rng.uniform(lo, hi), rng.uniform(0.0, TAU)))
                .collect::<Vec<_>>()
        };
        Self {
            terms: [component(), component(), component()],
        }
    }

    /// The wave's value at `t_s`.
    pub(crate) fn at(&self, t_s: f64) -> Vector3 {
        let eval = |terms: &[(f64, f64, f64)]| {
            terms
                .iter()
                .map(|&(a, f, p)| a * (TAU * f * t_s + p).sin())
                .sum::<f64>()
        };
        Vector3::new(
            eval(&self.terms[0]),
            eval(&self.terms[1]),
            eval(&self.terms[2]),
        )
    }
}

/// A small rigid motion of the hand frame: rotation vector `omega_rad` about the point
/// `centre`, then a translation, everything in `H`.
pub(crate) fn hand_offset(centre: &Point3, omega_rad: &Vector3, shift_mm: &Vector3) -> Pose {
    let r = Rotation3::new(*omega_rad);
    Pose::new(r, centre.coords - r * centre.coords + shift_mm)
}

/// `a` to `b` by `s`: translations linearly, rotations along the geodesic.
pub(crate) fn blend_pose(a: &Pose, b: &Pose, s: f64) -> Pose {
    if s <= 0.0 {
        return *a;
    }
    if s >= 1.0 {
        return *b;
    }
    let qa = UnitQuaternion::from_rotation_matrix(&a.rotation);
    let qb = UnitQuaternion::from_rotation_matrix(&b.rotation);
    // Slerp drifts off unit length by rounding; a rotation must stay a rotation.
    let q = UnitQuaternion::new_normalize(qa.try_slerp(&qb, s, 1e-12).unwrap_or(qb).into_inner());
    Pose::new(
        q.to_rotation_matrix(),
        a.translation + (b.translation - a.translation) * s,
    )
}

/// Per-cycle variation of the grasp: no two grasps are the same.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CycleShape {
    /// MP, PIP, DIP at full grasp, radians.
    pub(crate) peak: JointAngles,
    /// MP, PIP, DIP at the open end that starts this cycle, radians.
    pub(crate) open: JointAngles,
}

/// The grasp of one recording: `cycles` cycles on a two-second beat after `lead_s` of
/// holding open, then holding open again. Each cycle's shape is drawn from its own seeded
/// stream when needed, so an endless grasp (`usize::MAX` cycles) costs no memory.
#[derive(Debug, Clone)]
pub(crate) struct GraspProgram {
    seed: u64,
    range: GraspRange,
    open_deg: [f64; 3],
    cycles: usize,
    /// Holding open before the first cycle.
    lead_s: f64,
}

/// The grasp tempo (thesis 3-2-2: "a tempo of two seconds").
pub(crate) const CYCLE_S: f64 = 2.0;
/// Fractions of a cycle: hold open, flex, hold flexed, extend.
const HOLD_OPEN: f64 = 0.125;
const FLEX: f64 = 0.375;
const HOLD_FLEXED: f64 = 0.125;

impl GraspProgram {
    pub(crate) fn new(
        seed: u64,
        range: &GraspRange,
        cycles: usize,
        hyperextension: bool,
        lead_s: f64,
    ) -> Self {
        let open_deg = if hyperextension {
            range.hyperextension_deg
        } else {
            range.open_deg
        };
        Self {
            seed,
            range: *range,
            open_deg,
            cycles,
            lead_s,
        }
    }

    /// The same grasp after `lead_s` of holding open instead.
    pub(crate) fn with_lead(mut self, lead_s: f64) -> Self {
        self.lead_s = if lead_s.is_finite() {
            lead_s.max(0.0)
        } else {
            0.0
        };
        self
    }

    /// Cycle `k`'s peak, and the open posture that starts it: no two grasps are the same.
    fn shape(&self, k: usize) -> CycleShape {
        let mut rng = rng_for(
            self.seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            0x6772,
        );
        let range = &self.range;
        let mut jitter = |sd: f64| 1.0 + (sd * rng.normal()).clamp(-0.1, 0.1);
        let mp = range.mp_peak_deg * jitter(0.04);
        let pip = range.pip_peak_deg * jitter(0.04);
        let ratio = range.dip_ratio * jitter(0.06);
        let open = self.open_deg.map(|a| a + rng.normal().clamp(-2.0, 2.0));
        CycleShape {
            peak: JointAngles::from_deg(mp, pip, ratio * pip),
            open: JointAngles::from_deg(open[0], open[1], open[2]),
        }
    }

    /// The number of full cycles.
    pub(crate) fn cycles(&self) -> usize {
        self.cycles
    }

    /// The time the last cycle ends, from the program's start.
    pub(crate) fn end_s(&self) -> f64 {
        self.lead_s + self.cycles() as f64 * CYCLE_S
    }

    /// The angles at `tau_s` into the program.
    pub(crate) fn at(&self, tau_s: f64) -> JointAngles {
        let u = (tau_s - self.lead_s) / CYCLE_S;
        if u < 0.0 {
            return self.shape(0).open;
        }
        let k = u.floor();
        if k >= self.cycles() as f64 {
            return self.shape(self.cycles).open;
        }
        // k is a non-negative whole number below the cycle count.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let k_index = k as usize;
        let shape = self.shape(k_index);
        let next_open = self.shape(k_index + 1).open;
        let phase = u - k;
        // The MP leads and the DIP lags a little, so DIP is not a fixed multiple of PIP.
        let profile = |lag: f64| {
            let up = ramp((phase - HOLD_OPEN - lag) / FLEX);
            let down = ramp(
                (phase - HOLD_OPEN - FLEX - HOLD_FLEXED - lag)
                    / (1.0 - HOLD_OPEN - FLEX - HOLD_FLEXED - 0.03),
            );
            (up, down)
        };
        let joint = |open: f64, peak: f64, next: f64, lag: f64| {
            let (up, down) = profile(lag);
            if down > 0.0 {
                peak + (next - peak) * down
            } else {
                open + (peak - open) * up
            }
        };
        JointAngles {
            mp_rad: joint(
                shape.open.mp_rad,
                shape.peak.mp_rad,
                next_open.mp_rad,
                -0.02,
            ),
            pip_rad: joint(
                shape.open.pip_rad,
                shape.peak.pip_rad,
                next_open.pip_rad,
                0.0,
            ),
            dip_rad: joint(
                shape.open.dip_rad,
                shape.peak.dip_rad,
                next_open.dip_rad,
                0.03,
            ),
        }
    }
}

/// The free, surgery-like finger motion of the two-receiver trial: partially flexed,
/// varied, dipping into hyperextension now and then.
#[derive(Debug, Clone)]
pub(crate) struct FreeMotion {
    angles: Wave,
    dip_ratio: f64,
}

impl FreeMotion {
    pub(crate) fn new(rng: &mut impl Draw, dip_ratio: f64) -> Self {
        let angles = Wave::new(rng, &[(1.0, 0.12, 0.3), (0.35, 0.4, 0.8)]);
        Self { angles, dip_ratio }
    }

    pub(crate) fn at(&self, t_s: f64) -> JointAngles {
        let w = self.angles.at(t_s);
        let mp = 30.0 + 20.0 * w.x;
        let pip = 32.0 + 30.0 * w.y;
        let dip = self.dip_ratio * pip + 9.0 * w.z;
        JointAngles::from_deg(mp, pip, dip)
    }
}

/// The stylus pose that puts its tip at `tip_w` with the shaft pointing from the receiver
/// to the tip along `Z` tilted by `tilt_rad` towards the heading `heading_rad`, turned by
/// `spin_rad` about the vertical.
pub(crate) fn stylus_pose(
    tip_in_sensor: &Vector3,
    tip_w: &Point3,
    tilt_rad: f64,
    heading_rad: f64,
    spin_rad: f64,
) -> Pose {
    let down = Vector3::z();
    let shaft = tip_in_sensor.normalize();
    let to_down = Rotation3::rotation_between(&shaft, &down)
        .unwrap_or_else(|| Rotation3::new(shaft.cross(&Vector3::x()).normalize() * PI));
    let spin = Rotation3::new(down * spin_rad);
    let hinge = Vector3::new(-heading_rad.sin(), heading_rad.cos(), 0.0);
    let tilt = Rotation3::new(hinge * tilt_rad);
    let r = tilt * spin * to_down;
    Pose::new(r, tip_w.coords - r * tip_in_sensor)
}

/// The pivot calibration swing (thesis 3-1-1): start upright, then circles at a tilt that
/// breathes between 12° and 40°, with the operator's wrist twisting the shaft.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PivotSwing {
    pub(crate) heading0_rad: f64,
    pub(crate) turn_hz: f64,
    pub(crate) breathe_hz: f64,
    pub(crate) twist_hz: f64,
}

impl PivotSwing {
    pub(crate) fn new(rng: &mut impl Draw) -> Self {
        Self {
            heading0_rad: rng.uniform(0.0, TAU),
            turn_hz: rng.uniform(0.25, 0.4) * rng.sign(),
            breathe_hz: rng.uniform(0.12, 0.2),
            twist_hz: rng.uniform(0.15, 0.3),
        }
    }

    /// `(tilt, heading, spin)` at `tau_s`, radians.
    pub(crate) fn at(&self, tau_s: f64) -> (f64, f64, f64) {
        let start = ramp(tau_s / 1.0);
        let breathe = 0.5 - 0.5 * (TAU * self.breathe_hz * tau_s).cos();
        let tilt = start * (12.0 + 28.0 * breathe).to_radians();
        let heading = self.heading0_rad + TAU * self.turn_hz * tau_s;
        let spin = 25f64.to_radians() * (TAU * self.twist_hz * tau_s).sin();
        (tilt, heading, spin)
    }
}

//! The identifiability bound (docs/IDENTIFIABILITY.md): a receiver that turns on the
//! skin in proportion to the joint's flexion tilts the hinge axis that SCoRE + SARA
//! find, by a derived amount, and the data cannot tell the tilted hinge from the true
//! one. Exact data, no noise, no simulator: the hinge and the turn are built here, so
//! the only error is the turn's.
//!
//! The derivation (in full in docs/IDENTIFIABILITY.md). The child receiver turns by the
//! rotation vector `w · θ/θ_f` (its own frame) as the joint turns by `θ` about `a`; the
//! relative rotation of the two receivers is `R(θ) = Rot(a, θ) · Rot(ŵ, |w| θ/θ_f)`. A
//! hinge would need a direction `a'` with `R(θ) a' = a'` for every `θ`. To first order
//! in the small ratio `k = |w| / θ_f` (rad per rad) and in `θ`, `a' = a + k ŵ⊥` does it
//! (`ŵ⊥` the turn's direction across `a`): the fitted axis tilts by `k |ŵ⊥|` radians,
//! that is `turn / range` (1° over 84° of PIP: 0.68°; over 49° of DIP: 1.17°), and a
//! parent receiver turning too adds its own (with the opposite sign: turns of the two
//! receivers in opposite senses add up), so the PIP, with a skin receiver on both sides,
//! tilts by up to `2 × turn / range` = 1.36°.
//!
//! Over a whole grasp `θ` is not small (up to `θ_f`), and the least-squares hinge is
//! what the fit finds: still first order in `k`, but exact in `θ`, in the plane across
//! `a` (a complex number `z` for each direction, `Rot(a, θ)` the factor `e^{iθ}`) it is
//! the `z_c`, `z_p` minimising `Σ |e^{iθ} (z_c + θ k_c z_c') − θ k_p z_p' − z_p|²` over the
//! grasp's frames, with `z' = −i z_ŵ` each turn's direction turned by 90° (`ŵ × a`),
//! `z_p` the axis error in the parent receiver's frame (the model's axis). For one
//! receiver this is 1.01 × (49°) to 1.03 × (84°) `k` for the child, 1.06 × to 1.16 × for
//! the parent; for two turning in opposite senses
//! 0.83 × `2k` at 84° (the large-angle parts partly cancel); for two turning in the same
//! sense, which cancel at first order in `θ`, still 0.72 × `2k`: the small-angle figure
//! is not a bound over a whole grasp, the least squares is ([`predicted_tilt_deg`]). The
//! orientation misfit the tilted hinge leaves is 0.02-0.12° RMS, and SCoRE's position
//! residual (below) is under the white noise's own: the data cannot tell it from the
//! true hinge.
//!
//! The tolerance: SARA weighs the frames through the positions (each frame's lever about
//! the axis), not uniformly as the least squares above does: ± 5 % of the prediction.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

use nalgebra::Complex;
use phalanx_core::joint::{sara_axis, score};
use phalanx_core::math::{Point3, Rotation3, Vector3};
use phalanx_core::pose::Pose;
use phalanx_testkit::about;

/// The derived tilt ([module docs](self)): the least-squares hinge over the grasp's
/// angles `thetas`, first order in the turns per radian `k_child`, `k_parent` (rotation
/// vectors per radian of flexion, both in the parent receiver's frame), exact in `θ`.
/// Returns the axis error in the parent receiver's frame, degrees.
fn predicted_tilt_deg(a: &Vector3, thetas: &[f64], k_child: &Vector3, k_parent: &Vector3) -> f64 {
    let e1 = a.cross(&Vector3::z()).normalize();
    let e2 = a.cross(&e1);
    let z = |v: &Vector3| Complex::new(v.dot(&e1), v.dot(&e2));
    // `ŵ × a` for each turn, as a complex number across `a`.
    let (vc, vp) = (z(&k_child.cross(a)), z(&k_parent.cross(a)));
    // Least squares for (z_c, z_p) in e^{iθ} z_c − z_p = −θ (e^{iθ} vc − vp): the 2 × 2
    // normal equations.
    let n = thetas.len() as f64;
    let (mut sum_e, mut r1, mut r2) = (
        Complex::new(0.0, 0.0),
        Complex::new(0.0, 0.0),
        Complex::new(0.0, 0.0),
    );
    for &t in thetas {
        let e = Complex::from_polar(1.0, t);
        let b = -(e * vc - vp) * t;
        sum_e += e;
        r1 += e.conj() * b;
        r2 -= b;
    }
    let (a11, a12, a21, a22) = (
        Complex::new(n, 0.0),
        -sum_e.conj(),
        -sum_e,
        Complex::new(n, 0.0),
    );
    let det = a11 * a22 - a12 * a21;
    let z_p = (a11 * r2 - a21 * r1) / det;
    z_p.norm().to_degrees()
}

/// Frames per grasp and grasps: ten two-second grasps at 240 Hz.
const FRAMES: u32 = 4800;
const CYCLES: f64 = 10.0;

/// A receiver's mount on its bone: 12 mm dorsal, turned 20° about an oblique direction.
fn mount(turn: Vector3) -> Pose {
    Pose::new(Rotation3::new(turn), Vector3::new(-4.0, 2.0, 12.0))
}

struct Turned {
    /// The SARA axis's angle from the true axis, degrees.
    error_deg: f64,
    /// The small-angle prediction `|k_vec × a|`, degrees.
    first_order_deg: f64,
    /// The least-squares prediction over the grasp ([`predicted_tilt_deg`]), degrees.
    predicted_deg: f64,
    /// SCoRE's residual RMS, mm.
    residual_mm: f64,
}

/// A hinge about `a` through `c` (parent bone frame), flexing sinusoidally from 0 to
/// `range_deg`; the child receiver turns by `w_child_deg` (its own frame) and the parent
/// receiver by `w_parent_deg` (its own frame), both in proportion to the flexion and
/// reaching their full turn at full flexion.
fn hinge_with_turn(range_deg: f64, w_parent_deg: Vector3, w_child_deg: Vector3) -> Turned {
    let a = Vector3::new(0.05, 1.0, -0.08).normalize();
    let c = Vector3::new(-22.0, 1.0, 3.0);
    let mount_p = mount(Vector3::new(0.2, -0.25, 0.1));
    let mount_c = mount(Vector3::new(-0.1, 0.3, 0.2));
    let range = range_deg.to_radians();
    let w_p = w_parent_deg.map(f64::to_radians);
    let w_c = w_child_deg.map(f64::to_radians);
    let theta_at = |s: f64| range * 0.5 * (1.0 - (std::f64::consts::TAU * CYCLES * s).cos());
    let thetas: Vec<f64> = (0..FRAMES)
        .map(|i| theta_at(f64::from(i) / f64::from(FRAMES)))
        .collect();
    let pairs: Vec<(Pose, Pose)> = (0..FRAMES)
        .map(|i| {
            let s = f64::from(i) / f64::from(FRAMES);
            let theta = theta_at(s);
            let f = theta / range;
            // The hand moves slowly about the room (SCoRE needs the parent to move).
            let hand = Pose::new(
                Rotation3::new(Vector3::new(0.4 * s, -0.3 * s, 0.6 * s)),
                Vector3::new(200.0 * s, 50.0 * s, -30.0 * s),
            );
            let child_bone = hand * about(&Point3::from(c), &a, theta);
            let parent = hand * mount_p * Pose::new(Rotation3::new(w_p * f), Vector3::zeros());
            let child = child_bone * mount_c * Pose::new(Rotation3::new(w_c * f), Vector3::zeros());
            (parent, child)
        })
        .collect();
    let fit = score("pip", &pairs, true).unwrap();
    let axis = sara_axis(&fit).dir_in_parent;
    // The true axis in the parent receiver's frame at the reference (no turn yet).
    let truth = mount_p.rotation.inverse() * a;
    let error_deg = axis.angle(&truth).min(axis.angle(&-truth)).to_degrees();
    // The child's turn per radian, carried into the parent receiver's frame, and the
    // parent's own; at small angles the axis moves by their difference.
    let k_child = mount_p.rotation.inverse() * mount_c.rotation * w_c / range;
    let k_parent = w_p / range;
    let first_order_deg = (k_child - k_parent).cross(&truth).norm().to_degrees();
    Turned {
        error_deg,
        first_order_deg,
        predicted_deg: predicted_tilt_deg(&truth, &thetas, &k_child, &k_parent),
        residual_mm: fit.residual_rms_mm,
    }
}

/// A unit direction across the true axis, in the child receiver's frame (chosen so that
/// the turn tilts the axis as much as it can), and the same direction in the parent's.
fn across() -> (Vector3, Vector3) {
    let a = Vector3::new(0.05, 1.0, -0.08).normalize();
    let e = a.cross(&Vector3::z()).normalize();
    let mount_p = mount(Vector3::new(0.2, -0.25, 0.1));
    let mount_c = mount(Vector3::new(-0.1, 0.3, 0.2));
    (
        mount_c.rotation.inverse() * e,
        mount_p.rotation.inverse() * e,
    )
}

/// The white noise's own 3-D RMS in a SCoRE residual on data/A-E's noise (0.05 mm per
/// axis on each of the two receivers): `√6 × 0.05` mm.
const NOISE_RESIDUAL_MM: f64 = 0.122;

fn check(name: &str, t: &Turned, first_order_deg: f64) {
    println!(
        "{name}: SARA axis {:.3}° from the truth; derived {:.3}° (ratio {:.3}); small-angle {:.3}°; SCoRE residual {:.4} mm",
        t.error_deg,
        t.predicted_deg,
        t.error_deg / t.predicted_deg,
        t.first_order_deg,
        t.residual_mm
    );
    // The small-angle figure (turn / range per receiver, METHODS §16).
    assert!((t.first_order_deg - first_order_deg).abs() < 1e-3, "{name}");
    let ratio = t.error_deg / t.predicted_deg;
    assert!((0.95..=1.05).contains(&ratio), "{name}: ratio {ratio:.3}");
    // The tilted hinge fits the data to below the noise: not identifiable.
    assert!(t.residual_mm < NOISE_RESIDUAL_MM, "{name}");
}

/// DIP: one skin receiver (the middle, its parent) turning 1° over 49° of flexion (the
/// smallest DIP peak of the simulated subjects): the axis tilts by 1° / 49° = 1.17° at
/// small angles, METHODS §16's 1.2°, and 1.24° over the grasp (1.18° had it been the child).
#[test]
fn a_one_degree_turn_over_the_dip_range_tilts_its_axis_by_turn_over_range() {
    let (e_child, e_parent) = across();
    // The DIP's skin receiver is its parent (the distal one is on the nail).
    let t = hinge_with_turn(49.0, e_parent, Vector3::zeros());
    check(
        "DIP, middle (parent) 1° over 49°",
        &t,
        1.0 / 49f64.to_radians(),
    );
    // Had it been the child, as for the PIP's middle receiver.
    let t = hinge_with_turn(49.0, Vector3::zeros(), e_child);
    check("DIP range, child 1° over 49°", &t, 1.0 / 49f64.to_radians());
}

/// PIP: both receivers on skin, each turning 1° over 84° of flexion, in the senses that
/// add at small angles: 2 × 1° / 84° = 1.36°, METHODS §16's 1.4° (over the grasp 1.14°);
/// one alone 0.68° (the child 0.70°, the parent 0.79°); in the same sense, 0 at small angles but 0.98° over the
/// grasp.
#[test]
fn two_receivers_turning_over_the_pip_range_tilt_its_axis_by_twice_turn_over_range() {
    let (e_child, e_parent) = across();
    let both = hinge_with_turn(84.0, -e_parent, e_child);
    check("PIP, both 1° over 84°", &both, 2.0 / 84f64.to_radians());
    let one = hinge_with_turn(84.0, Vector3::zeros(), e_child);
    check("PIP, child 1° over 84°", &one, 1.0 / 84f64.to_radians());
    let parent = hinge_with_turn(84.0, e_parent, Vector3::zeros());
    check("PIP, parent 1° over 84°", &parent, 1.0 / 84f64.to_radians());
    let same = hinge_with_turn(84.0, e_parent, e_child);
    check("PIP, both 1° over 84°, same sense", &same, 0.0);
}

/// A turn about the joint's own axis only rescales the angle: no tilt at all, to
/// rounding (the prediction is 0: `ŵ⊥ = 0`).
#[test]
fn a_turn_about_the_axis_itself_does_not_tilt_it() {
    let a = Vector3::new(0.05, 1.0, -0.08).normalize();
    let mount_c = mount(Vector3::new(-0.1, 0.3, 0.2));
    let t = hinge_with_turn(84.0, Vector3::zeros(), mount_c.rotation.inverse() * a);
    println!("{:.2e}° {:.2e} mm", t.error_deg, t.residual_mm);
    assert!(t.predicted_deg < 1e-9 && t.first_order_deg < 1e-9);
    assert!(t.error_deg < 1e-6, "{}", t.error_deg);
}

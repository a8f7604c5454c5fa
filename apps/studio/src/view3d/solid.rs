//! The scene as solids: each digit's segments as tapered capsules between its
//! joints (radii from its bone lengths), the palm, the receivers as small
//! frames, the stylus, the landmarks, the joint centres and axes on demand,
//! and the floor grid. The same code draws one digit or five: it walks the
//! scene's list of digits.

use super::mesh::Mesh;
use super::{DigitDraw, OrbitCamera, Palm, Scene};
use glam::{DVec3, Vec3};
use phalanx_core::math::{Point3, Vector3};

/// Skin, sRGB.
const SKIN: [f32; 4] = [0.93, 0.79, 0.69, 1.0];
/// The palm: a little darker.
const PALM: [f32; 4] = [0.86, 0.71, 0.61, 1.0];
/// A digit out of tolerance.
const OUTSIDE: [f32; 4] = [0.95, 0.42, 0.30, 1.0];
/// A receiver's case.
const CASE: [f32; 4] = [0.30, 0.31, 0.34, 1.0];
/// The receivers' axes, x y z.
const AXES: [[f32; 4]; 3] = [
    [0.90, 0.30, 0.30, 1.0],
    [0.30, 0.80, 0.30, 1.0],
    [0.35, 0.55, 1.00, 1.0],
];
/// Joint centres.
const JOINT: [f32; 4] = [1.0, 0.50, 0.22, 1.0];
/// Joint axes.
const JOINT_AXIS: [f32; 4] = [0.35, 0.85, 0.95, 1.0];
/// The stylus.
const STYLUS: [f32; 4] = [0.94, 0.78, 0.24, 1.0];
/// Landmarks.
const LANDMARK: [f32; 4] = [0.47, 0.86, 1.0, 1.0];
/// The floor's lines.
const GRID: [f32; 3] = [0.20, 0.20, 0.20];

/// Half-size of a receiver's case, mm (a Liberty micro sensor's order).
const CASE_HALF_MM: [f32; 3] = [4.0, 4.0, 2.0];
/// Length of a receiver's axis rods, mm.
const AXIS_MM: f32 = 12.0;
/// Half-length of a joint axis as drawn, mm.
const JOINT_AXIS_MM: f32 = 16.0;
/// With the joints shown, the segments are thinned to this fraction to show them.
const THIN: f64 = 0.4;
/// The palm's length as a fraction of the digit's (the index metacarpal, 68.1 mm,
/// against its three phalanges, 78.0 mm: Buryanov & Kotiuk 2010).
const PALM_OVER_DIGIT: f64 = 0.87;

fn v(p: &Point3) -> Vec3 {
    // Narrowed to f32 for the GPU: world coordinates in mm are far within its precision.
    #[allow(clippy::cast_possible_truncation)]
    Vec3::new(p.x as f32, p.y as f32, p.z as f32)
}

fn d(x: &Vector3) -> Vec3 {
    #[allow(clippy::cast_possible_truncation)]
    Vec3::new(x.x as f32, x.y as f32, x.z as f32)
}

#[allow(clippy::cast_possible_truncation)]
fn f(x: f64) -> f32 {
    x as f32
}

/// Towards the key light: above the camera and to its left, so that the
/// hand's upper faces are lit and its undersides shaded.
pub fn light(camera: &OrbitCamera) -> DVec3 {
    let to_eye = (camera.eye() - camera.target).normalize_or(DVec3::Z);
    let up = camera.up.normalize_or(DVec3::Z);
    let left = up.cross(to_eye).normalize_or(DVec3::X);
    (to_eye + up * 0.9 + left * 0.5).normalize_or(to_eye)
}

/// The palm as a cushion: its outline (across and along) with the rim rounded
/// through its whole thickness — the Minkowski sum of the outline shrunk by the
/// half-thickness and a ball of that radius, i.e. a slab and four capsules along
/// its edges — so that it reads as a palm, not a box.
fn palm_solid(m: &mut Mesh, p: &Palm, half: [f32; 3]) {
    let r = half[2];
    let (hx, hy) = ((half[0] - r).max(0.0), (half[1] - r).max(0.0));
    let c = v(&p.centre);
    let axes = p.axes.map(|x| d(&x));
    m.cuboid(c, axes, [hx, hy, r], PALM);
    let corner = |sx: f32, sy: f32| c + axes[0] * (hx * sx) + axes[1] * (hy * sy);
    for (a, b) in [
        (corner(-1.0, -1.0), corner(1.0, -1.0)),
        (corner(1.0, -1.0), corner(1.0, 1.0)),
        (corner(1.0, 1.0), corner(-1.0, 1.0)),
        (corner(-1.0, 1.0), corner(-1.0, -1.0)),
    ] {
        m.capsule(a, b, r, r, PALM);
    }
}

/// The palm from the digits' MP joints (a finger's first joint), the thumb's
/// CMC (the thumb's first) and the hand's long axis: oriented across the MPs
/// (or, with one finger, along its MP axis), it holds every finger's MP, the MP
/// row moved back by the digit's length × [`PALM_OVER_DIGIT`] (the
/// metacarpals' bases) and, across and along, the thumb's CMC with its
/// segment's radius about it, so that the thumb's metacarpal starts within the
/// palm's outline. The palm keeps the MPs' thickness: the CMC lies palmar of
/// them, and a slab thick enough to hold it would hide the thumb.
pub fn palm_of(digits: &[(DigitDraw, Option<Vector3>, f64)]) -> Option<Palm> {
    let fingers: Vec<&(DigitDraw, Option<Vector3>, f64)> = digits
        .iter()
        .filter(|(d, _, _)| d.name != "thumb")
        .collect();
    let mps: Vec<Point3> = fingers
        .iter()
        .filter_map(|(d, _, _)| d.joints.first().copied().flatten())
        .collect();
    let (first, last) = (mps.first()?, mps.last()?);
    let (digit, distal, length) = fingers.first()?;
    let distal = (*distal)?;
    let lateral = if mps.len() >= 2 {
        (last - first).try_normalize(1e-6)?
    } else {
        digit.axes.first().copied().flatten()?
    };
    // The long axis, made square to the lateral one.
    let proximal = (-(distal - lateral * distal.dot(&lateral))).try_normalize(1e-6)?;
    let normal = lateral.cross(&proximal);
    let axes = [lateral, proximal, normal];
    let r_mp = digit.radii_mm.first().copied().unwrap_or(10.0);
    let palm_length = length * PALM_OVER_DIGIT;
    let origin = mps.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / mps.len() as f64;
    // Each point with its padding along the three axes: the MPs a little wider
    // than their segment across, none along (the palm ends at the MP row), their
    // segment's thickness through; the CMC its own segment's radius.
    let mut held: Vec<(Point3, [Option<f64>; 3])> = Vec::new();
    for mp in &mps {
        let pad = [Some(r_mp * 1.1), Some(0.0), Some(r_mp * 0.9)];
        let centre = Point3::from(origin + lateral * lateral.dot(&(mp.coords - origin)));
        held.push((centre, pad));
        held.push((centre + proximal * palm_length, pad));
    }
    if let Some((thumb, _, _)) = digits.iter().find(|(d, _, _)| d.name == "thumb")
        && let Some(Some(cmc)) = thumb.joints.first()
    {
        let r = thumb.radii_mm.first().copied().unwrap_or(r_mp);
        held.push((*cmc, [Some(r), Some(r), None]));
    }
    let mut centre = Vector3::zeros();
    let mut half_mm = [0.0; 3];
    for (k, axis) in axes.iter().enumerate() {
        let along = |(p, pad): &(Point3, [Option<f64>; 3])| {
            let x = axis.dot(&(p.coords - origin));
            pad[k].map(|pad| (x - pad, x + pad))
        };
        let (lo, hi) = held
            .iter()
            .filter_map(along)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), (a, b)| {
                (l.min(a), h.max(b))
            });
        centre += axis * f64::midpoint(lo, hi);
        half_mm[k] = (hi - lo) / 2.0;
    }
    Some(Palm {
        centre: Point3::from(origin + centre),
        axes,
        half_mm,
    })
}

/// One digit's segments (and, `joints`, its centres and axes).
fn digit_solids(m: &mut Mesh, digit: &DigitDraw, joints: bool) {
    let colour = if digit.outside { OUTSIDE } else { SKIN };
    let scale = if joints { THIN } else { 1.0 };
    let radius = |k: usize| f(digit.radii_mm.get(k).copied().unwrap_or(6.0) * scale);
    for k in 0..digit.joints.len().saturating_sub(1) {
        if let (Some(a), Some(b)) = (digit.joints[k], digit.joints[k + 1]) {
            m.capsule(v(&a), v(&b), radius(k), radius(k + 1), colour);
        }
    }
    if joints {
        for (k, j) in digit.joints.iter().enumerate() {
            let Some(j) = j else {
                continue;
            };
            let r = f(digit.radii_mm.get(k).copied().unwrap_or(6.0) * 0.3);
            m.sphere(v(j), r, JOINT);
            if let Some(Some(axis)) = digit.axes.get(k) {
                let a = d(axis) * JOINT_AXIS_MM;
                m.capsule(v(j) - a, v(j) + a, 0.9, 0.9, JOINT_AXIS);
            }
        }
    }
}

/// The scene's triangles and the floor's lines.
pub fn scene_mesh(scene: &Scene, camera: &OrbitCamera, joints: bool) -> Mesh {
    let mut m = Mesh::default();
    // The floor: a grid of 20 mm squares, 40 mm below the target.
    let up = camera.up.normalize_or(DVec3::Z);
    let a = up.any_orthonormal_vector();
    let b = up.cross(a);
    let base = camera.target - up * 40.0;
    for k in -10..=10 {
        let o = f64::from(k) * 20.0;
        m.line(
            (base + a * o - b * 200.0).as_vec3(),
            (base + a * o + b * 200.0).as_vec3(),
            GRID,
        );
        m.line(
            (base + b * o - a * 200.0).as_vec3(),
            (base + b * o + a * 200.0).as_vec3(),
            GRID,
        );
    }
    for digit in &scene.digits {
        digit_solids(&mut m, digit, joints);
    }
    if let Some(p) = &scene.palm {
        let scale = if joints { THIN } else { 1.0 };
        palm_solid(
            &mut m,
            p,
            [f(p.half_mm[0]), f(p.half_mm[1]), f(p.half_mm[2] * scale)],
        );
    }
    for (p, axes, _) in &scene.receivers {
        let c = v(p);
        let axes = axes.map(|x| d(&x));
        m.cuboid(c, axes, CASE_HALF_MM, CASE);
        for (axis, colour) in axes.iter().zip(AXES) {
            m.capsule(c, c + *axis * AXIS_MM, 0.7, 0.7, colour);
        }
    }
    if let Some((receiver, tip)) = &scene.stylus {
        match tip {
            Some(tip) => {
                m.capsule(v(receiver), v(tip), 2.2, 0.8, STYLUS);
                m.sphere(v(tip), 1.2, STYLUS);
            }
            None => m.sphere(v(receiver), 3.0, STYLUS),
        }
    }
    for (p, _) in &scene.landmarks {
        m.sphere(v(p), 2.0, LANDMARK);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn finger(outside: bool) -> DigitDraw {
        DigitDraw {
            name: "index".into(),
            labels: ["mp", "pip", "dip", "tip"].map(String::from).to_vec(),
            joints: [0.0, 40.0, 62.0, 78.0]
                .map(|x| Some(Point3::new(300.0 + x, 0.0, 0.0)))
                .to_vec(),
            axes: vec![
                Some(Vector3::y()),
                Some(Vector3::y()),
                Some(Vector3::y()),
                None,
            ],
            radii_mm: vec![9.0, 7.8, 6.6, 5.9],
            outside,
        }
    }

    #[test]
    fn five_digits_draw_five_times_one_and_the_colour_marks_the_one_outside() {
        let camera = OrbitCamera::default();
        let one = scene_mesh(
            &Scene {
                digits: vec![finger(false)],
                ..Scene::default()
            },
            &camera,
            false,
        );
        let five = scene_mesh(
            &Scene {
                digits: vec![
                    finger(false),
                    finger(false),
                    finger(true),
                    finger(false),
                    finger(false),
                ],
                ..Scene::default()
            },
            &camera,
            false,
        );
        assert_eq!(five.vertices.len(), one.vertices.len() * 5);
        assert_eq!(five.lines.len(), one.lines.len(), "one floor");
        let red = five.vertices.iter().filter(|v| v.colour == OUTSIDE).count();
        assert_eq!(red, one.vertices.len());
        // The segments span MP to the tip: from the MP sphere's back to the tip's front.
        let xs = one.vertices.iter().map(|v| v.position.x);
        let (lo, hi) = xs.fold((f32::MAX, f32::MIN), |(l, h), x| (l.min(x), h.max(x)));
        assert!(
            (lo - 291.0).abs() < 1e-3 && (hi - 383.9).abs() < 1e-3,
            "{lo} {hi}"
        );
    }

    #[test]
    fn the_palm_lies_behind_the_mp_along_the_long_axis() {
        let digit = finger(false);
        let palm = palm_of(&[(digit, Some(Vector3::x()), 78.0)]).expect("a palm");
        // Across: the MP axis (y); proximal: −x; 0.87 × 78 mm long.
        assert!((palm.axes[0] - Vector3::y()).norm() < 1e-12);
        assert!((palm.axes[1] + Vector3::x()).norm() < 1e-12);
        assert!((palm.half_mm[1] * 2.0 - 78.0 * PALM_OVER_DIGIT).abs() < 1e-9);
        assert!((palm.centre.x - (300.0 - 78.0 * PALM_OVER_DIGIT / 2.0)).abs() < 1e-9);
    }

    /// The index and the little finger across, the thumb's CMC radial of the
    /// index's MP and back towards the wrist: the palm's outline holds the CMC,
    /// with the thumb's radius about it, so that its metacarpal starts inside.
    #[test]
    fn the_palm_spans_from_the_thumbs_cmc_to_the_fingers_mps() {
        let index = finger(false);
        let mut little = finger(false);
        little.name = "little".into();
        for j in little.joints.iter_mut().flatten() {
            j.y -= 50.0;
        }
        let cmc = Point3::new(300.0 - 55.0, 30.0, -8.0);
        let thumb = DigitDraw {
            name: "thumb".into(),
            joints: vec![Some(cmc), Some(Point3::new(280.0, 40.0, -4.0)), None, None],
            radii_mm: vec![10.0, 9.0, 8.0, 7.0],
            ..finger(false)
        };
        let palm = palm_of(&[
            (thumb, None, 70.0),
            (index, Some(Vector3::x()), 78.0),
            (little, Some(Vector3::x()), 78.0),
        ])
        .expect("a palm");
        // In the palm's axes: across (the index to the little: −y), proximal (−x), normal.
        let local = |p: &Point3| palm.axes.map(|a| a.dot(&(p - palm.centre)));
        let at_cmc = local(&cmc);
        // Across and along (its thickness is the MPs', as without the thumb).
        assert!((palm.half_mm[2] - 9.0 * 0.9).abs() < 1e-9);
        for (k, (x, half)) in at_cmc.iter().zip(palm.half_mm).take(2).enumerate() {
            // The thumb's radius at the CMC about it.
            assert!(
                x.abs() + 10.0 <= half + 1e-9,
                "axis {k}: the CMC at {x:.1} mm, the palm's half {half:.1} mm"
            );
        }
        // The fingers' side as before: the MP row its distal face, the little's
        // MP inside with its radius across.
        let little_mp = local(&Point3::new(300.0, -50.0, 0.0));
        assert!(
            (little_mp[1] + palm.half_mm[1]).abs() < 1e-9,
            "{little_mp:?}"
        );
        assert!((little_mp[0].abs() + 9.0 * 1.1 - palm.half_mm[0]).abs() < 1e-9);
        // Back to the metacarpals' bases: 0.87 × 78 mm behind the MP row at least.
        assert!(palm.half_mm[1] * 2.0 >= 78.0 * PALM_OVER_DIGIT - 1e-9);
    }
}

//! The shaded hand's triangles, built on the CPU each frame from what the
//! scene holds: every digit's segments as tapered capsules between its joints,
//! the palm as a slab from the MP joints and the dorsum, the receivers as small
//! frames, the joint centres and axes on demand. One list of digits draws one
//! finger or five alike.

use glam::Vec3;

/// One vertex: position (world, mm), normal, colour (sRGB, alpha 1 lit, 0 unlit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vertex {
    /// Position, mm.
    pub position: Vec3,
    /// Unit normal.
    pub normal: Vec3,
    /// sRGB colour; alpha 0 draws it unlit (lines, the floor).
    pub colour: [f32; 4],
}

/// Floats per vertex in the GPU's buffer.
pub const VERTEX_FLOATS: usize = 10;

/// Triangles (and the floor's lines, drawn apart).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle list, three indices each.
    pub triangles: Vec<u32>,
    /// Line list (unlit), two vertices each, not indexed.
    pub lines: Vec<Vertex>,
}

/// Around a capsule's axis.
const SIDES: u32 = 18;
/// Latitude rings of each end cap.
const CAP_RINGS: u32 = 5;

/// Two unit vectors perpendicular to `d` and to each other.
fn basis(d: Vec3) -> (Vec3, Vec3) {
    let u = d.any_orthonormal_vector();
    (u, d.cross(u))
}

impl Mesh {
    /// The index the next vertex will take.
    fn next_index(&self) -> u32 {
        // A frame's mesh holds tens of thousands of vertices, far below u32::MAX.
        u32::try_from(self.vertices.len()).unwrap_or(u32::MAX)
    }

    /// Vertices as the GPU's buffer takes them.
    pub fn vertex_bytes(vertices: &[Vertex]) -> Vec<u8> {
        let mut out = Vec::with_capacity(vertices.len() * VERTEX_FLOATS * 4);
        for v in vertices {
            for f in v
                .position
                .to_array()
                .into_iter()
                .chain(v.normal.to_array())
                .chain(v.colour)
            {
                out.extend_from_slice(&f.to_le_bytes());
            }
        }
        out
    }

    /// Indices as the GPU's buffer takes them.
    pub fn index_bytes(&self) -> Vec<u8> {
        self.triangles
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect()
    }

    /// A grid of rings about the axis `a → b`: ring `k` of `rings` at `(centre,
    /// radius, normal tilt along the axis)`; the rings joined into a tube.
    fn rings(&mut self, rings: &[(Vec3, f32, f32)], d: Vec3, colour: [f32; 4]) {
        let (u, v) = basis(d);
        let first = self.next_index();
        for &(centre, radius, tilt) in rings {
            for s in 0..SIDES {
                #[allow(clippy::cast_precision_loss)]
                let phi = std::f32::consts::TAU * s as f32 / SIDES as f32;
                let radial = u * phi.cos() + v * phi.sin();
                let normal = (radial * tilt.cos() + d * tilt.sin()).normalize_or_zero();
                self.vertices.push(Vertex {
                    position: centre + radial * radius,
                    normal,
                    colour,
                });
            }
        }
        let n = u32::try_from(rings.len()).unwrap_or(0);
        for r in 0..n.saturating_sub(1) {
            for s in 0..SIDES {
                let s1 = (s + 1) % SIDES;
                let (a, b) = (first + r * SIDES + s, first + r * SIDES + s1);
                let (c, e) = (a + SIDES, b + SIDES);
                self.triangles.extend_from_slice(&[a, b, e, a, e, c]);
            }
        }
    }

    /// A tapered capsule from `a` (radius `ra`) to `b` (radius `rb`): a cone
    /// between two spheres, each end closed by its sphere's cap.
    pub fn capsule(&mut self, a: Vec3, b: Vec3, ra: f32, rb: f32, colour: [f32; 4]) {
        let axis = b - a;
        let length = axis.length();
        if length < 1e-3 {
            self.sphere(a, ra.max(rb), colour);
            return;
        }
        let d = axis / length;
        // The cone tangent to both spheres leans by `slope` (0 for a cylinder).
        let slope = ((ra - rb) / length).clamp(-0.95, 0.95).asin();
        let mut rings = Vec::new();
        let half = std::f32::consts::FRAC_PI_2;
        // From a's pole round to the tangent circle, along the cone, then b's cap.
        for k in 0..=CAP_RINGS {
            #[allow(clippy::cast_precision_loss)]
            let t = -half + (half + slope) * k as f32 / CAP_RINGS as f32;
            rings.push((a + d * (ra * t.sin()), ra * t.cos(), t));
        }
        for k in 0..=CAP_RINGS {
            #[allow(clippy::cast_precision_loss)]
            let t = slope + (half - slope) * k as f32 / CAP_RINGS as f32;
            rings.push((b + d * (rb * t.sin()), rb * t.cos(), t));
        }
        self.rings(&rings, d, colour);
    }

    /// A sphere.
    pub fn sphere(&mut self, c: Vec3, r: f32, colour: [f32; 4]) {
        let half = std::f32::consts::FRAC_PI_2;
        let rings: Vec<(Vec3, f32, f32)> = (0..=CAP_RINGS * 2)
            .map(|k| {
                #[allow(clippy::cast_precision_loss)]
                let t = -half + std::f32::consts::PI * k as f32 / (CAP_RINGS * 2) as f32;
                (c + Vec3::Z * (r * t.sin()), r * t.cos(), t)
            })
            .collect();
        self.rings(&rings, Vec3::Z, colour);
    }

    /// A box centred on `c` with half-extents along the three unit `axes`, flat
    /// faces.
    pub fn cuboid(&mut self, c: Vec3, axes: [Vec3; 3], half: [f32; 3], colour: [f32; 4]) {
        for k in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let n = axes[k] * sign;
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                let centre = c + n * half[k];
                let (u, v) = (axes[i] * half[i], axes[j] * half[j] * sign);
                let first = self.next_index();
                for corner in [
                    centre - u - v,
                    centre + u - v,
                    centre + u + v,
                    centre - u + v,
                ] {
                    self.vertices.push(Vertex {
                        position: corner,
                        normal: n,
                        colour,
                    });
                }
                self.triangles.extend_from_slice(&[
                    first,
                    first + 1,
                    first + 2,
                    first,
                    first + 2,
                    first + 3,
                ]);
            }
        }
    }

    /// An unlit line.
    pub fn line(&mut self, a: Vec3, b: Vec3, colour: [f32; 3]) {
        let colour = [colour[0], colour[1], colour[2], 0.0];
        for position in [a, b] {
            self.lines.push(Vertex {
                position,
                normal: Vec3::ZERO,
                colour,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capsule_spans_its_ends_and_faces_outwards() {
        let mut m = Mesh::default();
        let (a, b) = (Vec3::new(0.0, 0.0, 0.0), Vec3::new(40.0, 0.0, 0.0));
        m.capsule(a, b, 9.0, 6.0, [1.0; 4]);
        assert_eq!(m.triangles.len() % 3, 0);
        assert!(m.triangles.iter().all(|&i| (i as usize) < m.vertices.len()));
        // Every vertex lies on a sphere of one end or on the cone between: its
        // distance from the axis segment is the radius there, within f32 rounding.
        let (lo, hi) = m.vertices.iter().fold((f32::MAX, f32::MIN), |(lo, hi), v| {
            (lo.min(v.position.x), hi.max(v.position.x))
        });
        assert!(
            (lo + 9.0).abs() < 1e-3 && (hi - 46.0).abs() < 1e-3,
            "{lo} {hi}"
        );
        for v in &m.vertices {
            assert!((v.normal.length() - 1.0).abs() < 1e-4);
            // The normal points away from the axis: the surface faces outwards.
            let on_axis = Vec3::new(v.position.x.clamp(0.0, 40.0), 0.0, 0.0);
            assert!(v.normal.dot(v.position - on_axis) >= -1e-3);
        }
    }

    #[test]
    fn a_cuboid_has_six_faces_of_outward_normals() {
        let mut m = Mesh::default();
        let c = Vec3::new(1.0, 2.0, 3.0);
        m.cuboid(c, [Vec3::X, Vec3::Y, Vec3::Z], [4.0, 2.0, 1.0], [1.0; 4]);
        assert_eq!(m.vertices.len(), 24);
        assert_eq!(m.triangles.len(), 36);
        for v in &m.vertices {
            assert!(v.normal.dot(v.position - c) > 0.0);
        }
        assert_eq!(
            Mesh::vertex_bytes(&m.vertices).len(),
            24 * VERTEX_FLOATS * 4
        );
    }
}

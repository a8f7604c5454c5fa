//! The live 3D view: an orbit camera, the scene (receivers, stylus, landmarks,
//! the digits and the palm), drawn as shaded solids on the GPU inside egui's
//! wgpu renderer ([`gpu`], from the triangles of [`mesh`] and [`solid`]) with
//! egui's painter adding the labels; where no GPU renderer is at hand (a test
//! that draws the panels alone) the painter draws it all as lines and dots.

pub mod gpu;
pub mod mesh;
pub mod solid;

use egui::{Color32, Pos2, Rect, Sense, Stroke, Ui, Vec2};
use glam::{DMat4, DVec3};
use phalanx_core::math::{Point3, Vector3};
use std::sync::Arc;

/// An orbit camera around a target: drag to rotate, scroll to zoom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    /// The point looked at, world frame, mm.
    pub target: DVec3,
    /// Rotation about the world up axis, radians.
    pub yaw_rad: f64,
    /// Elevation above the horizontal plane, radians.
    pub pitch_rad: f64,
    /// Distance from the target, mm.
    pub distance_mm: f64,
    /// The world's up direction (the Liberty's +Z points down, so `-Z` by default).
    pub up: DVec3,
    /// Vertical field of view, radians.
    pub fov_y_rad: f64,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: DVec3::new(300.0, 0.0, 0.0),
            yaw_rad: -0.9,
            pitch_rad: 0.55,
            distance_mm: 300.0,
            up: DVec3::NEG_Z,
            fov_y_rad: 45f64.to_radians(),
        }
    }
}

impl OrbitCamera {
    /// The eye position.
    pub fn eye(&self) -> DVec3 {
        // An orthonormal basis (a, b, up) of the world with `up` vertical.
        let up = self.up.normalize_or(DVec3::Z);
        let a = up.any_orthonormal_vector();
        let b = up.cross(a);
        let horizontal = a * self.yaw_rad.cos() + b * self.yaw_rad.sin();
        self.target
            + (horizontal * self.pitch_rad.cos() + up * self.pitch_rad.sin()) * self.distance_mm
    }

    /// World → clip space for a viewport of `aspect`, with wgpu's depth range
    /// (0 at the near plane, 1 at the far), for the shaded view.
    pub fn view_projection_wgpu(&self, aspect: f64) -> DMat4 {
        let view = glam::dcamera::rh::view::look_at_mat4(self.eye(), self.target, self.up);
        let proj = glam::dcamera::rh::proj::directx::perspective(
            self.fov_y_rad,
            aspect.max(1e-3),
            1.0,
            1.0e5,
        );
        proj * view
    }

    /// World → clip space for a viewport of `aspect` (width / height).
    pub fn view_projection(&self, aspect: f64) -> DMat4 {
        let view = glam::dcamera::rh::view::look_at_mat4(self.eye(), self.target, self.up);
        let proj = glam::dcamera::rh::proj::opengl::perspective(
            self.fov_y_rad,
            aspect.max(1e-3),
            1.0,
            1.0e5,
        );
        proj * view
    }

    /// Moves the camera a `step` (0 to 1) of the way towards framing `points`
    /// (a view of `aspect`): the target at their bounding box's centre, the
    /// distance that fits their bounding sphere with a margin. Nothing to frame
    /// leaves the camera where it is.
    pub fn frame_points(&mut self, points: &[Point3], aspect: f64, step: f64) {
        let Some(first) = points.first() else {
            return;
        };
        let (mut lo, mut hi) = (first.coords, first.coords);
        for p in points {
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        let centre = (lo + hi) / 2.0;
        let radius = ((hi - lo).norm() / 2.0).max(40.0);
        // The narrower of the two fields of view decides.
        let half = (self.fov_y_rad / 2.0).tan() * aspect.clamp(1e-3, 1.0);
        let distance = (radius * 1.25 / half.atan().sin()).clamp(50.0, 5000.0);
        let step = step.clamp(0.0, 1.0);
        let target = DVec3::new(centre.x, centre.y, centre.z);
        self.target += (target - self.target) * step;
        self.distance_mm += (distance - self.distance_mm) * step;
    }

    /// Applies a mouse drag (points) and a scroll (points).
    pub fn orbit(&mut self, drag: Vec2, scroll_y: f32) {
        self.yaw_rad -= f64::from(drag.x) * 0.01;
        self.pitch_rad = (self.pitch_rad + f64::from(drag.y) * 0.01).clamp(-1.5, 1.5);
        self.distance_mm =
            (self.distance_mm * (-f64::from(scroll_y) * 0.002).exp()).clamp(50.0, 5000.0);
    }
}

/// A projection of world points into a screen rectangle.
pub struct Projector {
    m: DMat4,
    rect: Rect,
}

impl Projector {
    /// The projector of a camera into `rect`.
    pub fn new(camera: &OrbitCamera, rect: Rect) -> Self {
        let aspect = f64::from(rect.width()) / f64::from(rect.height().max(1.0));
        Self {
            m: camera.view_projection(aspect),
            rect,
        }
    }

    /// The screen position of a world point, `None` behind the camera.
    pub fn project(&self, p: &Point3) -> Option<Pos2> {
        let clip = self.m * DVec3::new(p.x, p.y, p.z).extend(1.0);
        if clip.w <= 1e-6 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        // Narrowing to f32 for drawing: screen coordinates are far below f32's range.
        #[allow(clippy::cast_possible_truncation)]
        let (x, y) = (ndc.x as f32, ndc.y as f32);
        Some(Pos2::new(
            self.rect.center().x + x * self.rect.width() * 0.5,
            self.rect.center().y - y * self.rect.height() * 0.5,
        ))
    }
}

/// One digit as the view draws it: its joints proximal to distal, the tip last.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DigitDraw {
    /// Its name (`index`, `thumb`).
    pub name: String,
    /// Its joints' labels.
    pub labels: Vec<String>,
    /// Its joint centres (a joint no receiver places is absent).
    pub joints: Vec<Option<Point3>>,
    /// Each joint's axis, world, unit, where known.
    pub axes: Vec<Option<Vector3>>,
    /// The segment radius at each joint, mm.
    pub radii_mm: Vec<f64>,
    /// Out of tolerance (the model's report, or a live alarm): the warning colour.
    pub outside: bool,
}

/// The palm: a slab from the MP joints back along the hand's long axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Palm {
    /// Its centre.
    pub centre: Point3,
    /// Its axes: across the MPs, proximal, and the normal.
    pub axes: [Vector3; 3],
    /// Its half-extents along them, mm.
    pub half_mm: [f64; 3],
}

/// What the view draws.
#[derive(Debug, Clone, Default)]
pub struct Scene {
    /// Receivers: position, axes (x, y, z unit vectors in the world), label.
    pub receivers: Vec<(Point3, [Vector3; 3], String)>,
    /// The stylus: receiver position and tip, when the tip is calibrated.
    pub stylus: Option<(Point3, Option<Point3>)>,
    /// Landmarks captured: world position and label.
    pub landmarks: Vec<(Point3, String)>,
    /// The digits, once a model places their joints (one today; five alike).
    pub digits: Vec<DigitDraw>,
    /// The palm, once the digits and the dorsum place it.
    pub palm: Option<Palm>,
}

/// How the view draws.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ViewOptions {
    /// Shaded solids on the GPU (egui's wgpu renderer holds the pipelines).
    pub solid: bool,
    /// The joint centres and axes, the segments thinned to show them.
    pub joints: bool,
}

/// Labels placed so far in one drawing, so that a new one moves clear of them.
struct Labels<'a> {
    painter: &'a egui::Painter,
    placed: Vec<Rect>,
    font: egui::FontId,
}

impl Labels<'_> {
    /// Draws `text` on a dark plate with its `anchor` corner at `pos`, moved down
    /// (or up) as far as needed to stay clear of the labels drawn before it.
    fn add(&mut self, pos: Pos2, anchor: egui::Align2, text: &str, colour: Color32) {
        let galley = self
            .painter
            .layout_no_wrap(text.to_owned(), self.font.clone(), colour);
        let size = galley.size() + Vec2::new(6.0, 2.0);
        let mut rect = anchor.anchor_size(pos, size);
        let step = size.y + 1.0;
        for k in 0..8 {
            if !self.placed.iter().any(|r| r.intersects(rect)) {
                break;
            }
            // Alternate below and above, further each time.
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            #[allow(clippy::cast_precision_loss)]
            let shift = sign * step * (k / 2 + 1) as f32;
            rect = anchor.anchor_size(pos + Vec2::new(0.0, shift), size);
        }
        self.painter
            .rect_filled(rect, 3.0, Color32::from_black_alpha(170));
        self.painter
            .galley(rect.min + Vec2::new(3.0, 1.0), galley, colour);
        self.placed.push(rect);
    }
}

/// What the user did to the view this frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ViewInput {
    /// Dragged or scrolled: the camera is the user's until reframed.
    pub moved: bool,
    /// Double-clicked: frame the hand again.
    pub reframe: bool,
}

/// Draws the scene with an orbit camera; drag rotates, scroll zooms,
/// double-click asks to frame the hand again.
pub fn finger_view_ui(
    ui: &mut Ui,
    camera: &mut OrbitCamera,
    scene: &Scene,
    options: ViewOptions,
) -> ViewInput {
    let size = ui.available_size();
    let (response, painter) = ui.allocate_painter(size, Sense::click_and_drag());
    let mut moved = false;
    let reframe = response.double_clicked();
    if response.dragged() {
        camera.orbit(response.drag_delta(), 0.0);
        moved = true;
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            camera.orbit(Vec2::ZERO, scroll);
            moved = true;
        }
    }
    let rect = response.rect;
    let proj = Projector::new(camera, rect);
    let font = egui::FontId::proportional(12.0);
    let mut labels = Labels {
        painter: &painter,
        placed: Vec::new(),
        font: font.clone(),
    };
    if options.solid {
        let ppp = ui.ctx().pixels_per_point();
        let aspect = f64::from(rect.width()) / f64::from(rect.height().max(1.0));
        // Physical pixels of the view: far below u32's range.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let size_px = [
            (rect.width() * ppp).round().max(1.0) as u32,
            (rect.height() * ppp).round().max(1.0) as u32,
        ];
        let view = gpu::SolidView {
            mesh: Arc::new(solid::scene_mesh(scene, camera, options.joints)),
            view_proj: camera.view_projection_wgpu(aspect).as_mat4(),
            eye: camera.eye().as_vec3(),
            light: solid::light(camera).as_vec3(),
            background: [BACKGROUND_SRGB; 3],
            size_px,
        };
        painter.add(eframe::egui_wgpu::Callback::new_paint_callback(rect, view));
        solid_labels(&mut labels, &proj, scene);
        hint(&painter, rect, font);
        return ViewInput { moved, reframe };
    }
    painter.rect_filled(rect, 0.0, Color32::from_gray(24));
    let line = |a: &Point3, b: &Point3, stroke: Stroke| {
        if let (Some(pa), Some(pb)) = (proj.project(a), proj.project(b)) {
            painter.line_segment([pa, pb], stroke);
        }
    };

    // A floor grid through the target, 20 mm squares, to give depth.
    let up = camera.up.normalize_or(DVec3::Z);
    let a = up.any_orthonormal_vector();
    let b = up.cross(a);
    let grid = Stroke::new(1.0, Color32::from_gray(48));
    let to_p = |v: DVec3| Point3::new(v.x, v.y, v.z);
    let base = camera.target - up * 40.0;
    for k in -10..=10 {
        let o = f64::from(k) * 20.0;
        line(
            &to_p(base + a * o - b * 200.0),
            &to_p(base + a * o + b * 200.0),
            grid,
        );
        line(
            &to_p(base + b * o - a * 200.0),
            &to_p(base + b * o + a * 200.0),
            grid,
        );
    }

    // The skeleton first: its labels matter most and take their places first.
    for digit in &scene.digits {
        let joints = &digit.joints;
        let bone = Stroke::new(6.0, Color32::from_rgb(235, 225, 210));
        for w in joints.windows(2) {
            if let (Some(a), Some(b)) = (&w[0], &w[1]) {
                line(a, b, bone);
            }
        }
        let on_screen: Vec<Option<Pos2>> = joints
            .iter()
            .map(|j| j.as_ref().and_then(|j| proj.project(j)))
            .collect();
        let seen: Vec<Pos2> = on_screen.iter().flatten().copied().collect();
        #[allow(clippy::cast_precision_loss)]
        let middle =
            seen.iter().fold(Vec2::ZERO, |a, p| a + p.to_vec2()) / seen.len().max(1) as f32;
        for (s, name) in on_screen.iter().zip(&digit.labels) {
            if let Some(s) = s {
                painter.circle_filled(*s, 5.5, Color32::from_rgb(255, 120, 60));
                // Away from the skeleton's middle, so that labels sit outside the finger.
                let out = (*s - middle.to_pos2()).normalized();
                let out = if out.is_finite() {
                    out
                } else {
                    Vec2::new(1.0, 0.0)
                };
                let anchor = egui::Align2([
                    if out.x >= 0.0 {
                        egui::Align::Min
                    } else {
                        egui::Align::Max
                    },
                    if out.y >= 0.0 {
                        egui::Align::Min
                    } else {
                        egui::Align::Max
                    },
                ]);
                labels.add(
                    *s + out * 9.0,
                    anchor,
                    name,
                    Color32::from_rgb(255, 170, 120),
                );
            }
        }
    }
    for (p, axes, label) in &scene.receivers {
        let colours = [
            Color32::from_rgb(230, 80, 80),
            Color32::from_rgb(80, 200, 80),
            Color32::from_rgb(90, 140, 255),
        ];
        for (axis, colour) in axes.iter().zip(colours) {
            line(p, &(p + axis * 12.0), Stroke::new(2.0, colour));
        }
        if let Some(s) = proj.project(p) {
            painter.circle_filled(s, 3.0, Color32::WHITE);
            labels.add(
                s + Vec2::new(6.0, -6.0),
                egui::Align2::LEFT_BOTTOM,
                label,
                Color32::LIGHT_GRAY,
            );
        }
    }
    if let Some((receiver, tip)) = &scene.stylus {
        if let Some(tip) = tip {
            line(
                receiver,
                tip,
                Stroke::new(3.0, Color32::from_rgb(240, 200, 60)),
            );
            if let Some(s) = proj.project(tip) {
                painter.circle_filled(s, 3.5, Color32::from_rgb(255, 230, 120));
            }
        } else if let Some(s) = proj.project(receiver) {
            painter.circle_stroke(s, 6.0, Stroke::new(2.0, Color32::from_rgb(240, 200, 60)));
        }
    }
    for (p, label) in &scene.landmarks {
        if let Some(s) = proj.project(p) {
            painter.circle_stroke(s, 5.0, Stroke::new(2.0, Color32::from_rgb(120, 220, 255)));
            labels.add(
                s + Vec2::new(-6.0, -8.0),
                egui::Align2::RIGHT_BOTTOM,
                label,
                Color32::from_rgb(120, 220, 255),
            );
        }
    }
    hint(&painter, rect, font);
    ViewInput { moved, reframe }
}

/// The view's background, sRGB (24 of 255, as the painter's).
const BACKGROUND_SRGB: f64 = 24.0 / 255.0;

/// The controls, in the view's corner.
fn hint(painter: &egui::Painter, rect: Rect, font: egui::FontId) {
    painter.text(
        rect.left_bottom() + Vec2::new(8.0, -8.0),
        egui::Align2::LEFT_BOTTOM,
        "drag to rotate · scroll to zoom · double-click to frame the hand",
        font,
        Color32::GRAY,
    );
}

/// A label's corner away from `middle`, so that it sits outside the digit.
fn away_from(s: Pos2, middle: Pos2) -> (Vec2, egui::Align2) {
    let out = (s - middle).normalized();
    let out = if out.is_finite() {
        out
    } else {
        Vec2::new(1.0, 0.0)
    };
    let side = |v: f32| {
        if v >= 0.0 {
            egui::Align::Min
        } else {
            egui::Align::Max
        }
    };
    (out, egui::Align2([side(out.x), side(out.y)]))
}

/// The labels over the shaded view: each digit's joints, the receivers, the
/// landmarks (the solids themselves are the GPU's).
fn solid_labels(labels: &mut Labels<'_>, proj: &Projector, scene: &Scene) {
    for digit in &scene.digits {
        let on_screen: Vec<Option<Pos2>> = digit
            .joints
            .iter()
            .map(|j| j.as_ref().and_then(|j| proj.project(j)))
            .collect();
        let seen: Vec<Pos2> = on_screen.iter().flatten().copied().collect();
        #[allow(clippy::cast_precision_loss)]
        let middle = (seen.iter().fold(Vec2::ZERO, |a, p| a + p.to_vec2())
            / seen.len().max(1) as f32)
            .to_pos2();
        let colour = if digit.outside {
            Color32::from_rgb(255, 150, 120)
        } else {
            Color32::from_rgb(255, 190, 140)
        };
        for (s, name) in on_screen.iter().zip(&digit.labels) {
            if let Some(s) = s {
                let (out, anchor) = away_from(*s, middle);
                labels.add(*s + out * 16.0, anchor, name, colour);
            }
        }
    }
    for (p, _, label) in &scene.receivers {
        if let Some(s) = proj.project(p) {
            labels.add(
                s + Vec2::new(8.0, -8.0),
                egui::Align2::LEFT_BOTTOM,
                label,
                Color32::LIGHT_GRAY,
            );
        }
    }
    for (p, label) in &scene.landmarks {
        if let Some(s) = proj.project(p) {
            labels.add(
                s + Vec2::new(-6.0, -8.0),
                egui::Align2::RIGHT_BOTTOM,
                label,
                Color32::from_rgb(120, 220, 255),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_projects_to_the_centre_and_depth_order_holds() {
        let camera = OrbitCamera::default();
        let rect = Rect::from_min_size(Pos2::ZERO, Vec2::new(800.0, 600.0));
        let proj = Projector::new(&camera, rect);
        let t = camera.target;
        let c = proj.project(&Point3::new(t.x, t.y, t.z)).unwrap();
        assert!((c - rect.center()).length() < 1e-3);
        // A point behind the eye is not drawn.
        let behind = camera.eye() + (camera.eye() - camera.target);
        assert!(
            proj.project(&Point3::new(behind.x, behind.y, behind.z))
                .is_none()
        );
    }

    #[test]
    fn orbit_keeps_the_distance_and_zoom_changes_it() {
        let mut camera = OrbitCamera::default();
        let d0 = (camera.eye() - camera.target).length();
        camera.orbit(Vec2::new(40.0, 10.0), 0.0);
        assert!(((camera.eye() - camera.target).length() - d0).abs() < 1e-9);
        camera.orbit(Vec2::ZERO, 100.0);
        assert!(camera.distance_mm < d0);
    }
}

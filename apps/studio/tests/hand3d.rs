//! The shaded hand and each digit's live figures from a hand-built state: the
//! simulated subject A's session walked to its model in this thread, then one
//! grasp frame taken as the session thread takes it, drawn by [`StudioView`]
//! through eframe's wgpu renderer (Mesa's software renderer here), and the
//! distortion witness fed a receiver that slips.

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use phalanx_core::model::{BuildOptions, FingerModel, build_model};
use phalanx_core::sample::{Frame, Segment};
use phalanx_session::protocol::{Gates, Protocol, Step};
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::panels::{StudioView, ViewOutput};
use phalanx_studio::session::{Live, SessionState};
use phalanx_studio::view3d::gpu;
use phalanx_synth::{SimConfig, SimulatedSession, Subject, simulate_session};

fn session(seed: u64) -> SimulatedSession {
    let subject = Subject::preset("A").expect("preset subject A");
    simulate_session(
        &subject,
        &SimConfig {
            seed,
            ..SimConfig::default()
        },
    )
}

/// The protocol at the Trials step with `s`'s model, and the model.
fn at_trials(s: &SimulatedSession) -> (Protocol, FingerModel) {
    let c = &s.capture;
    let mut p = Protocol::new(c.meta.clone(), Gates::default());
    let feed = |p: &mut Protocol, frames: &[Frame]| {
        for f in frames {
            p.push(f);
        }
    };
    feed(&mut p, &c.stylus_pivot[..1]);
    p.accept().expect("setup passes");
    for frames in [&c.stylus_pivot, &c.reference] {
        p.start().expect("starts");
        feed(&mut p, frames);
        p.stop();
        p.accept().expect("the simulated recording passes its gate");
    }
    for rec in &c.landmarks {
        p.capture_landmark(&rec.label).expect("captures");
        feed(&mut p, &rec.frames);
    }
    p.accept().expect("landmarks pass");
    p.start().expect("starts the grasp");
    feed(&mut p, &c.grasp);
    p.stop();
    p.accept().expect("the grasp passes");
    let model = build_model(&p.capture(), &BuildOptions::default()).expect("A's model builds");
    p.set_model(Ok(model.clone()))
        .expect("the model step is current");
    p.accept().expect("the model is accepted");
    assert_eq!(p.current(), Step::Trials);
    (p, model)
}

/// The frame of the grasp where the finger is most flexed (the PIP furthest
/// from the line MP-tip is not needed: the frame of the largest tip travel).
fn flexed_frame(s: &SimulatedSession) -> Frame {
    let g = &s.capture.grasp;
    g[g.len() / 2 + g.len() / 40].clone()
}

#[test]
fn the_shaded_hand_draws_through_the_wgpu_renderer() {
    let s = session(1);
    let (p, model) = at_trials(&s);
    let mut state = SessionState::new(p, "session".into(), Some(s.truth.clone()));
    state.take_model(&model);
    state.take_frame(&flexed_frame(&s));
    let live = Live::of(&state);
    assert_eq!(live.digits.len(), 1, "one digit today");
    assert!(live.digits[0].joints.iter().all(Option::is_some));

    let render_state = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::PREDICTABLE,
    );
    gpu::install(&render_state);
    assert!(gpu::installed(&render_state));
    let device = DeviceChoice::Simulated {
        subject: "A".into(),
        seed: 1,
        speed: 1.0,
    };
    let mut view = StudioView::with_ports(&device, "A", Vec::new());
    view.view3d.solid = true;
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 860.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(
            render_state,
        ))
        .build_ui_state(
            |ui, (view, live, out): &mut (StudioView, Live, ViewOutput)| {
                let this = view.window_ui(ui, live);
                if this != ViewOutput::default() {
                    *out = this;
                }
            },
            (view, live, ViewOutput::default()),
        );
    h.run();
    h.get_by_label("joint centres and axes");
    h.get_by_label("Digits, live");
    let image = h.render().expect("renders");
    // The central view (between the 230-point steps panel and the 430-point step
    // panel) holds skin: pixels where red leads green leads blue, bright — the
    // painter's fallback draws none (its bones are grey-white lines).
    let (w, ht) = image.dimensions();
    let skin = (0..ht)
        .flat_map(|y| (260..w.saturating_sub(460)).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let [r, g, b, _] = image.get_pixel(x, y).0;
            r > 120 && i32::from(r) - i32::from(g) > 12 && i32::from(g) - i32::from(b) > 8
        })
        .count();
    assert!(skin > 4000, "{skin} skin pixels in the 3D view");
    h.snapshot_options(
        "hand_shaded",
        &egui_kittest::SnapshotOptions::new()
            .threshold(2.0)
            .max_failed_pixels(4_000),
    );
}

/// A receiver that slips on the skin shows on the witness of the joints it
/// places (PIP and DIP for the middle receiver), once held for the witness's
/// hold time, and not on a recording of the same subject with other noise.
#[test]
fn the_witness_shows_a_slipped_receiver_and_not_a_clean_recording() {
    let s = session(1);
    let (p, model) = at_trials(&s);
    let mut state = SessionState::new(p, "session".into(), Some(s.truth.clone()));
    state.take_model(&model);
    // The same subject, other noise and motion: its grasp, the model's own
    // range of motion, stays under every floor.
    let other = session(2);
    for f in &other.capture.grasp {
        state.take_frame(f);
        let d = &state.digits[0];
        assert!(
            d.witness.iter().all(|w| !w.alarm),
            "a clean frame {} shown: {:?}",
            f.frame,
            d.witness
        );
    }
    let peak_clean = state.digits[0]
        .witness
        .iter()
        .map(|w| w.peak_mm)
        .fold(0.0, f64::max);
    // The middle receiver slips 6 mm along the finger at the reference posture.
    let middle = model
        .stations
        .station(Segment::Middle)
        .expect("middle station");
    let mut slipped: Vec<Frame> = other.capture.reference.clone();
    for f in &mut slipped {
        if let Some(pose) = f.pose(middle).copied() {
            let along = pose.rotation * phalanx_core::math::Vector3::x() * 6.0;
            let mut moved = pose;
            moved.translation += along;
            f.insert(middle, moved, None);
        }
    }
    let rate = s.capture.meta.rate_hz;
    // A fraction of a second at 240 Hz: a small positive count.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let hold_frames = (phalanx_studio::digits::WITNESS_HOLD_S * rate).ceil() as usize;
    for (k, f) in slipped.iter().enumerate() {
        state.take_frame(f);
        let pip = state.digits[0].witness[1];
        if k + 2 < hold_frames {
            assert!(!pip.alarm, "shown after {k} frames, before the hold time");
        }
    }
    let d = &state.digits[0];
    let shown: Vec<&str> = d
        .witness
        .iter()
        .filter(|w| w.alarm)
        .map(|w| w.floor.joint.name())
        .collect();
    assert_eq!(
        shown,
        ["pip", "dip"],
        "{:?} (clean peak {peak_clean:.2} mm)",
        d.witness
    );
    assert!(d.live_alarm());
}

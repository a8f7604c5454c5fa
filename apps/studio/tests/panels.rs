//! The window drawn from a hand-built state, with no device, session or
//! recorder thread: the protocol is walked through its steps on the simulated
//! subject A's recordings in this thread, then [`StudioView`] draws it and the
//! widgets are found by their labels, as a user would read them.

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use phalanx_core::model::{BuildOptions, build_model};
use phalanx_session::protocol::{Gates, Protocol, Step};
use phalanx_studio::device::DeviceChoice;
use phalanx_studio::panels::{StudioView, ViewOutput};
use phalanx_studio::report::ModelReport;
use phalanx_studio::session::{Command, Live};
use phalanx_synth::{SimConfig, SimulatedSession, Subject, simulate_session};

fn session() -> SimulatedSession {
    let subject = Subject::preset("A").expect("preset subject A");
    simulate_session(&subject, &SimConfig::default())
}

/// The protocol walked through its steps on `s`'s recordings until `until` is
/// current, with `landmarks` of the four captured when it is the landmarks step.
fn protocol_at(s: &SimulatedSession, until: Step, landmarks: usize) -> Protocol {
    let c = &s.capture;
    let mut p = Protocol::new(c.meta.clone(), Gates::default());
    let mut records = Vec::new();
    let mut feed = |p: &mut Protocol, frames: &[phalanx_core::sample::Frame]| {
        for f in frames {
            records.extend(p.push(f));
        }
    };
    // Setup: every station seen in a frame.
    feed(&mut p, &c.stylus_pivot[..1]);
    p.accept().expect("setup passes");
    for (step, frames) in [
        (Step::StylusPivot, &c.stylus_pivot),
        (Step::Reference, &c.reference),
    ] {
        if p.current() == until {
            return p;
        }
        assert_eq!(p.current(), step);
        p.start().expect("starts");
        feed(&mut p, frames);
        p.stop();
        p.accept().expect("the simulated recording passes its gate");
    }
    let count = if until == Step::Landmarks {
        landmarks
    } else {
        4
    };
    for rec in c.landmarks.iter().take(count) {
        p.capture_landmark(&rec.label).expect("captures");
        feed(&mut p, &rec.frames);
    }
    if until == Step::Landmarks {
        return p;
    }
    p.accept().expect("landmarks pass");
    p.start().expect("starts the grasp");
    feed(&mut p, &c.grasp);
    p.stop();
    p.accept().expect("the grasp passes");
    assert_eq!(p.current(), Step::Model);
    p
}

fn harness(live: Live) -> Harness<'static, (StudioView, Live, ViewOutput)> {
    let device = DeviceChoice::Simulated {
        subject: "A".into(),
        seed: 1,
        speed: 1.0,
    };
    // No ports: the machine's own would make the drawing depend on it.
    let view = StudioView::with_ports(&device, "A", Vec::new());
    Harness::builder()
        .with_size(egui::vec2(1400.0, 860.0))
        .build_ui_state(
            |ui, (view, live, out): &mut (StudioView, Live, ViewOutput)| {
                let this = view.window_ui(ui, live);
                if this != ViewOutput::default() {
                    *out = this;
                }
            },
            (view, live, ViewOutput::default()),
        )
}

/// Two landmarks captured: the table shows a row per landmark with a Capture
/// button, the next to capture is named, and a button press comes back as the
/// command for the session thread.
#[test]
fn the_landmarks_step_draws_its_table_from_a_hand_built_state() {
    let s = session();
    let p = protocol_at(&s, Step::Landmarks, 2);
    assert_eq!(p.current(), Step::Landmarks);
    let next = p.next_landmark().expect("two landmarks remain");
    let mut h = harness(Live::new(p, "session".into(), Some(s.truth.clone())));
    h.run();
    // The step's title, in the steps list and as the right panel's heading.
    assert_eq!(h.query_all_by_label("Landmarks").count(), 2);
    for label in ["tip", "dip", "pip", "mp"] {
        h.get_by_label(&format!("Capture {label}"));
    }
    h.get_by_label(&format!("Space captures {next}."));
    // No thread and no live frame: the drawing is the same on every run.
    h.snapshot("landmarks_step");
    h.get_by_label("Capture pip").click();
    h.run();
    assert_eq!(h.state().2.commands, vec![Command::Capture("pip")]);
}

/// The model built from the recordings: the report's tables are drawn with the
/// errors against the simulated truth, and the figure says it is built.
#[test]
fn the_model_report_draws_from_a_hand_built_state() {
    let s = session();
    let mut p = protocol_at(&s, Step::Model, 4);
    let model = build_model(&p.capture(), &BuildOptions::default()).expect("A's model builds");
    let report = ModelReport::new(&model, Some(&s.truth)).expect("a built model has its figures");
    p.set_model(Ok(model)).expect("the model step is current");
    let mut live = Live::new(p, "session".into(), Some(s.truth.clone()));
    live.report = Some(report.clone());
    let mut h = harness(live);
    h.run();
    h.get_by_label("Model report");
    h.get_by_label("model built: its report is below");
    for header in ["segment", "length", "error vs truth", "joint", "axis err"] {
        h.get_by_label(header);
    }
    for joint in ["mp", "pip", "dip"] {
        assert!(
            h.query_all_by_label(joint).next().is_some(),
            "a row for {joint}"
        );
    }
    h.get_by_label(&format!("{:.2} mm", report.lengths_mm[0]));
    h.get_by_label("Build model").click();
    h.run();
    assert_eq!(h.state().2.commands, vec![Command::BuildModel]);
}

/// The setup step with a serial port chosen: the link, the baud rate and the
/// unit's settings grid appear, and Connect asks for that port. With
/// `PHALANX_SCREENSHOTS=1` the window is saved as `docs/studio-setup-liberty.png`.
#[test]
fn the_setup_step_offers_the_unit_settings_for_a_serial_port() {
    let s = session();
    let device = DeviceChoice::Simulated {
        subject: "A".into(),
        seed: 1,
        speed: 1.0,
    };
    let ports = vec![phalanx_liberty::port::PortEntry {
        spec: "/dev/ttyS0".into(),
        description: "serial port".into(),
        usable: true,
    }];
    let view = StudioView::with_ports(&device, "A", ports);
    // One frame with every receiver, as the session thread would have handed it.
    let frame = s.capture.reference[0].clone();
    let mut protocol = Protocol::new(s.capture.meta.clone(), Gates::default());
    protocol.push(&frame);
    let mut live = Live::new(protocol, "session".into(), Some(s.truth.clone()));
    live.frame = Some(frame);
    let mut h = Harness::builder()
        .with_size(egui::vec2(1400.0, 860.0))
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
    assert!(
        h.query_by_label("hemisphere").is_none(),
        "simulated: no unit settings"
    );
    h.get_by_label("device").click();
    h.run();
    h.get_by_label("/dev/ttyS0").click();
    h.run();
    h.get_by_label("RS-232").click();
    h.run();
    for field in [
        "rate",
        "hemisphere",
        "adaptive filters",
        "USB buffering",
        "distortion level",
    ] {
        h.get_by_label(field);
    }
    h.get_by_label("240 Hz");
    if std::env::var_os("PHALANX_SCREENSHOTS").is_some() {
        h.run_steps(3);
        let image = h.render().expect("renders");
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../docs/studio-setup-liberty.png");
        image.save(&path).expect("saves");
    }
    h.get_by_label("Connect").click();
    h.run();
    assert!(matches!(
        &h.state().2.switch,
        Some(DeviceChoice::Port { path, link: phalanx_liberty::driver::Link::Rs232 { .. }, .. })
            if path == "/dev/ttyS0"
    ));
}

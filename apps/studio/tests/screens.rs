//! A snapshot of the main view, and the screenshots in `docs/` (rendered with
//! wgpu; `PHALANX_SCREENSHOTS=1` rewrites them).

use egui_kittest::{Harness, SnapshotOptions};
use phalanx_session::protocol::{Phase, Step};
use phalanx_studio::Studio;

mod support;
use support::{click, current, wait, wait_device};

fn save(h: &mut Harness<'static, Studio>, name: &str) {
    if std::env::var_os("PHALANX_SCREENSHOTS").is_none() {
        return;
    }
    h.run_steps(3);
    let image = h.render().expect("renders");
    // docs/ is filmed from the real window (docs/film.sh); these renders of
    // the same steps go beside the build, to compare.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/screenshots");
    std::fs::create_dir_all(&dir).expect("creates target/screenshots");
    let path = dir.join(name);
    image.save(&path).expect("saves");
}

#[test]
fn main_view_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = support::harness_gpu(dir.path(), "A", 3, 25.0, [1400.0, 860.0]);
    wait_device(&mut h, 1.0);
    // The layout must hold still; the live 3D view and the plots move with the
    // simulated subject's sway, hence the allowance of changed pixels (2 %).
    h.run_steps(3);
    assert!(h.state().view_solid(), "the 3D view is shaded through wgpu");
    h.snapshot_options(
        "main_view",
        &SnapshotOptions::new()
            .threshold(2.0)
            .max_failed_pixels(24_000),
    );
    let mut studio = h.into_state();
    studio.shutdown();
}

/// Walks a session and renders each step into `target/screenshots/` (slow under
/// software rendering): `PHALANX_SCREENSHOTS=1 cargo test -p phalanx-studio --test screens -- --ignored`.
#[test]
#[ignore = "renders screenshots into target/screenshots; run on demand"]
fn screenshots() {
    let dir = tempfile::tempdir().unwrap();
    let mut h = support::harness_gpu(dir.path(), "A", 3, 25.0, [1400.0, 860.0]);
    wait_device(&mut h, 1.0);

    click(&mut h, "Next");
    wait(&mut h, "the next screen", |s| {
        current(s) == Step::StylusPivot
    });
    wait_device(&mut h, 1.0);
    click(&mut h, "Start");
    wait_device(&mut h, 4.0);
    save(&mut h, "studio-pivot.png");
    click(&mut h, "Next");
    wait(&mut h, "the next screen", |s| current(s) == Step::Reference);
    wait_device(&mut h, 1.5);
    wait(&mut h, "the next screen", |s| {
        s.live().protocol.quality().is_some_and(|q| q.passes())
    });
    click(&mut h, "Start");
    wait(&mut h, "the next screen", |s| {
        s.live().protocol.phase() == Phase::Recorded
    });
    click(&mut h, "Next");
    wait(&mut h, "the next screen", |s| current(s) == Step::Landmarks);
    for label in ["tip", "dip", "pip", "mp"] {
        wait_device(&mut h, 1.0);
        click(&mut h, &format!("Capture {label}"));
        wait(&mut h, "the next screen", |s| {
            s.live().protocol.capturing_landmark().is_none()
        });
    }
    click(&mut h, "Next");
    wait(&mut h, "the next screen", |s| current(s) == Step::Grasp);
    wait_device(&mut h, 1.0);
    click(&mut h, "Start");
    wait(&mut h, "the next screen", |s| {
        s.live().protocol.cycles() >= 4
    });
    save(&mut h, "studio-grasp.png");
    wait(&mut h, "the next screen", |s| {
        s.live().protocol.phase() == Phase::Recorded
    });
    click(&mut h, "Next");
    wait(&mut h, "the next screen", |s| current(s) == Step::Model);
    click(&mut h, "Build model");
    wait(&mut h, "the next screen", |s| {
        s.live().protocol.model().is_some()
    });
    save(&mut h, "studio-model.png");
    click(&mut h, "Next");
    wait(&mut h, "the next screen", |s| current(s) == Step::Trials);
    click(&mut h, "Start trial");
    wait_device(&mut h, 3.0);
    save(&mut h, "studio-trial.png");
    click(&mut h, "Stop trial");
    let mut studio = h.into_state();
    studio.shutdown();
}

//! phalanx-studio: the guided capture session and the live 3D finger.

fn main() -> eframe::Result {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("phalanx-studio")
            .with_inner_size([1280.0, 800.0]),
        ..Default::default()
    };
    eframe::run_native(
        "phalanx-studio",
        options,
        Box::new(|_cc| Ok(Box::new(Studio))),
    )
}

/// The application state.
struct Studio;

impl eframe::App for Studio {
    fn update(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        egui::CentralPanel::default().show(ctx, |ui| {
            ui.heading("phalanx-studio");
        });
    }
}

//! What the GUI tests share: a private copy of the sample take and a harness that runs the
//! workstation's frames without a GPU.

use std::path::PathBuf;

use egui_kittest::Harness;
use ringside_app::gui::app::RingsideApp;

/// A private copy of the sample take (each test its own folder: tests run in parallel).
pub fn sample_copy(test: &str) -> PathBuf {
    ringside_tests::sample_copy(&format!("gui-{test}"))
}

/// The workstation in a window of `size` points.
pub fn harness(app: RingsideApp, size: [f32; 2]) -> Harness<'static, RingsideApp> {
    Harness::builder()
        .with_size(size)
        .build_ui_state(|ui, app: &mut RingsideApp| app.frame(ui), app)
}

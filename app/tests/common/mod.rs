//! What the GUI tests share: a private copy of the sample take, a harness that runs the
//! workstation's frames without a GPU, and waiting on its workers.

use std::path::PathBuf;
use std::time::{Duration, Instant};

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

/// Runs frames until `done` holds, as the window would while the user waits on a worker;
/// fails after `limit`, with the status log.
pub fn run_until(
    h: &mut Harness<'_, RingsideApp>,
    limit: Duration,
    mut done: impl FnMut(&Harness<'_, RingsideApp>) -> bool,
) {
    let start = Instant::now();
    while !done(h) {
        assert!(start.elapsed() < limit, "{:?}", h.state().messages);
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(10));
    }
}

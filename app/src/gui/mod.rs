//! The workstation GUI (eframe/egui): open takes, view them in 3D, play, clean, annotate
//! and correct labels, train a model on them, and drive the trained boxer live.
//!
//! Data flow: [`document::Document`] holds one take and is changed only through
//! [`document::Command`]s applied in one place; panels and the timeline return commands.
//! Every thread is a [`jobs::BackgroundJob`]: loading ([`jobs::LoadJob`]), cleanup
//! ([`jobs::CleanupJob`], the latest request winning), training ([`training::TrainJob`],
//! which streams its progress back, one run or a queue), the live controller
//! ([`driving::DriveJob`], at 60 Hz), expert traces ([`experts`]) and evaluations
//! ([`evaluation`]). Menus and keys read one command table ([`commands::UiCommand`]); the
//! playhead is a small pure type ([`playback::Playback`]); files are chosen in
//! [`file_browser`].

pub mod app;
pub mod camera;
pub mod commands;
pub mod document;
pub mod driving;
pub mod error;
pub mod evaluation;
pub mod experts;
pub mod file_browser;
pub mod jobs;
pub mod panels;
pub mod playback;
pub mod plots;
pub mod screenshot;
pub mod tab_output;
pub mod tabs;
pub mod take_rows;
pub mod takes;
pub mod theme;
pub mod timeline;
pub mod training;
pub mod viewport;

use std::path::PathBuf;

/// Opens the workstation window; `screenshot` renders a few frames, writes a PNG and exits;
/// `model` is chosen for the Drive tab, which opens (unless `tab` names another); `window`
/// is the window's size in points (default 1400 x 860).
pub fn run(
    open: Option<PathBuf>,
    screenshot: Option<PathBuf>,
    model: Option<PathBuf>,
    tab: Option<app::Tab>,
    window: Option<[f32; 2]>,
) -> anyhow::Result<std::process::ExitCode> {
    if let Some(m) = &model
        && !m.is_file()
    {
        anyhow::bail!("--model {}: no such file", m.display());
    }
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size(window.unwrap_or([1400.0, 860.0]))
            .with_title("Ringside")
            .with_drag_and_drop(true),
        persist_window: screenshot.is_none(),
        ..Default::default()
    };
    let status = std::sync::Arc::new(std::sync::atomic::AtomicU8::new(0));
    let status_in = status.clone();
    let shot = screenshot.clone();
    eframe::run_native(
        "Ringside",
        options,
        Box::new(move |cc| {
            let persisted = if shot.is_some() {
                app::Persisted::default()
            } else {
                cc.storage
                    .and_then(|s| eframe::get_value(s, eframe::APP_KEY))
                    .unwrap_or_default()
            };
            let mut persisted = persisted;
            if let Some(m) = model {
                persisted.drive.model = Some(m);
                persisted.tab = app::Tab::Drive;
            }
            if let Some(t) = tab {
                persisted.tab = t;
            }
            let mut app = app::RingsideApp::new(persisted, open, Some(&cc.egui_ctx));
            app.screenshot_ok = status_in;
            if let Some(path) = shot {
                app = app.with_screenshot(path);
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the window could not be opened: {e}"))?;
    Ok(
        match (screenshot, status.load(std::sync::atomic::Ordering::SeqCst)) {
            (None, _) => std::process::ExitCode::SUCCESS,
            (Some(path), 1) => {
                println!("wrote {}", path.display());
                std::process::ExitCode::SUCCESS
            }
            (Some(path), _) => {
                eprintln!(
                    "ringside: the screenshot {} is blank or was not written",
                    path.display()
                );
                std::process::ExitCode::from(3)
            }
        },
    )
}

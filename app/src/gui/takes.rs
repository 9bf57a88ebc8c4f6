//! The Takes tab: the open folder's captures, which are labelled, click to open. The folder
//! is read again every few seconds on a worker (a slow disk never holds up the window); the
//! last listing shows meanwhile.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use egui::Ui;

use super::jobs::{BackgroundJob, PanelJob, Polled};
use super::tab_output::{Action, TabOutput};

/// A folder, when it was read, and its captures (with whether each has a take file).
type Listing = (PathBuf, Instant, Vec<(PathBuf, bool)>);

/// How often the folder is read again.
const REFRESH_EVERY: Duration = Duration::from_secs(2);

/// The Takes tab's state: the last listing and the read under way.
#[derive(Default)]
pub struct TakesPanel {
    listing: Option<Listing>,
    scan: Option<BackgroundJob<Listing>>,
    /// The folder the read under way lists (for its failure message).
    scanning: Option<PathBuf>,
}

impl TakesPanel {
    /// Starts reading `folder` when the last listing is of another folder or older than a
    /// few seconds and no read is under way; wakes the window for the next one. A message
    /// when the worker cannot start.
    pub fn refresh(&mut self, folder: &Path, ctx: &egui::Context) -> Option<String> {
        ctx.request_repaint_after(REFRESH_EVERY);
        let stale = self
            .listing
            .as_ref()
            .is_none_or(|(dir, at, _)| dir != folder || at.elapsed() >= REFRESH_EVERY);
        if !stale || self.scan.is_some() {
            return None;
        }
        let wake = ctx.clone();
        let dir = folder.to_owned();
        match BackgroundJob::spawn(
            "ringside-folder",
            move || wake.request_repaint(),
            move |out| out.send((dir.clone(), Instant::now(), list_captures(&dir))),
        ) {
            Ok(job) => {
                self.scan = Some(job);
                self.scanning = Some(folder.to_owned());
                None
            }
            Err(e) => Some(format!("cannot list {}: {e}", folder.display())),
        }
    }

    /// The folder's captures; a click asks to open one (`open` is the take open now).
    pub fn ui(&self, ui: &mut Ui, folder: Option<&Path>, open: Option<&Path>) -> TabOutput {
        let Some(folder) = folder else {
            ui.label("File > Open folder... lists its captures here.");
            return TabOutput::default();
        };
        ui.label(folder.display().to_string());
        let mut action = None;
        let files = self
            .listing
            .as_ref()
            .filter(|(dir, _, _)| dir == folder)
            .map(|(_, _, f)| f.as_slice())
            .unwrap_or_default();
        for (f, labelled) in files {
            let name = format!(
                "{}{}",
                f.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                if *labelled { "  (labelled)" } else { "" }
            );
            if ui
                .selectable_label(open == Some(f.as_path()), name)
                .clicked()
            {
                action = Some(Action::Open(f.clone()));
            }
        }
        TabOutput {
            action,
            ..TabOutput::default()
        }
    }
}

impl PanelJob for TakesPanel {
    fn poll_news(&mut self) -> Option<String> {
        let scan = self.scan.as_ref()?;
        match scan.poll() {
            Polled::Message(listing) => {
                self.listing = Some(listing);
                self.scan = None;
                None
            }
            Polled::Finished => {
                let text = scan.ended_text("listing the folder");
                self.scan = None;
                let folder = self.scanning.take().unwrap_or_default();
                Some(format!("{}: {text}", folder.display()))
            }
            Polled::Empty => None,
        }
    }
}

/// The captures in `dir`, sorted, each with whether it has a take file (an unreadable
/// folder lists nothing).
fn list_captures(dir: &Path) -> Vec<(PathBuf, bool)> {
    let mut files: Vec<(PathBuf, bool)> = std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| ringside_core::CaptureFormat::from_path(p).is_some())
                .map(|p| {
                    let labelled = ringside_core::io::take::take_path(&p).exists();
                    (p, labelled)
                })
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

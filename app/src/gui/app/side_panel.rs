//! The side panel: its tabs (Annotate, Clean, Stats, Takes, Train, Drive), the takes
//! browser and the selected label's inspector.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use egui::Ui;

use super::super::document::Command;
use super::super::driving::drive_ui;
use super::super::experts::experts_ui;
use super::super::file_browser::Browse;
use super::super::jobs::{BackgroundJob, Polled};
use super::super::panels;
use super::super::tab_output::TabOutput;
use super::super::training::training_ui;
use super::{RingsideApp, Tab};

/// The Takes tab's folder, when it was read, and its captures (with whether each has a
/// take file).
pub(super) type TakesListing = (PathBuf, Instant, Vec<(PathBuf, bool)>);

/// How often the Takes tab reads its folder again.
const TAKES_REFRESH_EVERY: Duration = Duration::from_secs(2);

impl RingsideApp {
    /// Draws the side panel of the chosen tab.
    pub(super) fn side_panel(&mut self, ui: &mut Ui) {
        ui.horizontal_wrapped(|ui| {
            for (tab, name) in [
                (Tab::Annotate, "Annotate"),
                (Tab::Clean, "Clean"),
                (Tab::Stats, "Stats"),
                (Tab::Takes, "Takes"),
                (Tab::Train, "Train"),
                (Tab::Drive, "Drive"),
                (Tab::Evaluate, "Evaluate"),
            ] {
                ui.selectable_value(&mut self.persisted.tab, tab, name);
            }
        });
        ui.separator();
        let mut out = TabOutput::default();
        if matches!(self.persisted.tab, Tab::Stats | Tab::Drive | Tab::Evaluate) {
            current_model_ui(ui, self.persisted.drive.model.as_deref(), &mut out.browse);
            ui.separator();
        }
        let asked = self.asked_cleanup().unwrap_or_default();
        let cleaning = self.cleaning();
        let (model, frame) = (self.persisted.drive.model.clone(), self.playback.frame);
        // Both ways, not shrunk to the content: a wide table or plot scrolls sideways
        // instead of widening the panel.
        egui::ScrollArea::both()
            .auto_shrink([false, false])
            .show(ui, |ui| {
                let tab = match (self.persisted.tab, self.doc.as_ref()) {
                    (Tab::Annotate, Some(doc)) => panels::annotation_ui(ui, doc, asked),
                    (Tab::Clean, Some(doc)) => panels::cleanup_ui(ui, doc, frame, asked, cleaning),
                    (Tab::Stats, Some(doc)) => {
                        panels::stats_ui(ui, doc);
                        ui.separator();
                        experts_ui(ui, &self.experts, model.as_ref(), doc)
                    }
                    (Tab::Takes, _) => {
                        self.takes_ui(ui);
                        TabOutput::default()
                    }
                    (Tab::Train, doc) => {
                        training_ui(ui, &mut self.training, &mut self.persisted.train, doc)
                    }
                    (Tab::Drive, doc) => {
                        drive_ui(ui, self.driving.as_ref(), &mut self.persisted.drive, doc)
                    }
                    (Tab::Evaluate, doc) => super::super::evaluation::evaluation_ui(
                        ui,
                        &mut self.evaluation,
                        model.as_ref(),
                        doc,
                    ),
                    (_, None) => {
                        ui.label("No take open.");
                        TabOutput::default()
                    }
                };
                out = std::mem::take(&mut out).and(tab);
                if !matches!(self.persisted.tab, Tab::Train | Tab::Drive | Tab::Evaluate)
                    && let Some(doc) = self.doc.as_ref()
                {
                    ui.separator();
                    ui.heading("Selected label");
                    out =
                        std::mem::take(&mut out).and(panels::inspector_ui(ui, doc, self.selected));
                }
            });
        self.apply_tab_output(out, ui);
    }

    /// Carries out what a tab handed back: its message, its commands (then the end of the
    /// gesture that made them), the worker it starts or stops, the file dialog it asked for.
    fn apply_tab_output(&mut self, out: TabOutput, ui: &Ui) {
        if let Some(m) = out.message {
            self.messages.push(m);
        }
        // A settings change made without a drag (a click, a key, a typed value) or a drag
        // let go ends its gesture: the next change is an undo step of its own.
        let gesture_over = ui.input(|i| i.pointer.any_released())
            || (!out.commands.is_empty() && ui.ctx().dragged_id().is_none());
        for c in out.commands {
            self.command(c);
        }
        if gesture_over {
            self.command(Command::EndGesture);
        }
        if let Some(action) = out.action {
            self.act(action, ui.ctx());
        }
        if let Some(purpose) = out.browse {
            self.browse(purpose);
        }
    }

    /// The Takes tab: the open folder's captures, which are labelled, click to open.
    fn takes_ui(&mut self, ui: &mut Ui) {
        let Some(folder) = self.persisted.folder.clone() else {
            ui.label("File > Open folder... lists its captures here.");
            return;
        };
        ui.label(folder.display().to_string());
        // The folder is read again every few seconds, on a worker (a slow disk never holds
        // up the window); the last listing shows meanwhile.
        if let Some(scan) = self.takes_scan.as_ref() {
            match scan.poll() {
                Polled::Message(listing) => {
                    self.takes_listing = Some(listing);
                    self.takes_scan = None;
                }
                Polled::Finished => {
                    self.messages.push(format!(
                        "{}: {}",
                        folder.display(),
                        scan.ended_text("listing the folder")
                    ));
                    self.takes_scan = None;
                }
                Polled::Empty => {}
            }
        }
        let stale = self
            .takes_listing
            .as_ref()
            .is_none_or(|(dir, at, _)| *dir != folder || at.elapsed() >= TAKES_REFRESH_EVERY);
        if stale && self.takes_scan.is_none() {
            let ctx = ui.ctx().clone();
            let dir = folder.clone();
            match BackgroundJob::spawn(
                "ringside-folder",
                move || ctx.request_repaint(),
                move |out| out.send((dir.clone(), Instant::now(), list_captures(&dir))),
            ) {
                Ok(job) => self.takes_scan = Some(job),
                Err(e) => self
                    .messages
                    .push(format!("cannot list {}: {e}", folder.display())),
            }
        }
        ui.ctx().request_repaint_after(TAKES_REFRESH_EVERY);
        let files = self
            .takes_listing
            .as_ref()
            .map(|(_, _, f)| f.clone())
            .unwrap_or_default();
        for (f, labelled) in files {
            let open = self.doc.as_ref().is_some_and(|d| d.path == f);
            let name = format!(
                "{}{}",
                f.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                if labelled { "  (labelled)" } else { "" }
            );
            if ui.selectable_label(open, name).clicked() {
                self.open(f, Some(ui.ctx()));
            }
        }
    }
}

/// The current model (the one just trained, or the one chosen) that Stats, Drive and
/// Evaluate all use, and the button to choose another.
fn current_model_ui(ui: &mut Ui, model: Option<&std::path::Path>, browse: &mut Option<Browse>) {
    ui.horizontal_wrapped(|ui| {
        ui.strong("Model:");
        match model {
            Some(p) => {
                let name = p.file_name().map_or_else(
                    || p.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                );
                ui.label(name).on_hover_text(format!(
                    "{}\nStats, Drive and Evaluate use this model; a model trained in the Train tab becomes the current one",
                    p.display()
                ));
            }
            None => {
                ui.weak("none: train one in the Train tab, or choose a file");
            }
        }
        if ui.button("Choose model...").clicked() {
            *browse = Some(Browse::DriveModel);
        }
    });
    ui.weak(super::super::plots::PLOT_HINT);
}

/// The captures in `dir`, sorted, each with whether it has a take file (an unreadable
/// folder lists nothing).
fn list_captures(dir: &std::path::Path) -> Vec<(PathBuf, bool)> {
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

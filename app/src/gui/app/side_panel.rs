//! The side panel: its tabs (Annotate, Clean, Stats, Takes, Train, Drive), the takes
//! browser and the selected label's inspector.

use std::path::PathBuf;

use egui::Ui;

use super::super::driving::drive_ui;
use super::super::panels;
use super::super::training::training_ui;
use super::{RingsideApp, Tab};

impl RingsideApp {
    /// Draws the side panel of the chosen tab.
    pub(super) fn side_panel(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            for (tab, name) in [
                (Tab::Annotate, "Annotate"),
                (Tab::Clean, "Clean"),
                (Tab::Stats, "Stats"),
                (Tab::Takes, "Takes"),
                (Tab::Train, "Train"),
                (Tab::Drive, "Drive"),
            ] {
                ui.selectable_value(&mut self.persisted.tab, tab, name);
            }
        });
        ui.separator();
        let mut commands = Vec::new();
        egui::ScrollArea::vertical().show(ui, |ui| {
            match (self.persisted.tab, self.doc.as_ref()) {
                (Tab::Annotate, Some(doc)) => commands = panels::annotation_ui(ui, doc),
                (Tab::Clean, Some(doc)) => {
                    commands = panels::cleanup_ui(ui, doc, self.playback.frame);
                }
                (Tab::Stats, Some(doc)) => panels::stats_ui(ui, doc),
                (Tab::Takes, _) => self.takes_ui(ui),
                (Tab::Train, doc) => {
                    if let Some(m) =
                        training_ui(ui, &mut self.training, &mut self.persisted.train, doc)
                    {
                        self.messages.push(m);
                    }
                }
                (Tab::Drive, doc) => {
                    let trained = match &self.training.outcome {
                        Some(Ok(f)) => Some(&f.path),
                        _ => None,
                    };
                    if let Some(m) = drive_ui(
                        ui,
                        &mut self.driving,
                        &mut self.persisted.drive,
                        doc,
                        trained,
                        self.playback.frame,
                    ) {
                        self.messages.push(m);
                    }
                }
                (_, None) => {
                    ui.label("No take open.");
                }
            }
            if !matches!(self.persisted.tab, Tab::Train | Tab::Drive)
                && let Some(doc) = self.doc.as_ref()
            {
                ui.separator();
                ui.heading("Selected label");
                commands.extend(panels::inspector_ui(ui, doc, self.selected));
            }
        });
        for c in commands {
            self.command(c);
        }
    }

    /// The Takes tab: the open folder's captures, which are labelled, click to open.
    fn takes_ui(&mut self, ui: &mut Ui) {
        let Some(folder) = self.persisted.folder.clone() else {
            ui.label("File > Open folder... lists its captures here.");
            return;
        };
        ui.label(folder.display().to_string());
        let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
            .map(|d| {
                d.flatten()
                    .map(|e| e.path())
                    .filter(|p| ringside_core::CaptureFormat::from_path(p).is_some())
                    .collect()
            })
            .unwrap_or_default();
        files.sort();
        for f in files {
            let open = self.doc.as_ref().is_some_and(|d| d.path == f);
            let labelled = ringside_core::io::take::take_path(&f).exists();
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

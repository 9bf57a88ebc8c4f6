//! The side panel: the tab bar, the current model, the chosen tab (each a
//! [`SideTab`](super::super::tabs::SideTab)) and the selected label's inspector; what they
//! hand back is applied here.

use egui::Ui;

use super::super::document::Command;
use super::super::file_browser::Browse;
use super::super::panels;
use super::super::tab_output::TabOutput;
use super::super::tabs::{
    AnnotateTab, CleanTab, DriveTab, EvaluateTab, SideTab, StatsTab, TabContext, TakesTab, TrainTab,
};
use super::{RingsideApp, Tab};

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
        let model = self.persisted.drive.model.clone();
        let cx = TabContext {
            doc: self.doc.as_ref(),
            model: model.as_ref(),
            playhead: self.playback.frame,
            asked_cleanup: self.asked_cleanup().unwrap_or_default(),
            cleaning: self.cleaning(),
            folder: self.persisted.folder.as_deref(),
        };
        let mut tab: Box<dyn SideTab + '_> = match self.persisted.tab {
            Tab::Annotate => Box::new(AnnotateTab),
            Tab::Clean => Box::new(CleanTab),
            Tab::Stats => Box::new(StatsTab(&self.experts)),
            Tab::Takes => Box::new(TakesTab(&self.takes)),
            Tab::Train => Box::new(TrainTab {
                panel: &mut self.training,
                settings: &mut self.persisted.train,
            }),
            Tab::Drive => Box::new(DriveTab {
                job: self.driving.as_ref(),
                settings: &mut self.persisted.drive,
            }),
            Tab::Evaluate => Box::new(EvaluateTab(&mut self.evaluation)),
        };
        let inspector = !matches!(self.persisted.tab, Tab::Train | Tab::Drive | Tab::Evaluate);
        // Both ways, not shrunk to the content: a wide table or plot scrolls sideways
        // instead of widening the panel.
        egui::ScrollArea::both()
            .auto_shrink([false, false])
            .show(ui, |ui| {
                if tab.needs_take() && cx.doc.is_none() {
                    ui.label("No take open.");
                    return;
                }
                out = std::mem::take(&mut out).and(tab.ui(ui, &cx));
                if inspector && let Some(doc) = cx.doc {
                    ui.separator();
                    ui.heading("Selected label");
                    out =
                        std::mem::take(&mut out).and(panels::inspector_ui(ui, doc, self.selected));
                }
            });
        // The tab borrows the app's panels; it goes before the app applies its output.
        drop(tab);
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

//! The menu bar: File, Edit, Play and View, each entry read from the command table, and
//! what is loading or open.

use egui::Ui;

use super::super::commands::UiCommand;
use super::RingsideApp;

impl RingsideApp {
    /// Draws the menu bar.
    pub(super) fn menu(&mut self, ui: &mut Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                for command in [UiCommand::Open, UiCommand::OpenFolder] {
                    if command.menu_button(ui, true) {
                        ui.close();
                        self.run(command);
                    }
                }
                ui.menu_button("Recent", |ui| {
                    for p in self.persisted.recent.clone() {
                        if ui.button(p.display().to_string()).clicked() {
                            self.open(p, Some(ui.ctx()));
                            ui.close();
                        }
                    }
                });
                if UiCommand::Save.menu_button(ui, self.doc.is_some()) {
                    self.run(UiCommand::Save);
                    ui.close();
                }
                ui.separator();
                if UiCommand::Quit.menu_button(ui, true) {
                    self.run(UiCommand::Quit);
                    ui.close();
                }
            });
            ui.menu_button("Edit", |ui| {
                let (can_undo, can_redo) = self.doc.as_ref().map_or((false, false), |d| {
                    (d.labels.can_undo(), d.labels.can_redo())
                });
                for (command, enabled) in [(UiCommand::Undo, can_undo), (UiCommand::Redo, can_redo)]
                {
                    if command.menu_button(ui, enabled) {
                        self.run(command);
                    }
                }
                let has_label = self.selected.is_some();
                for (command, enabled) in [
                    (UiCommand::AddLabel, self.doc.is_some()),
                    (UiCommand::DeleteLabel, has_label),
                ] {
                    if command.menu_button(ui, enabled) {
                        self.run(command);
                    }
                }
            });
            ui.menu_button("Play", |ui| {
                let open = self.doc.is_some();
                for command in [
                    UiCommand::PlayPause,
                    UiCommand::PreviousFrame,
                    UiCommand::NextFrame,
                    UiCommand::PreviousLabel,
                    UiCommand::NextLabel,
                    UiCommand::FirstFrame,
                    UiCommand::LastFrame,
                ] {
                    if command.menu_button(ui, open) {
                        self.run(command);
                    }
                }
            });
            // The View menu stays open while its boxes are ticked (a click outside closes it).
            let stays_open = egui::containers::menu::MenuConfig::new()
                .close_behavior(egui::PopupCloseBehavior::CloseOnClickOutside);
            egui::containers::menu::MenuButton::new("View")
                .config(stays_open)
                .ui(ui, |ui| {
                    let v = &mut self.persisted.view;
                    ui.checkbox(&mut v.follow, "Follow character");
                    ui.checkbox(&mut v.ghost, "Original as ghost");
                    ui.checkbox(&mut v.show_contacts, "Foot contacts");
                    ui.checkbox(&mut v.show_local_frame, "Character frame");
                    ui.checkbox(&mut v.show_trajectory, "Trajectory window");
                    ui.checkbox(&mut v.timeline_follows, "Timeline follows playhead");
                    ui.add(egui::Slider::new(&mut v.window_frames, 1..=60).text("window w"));
                    ui.add(egui::Slider::new(&mut v.step_frames, 1..=10).text("step fs"));
                    ui.checkbox(&mut self.show_log, "Log window");
                    if UiCommand::ResetCamera.menu_button(ui, true) {
                        self.run(UiCommand::ResetCamera);
                        ui.close();
                    }
                });
            if let Some(job) = &self.loading {
                ui.spinner();
                ui.label(format!("loading {}", job.path.display()));
            }
            if let Some(doc) = &self.doc {
                ui.label(format!(
                    "{}{}",
                    doc.path.display(),
                    if doc.dirty { " (unsaved)" } else { "" }
                ));
            }
        });
    }
}

//! The window's status surfaces: the recovery banner, the message bar and the
//! unsaved-changes dialog on close.

use egui::Ui;

use super::RingsideApp;

impl RingsideApp {
    /// Offers to restore or discard autosaved changes found for the open take.
    pub(super) fn recovery_bar(&mut self, ui: &mut Ui) {
        if let Some(doc) = self.doc.as_mut()
            && let Some(recovery) = doc.recovery.clone()
        {
            let mut restore = false;
            let mut discard = false;
            egui::Panel::top("recovery").show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.label(format!(
                        "Unsaved changes from an earlier session were found ({}).",
                        recovery.display()
                    ));
                    restore = ui.button("Restore").clicked();
                    discard = ui.button("Discard").clicked();
                });
            });
            if restore {
                if let Err(e) = doc.restore_recovery() {
                    self.messages.push(crate::error_text::error_text(&e));
                }
            } else if discard {
                doc.discard_recovery();
            }
        }
    }

    /// The latest error or notice, with a button to dismiss them all.
    pub(super) fn messages_bar(&mut self, ui: &mut Ui) {
        if !self.messages.is_empty() {
            let mut clear = false;
            egui::Panel::bottom("messages").show(ui, |ui| {
                ui.horizontal(|ui| {
                    ui.label(self.messages.last().cloned().unwrap_or_default());
                    clear = ui.small_button("dismiss").clicked();
                });
            });
            if clear {
                self.messages.clear();
            }
        }
    }

    /// Asks what to do with unsaved changes when the window is being closed.
    pub(super) fn confirm_close_modal(&mut self, ui: &mut Ui) {
        egui::Modal::new(egui::Id::unique("confirm_close")).show(ui.ctx(), |ui| {
            ui.label("The take has unsaved changes.");
            ui.horizontal(|ui| {
                if ui.button("Save and quit").clicked() {
                    self.save();
                    self.quit = true;
                }
                if ui.button("Quit without saving").clicked() {
                    self.quit = true;
                }
                if ui.button("Cancel").clicked() {
                    self.confirm_close = false;
                }
            });
        });
        if self.quit {
            self.confirm_close = false;
            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }
}

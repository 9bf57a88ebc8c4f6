//! The window's status surfaces: the recovery banner, the message bar, the log window and
//! the unsaved-changes dialog on close.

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
                    if ui.small_button("log").clicked() {
                        self.show_log = true;
                    }
                });
            });
            if clear {
                self.messages.clear();
                self.messages_logged = 0;
            }
        }
    }

    /// Copies messages not yet in the log into it (the log window then holds both).
    pub(super) fn log_messages(&mut self) {
        for m in self.messages.iter().skip(self.messages_logged) {
            crate::logging::keep(log::Level::Info, "ringside", m.clone());
        }
        self.messages_logged = self.messages.len();
    }

    /// The log window: the recent log records and messages, newest at the bottom.
    pub(super) fn log_window(&mut self, ui: &mut Ui) {
        let mut open = self.show_log;
        egui::Window::new("Log")
            .open(&mut open)
            .default_size([640.0, 300.0])
            .show(ui.ctx(), |ui| {
                let lines = crate::logging::recent();
                ui.horizontal(|ui| {
                    ui.label(format!(
                        "{} records (RUST_LOG picks the levels)",
                        lines.len()
                    ));
                    if ui.button("Copy all").clicked() {
                        let text: Vec<String> = lines.iter().map(line_text).collect();
                        ui.ctx().copy_text(text.join("\n"));
                    }
                });
                ui.separator();
                egui::ScrollArea::vertical()
                    .stick_to_bottom(true)
                    .auto_shrink([false, false])
                    .show(ui, |ui| {
                        for line in &lines {
                            let colour = match line.level {
                                log::Level::Error => super::super::theme::LOG_ERROR,
                                log::Level::Warn => super::super::theme::LOG_WARNING,
                                _ => ui.visuals().text_color(),
                            };
                            ui.colored_label(colour, line_text(line));
                        }
                    });
            });
        self.show_log = open;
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

/// One log line as text: UTC time of day, level, module, message.
fn line_text(line: &crate::logging::LogLine) -> String {
    let secs = line
        .at
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (h, m, s) = ((secs / 3600) % 24, (secs / 60) % 60, secs % 60);
    format!(
        "{h:02}:{m:02}:{s:02} {:<5} {}: {}",
        line.level, line.target, line.text
    )
}

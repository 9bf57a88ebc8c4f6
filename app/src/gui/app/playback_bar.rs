//! The playback bar above the timeline: play/pause, frame steps, speed, frame number and
//! looping the selected label.

use egui::Ui;

use super::super::commands::UiCommand;
use super::super::document::Document;
use super::super::playback::SPEEDS;
use super::RingsideApp;

impl RingsideApp {
    /// Draws the playback bar.
    pub(super) fn playback_bar(&mut self, ui: &mut Ui) {
        let frames = self.doc.as_ref().map_or(0, Document::frame_count);
        let frame_time_s = self
            .doc
            .as_ref()
            .map_or(1.0 / 60.0, |d| d.clip().frame_time_s);
        // Wrapped: in a narrow window the bar takes two rows instead of running off.
        ui.horizontal_wrapped(|ui| {
            let play = if self.playback.playing {
                "Pause"
            } else {
                "Play"
            };
            let ctx = ui.ctx().clone();
            let tip = |c: UiCommand| c.hover_text(&ctx);
            if ui
                .button(play)
                .on_hover_text(tip(UiCommand::PlayPause))
                .clicked()
            {
                self.playback.toggle();
            }
            if ui
                .button("<")
                .on_hover_text(tip(UiCommand::PreviousFrame))
                .clicked()
            {
                self.playback.step(-1, frames);
            }
            if ui
                .button(">")
                .on_hover_text(tip(UiCommand::NextFrame))
                .clicked()
            {
                self.playback.step(1, frames);
            }
            egui::ComboBox::from_label("Speed")
                .selected_text(format!("{}x", self.playback.speed))
                .show_ui(ui, |ui| {
                    for s in SPEEDS {
                        ui.selectable_value(&mut self.playback.speed, s, format!("{s}x"));
                    }
                });
            let mut f = self.playback.frame;
            ui.add(
                egui::DragValue::new(&mut f)
                    .range(0..=frames.saturating_sub(1))
                    .prefix("frame "),
            );
            self.playback.seek(f, frames);
            ui.label(format!("/ {frames}  ({:.2} s)", f as f64 * frame_time_s));
            let looping = self.playback.loop_range.is_some();
            if ui.selectable_label(looping, "Loop selection").clicked() {
                self.playback.loop_range = if looping {
                    None
                } else {
                    self.selected
                        .and_then(|id| self.doc.as_ref()?.labels.get(id).map(|l| (l.start, l.end)))
                };
            }
        });
    }
}

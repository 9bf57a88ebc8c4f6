//! What the user's keys, the command table and the tabs' actions do: menu and shortcut
//! commands, the starts and stops of the workers (training, driving, evaluation, the
//! experts' run), the drive keys (W/A/S/D, J/K), and advancing playback.

use super::super::file_browser::Browse;
use egui::Key;

use super::super::driving::drive_act;
use super::super::evaluation::evaluation_act;
use super::super::experts::experts_act;
use super::super::tab_output::Action;
use super::super::training::training_act;

use super::super::camera::OrbitCamera;
use super::super::commands::UiCommand;
use super::super::document::{Command, Document};
use super::super::timeline::label_to_add;
use super::RingsideApp;

impl RingsideApp {
    /// Starts or stops a worker, as a tab asked, with the open take, the current model
    /// and the playhead: the one place where the workstation's workers start and stop.
    pub(super) fn act(&mut self, action: Action, ctx: &egui::Context) {
        if let Action::Open(path) = action {
            self.open(path, Some(ctx));
            return;
        }
        let doc = self.doc.as_ref();
        let model = self.persisted.drive.model.clone();
        let frame = self.playback.frame;
        let message = match action {
            Action::StartTraining | Action::StartSweep(_) | Action::StopTraining => {
                training_act(action, ctx, &mut self.training, &self.persisted.train, doc)
            }
            Action::StartDriving
            | Action::StopDriving
            | Action::StartRecording
            | Action::StopRecording => drive_act(
                &action,
                ctx,
                &mut self.driving,
                &self.persisted.drive,
                doc,
                frame,
            ),
            Action::StartEvaluation
            | Action::StopEvaluation
            | Action::LoadTargets
            | Action::ClearTargets => evaluation_act(
                &action,
                ctx,
                &mut self.evaluation,
                model.as_ref(),
                doc,
                frame,
            ),
            Action::RunExperts => experts_act(ctx, &mut self.experts, model.as_ref(), doc),
            Action::Open(_) => None,
        };
        if let Some(m) = message {
            self.messages.push(m);
        }
    }

    /// (start, id) of every label, by start.
    fn label_starts(&self) -> Vec<(usize, u64)> {
        let mut v: Vec<(usize, u64)> = self
            .doc
            .as_ref()
            .map(|d| d.labels.labels().iter().map(|l| (l.start, l.id)).collect())
            .unwrap_or_default();
        v.sort_unstable();
        v
    }

    /// W/A/S/D step the driven boxer (as seen from the camera), Q and E turn it left and
    /// right, J and K punch straight ahead.
    fn drive_keys(&mut self, ctx: &egui::Context) {
        let Some(job) = self.driving.as_ref() else {
            return;
        };
        let typing = ctx.egui_wants_keyboard_input();
        let (w, a, s, d, j, k, q, e) = ctx.input(|i| {
            let plain = !i.modifiers.command && !i.modifiers.ctrl;
            (
                i.key_down(Key::W),
                i.key_down(Key::A),
                i.key_down(Key::S),
                i.key_down(Key::D),
                i.key_pressed(Key::J),
                i.key_pressed(Key::K),
                plain && i.key_down(Key::Q),
                plain && i.key_down(Key::E),
            )
        });
        let camera = &self.persisted.camera;
        let eye = camera.eye();
        let forward = glam::Vec3::new(camera.target[0] - eye.x, 0.0, camera.target[2] - eye.z)
            .normalize_or(glam::Vec3::Z);
        let right = forward.cross(glam::Vec3::Y);
        let mut wish = glam::Vec3::ZERO;
        if !typing {
            for (down, dir) in [(w, forward), (s, -forward), (d, right), (a, -right)] {
                if down {
                    wish += dir;
                }
            }
        }
        job.set_velocity(wish.normalize_or_zero() * self.persisted.drive.speed_m_s);
        job.set_turn(if typing { 0 } else { i8::from(q) - i8::from(e) });
        if !typing && (j || k) {
            let view = job.view();
            let settings = &self.persisted.drive;
            let ahead = view.local.point_to_world(glam::Vec3::new(
                0.0,
                settings.target_height_m,
                settings.target_distance_m,
            ));
            for (pressed, hand) in [(j, 0), (k, 1)] {
                if pressed {
                    job.punch(hand, ahead);
                }
            }
        }
        ctx.request_repaint();
    }

    pub(super) fn shortcuts(&mut self, ctx: &egui::Context) {
        self.drive_keys(ctx);
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        while let Some(command) = UiCommand::pressed(ctx) {
            self.run(command);
        }
    }

    /// Carries out a command of the table (from a menu or its shortcut).
    pub fn run(&mut self, command: UiCommand) {
        let frames = self.doc.as_ref().map_or(0, Document::frame_count);
        match command {
            UiCommand::Open => self.browse(Browse::OpenTake),
            UiCommand::OpenFolder => self.browse(Browse::OpenFolder),
            UiCommand::Save => self.save(),
            UiCommand::Undo => self.command(Command::Undo),
            UiCommand::Redo => self.command(Command::Redo),
            UiCommand::PlayPause => self.playback.toggle(),
            UiCommand::PreviousFrame => self.playback.step(-1, frames),
            UiCommand::NextFrame => self.playback.step(1, frames),
            UiCommand::FirstFrame => self.playback.seek(0, frames),
            UiCommand::LastFrame => self.playback.seek(frames, frames),
            UiCommand::PreviousLabel | UiCommand::NextLabel => {
                // Jump to the previous/next label start and select that label.
                let starts = self.label_starts();
                let f = self.playback.frame;
                let target = if command == UiCommand::PreviousLabel {
                    starts.iter().rev().find(|s| s.0 < f).copied()
                } else {
                    starts.iter().find(|s| s.0 > f).copied()
                };
                if let Some((t, id)) = target {
                    self.playback.seek(t, frames);
                    self.selected = Some(id);
                }
            }
            UiCommand::DeleteLabel => {
                if let Some(id) = self.selected {
                    self.command(Command::Edit(ringside_core::annotate::Edit::Delete(id)));
                }
            }
            UiCommand::AddLabel => {
                let track = self
                    .selected
                    .and_then(|id| self.doc.as_ref()?.labels.get(id).map(|l| l.track))
                    .unwrap_or(ringside_core::annotate::Track::LeftPunch);
                let Some(doc) = self.doc.as_ref() else { return };
                match label_to_add(doc, track, self.playback.frame) {
                    Ok(label) => {
                        self.command(Command::Edit(ringside_core::annotate::Edit::Add(label)));
                    }
                    Err(e) => self.messages.push(e.text()),
                }
            }
            UiCommand::ResetCamera => self.persisted.camera = OrbitCamera::default(),
            UiCommand::Quit => {
                // The same path as the window's close button: unsaved changes ask first.
                if self.doc.as_ref().is_some_and(|d| d.dirty) {
                    self.confirm_close = true;
                } else {
                    self.quit = true;
                    if let Some(ctx) = &self.ctx {
                        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                    }
                }
            }
        }
    }

    pub(super) fn advance_playback(&mut self, ctx: &egui::Context) {
        let Some(doc) = self.doc.as_ref() else { return };
        let dt = f64::from(ctx.input(|i| i.stable_dt)).min(0.1);
        if self
            .playback
            .advance(dt, doc.clip().frame_time_s, doc.frame_count())
        {
            ctx.request_repaint();
        }
    }
}

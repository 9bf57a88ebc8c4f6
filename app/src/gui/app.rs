//! The workstation: menus, panels, viewport, timeline, playback, keyboard shortcuts, saving,
//! autosave and recovery, and the window state that persists between runs.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use egui::{Key, Ui};
use serde::{Deserialize, Serialize};

use super::camera::OrbitCamera;
use super::commands::UiCommand;
use super::document::{Command, Document};
use super::driving::{DriveJob, DriveSettings, drive_ui};
use super::jobs::LoadJob;
use super::panels;
use super::playback::{Playback, SPEEDS};
use super::timeline::{TimelinePanel, new_label};
use super::training::{TrainSettings, TrainingPanel, training_ui};
use super::viewport::{ViewOptions, drive_viewport_ui, viewport_ui};

/// Seconds between autosaves while there are unsaved changes.
const AUTOSAVE_EVERY: Duration = Duration::from_secs(5);

/// Window state saved between runs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Persisted {
    /// Recently opened takes, newest first.
    pub recent: Vec<PathBuf>,
    /// The take open at exit.
    pub last_take: Option<PathBuf>,
    /// Camera.
    pub camera: OrbitCamera,
    /// Viewport toggles.
    pub view: ViewOptions,
    /// The side panel's tab.
    pub tab: Tab,
    /// A folder of captures listed in the side panel.
    pub folder: Option<PathBuf>,
    /// The Train tab's settings.
    pub train: TrainSettings,
    /// The Drive tab's settings.
    pub drive: DriveSettings,
}

/// Tabs of the side panel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Tab {
    /// Annotation thresholds.
    #[default]
    Annotate,
    /// Cleanup.
    Clean,
    /// Statistics plots.
    Stats,
    /// Takes of the folder.
    Takes,
    /// Training a model.
    Train,
    /// Driving the trained boxer.
    Drive,
}

/// The app.
pub struct RingsideApp {
    /// Saved state.
    pub persisted: Persisted,
    /// The open take.
    pub doc: Option<Document>,
    /// A take being loaded.
    pub loading: Option<LoadJob>,
    /// The selected label.
    pub selected: Option<u64>,
    /// Errors and notices to show.
    pub messages: Vec<String>,
    /// The Train tab: the run in progress and its curves.
    pub training: TrainingPanel,
    /// The boxer being driven live.
    pub driving: Option<DriveJob>,
    timeline: TimelinePanel,
    playback: Playback,
    last_autosave: Instant,
    confirm_close: bool,
    /// Screenshot mode: where to write the PNG, and frames rendered so far.
    screenshot: Option<(PathBuf, u32)>,
    /// Set when the app should exit (screenshot done, close confirmed).
    pub quit: bool,
    /// Outcome of screenshot mode (true when the image had content).
    pub screenshot_ok: std::sync::Arc<std::sync::atomic::AtomicU8>,
}

impl RingsideApp {
    /// A new app; `open` is loaded in the background (else the last take, else the sample).
    #[must_use]
    pub fn new(persisted: Persisted, open: Option<PathBuf>, ctx: Option<&egui::Context>) -> Self {
        let mut app = Self {
            persisted,
            doc: None,
            loading: None,
            selected: None,
            messages: Vec::new(),
            training: TrainingPanel::default(),
            driving: None,
            timeline: TimelinePanel::default(),
            playback: Playback::default(),
            last_autosave: Instant::now(),
            confirm_close: false,
            screenshot: None,
            quit: false,
            screenshot_ok: std::sync::Arc::default(),
        };
        let target = open
            .or_else(|| app.persisted.last_take.clone().filter(|p| p.exists()))
            .unwrap_or_else(crate::cli::default_take);
        app.open(target, ctx);
        app
    }

    /// Screenshot mode: render a few frames, write `path`, quit.
    #[must_use]
    pub fn with_screenshot(mut self, path: PathBuf) -> Self {
        self.screenshot = Some((path, 0));
        self
    }

    /// Starts loading a take (in the background when a context is given, else at once).
    pub fn open(&mut self, path: PathBuf, ctx: Option<&egui::Context>) {
        if let Some(ctx) = ctx {
            let ctx = ctx.clone();
            match LoadJob::start(path.clone(), move || ctx.request_repaint()) {
                Ok(job) => self.loading = Some(job),
                Err(e) => self
                    .messages
                    .push(format!("{}: cannot start loading: {e}", path.display())),
            }
        } else {
            let result = Document::load(&path).map_err(|e| format!("{e:#}"));
            self.finish_load(path, result);
        }
    }

    fn finish_load(&mut self, path: PathBuf, result: Result<Document, String>) {
        match result {
            Ok(doc) => {
                self.messages.extend(
                    doc.notices
                        .iter()
                        .map(|n| format!("{}: {n}", path.display())),
                );
                self.persisted.recent.retain(|p| p != &path);
                self.persisted.recent.insert(0, path.clone());
                self.persisted.recent.truncate(12);
                self.persisted.last_take = Some(path);
                self.playback.rewind();
                self.selected = None;
                self.timeline.mapping = None;
                self.driving = None;
                self.doc = Some(doc);
            }
            Err(e) => self.messages.push(e),
        }
    }

    /// Applies a command to the open take, reporting errors.
    pub fn command(&mut self, command: Command) {
        let Some(doc) = self.doc.as_mut() else { return };
        match doc.apply(command) {
            Ok(Some(id)) => self.selected = Some(id),
            Ok(None) => {}
            Err(e) => self.messages.push(format!("{e:#}")),
        }
        if let Some(id) = self.selected
            && doc.labels.get(id).is_none()
        {
            self.selected = None;
        }
        let frames = doc.frame_count();
        self.playback.seek(self.playback.frame, frames);
    }

    /// Saves the take file.
    pub fn save(&mut self) {
        if let Some(doc) = self.doc.as_mut() {
            match doc.save() {
                Ok(path) => self.messages.push(format!("saved {}", path.display())),
                Err(e) => self.messages.push(format!("not saved: {e:#}")),
            }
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

    /// W/A/S/D step the driven boxer (as seen from the camera), J and K punch straight ahead.
    fn drive_keys(&mut self, ctx: &egui::Context) {
        let Some(job) = self.driving.as_ref() else {
            return;
        };
        let typing = ctx.egui_wants_keyboard_input();
        let (w, a, s, d, j, k) = ctx.input(|i| {
            (
                i.key_down(Key::W),
                i.key_down(Key::A),
                i.key_down(Key::S),
                i.key_down(Key::D),
                i.key_pressed(Key::J),
                i.key_pressed(Key::K),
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

    fn shortcuts(&mut self, ctx: &egui::Context) {
        self.drive_keys(ctx);
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        while let Some(command) = UiCommand::pressed(ctx) {
            self.run(command, ctx);
        }
    }

    /// Carries out a command of the table (from a menu or its shortcut).
    pub fn run(&mut self, command: UiCommand, ctx: &egui::Context) {
        let frames = self.doc.as_ref().map_or(0, Document::frame_count);
        match command {
            UiCommand::Open => {
                if let Some(path) = rfd::FileDialog::new()
                    .add_filter("captures", &["bvh", "mvnx", "BVH", "MVNX"])
                    .pick_file()
                {
                    self.open(path, Some(ctx));
                }
            }
            UiCommand::OpenFolder => {
                if let Some(path) = rfd::FileDialog::new().pick_folder() {
                    self.persisted.folder = Some(path);
                    self.persisted.tab = Tab::Takes;
                }
            }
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
                let label = new_label(track, self.playback.frame, frames);
                self.command(Command::Edit(ringside_core::annotate::Edit::Add(label)));
            }
            UiCommand::ResetCamera => self.persisted.camera = OrbitCamera::default(),
        }
    }

    fn advance_playback(&mut self, ctx: &egui::Context) {
        let Some(doc) = self.doc.as_ref() else { return };
        let dt = f64::from(ctx.input(|i| i.stable_dt)).min(0.1);
        if self
            .playback
            .advance(dt, doc.clip().frame_time_s, doc.frame_count())
        {
            ctx.request_repaint();
        }
    }

    /// Per-frame work that is not drawing: finished jobs, autosave, playback, shortcuts.
    pub fn logic(&mut self, ctx: &egui::Context) {
        if let Some(job) = self.loading.as_mut()
            && let Some(result) = job.poll()
        {
            let path = job.path.clone();
            self.loading = None;
            self.finish_load(path, result);
        }
        if let Some(doc) = self.doc.as_ref()
            && doc.dirty
            && self.last_autosave.elapsed() >= AUTOSAVE_EVERY
        {
            if let Err(e) = doc.autosave() {
                self.messages.push(format!("autosave failed: {e:#}"));
            }
            self.last_autosave = Instant::now();
        }
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .filter(|p| !p.as_os_str().is_empty())
                .collect()
        });
        if let Some(p) = dropped.into_iter().next() {
            self.open(p, Some(ctx));
        }
        if self.training.poll() {
            match &self.training.outcome {
                Some(Ok(f)) => self.messages.push(format!(
                    "training {}: {} ({} epochs)",
                    if f.stopped { "stopped" } else { "done" },
                    f.path.display(),
                    f.epochs
                )),
                Some(Err(e)) => self.messages.push(format!("training failed: {e}")),
                None => {}
            }
        }
        self.shortcuts(ctx);
        self.advance_playback(ctx);
        if ctx.input(|i| i.viewport().close_requested())
            && self.doc.as_ref().is_some_and(|d| d.dirty)
            && !self.quit
        {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.confirm_close = true;
        }
    }

    fn menu(&mut self, ui: &mut Ui) {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                for command in [UiCommand::Open, UiCommand::OpenFolder] {
                    if command.menu_button(ui, true) {
                        ui.close();
                        self.run(command, ui.ctx());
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
                    self.run(UiCommand::Save, ui.ctx());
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
                        self.run(command, ui.ctx());
                    }
                }
                let has_label = self.selected.is_some();
                for (command, enabled) in [
                    (UiCommand::AddLabel, self.doc.is_some()),
                    (UiCommand::DeleteLabel, has_label),
                ] {
                    if command.menu_button(ui, enabled) {
                        self.run(command, ui.ctx());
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
                        self.run(command, ui.ctx());
                    }
                }
            });
            ui.menu_button("View", |ui| {
                let v = &mut self.persisted.view;
                ui.checkbox(&mut v.follow, "Follow character");
                ui.checkbox(&mut v.ghost, "Original as ghost");
                ui.checkbox(&mut v.show_contacts, "Foot contacts");
                ui.checkbox(&mut v.show_local_frame, "Character frame");
                ui.checkbox(&mut v.show_trajectory, "Trajectory window");
                ui.add(egui::Slider::new(&mut v.window_frames, 1..=60).text("window w"));
                ui.add(egui::Slider::new(&mut v.step_frames, 1..=10).text("step fs"));
                if UiCommand::ResetCamera.menu_button(ui, true) {
                    self.run(UiCommand::ResetCamera, ui.ctx());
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

    fn side_panel(&mut self, ui: &mut Ui) {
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

    fn playback_bar(&mut self, ui: &mut Ui) {
        let frames = self.doc.as_ref().map_or(0, Document::frame_count);
        ui.horizontal(|ui| {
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
            ui.label(format!("/ {frames}  ({:.2} s)", f as f64 / 60.0));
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

    /// One whole frame, logic then drawing (what eframe's two hooks do together; tests and
    /// benchmarks drive the app through this).
    pub fn frame(&mut self, ui: &mut Ui) {
        self.logic(ui.ctx());
        self.draw(ui);
    }

    /// Draws everything (the eframe `ui` hook).
    pub fn draw(&mut self, ui: &mut Ui) {
        egui::Panel::top("menu").show(ui, |ui| self.menu(ui));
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
                    self.messages.push(format!("{e:#}"));
                }
            } else if discard {
                doc.discard_recovery();
            }
        }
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
        egui::Panel::left("side")
            .default_size(330.0)
            .resizable(true)
            .show(ui, |ui| self.side_panel(ui));
        if self.doc.is_some() {
            egui::Panel::bottom("timeline")
                .resizable(false)
                .show(ui, |ui| {
                    self.playback_bar(ui);
                    let Some(doc) = self.doc.as_ref() else { return };
                    let out = self
                        .timeline
                        .ui(ui, doc, self.playback.frame, self.selected);
                    if let Some(f) = out.playhead {
                        self.playback.seek(f, doc.frame_count());
                    }
                    if let Some(sel) = out.select {
                        self.selected = sel;
                    }
                    for c in out.commands {
                        self.command(c);
                    }
                });
        }
        egui::CentralPanel::default().show(ui, |ui| {
            if let Some(job) = self.driving.as_ref() {
                if let Some((hand, target)) = drive_viewport_ui(
                    ui,
                    job,
                    &mut self.persisted.camera,
                    &self.persisted.view,
                    self.persisted.drive.target_height_m,
                ) {
                    job.punch(hand, target);
                }
            } else if let Some(doc) = self.doc.as_ref() {
                viewport_ui(
                    ui,
                    doc,
                    self.playback.frame,
                    &mut self.persisted.camera,
                    &self.persisted.view,
                );
            } else if self.loading.is_some() {
                ui.centered_and_justified(egui::Ui::spinner);
            } else {
                ui.centered_and_justified(|ui| {
                    ui.label("Drop a .bvh or .mvnx here, or File > Open.")
                });
            }
        });
        if self.confirm_close {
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
        self.screenshot_step(ui.ctx());
    }

    fn screenshot_step(&mut self, ctx: &egui::Context) {
        let Some((path, frames)) = self.screenshot.as_mut() else {
            return;
        };
        if self.doc.is_none() && self.loading.is_some() {
            ctx.request_repaint();
            return;
        }
        *frames += 1;
        ctx.request_repaint();
        if *frames == 5 {
            let path = path.clone();
            let ok = self.screenshot_ok.clone();
            let ctx2 = ctx.clone();
            ctx.request_screenshot(move |image| {
                let result = super::screenshot::write_png(&path, &image);
                ok.store(
                    if result.is_ok_and(|distinct| distinct > 16) {
                        1
                    } else {
                        2
                    },
                    std::sync::atomic::Ordering::SeqCst,
                );
                ctx2.request_repaint();
            });
        }
        if *frames > 5 && self.screenshot_ok.load(std::sync::atomic::Ordering::SeqCst) != 0 {
            self.quit = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        if *frames > 600 {
            self.messages.push("screenshot timed out".to_owned());
            self.screenshot_ok
                .store(2, std::sync::atomic::Ordering::SeqCst);
            self.quit = true;
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }
}

impl eframe::App for RingsideApp {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        RingsideApp::logic(self, ctx);
    }

    fn ui(&mut self, ui: &mut Ui, _frame: &mut eframe::Frame) {
        self.draw(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        if self.screenshot.is_none() {
            eframe::set_value(storage, eframe::APP_KEY, &self.persisted);
        }
    }
}

//! The workstation: menus, panels, viewport, timeline, playback, keyboard shortcuts, saving,
//! autosave and recovery, and the window state that persists between runs.
//!
//! Split by concern: [`actions`] (commands, keys, playback), [`menu`], [`side_panel`],
//! [`playback_bar`], [`status`] (banners and the close dialog) and [`screenshot_mode`];
//! this file holds the state, loading, saving and the frame's layout.

mod actions;
mod menu;
mod playback_bar;
mod screenshot_mode;
mod side_panel;
mod status;

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use egui::Ui;
use serde::{Deserialize, Serialize};

use super::camera::OrbitCamera;
use super::document::{Command, Document};
use super::driving::{DriveJob, DriveSettings};
use super::error::GuiError;
use super::file_browser::{Browse, FileBrowser, Outcome};
use super::jobs::{CleanupJob, LoadJob, PanelJob};
use super::playback::Playback;
use super::timeline::TimelinePanel;
use super::training::{TrainSettings, TrainingPanel};
use super::viewport::{ViewOptions, drive_viewport_ui, viewport_ui};

/// Seconds between autosaves while there are unsaved changes.
const AUTOSAVE_EVERY: Duration = Duration::from_secs(5);

/// The side panel's width at first start, points.
const SIDE_PANEL_WIDTH: f32 = 330.0;
/// The narrowest the side panel can be dragged, points.
const SIDE_PANEL_MIN_WIDTH: f32 = 200.0;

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
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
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
    /// The thesis' protocols for a model on the open take.
    Evaluate,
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
    /// How many of `messages` went to the log.
    messages_logged: usize,
    /// The log window is open.
    pub show_log: bool,
    /// The file dialog, while one is open.
    pub browser: Option<FileBrowser>,
    /// Expert activations over the open take.
    pub experts: super::experts::ExpertsPanel,
    /// The Evaluate tab.
    pub evaluation: super::evaluation::EvaluationPanel,
    /// The Train tab: the run in progress and its curves.
    pub training: TrainingPanel,
    /// The boxer being driven live.
    pub driving: Option<DriveJob>,
    /// The timeline's view and drag state.
    pub timeline: TimelinePanel,
    /// The Takes tab's folder listing.
    takes: super::takes::TakesPanel,
    /// Commands waiting, in order, for the cleanup the first one needs.
    pending: VecDeque<Command>,
    /// The open take's cleanup worker.
    cleanup: Option<CleanupJob>,
    /// The context to wake (none in tests that drive the app without a window: commands
    /// then run at once).
    ctx: Option<egui::Context>,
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
            messages_logged: 0,
            show_log: false,
            browser: None,
            experts: super::experts::ExpertsPanel::default(),
            evaluation: super::evaluation::EvaluationPanel::default(),
            training: TrainingPanel::default(),
            driving: None,
            timeline: TimelinePanel::default(),
            takes: super::takes::TakesPanel::default(),
            pending: VecDeque::new(),
            cleanup: None,
            ctx: ctx.cloned(),
            playback: Playback::default(),
            last_autosave: Instant::now(),
            confirm_close: false,
            screenshot: None,
            quit: false,
            screenshot_ok: std::sync::Arc::default(),
        };
        let target = open
            .or_else(|| app.persisted.last_take.clone().filter(|p| p.exists()))
            .unwrap_or_else(crate::default_take);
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
                Ok(job) => {
                    // The load it replaces finishes on its own, unwaited for.
                    if let Some(old) = self.loading.replace(job) {
                        old.abandon();
                    }
                }
                Err(e) => self
                    .messages
                    .push(format!("{}: cannot start loading: {e}", path.display())),
            }
        } else {
            let result = Document::load(&path).map_err(GuiError::of);
            self.finish_load(path, result);
        }
    }

    fn finish_load(&mut self, path: PathBuf, result: Result<Document, GuiError>) {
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
                self.pending.clear();
                self.cleanup = None;
                self.doc = Some(doc);
            }
            Err(e) => self.messages.push(e.text()),
        }
    }

    /// Queues a command for the open take and runs what can run: a command whose cleanup
    /// is not at hand waits (with those after it) while a worker computes it, and a new
    /// cleanup setting replaces one still waiting at the end of the queue (a slider drag
    /// computes only its latest value).
    pub fn command(&mut self, command: Command) {
        if self.doc.is_none() {
            return;
        }
        if let (Some(Command::SetCleanup(_)), Command::SetCleanup(_)) =
            (self.pending.back(), &command)
        {
            self.pending.pop_back();
        }
        self.pending.push_back(command);
        self.run_pending();
    }

    /// Runs queued commands until one needs a cleanup being computed.
    fn run_pending(&mut self) {
        while let Some(front) = self.pending.front() {
            let Some(doc) = self.doc.as_ref() else {
                self.pending.clear();
                return;
            };
            if let (Some(params), Some(ctx)) = (doc.cleanup_needed(front), self.ctx.as_ref()) {
                if self.cleanup.as_ref().is_none_or(|j| !j.alive()) {
                    let ctx = ctx.clone();
                    match CleanupJob::start(doc.capture.clone(), move || ctx.request_repaint()) {
                        Ok(job) => self.cleanup = Some(job),
                        Err(e) => {
                            // No worker: clean here rather than not at all.
                            log::warn!("cannot start the cleanup worker: {e}");
                        }
                    }
                }
                if let Some(job) = self.cleanup.as_mut() {
                    job.ask(params);
                    return;
                }
            }
            if let Some(c) = self.pending.pop_front() {
                self.apply_now(c);
            }
        }
    }

    /// Takes the cleanup worker's answers and runs what was waiting for them.
    fn poll_cleanup(&mut self) {
        let Some(job) = self.cleanup.as_mut() else {
            return;
        };
        let answers = job.poll();
        let alive = job.alive();
        if answers.is_empty() {
            return;
        }
        for (params, result) in answers {
            match result {
                Ok(cleaned) => {
                    if let Some(doc) = self.doc.as_mut() {
                        doc.offer_cleanup(params, cleaned);
                    }
                }
                Err(e) => {
                    self.messages.push(e.text());
                    // The command that needed it cannot run: drop it, keep the rest.
                    let needed = self
                        .doc
                        .as_ref()
                        .zip(self.pending.front())
                        .and_then(|(d, c)| d.cleanup_needed(c));
                    if !alive || needed == Some(params) {
                        self.pending.pop_front();
                    }
                }
            }
        }
        self.run_pending();
    }

    /// The cleanup settings as last asked: a change still being computed, else the take's.
    #[must_use]
    pub fn asked_cleanup(&self) -> Option<ringside_core::cleanup::CleanupParams> {
        self.pending
            .iter()
            .rev()
            .find_map(|c| match c {
                Command::SetCleanup(p) => Some(*p),
                _ => None,
            })
            .or_else(|| self.doc.as_ref().map(|d| d.take.cleanup))
    }

    /// Opens the file dialog for `purpose`, starting where its current choice is.
    pub fn browse(&mut self, purpose: Browse) {
        let start = match purpose {
            Browse::OpenTake => self.doc.as_ref().map(|d| d.path.clone()),
            Browse::OpenFolder => self.persisted.folder.clone(),
            Browse::TrainFolder => self.persisted.train.folder.clone(),
            Browse::SaveModel => self.persisted.train.out.clone().or_else(|| {
                self.doc
                    .as_ref()
                    .map(|d| d.path.with_extension("safetensors"))
            }),
            Browse::DriveModel => self.persisted.drive.model.clone(),
            Browse::SaveCsv => self
                .doc
                .as_ref()
                .map(|d| d.path.with_extension("gating.csv")),
        }
        .or_else(|| self.doc.as_ref().map(|d| d.path.clone()));
        self.browser = Some(FileBrowser::new(purpose, start.as_deref()));
    }

    /// Acts on a path chosen in the file dialog.
    fn chosen(&mut self, purpose: Browse, path: PathBuf, ctx: &egui::Context) {
        match purpose {
            Browse::OpenTake => self.open(path, Some(ctx)),
            Browse::OpenFolder => {
                self.persisted.folder = Some(path);
                self.persisted.tab = Tab::Takes;
            }
            Browse::TrainFolder => self.persisted.train.folder = Some(path),
            Browse::SaveModel => self.persisted.train.out = Some(path),
            Browse::DriveModel => self.persisted.drive.model = Some(path),
            Browse::SaveCsv => {
                let Some(r) = self.experts.result.as_ref() else {
                    return;
                };
                let csv = ringside_trainer::gating::trace_csv(&r.trace);
                self.messages.push(
                    match ringside_core::io::atomic::write_atomic(&path, csv.as_bytes()) {
                        Ok(()) => format!("wrote {}", path.display()),
                        Err(e) => format!("{}: not written: {e}", path.display()),
                    },
                );
            }
        }
    }

    /// The playhead: a frame of the shown clip.
    #[must_use]
    pub fn playhead(&self) -> usize {
        self.playback.frame
    }

    /// True while a command waits for its cleanup.
    #[must_use]
    pub fn cleaning(&self) -> bool {
        !self.pending.is_empty()
    }

    /// Applies a command to the open take now, reporting errors.
    fn apply_now(&mut self, command: Command) {
        let Some(doc) = self.doc.as_mut() else { return };
        // The playhead stays on the same moment of the motion when a trim moves the window.
        let source_frame = self.playback.frame + doc.take.label_offset();
        match doc.apply(command) {
            Ok(Some(id)) => self.selected = Some(id),
            Ok(None) => {}
            Err(e) => self.messages.push(crate::error_text::error_text(&e)),
        }
        if let Some(id) = self.selected
            && doc.labels.get(id).is_none()
        {
            self.selected = None;
        }
        let frames = doc.frame_count();
        let frame = source_frame.saturating_sub(doc.take.label_offset());
        self.playback.seek(frame, frames);
    }

    /// Saves the take file.
    pub fn save(&mut self) {
        if let Some(doc) = self.doc.as_mut() {
            match doc.save() {
                Ok(path) => self.messages.push(format!("saved {}", path.display())),
                Err(e) => self
                    .messages
                    .push(format!("not saved: {}", crate::error_text::error_text(&e))),
            }
        }
    }

    /// Per-frame work that is not drawing: finished jobs, autosave, playback, shortcuts.
    pub fn logic(&mut self, ctx: &egui::Context) {
        self.poll_cleanup();
        if self.persisted.tab == Tab::Takes
            && let Some(folder) = self.persisted.folder.as_deref()
            && let Some(m) = self.takes.refresh(folder, ctx)
        {
            self.messages.push(m);
        }
        let panels: [&mut dyn PanelJob; 4] = [
            &mut self.experts,
            &mut self.evaluation,
            &mut self.training,
            &mut self.takes,
        ];
        for panel in panels {
            if let Some(m) = panel.poll_news() {
                self.messages.push(m);
            }
        }
        // The model just trained is the one Stats, Drive and Evaluate use.
        if let Some(path) = self.training.new_model.take() {
            self.persisted.drive.model = Some(path);
        }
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
                self.messages.push(format!(
                    "autosave failed: {}",
                    crate::error_text::error_text(&e)
                ));
            }
            self.last_autosave = Instant::now();
        }
        if self.doc.as_ref().is_some_and(|d| d.dirty) {
            // Wake up for the next autosave even when no input arrives, so the recovery
            // file is never more than a few seconds behind.
            ctx.request_repaint_after(AUTOSAVE_EVERY.saturating_sub(self.last_autosave.elapsed()));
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

    /// One whole frame, logic then drawing (what eframe's two hooks do together; tests and
    /// benchmarks drive the app through this).
    pub fn frame(&mut self, ui: &mut Ui) {
        self.logic(ui.ctx());
        self.draw(ui);
    }

    /// Draws everything (the eframe `ui` hook).
    pub fn draw(&mut self, ui: &mut Ui) {
        egui::Panel::top("menu").show(ui, |ui| self.menu(ui));
        self.recovery_bar(ui);
        if !self.messages.is_empty() {
            self.messages_bar(ui);
        }
        // The side panel keeps the width it is given (its content scrolls sideways rather
        // than widening it) and leaves the viewport at least half the window.
        let window_width = ui.ctx().content_rect().width();
        egui::Panel::left("side")
            .default_size(SIDE_PANEL_WIDTH.min(window_width * 0.45))
            .size_range(SIDE_PANEL_MIN_WIDTH..=(window_width * 0.5).max(SIDE_PANEL_MIN_WIDTH))
            .resizable(true)
            .show(ui, |ui| self.side_panel(ui));
        if self.doc.is_some() {
            egui::Panel::bottom("timeline")
                .resizable(false)
                .show(ui, |ui| {
                    self.playback_bar(ui);
                    let Some(doc) = self.doc.as_ref() else { return };
                    let experts = self.experts.trace_for(doc).map(|r| &r.trace);
                    let out = self.timeline.ui(
                        ui,
                        doc,
                        self.playback.frame,
                        self.selected,
                        self.persisted.view.timeline_follows,
                        experts,
                    );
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
        if let Some(b) = self.browser.as_mut() {
            match b.show(ui.ctx()) {
                Outcome::Open => {}
                Outcome::Cancelled => self.browser = None,
                Outcome::Chosen(path) => {
                    let purpose = b.purpose;
                    self.browser = None;
                    self.chosen(purpose, path, ui.ctx());
                }
            }
        }
        self.log_messages();
        if self.show_log {
            self.log_window(ui);
        }
        if self.confirm_close {
            self.confirm_close_modal(ui);
        }
        self.screenshot_step(ui.ctx());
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

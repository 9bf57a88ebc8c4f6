//! The Drive tab: a trained model drives the boxer live from the playhead of the open take.
//! The controller runs on its own named thread at 60 Hz (the window never waits on the
//! network); the window sends the stepping velocity and punch requests and reads back the
//! latest pose and the experts' activations.

use crate::gui::tab_output::{Action, TabOutput};
use crate::motion_out::RequestLog;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use egui::Ui;
use glam::{Quat, Vec3};
use ringside_core::features::dataset::EdgeMode;
use ringside_core::kinematics::local_frame::LocalFrame;
use ringside_trainer::controller::{
    ControlInput, ControlSettings, Controller, ControllerState, GuardReport,
};
use ringside_trainer::model::Model;
use ringside_trainer::predictor::Precision;
use ringside_trainer::recovery::RecoveryPoses;
use serde::{Deserialize, Serialize};

use super::document::Document;
use super::error::GuiError;
use super::jobs::{BackgroundJob, Outbox};
use super::plots;
use super::take_rows::TakeRows;

/// Frames of expert activations kept for the plot (5 s).
const ALPHA_HISTORY: usize = 300;

/// The longest recording, frames (30 minutes at 60 Hz, about 60 MB of poses for the Xsens
/// skeleton); recording stops there and says so.
const MAX_RECORDED_FRAMES: usize = 30 * 60 * 60;

/// Settings of the Drive tab (saved between runs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DriveSettings {
    /// The model file.
    pub model: Option<PathBuf>,
    /// Stepping speed, m/s.
    pub speed_m_s: f32,
    /// Height of punch targets, metres.
    pub target_height_m: f32,
    /// Distance of keyboard punch targets in front of the hips, metres.
    pub target_distance_m: f32,
    /// The controller's settings (the type `ringside evaluate` and `serve` take).
    pub control: ControlSettings,
    /// Run the network with bf16 expert weights (faster, approximate; from the next start).
    pub bf16_weights: bool,
    /// The model whose own controller settings (chosen by its training) the controls took
    /// the first time it was driven; they are taken once per model, then the controls are
    /// the user's.
    pub adopted_model: Option<PathBuf>,
}

impl Default for DriveSettings {
    fn default() -> Self {
        Self {
            model: None,
            speed_m_s: 0.8,
            target_height_m: 1.5,
            target_distance_m: 0.55,
            control: ControlSettings::default(),
            bf16_weights: false,
            adopted_model: None,
        }
    }
}

impl DriveSettings {
    /// The controller settings these ask for, each field brought into the range
    /// [`ControlSettings::validate`] allows (saved settings may come from anywhere); a
    /// field that is not a number takes its default.
    #[must_use]
    pub fn control(&self) -> ControlSettings {
        let d = ControlSettings::default();
        let c = &self.control;
        let fit = |v: f32, lo: f32, hi: f32, default: f32| {
            if v.is_nan() { default } else { v.clamp(lo, hi) }
        };
        let fit_in = |v: f32, r: std::ops::RangeInclusive<f32>, default: f32| {
            fit(v, *r.start(), *r.end(), default)
        };
        let mut out = *c;
        out.tau = fit(c.tau, 0.01, 10.0, d.tau);
        out.punch_strength = fit_in(
            c.punch_strength,
            ControlSettings::PUNCH_STRENGTH,
            d.punch_strength,
        );
        out.punch_frames = c.punch_frames.clamp(1, 600);
        out.min_punch_frames = c.min_punch_frames.min(out.punch_frames);
        out.input_clamp_std = c.input_clamp_std.map(|k| fit(k, 0.1, 1000.0, 8.0));
        out.speed_feedback = fit_in(
            c.speed_feedback,
            ControlSettings::SPEED_FEEDBACK,
            d.speed_feedback,
        );
        out.path_feedback = fit_in(
            c.path_feedback,
            ControlSettings::PATH_FEEDBACK,
            d.path_feedback,
        );
        out.reach_step_m_s = fit_in(
            c.reach_step_m_s,
            ControlSettings::REACH_STEP_M_S,
            d.reach_step_m_s,
        );
        out.velocity_blend = fit(c.velocity_blend, 0.0, 1.0, d.velocity_blend);
        out.facing_hold = fit(c.facing_hold, 0.0, 1.0, d.facing_hold);
        out.guard_hold = fit(c.guard_hold, 0.0, 1.0, d.guard_hold);
        out.contact_blend = fit(c.contact_blend, 0.0, 1.0, d.contact_blend);
        let (l, dl) = (&c.foot_lock, &d.foot_lock);
        out.foot_lock.release_frames = l.release_frames.clamp(1, 60);
        out.foot_lock.max_slip_m = fit(l.max_slip_m, 0.02, 1.0, dl.max_slip_m);
        out.foot_lock.lift_m = fit(l.lift_m, 0.0, 0.2, dl.lift_m);
        out
    }
}

/// What the window shows of the driven boxer.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DriveView {
    /// Frames driven so far.
    pub frames: usize,
    /// World positions of the skeleton's joints.
    pub positions: Vec<Vec3>,
    /// Its character-local frame.
    pub local: LocalFrame,
    /// Planted feet (heel L, toe L, heel R, toe R) and their joints.
    pub contacts: [bool; 4],
    /// Targets of the punches under way (left, right).
    pub targets: [Option<Vec3>; 2],
    /// Expert activations, oldest first.
    pub alpha: VecDeque<Vec<f32>>,
    /// Mean time of one controller step, microseconds.
    pub step_us: f64,
    /// Diverged predictions the controller refused so far.
    pub guard: GuardReport,
    /// Why driving stopped, if it failed.
    pub error: Option<String>,
    /// Frames recorded so far while recording.
    pub recorded: Option<usize>,
    /// The controller settings the model's training chose for it, if any.
    pub model_control: Option<ControlSettings>,
}

#[derive(Default)]
struct Shared {
    velocity: Vec3,
    /// Turning asked: 1 left, -1 right, 0 none.
    turn: i8,
    punch: Option<(usize, Vec3)>,
    view: DriveView,
    /// The driven poses and what was asked, while recording.
    recording: Option<(Vec<Vec<Vec3>>, RequestLog)>,
    /// Controller settings changed in the window, for the worker to take.
    control: Option<ControlSettings>,
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A driving session on its own thread; dropping it stops and joins the thread.
pub struct DriveJob {
    shared: Arc<Mutex<Shared>>,
    job: BackgroundJob<()>,
    /// Joint parents of the driven skeleton (for drawing).
    pub parents: Vec<Option<usize>>,
    /// Joints of the four foot effectors.
    pub foot_joints: [usize; 4],
    /// Each joint's limb side (see [`ringside_core::RoleTable::limb_sides`]).
    pub sides: Vec<u8>,
    /// The take's floor height, metres.
    pub floor_m: f32,
    /// The driven skeleton, its roles and its frame time (what a recording is written on).
    skeleton: ringside_core::Skeleton,
    roles: ringside_core::RoleTable,
    frame_time_s: f64,
}

impl DriveJob {
    /// Loads `model` and drives it from frame `start` of `take`; `wake` runs on the worker
    /// after every frame.
    pub fn start(
        model: PathBuf,
        take: TakeRows,
        start: usize,
        control: ControlSettings,
        precision: Precision,
        wake: impl Fn() + Send + 'static,
    ) -> std::io::Result<Self> {
        let shared = Arc::new(Mutex::new(Shared {
            control: Some(control),
            ..Shared::default()
        }));
        let parents = take.clip.skeleton.parents();
        let skeleton = take.clip.skeleton.clone();
        let roles = take.roles.clone();
        let sides = roles.limb_sides(&parents);
        let floor_m = take.contacts.floor_m;
        let frame_time_s = take.clip.frame_time_s;
        let foot_joints = [0, 1, 2, 3].map(|e| take.contacts.joints.get(e).copied().unwrap_or(0));
        let s = shared.clone();
        let job = BackgroundJob::spawn("ringside-drive", wake, move |outbox| {
            if let Err(e) = drive(&model, &take, start, precision, &s, outbox) {
                lock(&s).view.error = Some(e.text());
            }
        })?;
        Ok(Self {
            shared,
            job,
            parents,
            foot_joints,
            sides,
            floor_m,
            skeleton,
            roles,
            frame_time_s,
        })
    }

    /// Starts keeping every driven pose (from the next frame).
    pub fn start_recording(&self) {
        let mut s = lock(&self.shared);
        s.recording = Some((Vec::new(), RequestLog::default()));
        s.view.recorded = Some(0);
    }

    /// Ends the recording and writes it as BVH on the take's skeleton to `path`; returns
    /// a line for the status bar. Nothing is written when no frame was recorded.
    #[must_use]
    pub fn stop_recording(&self, path: &Path) -> String {
        let (poses, requests) = {
            let mut s = lock(&self.shared);
            s.view.recorded = None;
            s.recording.take().unwrap_or_default()
        };
        if poses.is_empty() {
            return "nothing recorded (no frame was driven while recording)".to_owned();
        }
        match crate::motion_out::write_driven_take(
            path,
            &self.skeleton,
            &self.roles,
            self.frame_time_s,
            &poses,
            requests,
        ) {
            Ok((frames, asked, worst_m)) => format!(
                "recorded {frames} frames ({:.1} s) to {} with its take file ({asked} punches and steps asked; FK within {:.2} mm of the driven joints)",
                frames as f64 * self.frame_time_s,
                path.display(),
                worst_m * 1000.0
            ),
            Err(e) => crate::error_text::error_text(&e),
        }
    }

    /// Sets the stepping velocity (world, m/s).
    pub fn set_velocity(&self, v: Vec3) {
        lock(&self.shared).velocity = v;
    }

    /// Turns the boxer while `turn` is non-zero (1 left, -1 right) and stops it turning
    /// when it is back to 0.
    pub fn set_turn(&self, turn: i8) {
        lock(&self.shared).turn = turn.signum();
    }

    /// Changes the controller's settings from the next frame on.
    pub fn set_control(&self, control: ControlSettings) {
        lock(&self.shared).control = Some(control);
    }

    /// Asks for a punch by `hand` (0 left, 1 right) at a world target.
    pub fn punch(&self, hand: usize, target: Vec3) {
        lock(&self.shared).punch = Some((hand, target));
    }

    /// The latest view.
    #[must_use]
    pub fn view(&self) -> DriveView {
        lock(&self.shared).view.clone()
    }

    /// True while the worker runs.
    #[must_use]
    pub fn running(&self) -> bool {
        self.job.running()
    }

    /// Why the worker ended, when it panicked.
    #[must_use]
    pub fn failure(&self) -> Option<String> {
        self.job.failure().map(|_| self.job.ended_text("driving"))
    }
}

fn drive(
    path: &Path,
    take: &TakeRows,
    start: usize,
    precision: Precision,
    shared: &Mutex<Shared>,
    outbox: &Outbox<()>,
) -> Result<(), GuiError> {
    let model = Model::load(path).map_err(|e| GuiError::Failed(e.into()))?;
    model
        .fits_skeleton(&take.clip.skeleton)
        .map_err(|e| GuiError::file(path, e))?;
    let own = model
        .header
        .control
        .is_some()
        .then(|| ControlSettings::of_model(&model))
        .transpose()
        .map_err(|e| GuiError::file(path, e))?;
    lock(shared).view.model_control = own;
    let layout = &model.header.dataset.layout;
    let recorded = take
        .as_labelled()
        .recorded(EdgeMode::Skip)
        .map_err(|e| GuiError::Failed(e.into()))?;
    let (state, _) = ControllerState::start_at(&recorded, layout, start)
        .map_err(|e| GuiError::Failed(e.into()))?;
    let recovery = RecoveryPoses::from_take(&recorded, layout).map(Arc::new);
    let mut controller =
        Controller::with_precision(&model, state, &take.clip.skeleton.parents(), 2, precision)
            .map_err(|e| GuiError::Failed(e.into()))?
            .with_recovery(recovery);
    let tick = Duration::from_secs_f64(take.clip.frame_time_s);
    let mut next = Instant::now();
    let mut total = Duration::ZERO;
    let mut steps = 0u32;
    let mut turning = 0i8;
    while !outbox.stop_requested() {
        let input = {
            let mut s = lock(shared);
            if let Some(control) = s.control.take() {
                controller.settings = control;
            }
            // Turning asks for a facing a little ahead of the held one (so it turns at the
            // controller's fastest); letting go asks for the facing reached.
            let facing = match (s.turn, turning) {
                (0, 0) => None,
                (0, _) => Some(controller.heading()),
                (t, _) => Some(Quat::from_rotation_y(f32::from(t) * 0.5) * controller.heading()),
            };
            turning = s.turn;
            ControlInput {
                velocity: s.velocity,
                punch: s.punch.take(),
                facing,
            }
        };
        let t = Instant::now();
        controller.step(&input);
        total += t.elapsed();
        steps += 1;
        {
            let pose = controller.pose();
            let mut s = lock(shared);
            let v = &mut s.view;
            v.frames = steps as usize;
            v.positions.clone_from(&pose.positions);
            v.local = pose.local;
            v.contacts = pose.contacts;
            v.targets = [0, 1].map(|h| controller.punch_target(h));
            v.alpha.push_back(controller.alpha.clone());
            if v.alpha.len() > ALPHA_HISTORY {
                v.alpha.pop_front();
            }
            v.step_us = total.as_secs_f64() * 1e6 / f64::from(steps);
            v.guard = controller.guard_report;
            let full = s
                .recording
                .as_ref()
                .is_some_and(|(r, _)| r.len() >= MAX_RECORDED_FRAMES);
            if let (Some((r, requests)), false) = (s.recording.as_mut(), full) {
                requests.push(r.len(), &controller, &input);
                r.push(pose.positions.clone());
                let n = r.len();
                s.view.recorded = Some(n);
            }
        }
        outbox.wake();
        next += tick;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    Ok(())
}

/// The Drive tab; its message for the status line goes in the [`TabOutput`].
pub fn drive_ui(
    ui: &mut Ui,
    job: Option<&DriveJob>,
    settings: &mut DriveSettings,
    doc: Option<&Document>,
) -> TabOutput {
    ui.heading("Drive");
    ui.add(egui::Slider::new(&mut settings.speed_m_s, 0.1..=2.5).text("step speed (m/s)"));
    ui.add(egui::Slider::new(&mut settings.target_height_m, 0.8..=2.0).text("target height (m)"));
    ui.add(
        egui::Slider::new(&mut settings.target_distance_m, 0.2..=1.0)
            .text("key target distance (m)"),
    );
    control_section(ui, job, settings);
    let action = run_buttons(ui, job, doc);
    ui.label(
        "W/A/S/D step (as seen from the camera); Q and E turn left and right; J and K \
         punch left and right straight ahead; in the viewport, click to punch there (left \
         button left hand, right button right hand).",
    );
    TabOutput {
        message: status(ui, job, settings),
        action,
        ..TabOutput::default()
    }
}

/// The "Feet and stepping" section: the controller settings, sent to a running drive as they change.
fn control_section(ui: &mut Ui, job: Option<&DriveJob>, settings: &mut DriveSettings) {
    ui.collapsing("Feet and stepping", |ui| {
        let before = settings.clone();
        let c = &mut settings.control;
        ui.checkbox(&mut c.foot_lock.enabled, "hold planted feet on the floor")
            .on_hover_text("the foot lock: off shows the network's own feet");
        ui.add_enabled_ui(c.foot_lock.enabled, |ui| {
            ui.add(
                egui::Slider::new(&mut c.foot_lock.lift_m, 0.0..=0.1)
                    .text("carry a released foot over the floor (m)"),
            );
            ui.add(
                egui::Slider::new(&mut c.foot_lock.release_frames, 1..=30)
                    .text("frames to swing it back"),
            );
            ui.add(
                egui::Slider::new(&mut c.foot_lock.max_slip_m, 0.05..=0.5)
                    .text("let a dragged foot go beyond (m)"),
            );
        });
        ui.add(egui::Slider::new(&mut c.speed_feedback, 0.0..=2.0).text("stepping speed correction"))
            .on_hover_text("how much of the root's shortfall against the asked speed is asked again");
        ui.add(egui::Slider::new(&mut c.path_feedback, 0.0..=2.0).text("stepping path correction"))
            .on_hover_text("how much of the root's lag behind the path asked since the request began is asked again, times the speed correction (0: none; training tries 0.5)");
        let reach = ControlSettings::REACH_STEP_M_S;
        ui.add(egui::Slider::new(&mut c.reach_step_m_s, reach).text("step in for far punches (m/s)"))
            .on_hover_text("while a punch runs at a target beyond the arm's reach (by up to half a metre), step towards it at up to this speed (0: none)");
        ui.add(egui::Slider::new(&mut c.facing_hold, 0.0..=1.0).text("hold the facing"))
            .on_hover_text("keep facing the way asked last (Q and E turn), or while no step is asked the way the boxer stopped stepping (0: the network turns as it likes)");
        ui.add(egui::Slider::new(&mut c.guard_hold, 0.0..=1.0).text("pull idle hands to guard"))
            .on_hover_text("while no step is asked, share of the way a hand not punching is pulled towards the take's guard at the far future sample (0: none)");
        ui.add(egui::Slider::new(&mut c.velocity_blend, 0.0..=1.0).text("velocity blend"))
            .on_hover_text("share of each joint's new position taken from its last one moved on by the predicted velocity (MANN: 0.5)");
        ui.add(egui::Slider::new(&mut c.tau, 0.05..=1.0).text("stepping blend tau"))
            .on_hover_text("how soon the future trajectory follows the request (smaller: sooner)");
        let mut clamp = c.input_clamp_std.is_some();
        ui.horizontal(|ui| {
            ui.checkbox(&mut clamp, "clamp the inputs to")
                .on_hover_text("the network's normalized inputs held within K training standard deviations");
            let mut k = c.input_clamp_std.unwrap_or(8.0);
            ui.add_enabled(clamp, egui::Slider::new(&mut k, 1.0..=20.0).suffix(" std"));
            c.input_clamp_std = clamp.then_some(k);
        });
        let mut hold = c.pelvis_margin_m.is_some();
        ui.horizontal(|ui| {
            ui.checkbox(&mut hold, "hold the pelvis within")
                .on_hover_text("the pelvis kept within this margin of the heights of the take driven from (the whole pose moved up or down)");
            let mut m = c.pelvis_margin_m.unwrap_or(0.0);
            ui.add_enabled(hold, egui::Slider::new(&mut m, 0.0..=0.2).suffix(" m"));
            c.pelvis_margin_m = hold.then_some(m);
        });
        ui.checkbox(&mut settings.bf16_weights, "bf16 weights (from the next start)")
            .on_hover_text(
                "the network's expert weights rounded to bfloat16: about half the time per frame, a small error against f32",
            );
        ui.horizontal(|ui| {
            if ui.button("Defaults").clicked() {
                // The model and the Drive section's choices stay.
                *settings = DriveSettings {
                    model: settings.model.take(),
                    speed_m_s: settings.speed_m_s,
                    target_height_m: settings.target_height_m,
                    target_distance_m: settings.target_distance_m,
                    adopted_model: settings.adopted_model.take(),
                    ..DriveSettings::default()
                };
            }
            let own = job.and_then(|j| j.view().model_control);
            if let Some(own) = own
                && ui
                    .button("The model's own")
                    .on_hover_text("the settings the model's training chose for it")
                    .clicked()
            {
                settings.control = own;
            }
        });
        if *settings != before
            && let Some(j) = job
        {
            j.set_control(settings.control());
        }
    });
}

/// Drive and Stop, Record and Stop recording: the action asked for.
fn run_buttons(ui: &mut Ui, job: Option<&DriveJob>, doc: Option<&Document>) -> Option<Action> {
    let mut action = None;
    let running = job.is_some_and(DriveJob::running);
    ui.horizontal(|ui| {
        if running {
            if ui.button("Stop driving").clicked() {
                action = Some(Action::StopDriving);
            }
        } else if ui.button("Drive from the playhead").clicked() {
            action = Some(Action::StartDriving);
        }
        if let (Some(j), true) = (job, running) {
            match (j.view().recorded, doc) {
                (None, _) => {
                    if ui
                        .button("Record")
                        .on_hover_text(
                            "keep the driven motion; Stop writes it as BVH beside the take",
                        )
                        .clicked()
                    {
                        action = Some(Action::StartRecording);
                    }
                }
                (Some(frames), Some(_)) => {
                    let label = if frames >= MAX_RECORDED_FRAMES {
                        format!("Stop recording ({frames} frames, the most kept)")
                    } else {
                        format!("Stop recording ({frames} frames)")
                    };
                    if ui.button(label).clicked() {
                        action = Some(Action::StopRecording);
                    }
                }
                (Some(_), None) => {}
            }
        }
    });
    action
}

/// Carries out a Drive action (the app's one place for actions calls it): start from the
/// playhead, stop (a recording under way is written first), start or stop recording
/// beside the take; the message for the status line.
pub fn drive_act(
    action: &Action,
    ctx: &egui::Context,
    job: &mut Option<DriveJob>,
    settings: &DriveSettings,
    doc: Option<&Document>,
    playhead: usize,
) -> Option<String> {
    let record_path = |d: &Document| crate::motion_out::next_recording_path(&d.path);
    match action {
        Action::StartDriving => start(ctx, job, settings, doc, playhead)
            .err()
            .map(|e| e.text()),
        Action::StopDriving => {
            let message = match (job.as_ref(), doc) {
                (Some(j), Some(d)) if j.view().recorded.is_some() => {
                    Some(j.stop_recording(&record_path(d)))
                }
                _ => None,
            };
            *job = None;
            message
        }
        Action::StartRecording => {
            if let Some(j) = job.as_ref() {
                j.start_recording();
            }
            None
        }
        Action::StopRecording => match (job.as_ref(), doc) {
            (Some(j), Some(d)) if j.view().recorded.is_some() => {
                Some(j.stop_recording(&record_path(d)))
            }
            _ => None,
        },
        _ => None,
    }
}

/// The running drive's state: its failure or divergences, its speed, the experts' plots; it adopts a newly driven model's own settings (the message says so).
fn status(ui: &mut Ui, job: Option<&DriveJob>, settings: &mut DriveSettings) -> Option<String> {
    let mut message = None;
    if let Some(j) = job {
        let view = j.view();
        if let Some(own) = view.model_control
            && settings.adopted_model != settings.model
        {
            // A model driven for the first time brings the settings its training chose.
            settings.control = own;
            settings.adopted_model.clone_from(&settings.model);
            j.set_control(settings.control());
            message = Some(format!(
                "driving with the model's own controller settings ({}); Defaults in Feet and stepping gives the usual ones",
                own.differences_text()
            ));
        }
        if let Some(failure) = j.failure() {
            ui.colored_label(ui.visuals().error_fg_color, failure);
        }
        if let Some(e) = &view.error {
            ui.colored_label(ui.visuals().error_fg_color, e);
        } else {
            ui.label(format!(
                "{} frames driven, {:.2} ms per frame",
                view.frames,
                view.step_us / 1000.0
            ));
            if view.guard.events > 0 {
                ui.colored_label(
                    ui.visuals().warn_fg_color,
                    format!(
                        "The model diverged: {}. Those frames were replaced by the last pose moved on by its root velocity.",
                        view.guard
                    ),
                );
            }
        }
        alpha_plots(ui, &view.alpha);
    }
    message
}

fn start(
    ctx: &egui::Context,
    job: &mut Option<DriveJob>,
    settings: &DriveSettings,
    doc: Option<&Document>,
    playhead: usize,
) -> Result<(), GuiError> {
    let doc = doc.ok_or(GuiError::Missing("open a take to start from"))?;
    let model = settings.model.clone().ok_or(GuiError::Missing(
        "choose a model (or train one in the Train tab)",
    ))?;
    let take = TakeRows::of_document(
        doc,
        ringside_core::features::dataset::DatasetParams::default(),
    );
    let ctx = ctx.clone();
    let precision = Precision::bf16_if(settings.bf16_weights);
    *job = None;
    *job = Some(
        DriveJob::start(
            model,
            take,
            playhead,
            settings.control(),
            precision,
            move || {
                ctx.request_repaint();
            },
        )
        .map_err(|e| GuiError::spawn("driving", e))?,
    );
    Ok(())
}

/// Expert activations over the last frames (a line per expert) and now (bars).
fn alpha_plots(ui: &mut Ui, alpha: &VecDeque<Vec<f32>>) {
    let Some(now) = alpha.back() else { return };
    ui.label("Expert activations, last 5 s");
    plots::expert_lines(ui, "drive_alpha", 140.0, now.len(), |k| {
        alpha
            .iter()
            .enumerate()
            .map(|(i, a)| [i as f64 / 60.0, f64::from(a[k])])
            .collect()
    });
    let now: Vec<f64> = now.iter().map(|a| f64::from(*a)).collect();
    plots::expert_bars(ui, "drive_alpha_now", 90.0, "now", &now);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drive_settings_ask_for_the_controller_defaults_and_clamp_the_rest() {
        let d = DriveSettings::default();
        assert_eq!(d.control(), ControlSettings::default());
        let mut odd = d.clone();
        odd.control.foot_lock.enabled = false;
        odd.control.foot_lock.lift_m = 3.0;
        odd.control.foot_lock.release_frames = 0;
        odd.control.foot_lock.max_slip_m = -1.0;
        odd.control.speed_feedback = f32::INFINITY;
        odd.control.tau = f32::NAN;
        let c = odd.control();
        assert!(!c.foot_lock.enabled);
        assert!((c.foot_lock.lift_m - 0.2).abs() < 1e-6);
        assert_eq!(c.foot_lock.release_frames, 1);
        assert!((c.foot_lock.max_slip_m - 0.02).abs() < 1e-6);
        assert!((c.speed_feedback - 5.0).abs() < 1e-6);
        assert!((c.tau - ControlSettings::default().tau).abs() < 1e-6);
        assert!(c.validate().is_ok());
    }
}

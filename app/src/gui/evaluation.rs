//! The Evaluate tab: the thesis' protocols (`trainer::evaluate`, what `ringside evaluate`
//! runs) for the Drive tab's model on the open take from the playhead, on a named worker
//! with progress. It shows the PA/PE/SPE/FSE table, each hand's uniform targets as top and
//! side scatter plots by hit and miss (the thesis' punch-accuracy plots), and the stepping
//! goal paths against the driven root paths; the results are saved beside the model as
//! JSON (`MODEL.eval-TAKE.json`).

use super::tab_output::{Action, TabOutput};
use std::path::{Path, PathBuf};

use egui::{Color32, Ui};
use egui_plot::{Legend, Line, PlotPoints, Points};
use ringside_trainer::closed_loop::{CheckPart, ClosedLoopCheck};
use ringside_trainer::evaluate::{EvalSettings, Evaluation, PunchScore, PunchTrial};
use ringside_trainer::model::Model;

use super::document::Document;
use super::error::{BoxError, GuiError};
use super::jobs::{BackgroundJob, Polled};
use super::take_rows::TakeRows;

/// What the worker sends.
enum EvalMessage {
    Progress(usize, usize),
    Done(Box<Result<EvalOutcome, GuiError>>),
}

/// A finished evaluation.
pub struct EvalOutcome {
    /// The model.
    pub model: PathBuf,
    /// The take.
    pub take: PathBuf,
    /// The frame the trials started from.
    pub start_frame: usize,
    /// What the protocols measured.
    pub evaluation: Evaluation,
    /// Where the JSON went, or why it did not.
    pub saved: Result<PathBuf, GuiError>,
}

/// The tab's settings, run and result.
pub struct EvaluationPanel {
    job: Option<BackgroundJob<EvalMessage>>,
    progress: (usize, usize),
    /// The last finished evaluation.
    pub outcome: Option<EvalOutcome>,
    /// Uniform targets per axis and hand.
    pub grid: usize,
    /// At most this many punches at the take's targets.
    pub max_punches: usize,
    /// Stepping speed, m/s.
    pub speed: f32,
    /// Minutes of free driving (0: none).
    pub soak_minutes: f64,
    /// A punch counts within this many metres of its target.
    pub threshold_m: f32,
    /// The target file typed in (the thesis' format; see `ringside evaluate --targets`).
    pub targets_path: String,
    /// The targets loaded from it (hand, character-local), punched as their own protocol.
    pub target_set: Vec<(usize, glam::Vec3)>,
}

impl Default for EvaluationPanel {
    fn default() -> Self {
        Self {
            job: None,
            progress: (0, 0),
            outcome: None,
            grid: 4,
            max_punches: 100,
            speed: 0.5,
            soak_minutes: 0.0,
            threshold_m: 0.10,
            targets_path: String::new(),
            target_set: Vec::new(),
        }
    }
}

/// `MODEL.eval-TAKE.json` beside the model.
#[must_use]
pub fn results_path(model: &Path, take: &Path) -> PathBuf {
    let stem = |p: &Path| {
        p.file_stem()
            .map_or_else(|| "x".to_owned(), |s| s.to_string_lossy().into_owned())
    };
    model.with_file_name(format!("{}.eval-{}.json", stem(model), stem(take)))
}

fn run(
    model: &Path,
    rows: &TakeRows,
    start: usize,
    settings: EvalSettings,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<EvalOutcome, GuiError> {
    let m = Model::load(model).map_err(|e| GuiError::file(model, e))?;
    m.fits_skeleton(&rows.clip.skeleton)
        .map_err(|e| GuiError::file(model, e))?;
    // The controller as the model's training chose it, as `ringside evaluate` drives it.
    let settings = EvalSettings {
        control: ringside_trainer::control_settings::ControlSettings::of_model(&m)
            .map_err(|e| GuiError::file(model, e))?,
        ..settings
    };
    let check = ClosedLoopCheck::from_take(
        &rows.as_labelled(),
        &m.header.dataset.layout,
        CheckPart::Whole { start },
        settings,
    )
    .map_err(|e| GuiError::step(rows.name.clone(), e))?;
    let evaluation = check
        .run_with_progress(&m, progress)
        .map_err(|e| GuiError::step("evaluation", e))?;
    let take = PathBuf::from(&rows.name);
    let path = results_path(model, &take);
    let saved = serde_json::to_vec_pretty(&evaluation)
        .map_err(BoxError::from)
        .and_then(|json| {
            ringside_core::io::atomic::write_atomic(&path, &json).map_err(BoxError::from)
        })
        .map(|()| path.clone())
        .map_err(|e| GuiError::file(&path, GuiError::step("not saved", e)));
    Ok(EvalOutcome {
        model: model.to_owned(),
        take,
        start_frame: check.start_frame,
        evaluation,
        saved,
    })
}

impl EvaluationPanel {
    /// Starts the protocols for `model` on the open take from `start`.
    pub fn start(
        &mut self,
        model: PathBuf,
        doc: &Document,
        start: usize,
        wake: impl Fn() + Send + 'static,
    ) -> Result<(), GuiError> {
        let rows = TakeRows::of_document(
            doc,
            ringside_core::features::dataset::DatasetParams::default(),
        );
        let settings = EvalSettings {
            grid: self.grid,
            max_dataset_punches: Some(self.max_punches),
            step_speed_m_s: self.speed,
            soak_frames: (self.soak_minutes * 3600.0).round() as usize,
            p_threshold_m: self.threshold_m,
            target_set: self.target_set.clone(),
            ..EvalSettings::default()
        };
        settings
            .validate()
            .map_err(|e| GuiError::step("not evaluated", e))?;
        let job = BackgroundJob::spawn("ringside-evaluate", wake, move |out| {
            let mut progress = |d, t| out.send(EvalMessage::Progress(d, t));
            let result = run(&model, &rows, start, settings, &mut progress);
            out.send(EvalMessage::Done(Box::new(result)));
        })
        .map_err(|e| GuiError::spawn("the evaluation", e))?;
        self.progress = (0, 0);
        self.job = Some(job);
        Ok(())
    }

    /// Loads the target file at [`Self::targets_path`] (a list for the hand its name gives,
    /// or `{"left": [...], "right": [...]}`); returns what happened, for the status line.
    /// A file that does not read keeps the targets loaded before.
    pub fn load_targets(&mut self) -> String {
        let path = Path::new(self.targets_path.trim());
        match read_targets(path) {
            Ok(targets) => {
                let left = targets.iter().filter(|t| t.0 == 0).count();
                self.target_set = targets;
                format!(
                    "{}: {left} left and {} right targets loaded",
                    path.display(),
                    self.target_set.len() - left
                )
            }
            Err(e) => e.text(),
        }
    }

    /// True while the protocols run.
    #[must_use]
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// Takes the worker's news; returns a message when it failed or saved.
    pub fn poll(&mut self) -> Option<String> {
        let mut message = None;
        while let Some(job) = self.job.as_ref() {
            match job.poll() {
                Polled::Empty => break,
                Polled::Message(EvalMessage::Progress(d, t)) => self.progress = (d, t),
                Polled::Message(EvalMessage::Done(result)) => {
                    self.job = None;
                    match *result {
                        Ok(o) => {
                            message = Some(match &o.saved {
                                Ok(p) => format!("evaluation saved to {}", p.display()),
                                Err(e) => e.text(),
                            });
                            self.outcome = Some(o);
                        }
                        Err(e) => message = Some(e.text()),
                    }
                }
                Polled::Finished => {
                    message = Some(job.ended_text("the evaluation"));
                    self.job = None;
                }
            }
        }
        message
    }

    /// Gives up on the evaluation under way (it finishes unseen on its worker).
    pub fn stop(&mut self) {
        if let Some(job) = self.job.take() {
            job.detach();
        }
    }
}

/// The targets of the file at `path` (a list for the hand its name gives, or an object with
/// `left` and `right`).
fn read_targets(path: &Path) -> Result<Vec<(usize, glam::Vec3)>, GuiError> {
    use ringside_core::annotate::target_volume::{hand_from_name, parse_target_set};
    let hand = path
        .file_name()
        .and_then(|n| hand_from_name(&n.to_string_lossy()));
    let text = ringside_core::io::regular_file::read_small_text(path)
        .map_err(|e| GuiError::file(path, e))?;
    parse_target_set(&text, hand).map_err(|e| GuiError::file(path, e))
}

fn score_row(ui: &mut Ui, name: &str, s: &PunchScore) {
    ui.label(name);
    ui.label(format!("{}", s.punches));
    ui.label(format!("{:.1} %", s.accuracy_percent));
    ui.label(s.error_cm.map_or("-".to_owned(), |e| format!("{e:.2} cm")));
    ui.label(
        s.hit_error_cm
            .map_or("-".to_owned(), |e| format!("{e:.2} cm")),
    );
    ui.end_row();
}

/// Green for a hit, red for a miss.
fn hit_color(hit: bool) -> Color32 {
    if hit {
        super::theme::HIT
    } else {
        super::theme::MISS
    }
}

/// One hand's uniform targets seen from above (x, z) or from the side (z, y).
fn target_plot(ui: &mut Ui, id: &str, trials: &[&PunchTrial], threshold: f32, top: bool) {
    let point = |t: &PunchTrial| {
        let [x, y, z] = t.target_local;
        if top {
            [f64::from(x), f64::from(z)]
        } else {
            [f64::from(z), f64::from(y)]
        }
    };
    let of_kind = |hit: bool| -> Vec<&PunchTrial> {
        trials
            .iter()
            .copied()
            .filter(|t| (t.closest_m < threshold) == hit)
            .collect()
    };
    let (hits, misses) = (of_kind(true), of_kind(false));
    super::plots::panel_plot(id)
        .height(170.0)
        .width(200.0)
        .data_aspect(1.0)
        .legend(Legend::default())
        // Hovering a target says how close its punch came.
        .label_formatter(move |pos| match pos {
            egui_plot::HoverPosition::NearDataPoint {
                plot_name, index, ..
            } => {
                let list = if *plot_name == "hit" { &hits } else { &misses };
                list.get(*index).map(|t| {
                    let [x, y, z] = t.target_local;
                    format!(
                        "{plot_name}: closest {:.1} cm\ntarget ({x:.2}, {y:.2}, {z:.2}) m",
                        t.closest_m * 100.0
                    )
                })
            }
            egui_plot::HoverPosition::Elsewhere { .. } => None,
        })
        .show(ui, |plot| {
            for hit in [true, false] {
                let pts: Vec<[f64; 2]> = of_kind(hit).into_iter().map(point).collect();
                plot.points(
                    Points::new(if hit { "hit" } else { "miss" }, PlotPoints::from(pts))
                        .color(hit_color(hit))
                        .radius(3.5),
                );
            }
        });
}

/// The tab; what it asks for (a run, a stop, loading or clearing the targets) goes in the
/// [`TabOutput`].
pub fn evaluation_ui(
    ui: &mut Ui,
    panel: &mut EvaluationPanel,
    model: Option<&PathBuf>,
    doc: Option<&Document>,
) -> TabOutput {
    let targets = settings_ui(ui, panel);
    let action = run_ui(ui, panel, model, doc).or(targets);
    if let Some(o) = panel.outcome.as_ref() {
        results_ui(ui, o);
    }
    TabOutput {
        action,
        ..TabOutput::default()
    }
}

/// The protocols' settings and the target file; Load or Clear of the file's targets.
fn settings_ui(ui: &mut Ui, panel: &mut EvaluationPanel) -> Option<Action> {
    let mut action = None;
    ui.add_enabled_ui(!panel.running(), |ui| {
        // The ranges `ringside evaluate` takes, logarithmic where they span decades.
        ui.add(
            egui::Slider::new(&mut panel.grid, EvalSettings::GRID).text("uniform targets per axis"),
        );
        ui.add(
            egui::Slider::new(&mut panel.max_punches, EvalSettings::MAX_DATASET_PUNCHES)
                .logarithmic(true)
                .text("dataset punches at most"),
        );
        ui.add(
            egui::Slider::new(&mut panel.speed, EvalSettings::STEP_SPEED_M_S)
                .logarithmic(true)
                .text("stepping speed")
                .suffix(" m/s"),
        );
        ui.add(
            egui::Slider::new(
                &mut panel.soak_minutes,
                f64::from(*EvalSettings::SOAK_MINUTES.start())
                    ..=f64::from(*EvalSettings::SOAK_MINUTES.end()),
            )
                .logarithmic(true)
                .text("free-driving soak")
                .suffix(" min"),
        );
        let mut cm = panel.threshold_m * 100.0;
        let cm_range = *EvalSettings::THRESHOLD_M.start() * 100.0..=*EvalSettings::THRESHOLD_M.end() * 100.0;
        if ui
            .add(
                egui::Slider::new(&mut cm, cm_range)
                    .logarithmic(true)
                    .text("hit threshold")
                    .suffix(" cm"),
            )
            .on_hover_text("The thesis' code counted a hit within 15 cm; Ringside's default is 10 cm")
            .changed()
        {
            panel.threshold_m = cm / 100.0;
        }
        ui.horizontal(|ui| {
            ui.label("Target file");
            ui.text_edit_singleline(&mut panel.targets_path).on_hover_text(
                "A JSON list of character-local [x, y, z] in metres (the hand from the file's name, ..._left.json) or {\"left\": [...], \"right\": [...]}",
            );
            if ui.button("Load").clicked() {
                action = Some(Action::LoadTargets);
            }
            if !panel.target_set.is_empty() {
                ui.label(format!("{} targets", panel.target_set.len()));
                if ui.button("Clear").clicked() {
                    action = Some(Action::ClearTargets);
                }
            }
        });
    });
    action
}

/// Progress and Stop while a run is under way, else the button that starts one: the
/// action asked for.
fn run_ui(
    ui: &mut Ui,
    panel: &EvaluationPanel,
    model: Option<&PathBuf>,
    doc: Option<&Document>,
) -> Option<Action> {
    let mut action = None;
    ui.horizontal(|ui| {
        if panel.running() {
            let (d, t) = panel.progress;
            let share = if t == 0 { 0.0 } else { d as f32 / t as f32 };
            ui.add(
                egui::ProgressBar::new(share)
                    .text(format!("{d} of {t} trials"))
                    .desired_width(200.0),
            );
            if ui.button("Stop").clicked() {
                action = Some(Action::StopEvaluation);
            }
        } else if model.is_some()
            && doc.is_some()
            && ui
                .button("Evaluate from the playhead")
                .on_hover_text("Punches at the take's targets and a uniform grid per hand, stepping forward and back, as `ringside evaluate`")
                .clicked()
        {
            action = Some(Action::StartEvaluation);
        }
    });
    action
}

/// Carries out an Evaluate action (the app's one place for actions calls it): start the
/// protocols for `model` on `doc` from `playhead`, or stop them; a message when starting
/// fails.
pub fn evaluation_act(
    action: &Action,
    ctx: &egui::Context,
    panel: &mut EvaluationPanel,
    model: Option<&PathBuf>,
    doc: Option<&Document>,
    playhead: usize,
) -> Option<String> {
    match (action, model, doc) {
        (Action::StartEvaluation, Some(m), Some(doc)) => {
            let ctx = ctx.clone();
            panel
                .start(m.clone(), doc, playhead, move || ctx.request_repaint())
                .err()
                .map(|e| e.text())
        }
        (Action::StartEvaluation, None, _) => Some("choose a model to evaluate".to_owned()),
        (Action::StartEvaluation, _, None) => Some("open a take to evaluate from".to_owned()),
        (Action::StopEvaluation, ..) => {
            panel.stop();
            None
        }
        (Action::LoadTargets, ..) => Some(panel.load_targets()),
        (Action::ClearTargets, ..) => {
            panel.target_set.clear();
            None
        }
        _ => None,
    }
}

/// The last run's figures: scores per protocol and hand, stepping, the soak, the targets
/// by hit and miss, and the stepping paths.
fn results_ui(ui: &mut Ui, o: &EvalOutcome) {
    let e = &o.evaluation;
    ui.separator();
    ui.label(format!(
        "{} from frame {} of {} (threshold {:.0} cm; closed-loop score {:.1})",
        o.model
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        o.start_frame,
        o.take
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        e.threshold_m * 100.0,
        e.closed_loop_score()
    ));
    egui::Grid::new("eval_scores").striped(true).show(ui, |ui| {
        for h in ["targets", "punches", "PA", "PE", "PE of hits"] {
            ui.strong(h);
        }
        ui.end_row();
        score_row(ui, "dataset", &e.dataset_score.all);
        score_row(ui, "  left", &e.dataset_score.left);
        score_row(ui, "  right", &e.dataset_score.right);
        score_row(ui, "uniform", &e.grid_score.all);
        score_row(ui, "  left", &e.grid_score.left);
        score_row(ui, "  right", &e.grid_score.right);
        for (what, trials) in e.target_protocols() {
            let name = match what {
                "volume" => "thesis volume grid",
                "random" => "thesis volume random",
                other => other,
            };
            score_row(ui, name, &trials.score.all);
            score_row(ui, "  left", &trials.score.left);
            score_row(ui, "  right", &trials.score.right);
        }
    });
    egui::Grid::new("eval_steps").striped(true).show(ui, |ui| {
        for h in ["stepping", "got", "SPE", "FSE"] {
            ui.strong(h);
        }
        ui.end_row();
        for s in &e.steps {
            ui.label(if s.direction > 0.0 {
                "forward"
            } else {
                "backward"
            });
            ui.label(format!(
                "{:.2} of {:.2} m ({:.0} %)",
                s.progress_m,
                s.asked_m,
                100.0 * s.share()
            ));
            ui.label(format!("{:.2} cm", s.spe_cm));
            ui.label(format!("{:.3} cm", s.fse_cm))
                .on_hover_text(format!(
                    "{:.3} cm before the foot lock (the network's own feet)",
                    s.network_fse_cm
                ));
            ui.end_row();
        }
    });
    if let Some(s) = &e.soak {
        ui.label(format!(
            "soak {:.1} min: a foot on the floor in {:.1} % of frames, worst bone error {:.2} mm, {} frames refused",
            s.frames as f64 / 3600.0,
            s.feet_on_floor_share * 100.0,
            s.worst_bone_error_m * 1000.0,
            s.guard.events
        ));
        ui.label(format!("{}; {}", s.pelvis_text(), s.settle_text()));
        let failures = s.failures();
        if failures.is_empty() {
            ui.colored_label(super::theme::HIT, "the soak meets its goals");
        } else {
            ui.colored_label(
                super::theme::MISS,
                format!("the soak misses: {}", failures.join("; ")),
            );
        }
    }
    ui.separator();
    ui.label("Uniform targets (character frame at the start; metres): top view x-z, side view z-y");
    for (hand, name) in [(0, "left"), (1, "right")] {
        let trials: Vec<&PunchTrial> = e.grid_punches.iter().filter(|t| t.hand == hand).collect();
        ui.label(format!("{name} hand"));
        ui.horizontal(|ui| {
            target_plot(
                ui,
                &format!("eval_top_{hand}"),
                &trials,
                e.threshold_m,
                true,
            );
            target_plot(
                ui,
                &format!("eval_side_{hand}"),
                &trials,
                e.threshold_m,
                false,
            );
        });
    }
    ui.label("Stepping: the goal path (thin) and the driven root (world x-z, metres)");
    super::plots::panel_plot("eval_paths")
        .height(200.0)
        .data_aspect(1.0)
        .legend(Legend::default())
        .show(ui, |plot| {
            for s in &e.steps {
                let name = if s.direction > 0.0 {
                    "forward"
                } else {
                    "backward"
                };
                let dt = s.frame_time_s as f32;
                let goal: Vec<[f64; 2]> = (0..=s.path_m.len())
                    .map(|f| {
                        let t = f as f32 * dt;
                        [
                            f64::from(s.from_m[0] + s.velocity_m_s[0] * t),
                            f64::from(s.from_m[1] + s.velocity_m_s[1] * t),
                        ]
                    })
                    .collect();
                plot.line(Line::new(format!("{name} goal"), PlotPoints::from(goal)).width(1.0));
                let driven: Vec<[f64; 2]> = s
                    .path_m
                    .iter()
                    .map(|p| [f64::from(p[0]), f64::from(p[1])])
                    .collect();
                plot.line(Line::new(format!("{name} driven"), PlotPoints::from(driven)).width(2.0));
            }
        });
}

impl super::jobs::PanelJob for EvaluationPanel {
    fn poll_news(&mut self) -> Option<String> {
        self.poll()
    }
}

//! The Train tab's widgets: source and settings, start and stop, progress with ETA, and the
//! loss, learning-rate, expert and closed-loop plots.

use crate::gui::error::GuiError;
use crate::gui::file_browser::Browse;
use crate::gui::tab_output::{Action, TabOutput};
use std::path::PathBuf;

use egui::Ui;
use egui_plot::{Legend, Line, PlotPoints};
use ringside_trainer::closed_loop::ClosedLoopScores;
use ringside_trainer::train::TrainConfig;

use super::{
    EpochRow, PRESETS, SourceKind, TrainInput, TrainJob, TrainSettings, TrainingPanel,
    default_model_path,
};
use crate::gui::document::Document;
use crate::gui::plots;

/// The Train tab; the file dialog and the start or stop it asks for go in the
/// [`TabOutput`].
pub fn training_ui(
    ui: &mut Ui,
    panel: &mut TrainingPanel,
    settings: &mut TrainSettings,
    doc: Option<&Document>,
) -> TabOutput {
    let mut browse = None;
    let running = panel.running();
    ui.add_enabled_ui(!running, |ui| settings_ui(ui, settings, doc, &mut browse));
    let out = settings
        .out
        .clone()
        .or_else(|| default_model_path(settings, doc));
    ui.horizontal(|ui| {
        ui.label("Model file:");
        ui.label(
            out.as_ref()
                .map_or("(choose a source)".to_owned(), |p| p.display().to_string()),
        );
    });
    ui.add_enabled_ui(!running, |ui| {
        if ui.button("Save model as...").clicked() {
            browse = Some(Browse::SaveModel);
        }
    });
    let mut action = None;
    ui.horizontal(|ui| {
        if running {
            let stopping = panel.job.as_ref().is_some_and(TrainJob::stopping);
            if ui
                .add_enabled(
                    !stopping,
                    egui::Button::new("Stop (keeps the model so far)"),
                )
                .clicked()
            {
                action = Some(Action::StopTraining);
            }
        } else if ui.button("Start training").clicked() {
            action = Some(Action::StartTraining);
        }
    });
    if let Some(q) = &panel.queue {
        let current = q.finished.len() + usize::from(panel.running());
        ui.label(if panel.running() {
            format!("sweep: run {current} of {}", q.total)
        } else {
            format!("sweep: {} of {} runs written", q.finished.len(), q.total)
        });
    }
    progress_ui(ui, panel);
    plots_ui(ui, panel);
    ui.separator();
    if let Some(a) = sweep_ui(ui, panel, settings, out.as_deref()) {
        action = Some(a);
    }
    if let Some(dir) = out.as_deref().and_then(std::path::Path::parent) {
        let dir = if dir.as_os_str().is_empty() {
            std::path::Path::new(".")
        } else {
            dir
        };
        panel.runs.refresh(dir, ui.ctx());
        super::runs::runs_ui(ui, &mut panel.runs);
    }
    TabOutput {
        browse,
        action,
        ..TabOutput::default()
    }
}

/// The sweep launcher: values of lr, K and hidden, every combination queued as a run of the
/// chosen preset and epochs, each model beside the model file named by its values.
fn sweep_ui(
    ui: &mut Ui,
    panel: &mut TrainingPanel,
    settings: &TrainSettings,
    out: Option<&std::path::Path>,
) -> Option<Action> {
    let mut action = None;
    egui::CollapsingHeader::new("Sweep: queue runs over lr, K and hidden").show(ui, |ui| {
        if panel.sweep_text.iter().all(String::is_empty) {
            panel.sweep_text = [
                "0.001, 0.0003".to_owned(),
                "4, 8".to_owned(),
                "64".to_owned(),
            ];
        }
        let [lr, k, h] = &mut panel.sweep_text;
        egui::Grid::new("sweep_values").show(ui, |ui| {
            ui.label("learning rates");
            ui.text_edit_singleline(lr);
            ui.end_row();
            ui.label("experts K");
            ui.text_edit_singleline(k);
            ui.end_row();
            ui.label("hidden units");
            ui.text_edit_singleline(h);
            ui.end_row();
        });
        let planned = (|| -> Result<Vec<(TrainConfig, PathBuf)>, String> {
            let base = settings.config().map_err(|e| e.text())?;
            let out = out.ok_or("choose where the models go")?;
            super::runs::sweep_runs(
                &base,
                out,
                &super::runs::parse_list(lr, "learning rates")?,
                &super::runs::parse_list(k, "experts")?,
                &super::runs::parse_list(h, "hidden units")?,
            )
        })();
        match planned {
            Err(e) => {
                ui.colored_label(ui.visuals().error_fg_color, e);
            }
            Ok(runs) => {
                let text = format!(
                    "Queue {} ({} epochs each)",
                    super::plural(runs.len(), "run", "runs"),
                    settings.epochs
                );
                if ui
                    .add_enabled(!panel.running(), egui::Button::new(text))
                    .clicked()
                {
                    action = Some(Action::StartSweep(runs));
                }
            }
        }
    });
    action
}

/// What a run trains on: the open take or the dataset folder chosen.
fn input_of(settings: &TrainSettings, doc: Option<&Document>) -> Result<TrainInput, GuiError> {
    Ok(match settings.source {
        SourceKind::OpenTake => {
            TrainInput::from_document(doc.ok_or(GuiError::Missing("no take is open"))?, settings)
        }
        SourceKind::Folder => TrainInput::Folder(
            settings
                .folder
                .clone()
                .ok_or(GuiError::Missing("choose a dataset folder first"))?,
        ),
    })
}

/// Carries out a Train action (the app's one place for actions calls it): start a run or a
/// sweep's queue, or stop; the message for the status line (a start says so, not the last
/// run's "done").
pub fn training_act(
    action: Action,
    ctx: &egui::Context,
    panel: &mut TrainingPanel,
    settings: &TrainSettings,
    doc: Option<&Document>,
) -> Option<String> {
    let ctx = ctx.clone();
    let wake = move || ctx.request_repaint();
    match action {
        Action::StartTraining => {
            panel.queue = None;
            let started = (|| {
                let config = settings.config()?;
                let input = input_of(settings, doc)?;
                let out = settings
                    .out
                    .clone()
                    .or_else(|| default_model_path(settings, doc))
                    .ok_or(GuiError::Missing("choose where the model goes"))?;
                panel.start(input, config, out, wake)
            })();
            Some(match started {
                Ok(()) => format!("training started ({} epochs)", settings.epochs),
                Err(e) => e.text(),
            })
        }
        Action::StartSweep(runs) => {
            let count = runs.len();
            Some(
                match input_of(settings, doc).and_then(|input| panel.start_queue(input, runs, wake))
                {
                    Ok(()) => format!("sweep started: {}", super::plural(count, "run", "runs")),
                    Err(e) => e.text(),
                },
            )
        }
        Action::StopTraining => {
            panel.stop_queue();
            None
        }
        _ => None,
    }
}

fn settings_ui(
    ui: &mut Ui,
    settings: &mut TrainSettings,
    doc: Option<&Document>,
    browse: &mut Option<Browse>,
) {
    ui.heading("Training set");
    ui.radio_value(
        &mut settings.source,
        SourceKind::OpenTake,
        "The open take, as labelled now",
    );
    if settings.source == SourceKind::OpenTake {
        ui.indent("take_rows", |ui| {
            if let Some(d) = doc {
                let punches = d
                    .labels
                    .labels()
                    .iter()
                    .filter(|l| l.track.is_punch())
                    .count();
                ui.label(format!(
                    "{} frames, {punches} punch labels{}",
                    d.frame_count(),
                    if d.take.cleanup_enabled {
                        ", cleaned"
                    } else {
                        ""
                    }
                ));
            } else {
                ui.label("No take is open.");
            }
            ui.add(egui::Slider::new(&mut settings.window_frames, 2..=60).text("window w"));
            ui.add(egui::Slider::new(&mut settings.step_frames, 1..=10).text("step fs"));
            ui.checkbox(&mut settings.mirror, "Add the mirrored take");
        });
    }
    ui.radio_value(&mut settings.source, SourceKind::Folder, "A dataset folder");
    if settings.source == SourceKind::Folder {
        ui.indent("folder_rows", |ui| {
            ui.label(
                settings
                    .folder
                    .as_ref()
                    .map_or("(none chosen)".to_owned(), |p| p.display().to_string()),
            );
            if ui.button("Choose folder...").clicked() {
                *browse = Some(Browse::TrainFolder);
            }
        });
    }
    ui.heading("Network");
    let before = settings.preset.clone();
    egui::ComboBox::from_label("Preset")
        .selected_text(settings.preset.clone())
        .show_ui(ui, |ui| {
            for (name, _) in PRESETS {
                ui.selectable_value(&mut settings.preset, name.to_owned(), name);
            }
        });
    if settings.preset != before
        && let Some(c) = TrainConfig::preset(&settings.preset)
    {
        settings.epochs = c.epochs;
    }
    if let Some((_, line)) = PRESETS.iter().find(|(n, _)| *n == settings.preset) {
        ui.label(*line);
    }
    ui.add(egui::Slider::new(&mut settings.epochs, 1..=300).text("epochs"));
    ui.checkbox(&mut settings.bf16_moments, "Optimizer moments in bf16")
        .on_hover_text(
            "Adam's two moments stored in bfloat16 with stochastic rounding: a third less \
             memory traffic per step and 2 bytes less per weight, the update still in f32. \
             Off: f32, as PyTorch.",
        );
}

fn progress_ui(ui: &mut Ui, panel: &TrainingPanel) {
    if let Some((train, validation)) = panel.rows {
        ui.label(format!(
            "{train} training rows, {validation} validation rows"
        ));
    } else if panel.running() {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label("building the training set");
        });
    }
    if panel.running() || panel.batch.is_some() {
        let (done, eta) = panel.progress();
        let text = match panel.batch {
            Some((epoch, batch, batches, loss)) => format!(
                "epoch {}/{} batch {}/{batches} loss {loss:.4}{}",
                epoch + 1,
                panel.total_epochs,
                batch + 1,
                eta.filter(|_| panel.running())
                    .map_or(String::new(), |s| format!(", {s:.0} s left"))
            ),
            None => "starting".to_owned(),
        };
        ui.add(egui::ProgressBar::new(done).text(text));
    }
    if let Some(last) = panel.epochs.last() {
        ui.label(format!(
            "epoch {}: train {:.5}, validation {}, learning rate {:.2e}",
            panel.epochs.len(),
            last.train,
            last.validation
                .map_or("-".to_owned(), |v| format!("{v:.5}")),
            last.learning_rate
        ));
    }
    match &panel.outcome {
        Some(Ok(f)) => {
            ui.label(format!(
                "{} {} ({} epochs)",
                if f.stopped {
                    "Stopped; the model so far is in"
                } else {
                    "Done: wrote"
                },
                f.path.display(),
                f.epochs
            ));
            if let Some(k) = &f.kept {
                ui.label(format!(
                    "It holds the weights after epoch {} ({}{}).",
                    k.epoch,
                    k.rule,
                    k.score
                        .map_or(String::new(), |s| format!(", closed-loop score {s:.1}"))
                ));
            }
        }
        Some(Err(e)) => {
            ui.colored_label(ui.visuals().error_fg_color, e.text());
        }
        None => {}
    }
}

fn plots_ui(ui: &mut Ui, panel: &TrainingPanel) {
    if panel.epochs.is_empty() {
        return;
    }
    ui.label("Loss (normalized MSE) per epoch");
    let series = |f: &dyn Fn(&EpochRow) -> Option<f64>| -> Vec<[f64; 2]> {
        panel
            .epochs
            .iter()
            .enumerate()
            .filter_map(|(i, e)| f(e).map(|v| [(i + 1) as f64, v]))
            .collect()
    };
    let train = series(&|e| Some(e.train));
    let validation = series(&|e| e.validation);
    plots::panel_plot("training_loss")
        .height(150.0)
        .legend(Legend::default())
        .include_x(0.0)
        .include_x(panel.epochs.len() as f64)
        .show(ui, |plot| {
            let (train_color, validation_color) = plots::loss_colors(0, 1);
            plot.line(
                Line::new("train", PlotPoints::from(train))
                    .color(train_color)
                    .style(plots::TRAIN_STYLE),
            );
            plot.line(
                Line::new("validation", PlotPoints::from(validation)).color(validation_color),
            );
        });
    if !panel.closed_loop.is_empty() {
        ui.label("Closed-loop checks: score (lower is better), PA %, SPE cm")
            .on_hover_text(
                "score = (100 - PA) + SPE + 10 FSE + 100 x trials that diverged; punches at the take's held-out targets, a 2 x 2 x 2 grid per hand over them and another over the thesis' target volume, 150 frames of stepping each way, a 60-second soak; at the end the best epochs are driven in a 10-minute soak and the first that passes is kept",
            );
        let points = |f: &dyn Fn(&ClosedLoopScores) -> f64| -> Vec<[f64; 2]> {
            panel
                .closed_loop
                .iter()
                .map(|c| [c.epoch as f64, f(c)])
                .collect()
        };
        // A single check would sit alone on an axis egui widens around it (-30..40):
        // the axis spans the epochs trained, from 0.
        let last_epoch = panel.closed_loop.iter().map(|c| c.epoch).max().unwrap_or(1);
        plots::panel_plot("closed_loop")
            .height(150.0)
            .legend(Legend::default())
            .include_x(0.0)
            .include_x(last_epoch.max(panel.epochs.len()) as f64)
            .include_y(0.0)
            .show(ui, |plot| {
                plot.line(Line::new("score", PlotPoints::from(points(&|c| c.score))));
                plot.line(Line::new(
                    "PA (all punches)",
                    PlotPoints::from(points(&|c| 0.5 * (c.dataset_pa + c.uniform_pa))),
                ));
                plot.line(Line::new("SPE", PlotPoints::from(points(&|c| c.spe_cm))));
            });
        if let Some(last) = panel.closed_loop.last() {
            ui.label(last.line());
        }
        for line in &panel.final_soaks {
            ui.label(line);
        }
    }
    let experts = panel.epochs.last().map_or(0, |e| e.experts.len());
    if experts == 0 {
        return;
    }
    ui.label("Mean expert activation on the probe rows, latest epoch");
    let latest = panel
        .epochs
        .last()
        .map(|e| e.experts.clone())
        .unwrap_or_default();
    plots::expert_bars(ui, "expert_activation", 120.0, "latest epoch", &latest);
    ui.label("Mean activation per expert over epochs");
    plots::expert_lines(ui, "expert_history", 120.0, experts, |k| {
        series(&|e| e.experts.get(k).copied())
    });
}

//! The Train tab's widgets: source and settings, start and stop, progress with ETA, and the
//! loss, learning-rate, expert and closed-loop plots.

use crate::gui::file_browser::Browse;
use std::path::PathBuf;

use egui::Ui;
use egui_plot::{Legend, Line, Plot, PlotPoints};
use ringside_trainer::closed_loop::ClosedLoopScores;
use ringside_trainer::train::TrainConfig;

use super::{
    EpochRow, PRESETS, SourceKind, TrainInput, TrainJob, TrainSettings, TrainingPanel,
    default_model_path,
};
use crate::gui::document::Document;
use crate::gui::plots;

/// The Train tab.
pub fn training_ui(
    ui: &mut Ui,
    panel: &mut TrainingPanel,
    settings: &mut TrainSettings,
    doc: Option<&Document>,
    browse: &mut Option<Browse>,
) -> Option<String> {
    let mut message = None;
    let running = panel.running();
    ui.add_enabled_ui(!running, |ui| settings_ui(ui, settings, doc, browse));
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
            *browse = Some(Browse::SaveModel);
        }
    });
    ui.horizontal(|ui| {
        if running {
            let stopping = panel.job.as_ref().is_some_and(TrainJob::stopping);
            if ui
                .add_enabled(
                    !stopping,
                    egui::Button::new("Stop (keeps the model so far)"),
                )
                .clicked()
                && let Some(job) = &panel.job
            {
                job.stop();
            }
        } else if ui.button("Start training").clicked() {
            message = start(ui.ctx(), panel, settings, doc, out.clone()).err();
        }
    });
    progress_ui(ui, panel);
    plots_ui(ui, panel);
    message
}

fn start(
    ctx: &egui::Context,
    panel: &mut TrainingPanel,
    settings: &TrainSettings,
    doc: Option<&Document>,
    out: Option<PathBuf>,
) -> Result<(), String> {
    let mut config = TrainConfig::preset(&settings.preset)
        .ok_or_else(|| format!("unknown preset `{}`", settings.preset))?;
    config.epochs = settings.epochs.max(1);
    let input = match settings.source {
        SourceKind::OpenTake => TrainInput::from_document(doc.ok_or("no take is open")?, settings),
        SourceKind::Folder => TrainInput::Folder(
            settings
                .folder
                .clone()
                .ok_or("choose a dataset folder first")?,
        ),
    };
    let out = out.ok_or("choose where the model goes")?;
    let ctx = ctx.clone();
    panel.start(input, config, out, move || ctx.request_repaint())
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
            ui.colored_label(ui.visuals().error_fg_color, e);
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
    Plot::new("training_loss")
        .height(150.0)
        .legend(Legend::default())
        .show(ui, |plot| {
            plot.line(Line::new("train", PlotPoints::from(train)));
            plot.line(Line::new("validation", PlotPoints::from(validation)));
        });
    if !panel.closed_loop.is_empty() {
        ui.label("Closed-loop checks: score (lower is better), PA %, SPE cm")
            .on_hover_text(
                "score = (100 - PA) + SPE + 10 FSE + 100 x trials that diverged; punches at the take's held-out targets and a 2 x 2 x 2 grid per hand, 150 frames of stepping each way, a 300-frame soak",
            );
        let points = |f: &dyn Fn(&ClosedLoopScores) -> f64| -> Vec<[f64; 2]> {
            panel
                .closed_loop
                .iter()
                .map(|c| [c.epoch as f64, f(c)])
                .collect()
        };
        Plot::new("closed_loop")
            .height(150.0)
            .legend(Legend::default())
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

//! Expert activations over the open take: the chosen model run over
//! the take's own rows on a worker (the row builder of training, no feedback), drawn as one
//! line per expert in a strip under the timeline's tracks (sharing its zoom, pan and
//! playhead), and in the Stats tab a table of each expert's mean activation per label class
//! with the class it is most active for; the trace exports as CSV.

use std::path::{Path, PathBuf};

use egui::{Color32, Painter, Pos2, Rect, Stroke, Ui};
use ringside_trainer::gating::{CLASSES, ClassMeans, GatingTrace, class_means, gating_over_take};
use ringside_trainer::model::Model;

use super::document::Document;
use super::error::GuiError;
use super::file_browser::Browse;
use super::jobs::{BackgroundJob, Polled};
use super::tab_output::{Action, TabOutput};
use super::take_rows::TakeRows;
use super::timeline::mapping::TimelineMapping;

/// Expert `k`'s colour, the one `egui_plot` gives its `k`-th line (so the strip and the
/// plots' legends agree).
#[must_use]
pub fn expert_color(k: usize) -> Color32 {
    let golden = (5.0_f32.sqrt() - 1.0) / 2.0;
    let h = (k as f32 * golden).fract();
    egui::ecolor::Hsva::new(h, 0.85, 0.5, 1.0).into()
}

/// A finished run over a take.
pub struct ExpertTrace {
    /// The model.
    pub model: PathBuf,
    /// The take it ran over.
    pub take: PathBuf,
    /// The document's edit count then (a later edit makes the table stale, not the trace).
    pub revision: u64,
    /// Frames of the shown clip then.
    pub frames: usize,
    /// Activations per frame with a row.
    pub trace: GatingTrace,
    /// Mean per class.
    pub means: ClassMeans,
}

type RunResult = Result<ExpertTrace, GuiError>;

/// The Stats tab's expert section and the timeline strip's data.
#[derive(Default)]
pub struct ExpertsPanel {
    job: Option<BackgroundJob<RunResult>>,
    /// The last finished run.
    pub result: Option<ExpertTrace>,
}

impl ExpertsPanel {
    /// Starts running `model` over the open take as shown now.
    pub fn start(
        &mut self,
        model: PathBuf,
        doc: &Document,
        wake: impl Fn() + Send + 'static,
    ) -> Result<(), GuiError> {
        let rows = TakeRows::of_document(
            doc,
            ringside_core::features::dataset::DatasetParams::default(),
        );
        let (take, revision, frames) = (doc.path.clone(), doc.revision, doc.frame_count());
        let job = BackgroundJob::spawn("ringside-gating", wake, move |out| {
            out.send(run(&model, &rows).map(|(trace, means)| ExpertTrace {
                model: model.clone(),
                take: take.clone(),
                revision,
                frames,
                trace,
                means,
            }));
        })
        .map_err(|e| GuiError::spawn("the expert run", e))?;
        self.job = Some(job);
        Ok(())
    }

    /// True while a run is under way.
    #[must_use]
    pub fn running(&self) -> bool {
        self.job.is_some()
    }

    /// Takes a finished run; returns a message when it failed.
    pub fn poll(&mut self) -> Option<String> {
        let job = self.job.as_ref()?;
        let message = match job.poll() {
            Polled::Empty => return None,
            Polled::Message(Ok(r)) => {
                self.result = Some(r);
                None
            }
            Polled::Message(Err(e)) => Some(e.text()),
            Polled::Finished => Some(job.ended_text("the expert run")),
        };
        self.job = None;
        message
    }

    /// The trace to draw for `doc` (none when it is another take or the clip changed
    /// length since).
    #[must_use]
    pub fn trace_for(&self, doc: &Document) -> Option<&ExpertTrace> {
        self.result
            .as_ref()
            .filter(|r| r.take == doc.path && r.frames == doc.frame_count())
    }
}

fn run(model: &Path, rows: &TakeRows) -> Result<(GatingTrace, ClassMeans), GuiError> {
    let m = Model::load(model).map_err(|e| GuiError::file(model, e))?;
    m.fits_skeleton(&rows.clip.skeleton)
        .map_err(|e| GuiError::file(model, e))?;
    let take = rows.as_labelled();
    let trace = gating_over_take(&m, &take).map_err(|e| GuiError::step(rows.name.clone(), e))?;
    let means = class_means(&trace, take.labels);
    Ok((trace, means))
}

/// The Stats tab's section: Run, the class table and Export; its action and the file
/// dialog it asks for go in the [`TabOutput`].
pub fn experts_ui(
    ui: &mut Ui,
    panel: &ExpertsPanel,
    model: Option<&PathBuf>,
    doc: &Document,
) -> TabOutput {
    let mut action = None;
    let mut browse = None;
    ui.heading("Expert activations");
    ui.horizontal(|ui| {
        let can_run = model.is_some() && !panel.running();
        if ui
            .add_enabled(can_run, egui::Button::new("Run over this take"))
            .on_hover_text("The model on the take's own rows, no feedback; the strip under the timeline shows each expert")
            .clicked()
        {
            action = Some(Action::RunExperts);
        }
        if panel.running() {
            ui.spinner();
        }
        if panel.trace_for(doc).is_some() && ui.button("Export CSV...").clicked() {
            browse = Some(Browse::SaveCsv);
        }
    });
    let Some(r) = panel.trace_for(doc) else {
        return TabOutput {
            browse,
            action,
            ..TabOutput::default()
        };
    };
    if r.revision != doc.revision {
        ui.weak("The labels changed since: the table is of the labels then (run again).");
    }
    ui.label(format!(
        "{} over {} frames",
        r.model
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        r.trace.frames.len()
    ));
    egui::Grid::new("expert_classes")
        .striped(true)
        .show(ui, |ui| {
            ui.label("expert");
            for (c, class) in CLASSES.iter().enumerate() {
                ui.label(format!("{class} ({})", r.means.frames[c]));
            }
            ui.label("most active for");
            ui.end_row();
            for (e, row) in r.means.mean.iter().enumerate() {
                ui.colored_label(expert_color(e), format!("{e}"));
                for v in row {
                    ui.label(format!("{v:.3}"));
                }
                ui.label(r.means.favourite(e).map_or("-", |c| CLASSES[c]));
                ui.end_row();
            }
        });
    TabOutput {
        browse,
        action,
        ..TabOutput::default()
    }
}

/// Carries out the Stats tab's action (the app's one place for actions calls it): run
/// `model`'s gating over `doc`; a message when it cannot start.
pub fn experts_act(
    ctx: &egui::Context,
    panel: &mut ExpertsPanel,
    model: Option<&PathBuf>,
    doc: Option<&Document>,
) -> Option<String> {
    let (Some(m), Some(doc)) = (model, doc) else {
        return Some("choose a model and open a take first".to_owned());
    };
    let ctx = ctx.clone();
    panel
        .start(m.clone(), doc, move || ctx.request_repaint())
        .err()
        .map(|e| e.text())
}

/// Paints each expert's activation over the visible frames into `area` (0 at the bottom,
/// 1 at the top), one line per expert.
pub fn paint_strip(painter: &Painter, area: Rect, mapping: &TimelineMapping, trace: &GatingTrace) {
    painter.rect_filled(area, 0.0, super::theme::STRIP_BACKGROUND);
    let Some(experts) = trace.alpha.first().map(Vec::len) else {
        return;
    };
    let first = mapping.first_frame.floor().max(0.0) as usize;
    let last = (mapping.first_frame + mapping.visible_frames).ceil() as usize;
    let start = trace.frames.partition_point(|&f| f < first);
    let end = trace.frames.partition_point(|&f| f <= last);
    // At most about one point per pixel column.
    let stride = ((end - start) as f32 / area.width().max(1.0))
        .ceil()
        .max(1.0) as usize;
    for e in 0..experts {
        let points: Vec<Pos2> = (start..end)
            .step_by(stride)
            .map(|i| {
                let x = mapping.frame_to_x(trace.frames[i] as f64 + 0.5);
                let y = area.bottom() - trace.alpha[i][e].clamp(0.0, 1.0) * area.height();
                Pos2::new(x, y)
            })
            .collect();
        if points.len() >= 2 {
            painter.add(egui::Shape::line(points, Stroke::new(1.2, expert_color(e))));
        }
    }
}

impl super::jobs::PanelJob for ExpertsPanel {
    fn poll_news(&mut self) -> Option<String> {
        self.poll()
    }
}

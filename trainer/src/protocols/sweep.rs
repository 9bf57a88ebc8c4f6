//! Sweeps of the trajectory window (w, fs) behind the thesis' punch and stepping tables: the
//! windows each table has, one cell trained and evaluated, the store of finished cells that
//! makes a sweep resumable, and the tables as text and CSV.
//!
//! A cell is one window: a dataset cut from the training takes with that `w` and `fs`, a
//! model trained on it with the plan's settings, and the thesis' protocols run from the
//! start of a take none of its rows came from. The punch table reads a cell's PA, PE and the
//! feet's skating while punching; the stepping table its SPE and FSE while stepping. A
//! window in both tables is trained once.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ringside_core::features::dataset::{DatasetError, DatasetParams, LabelledClip};
use ringside_core::io::take::Fingerprint;
use serde::{Deserialize, Serialize};

use crate::closed_loop::{CheckError, CheckPart, ClosedLoopCheck, between_epochs};
use crate::controller::ControllerError;
use crate::evaluate::{EvalSettings, Evaluation, HandScores};
use crate::model::{ModelError, RunRecord};
use crate::train::{Event, Flow, TrainConfig, TrainError, TrainingData, train_with};

/// A trajectory window: half-width `w` frames, sampled every `fs` frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Window {
    /// Half-width, frames.
    pub w: usize,
    /// Sample step, frames.
    pub fs: usize,
}

impl Window {
    /// The window with the same samples whose half-width is a whole number of steps:
    /// samples sit at `k * fs` for `|k| <= floor(w / fs)`, so w=14 fs=3 samples exactly
    /// what w=12 fs=3 does (0, ±3, ..., ±12), and trains the same model.
    #[must_use]
    pub fn effective(self) -> Self {
        Self {
            w: self.w / self.fs.max(1) * self.fs,
            fs: self.fs,
        }
    }

    /// The file-name key of the cell, `w14_fs3`.
    #[must_use]
    pub fn key(self) -> String {
        format!("w{}_fs{}", self.w, self.fs)
    }
}

impl std::fmt::Display for Window {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "w={} fs={}", self.w, self.fs)
    }
}

/// One of the thesis' two tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Table {
    /// 18 rows: w in 6, 8, ..., 16 and fs in 1, 2, 3 (the best punch model, w=14 fs=3, among
    /// them); PE, PA and FSE.
    Punch,
    /// 8 rows: w in 6, 8, 10, 12 and fs in 1, 2 (the best stepping model, w=10 fs=2, among
    /// them); SPE and FSE.
    Stepping,
}

impl Table {
    /// Both tables.
    pub const ALL: [Self; 2] = [Self::Punch, Self::Stepping];

    /// The table's name on the command line and in file names.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Punch => "punch",
            Self::Stepping => "stepping",
        }
    }

    /// The table of a name.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The table's windows in the order it prints them (w, then fs).
    #[must_use]
    pub fn windows(self) -> Vec<Window> {
        let (ws, fss): (&[usize], &[usize]) = match self {
            Self::Punch => (&[6, 8, 10, 12, 14, 16], &[1, 2, 3]),
            Self::Stepping => (&[6, 8, 10, 12], &[1, 2]),
        };
        ws.iter()
            .flat_map(|&w| fss.iter().map(move |&fs| Window { w, fs }))
            .collect()
    }

    /// The thesis' best model of this table and its figures, for the line under ours.
    #[must_use]
    pub fn thesis_best(self) -> &'static str {
        match self {
            Self::Punch => {
                "thesis, best punch model w=14 fs=3: PE 11.38 cm, PA 53.91 %, FSE 0.667 cm"
            }
            Self::Stepping => "thesis, best stepping model w=10 fs=2: SPE 33.61 cm, FSE 0.52 cm",
        }
    }
}

/// Every distinct sampling the tables need ([`Window::effective`]), each once, in order.
#[must_use]
pub fn cells(tables: &[Table]) -> Vec<Window> {
    let mut all: Vec<Window> = tables
        .iter()
        .flat_map(|t| t.windows())
        .map(Window::effective)
        .collect();
    all.sort_unstable();
    all.dedup();
    all
}

/// What every cell of a sweep is trained and evaluated with; a sweep folder keeps it, and a
/// rerun must ask for the same to reuse the cells already finished.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// Training settings (the preset with the sweep's epochs).
    pub training: TrainConfig,
    /// Dataset settings; each cell replaces the window.
    pub dataset: DatasetParams,
    /// The protocols run on the held-out take.
    pub evaluation: EvalSettings,
    /// The takes the rows are cut from.
    pub training_takes: Vec<Option<Fingerprint>>,
    /// The take the protocols run on; none of the rows came from it.
    pub held_out_take: Option<Fingerprint>,
}

impl SweepPlan {
    /// What differs from `other`, named for a message (`None`: the same plan).
    #[must_use]
    pub fn difference(&self, other: &Self) -> Option<&'static str> {
        if self.training != other.training {
            Some("training settings (preset or epochs)")
        } else if self.dataset != other.dataset {
            Some("dataset settings (mirroring, validation share)")
        } else if self.evaluation != other.evaluation {
            Some("evaluation settings")
        } else if self.training_takes != other.training_takes {
            Some("training takes")
        } else if self.held_out_take != other.held_out_take {
            Some("a held-out take")
        } else {
            None
        }
    }
}

/// One stepping trial's figures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepFigures {
    /// +1 forward, -1 backward.
    pub direction: f32,
    /// Stepping Path Error, cm.
    pub spe_cm: f64,
    /// Foot Skating Error, cm.
    pub fse_cm: f64,
    /// Distance covered along the asked direction, percent of the asked distance.
    pub progress_percent: f64,
}

/// A finished cell.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    /// Its window.
    pub window: Window,
    /// Training rows of its dataset (validation rows apart).
    pub train_rows: usize,
    /// Epochs trained.
    pub epochs: usize,
    /// The epoch whose weights were kept.
    pub kept_epoch: Option<usize>,
    /// Validation loss of the kept weights, when the dataset had validation rows.
    pub validation_loss: Option<f64>,
    /// Wall time of building the rows and training, seconds.
    pub train_seconds: f64,
    /// Wall time of the protocols, seconds.
    pub evaluate_seconds: f64,
    /// Punches at the uniform grid of targets.
    pub uniform: HandScores,
    /// Punches at the held-out take's own targets.
    pub dataset: HandScores,
    /// Foot Skating Error while punching, cm.
    pub punch_fse_cm: f64,
    /// Stepping forward and backward.
    pub steps: Vec<StepFigures>,
    /// Trials in which the controller refused a diverged prediction.
    pub diverged_trials: usize,
}

impl CellResult {
    /// The figures of an evaluation.
    #[must_use]
    pub fn of(window: Window, e: &Evaluation) -> Self {
        Self {
            window,
            train_rows: 0,
            epochs: 0,
            kept_epoch: None,
            validation_loss: None,
            train_seconds: 0.0,
            evaluate_seconds: 0.0,
            uniform: e.grid_score,
            dataset: e.dataset_score,
            punch_fse_cm: e.punch_fse_cm(),
            steps: e
                .steps
                .iter()
                .map(|s| StepFigures {
                    direction: s.direction,
                    spe_cm: s.spe_cm,
                    fse_cm: s.fse_cm,
                    progress_percent: 100.0 * s.share(),
                })
                .collect(),
            diverged_trials: e.diverged_trials().len(),
        }
    }

    /// The mean of `f` over the stepping trials (NaN without any).
    #[must_use]
    pub fn step_mean(&self, f: impl Fn(&StepFigures) -> f64) -> f64 {
        self.steps.iter().map(f).sum::<f64>() / self.steps.len() as f64
    }

    fn step(&self, direction: f32) -> Option<&StepFigures> {
        self.steps.iter().find(|s| s.direction == direction)
    }
}

/// Why a sweep or a cell could not go on.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// Reading or writing a file of the sweep folder failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The failure.
        source: std::io::Error,
    },
    /// A file of the sweep folder is not what the sweep writes.
    #[error("{}: not a sweep file Ringside can read ({message})", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What serde said.
        message: String,
    },
    /// The folder holds a sweep made with other settings.
    #[error(
        "{}: this folder holds a sweep made with different {what}; rerun with the same settings to continue it, or give another --out",
        path.display()
    )]
    OtherPlan {
        /// The plan file.
        path: PathBuf,
        /// What differs.
        what: &'static str,
    },
    /// The rows of a cell.
    #[error("{window}: {source}")]
    Dataset {
        /// The cell.
        window: Window,
        /// Why.
        source: DatasetError,
    },
    /// Training a cell.
    #[error("{window}: training: {source}")]
    Train {
        /// The cell.
        window: Window,
        /// Why.
        source: TrainError,
    },
    /// Setting up a cell's protocols.
    #[error("{window}: {source}")]
    Check {
        /// The cell.
        window: Window,
        /// Why.
        source: CheckError,
    },
    /// Running a cell's protocols.
    #[error("{window}: evaluation: {source}")]
    Controller {
        /// The cell.
        window: Window,
        /// Why.
        source: ControllerError,
    },
    /// Saving a cell's model.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// A sweep folder: `sweep.json` (the plan), `cells/KEY.json` (finished cells), and
/// `models/KEY.safetensors` with their run records.
#[derive(Clone, Debug)]
pub struct SweepStore {
    dir: PathBuf,
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), SweepError> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|e| SweepError::Corrupt {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    ringside_core::io::atomic::write_atomic(path, &bytes).map_err(|source| SweepError::Io {
        path: path.to_owned(),
        source,
    })
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, SweepError> {
    let bytes = std::fs::read(path).map_err(|source| SweepError::Io {
        path: path.to_owned(),
        source,
    })?;
    serde_json::from_slice(&bytes).map_err(|e| SweepError::Corrupt {
        path: path.to_owned(),
        message: e.to_string(),
    })
}

impl SweepStore {
    /// Opens `dir` for `plan`: a new folder takes the plan; one that holds a sweep must hold
    /// this plan.
    pub fn open(dir: &Path, plan: &SweepPlan) -> Result<Self, SweepError> {
        for sub in ["cells", "models"] {
            let path = dir.join(sub);
            std::fs::create_dir_all(&path).map_err(|source| SweepError::Io { path, source })?;
        }
        let plan_path = dir.join("sweep.json");
        if plan_path.exists() {
            let kept: SweepPlan = read_json(&plan_path)?;
            if let Some(what) = kept.difference(plan) {
                return Err(SweepError::OtherPlan {
                    path: plan_path,
                    what,
                });
            }
        } else {
            write_json(&plan_path, plan)?;
        }
        Ok(Self {
            dir: dir.to_owned(),
        })
    }

    fn cell_path(&self, window: Window) -> PathBuf {
        self.dir
            .join("cells")
            .join(format!("{}.json", window.key()))
    }

    /// Where a cell's model goes.
    #[must_use]
    pub fn model_path(&self, window: Window) -> PathBuf {
        self.dir
            .join("models")
            .join(format!("{}.safetensors", window.key()))
    }

    /// The finished cell of `window`, if there is one.
    pub fn finished(&self, window: Window) -> Result<Option<CellResult>, SweepError> {
        let path = self.cell_path(window);
        if !path.exists() {
            return Ok(None);
        }
        let cell: CellResult = read_json(&path)?;
        if cell.window != window {
            return Err(SweepError::Corrupt {
                path,
                message: format!("it holds the cell {}", cell.window),
            });
        }
        Ok(Some(cell))
    }

    /// Keeps a finished cell (atomically: an interrupted save leaves the cell unfinished).
    pub fn save(&self, cell: &CellResult) -> Result<(), SweepError> {
        write_json(&self.cell_path(cell.window), cell)
    }

    /// Writes the tables of `cells` as `TABLE_table.csv` and every cell with the plan as
    /// `sweep_results.json`; returns the files written.
    pub fn write_tables(
        &self,
        plan: &SweepPlan,
        tables: &[Table],
        cells: &[CellResult],
    ) -> Result<Vec<PathBuf>, SweepError> {
        let mut written = Vec::new();
        for &t in tables {
            let path = self.dir.join(format!("{}_table.csv", t.name()));
            ringside_core::io::atomic::write_atomic(&path, table_csv(t, cells).as_bytes())
                .map_err(|source| SweepError::Io {
                    path: path.clone(),
                    source,
                })?;
            written.push(path);
        }
        let path = self.dir.join("sweep_results.json");
        write_json(&path, &serde_json::json!({ "plan": plan, "cells": cells }))?;
        written.push(path);
        Ok(written)
    }
}

/// The training takes and the held-out take of a sweep.
#[derive(Clone, Copy, Debug)]
pub struct SweepTakes<'a> {
    /// Rows come from these.
    pub training: &'a [LabelledClip<'a>],
    /// The protocols run from this one's start.
    pub held_out: &'a LabelledClip<'a>,
}

/// Trains and evaluates one cell. `on_event` sees the training's events and may stop it;
/// a stopped cell gives `Ok(None)` and saves nothing.
pub fn run_cell(
    window: Window,
    takes: SweepTakes<'_>,
    plan: &SweepPlan,
    model_path: &Path,
    mut on_event: impl FnMut(&Event) -> Flow,
) -> Result<Option<CellResult>, SweepError> {
    let started = std::time::Instant::now();
    let params = DatasetParams {
        window_frames: window.w,
        step_frames: window.fs,
        ..plan.dataset.clone()
    };
    let dataset = ringside_core::features::dataset::dataset_from_takes(takes.training, &params)
        .map_err(|source| SweepError::Dataset { window, source })?;
    let data = TrainingData::from_dataset(&dataset)
        .map_err(|source| SweepError::Train { window, source })?;
    let layout = &dataset.header.layout;
    // Model selection reads the first training take's held-out end, never the take the
    // cell is judged on.
    let selection = ClosedLoopCheck::from_take(
        &takes.training[0],
        layout,
        CheckPart::HeldOut {
            fraction: params.validation_fraction,
        },
        between_epochs(),
    )
    .map_err(|source| SweepError::Check { window, source })?;
    let judge = ClosedLoopCheck::from_take(
        takes.held_out,
        layout,
        CheckPart::Whole { start: 0 },
        plan.evaluation.clone(),
    )
    .map_err(|source| SweepError::Check { window, source })?;
    let mut stopped = false;
    let model = train_with(
        &plan.training,
        &dataset.header,
        &data,
        None,
        Some(&selection),
        |event| {
            let flow = on_event(event);
            stopped |= flow == Flow::Stop;
            flow
        },
    )
    .map_err(|source| SweepError::Train { window, source })?;
    if stopped {
        return Ok(None);
    }
    model.save(model_path)?;
    RunRecord::of(&model.header).save_beside(model_path)?;
    let train_seconds = started.elapsed().as_secs_f64();
    let evaluation = judge
        .run(&model)
        .map_err(|source| SweepError::Controller { window, source })?;
    Ok(Some(CellResult {
        train_rows: dataset.header.train_rows,
        epochs: model.header.epochs,
        kept_epoch: model.header.kept.as_ref().map(|k| k.epoch),
        validation_loss: model
            .header
            .kept
            .as_ref()
            .map_or(model.header.final_validation_loss, |k| k.losses.1),
        train_seconds,
        evaluate_seconds: started.elapsed().as_secs_f64() - train_seconds,
        ..CellResult::of(window, &evaluation)
    }))
}

/// The table's rows that have a finished cell: (the row's window, the cell of its
/// sampling).
fn table_rows(table: Table, cells: &[CellResult]) -> Vec<(Window, &CellResult)> {
    table
        .windows()
        .into_iter()
        .filter_map(|w| {
            cells
                .iter()
                .find(|c| c.window == w.effective())
                .map(|c| (w, c))
        })
        .collect()
}

/// A row's window, marked when it samples like a smaller one (`14*` for w=14 fs=3, which
/// is w=12 fs=3's sampling).
fn row_w(w: Window) -> String {
    if w.effective() == w {
        w.w.to_string()
    } else {
        format!("{}*", w.w)
    }
}

/// One figure column of a sweep table, as printed and as written to CSV.
struct Column {
    /// Printed header, right-aligned to `width`.
    head: &'static str,
    width: usize,
    /// Decimals printed (the CSV always has 4).
    decimals: usize,
    csv: &'static str,
    /// `None` prints `-` and leaves the CSV cell empty.
    value: fn(&CellResult) -> Option<f64>,
}

const fn column(
    head: &'static str,
    width: usize,
    decimals: usize,
    csv: &'static str,
    value: fn(&CellResult) -> Option<f64>,
) -> Column {
    Column {
        head,
        width,
        decimals,
        csv,
        value,
    }
}

/// The punch table's columns: the thesis' own three, then ours.
const PUNCH_COLUMNS: [Column; 9] = [
    column("PE (cm)", 8, 2, "pe_cm", |c| c.uniform.all.error_cm),
    column("PA (%)", 7, 2, "pa_percent", |c| {
        Some(c.uniform.all.accuracy_percent)
    }),
    column("FSE (cm)", 8, 3, "fse_cm", |c| Some(c.punch_fse_cm)),
    column("PE hits", 7, 2, "pe_hits_cm", |c| {
        c.uniform.all.hit_error_cm
    }),
    column("PA left", 7, 1, "pa_left_percent", |c| {
        Some(c.uniform.left.accuracy_percent)
    }),
    column("PA right", 8, 1, "pa_right_percent", |c| {
        Some(c.uniform.right.accuracy_percent)
    }),
    column("PE left", 7, 2, "pe_left_cm", |c| c.uniform.left.error_cm),
    column("PE right", 8, 2, "pe_right_cm", |c| {
        c.uniform.right.error_cm
    }),
    column("dataset PA", 10, 1, "dataset_pa_percent", |c| {
        Some(c.dataset.all.accuracy_percent)
    }),
];

/// The stepping table's columns: the thesis' own two, then ours.
const STEPPING_COLUMNS: [Column; 6] = [
    column("SPE (cm)", 8, 2, "spe_cm", |c| {
        Some(c.step_mean(|s| s.spe_cm))
    }),
    column("FSE (cm)", 8, 3, "fse_cm", |c| {
        Some(c.step_mean(|s| s.fse_cm))
    }),
    column("SPE fwd", 7, 1, "spe_forward_cm", |c| {
        c.step(1.0).map(|s| s.spe_cm)
    }),
    column("SPE back", 8, 1, "spe_backward_cm", |c| {
        c.step(-1.0).map(|s| s.spe_cm)
    }),
    column("fwd (% of asked)", 16, 1, "forward_percent_of_asked", |c| {
        c.step(1.0).map(|s| s.progress_percent)
    }),
    column(
        "back (% of asked)",
        17,
        1,
        "backward_percent_of_asked",
        |c| c.step(-1.0).map(|s| s.progress_percent),
    ),
];

/// A table's columns and how many of them the thesis prints (ours follow a `|`).
fn columns(table: Table) -> (&'static [Column], usize) {
    match table {
        Table::Punch => (&PUNCH_COLUMNS, 3),
        Table::Stepping => (&STEPPING_COLUMNS, 2),
    }
}

/// The table as the thesis prints it (one row per window), our extra columns after its own.
#[must_use]
pub fn table_text(table: Table, cells: &[CellResult]) -> String {
    let (columns, thesis) = columns(table);
    let line = |w: &str, fs: &str, cells: &mut dyn Iterator<Item = String>| {
        let mut line = format!("{w:>3}  {fs:>2}");
        for ((i, col), text) in columns.iter().enumerate().zip(cells) {
            line.push_str(if i == thesis { "  | " } else { "  " });
            let _ = write!(line, "{text:>width$}", width = col.width);
        }
        line.push('\n');
        line
    };
    let mut out = line("w", "fs", &mut columns.iter().map(|c| c.head.to_owned()));
    for (w, c) in table_rows(table, cells) {
        out.push_str(&line(
            &row_w(w),
            &w.fs.to_string(),
            &mut columns.iter().map(|col| {
                (col.value)(c).map_or("-".to_owned(), |v| format!("{v:.*}", col.decimals))
            }),
        ));
    }
    if table.windows().iter().any(|w| w.effective() != *w) {
        out.push_str(
            "  (* samples only what w = floor(w / fs) * fs would, and shares the model of any row that samples so)\n",
        );
    }
    out
}

/// The table as CSV (header row, one row per finished window).
#[must_use]
pub fn table_csv(table: Table, cells: &[CellResult]) -> String {
    let (columns, _) = columns(table);
    let names: Vec<&str> = columns.iter().map(|c| c.csv).collect();
    let mut out = format!(
        "w,fs,sampled_w,{},train_rows,epochs,train_s\n",
        names.join(",")
    );
    for (w, c) in table_rows(table, cells) {
        let figures: Vec<String> = columns
            .iter()
            .map(|col| (col.value)(c).map_or(String::new(), |v| format!("{v:.4}")))
            .collect();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{:.1}",
            w.w,
            w.fs,
            c.window.w,
            figures.join(","),
            c.train_rows,
            c.epochs,
            c.train_seconds
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{Table, Window, cells};

    #[test]
    fn the_tables_have_the_thesis_row_counts_and_best_windows() {
        let punch = Table::Punch.windows();
        let stepping = Table::Stepping.windows();
        assert_eq!((punch.len(), stepping.len()), (18, 8));
        assert!(punch.contains(&Window { w: 14, fs: 3 }));
        assert!(stepping.contains(&Window { w: 10, fs: 2 }));
        // w=8 fs=3 samples as w=6 fs=3 does (0, ±3, ±6), w=14 fs=3 as w=12 fs=3: the punch
        // table has 16 distinct samplings, and every stepping window is one of them.
        assert_eq!(Window { w: 14, fs: 3 }.effective(), Window { w: 12, fs: 3 });
        assert_eq!(Window { w: 10, fs: 2 }.effective(), Window { w: 10, fs: 2 });
        assert_eq!(cells(&[Table::Punch]).len(), 16);
        assert_eq!(cells(&[Table::Punch, Table::Stepping]).len(), 16);
        assert_eq!(cells(&[Table::Stepping]).len(), 8);
        assert!(punch.iter().all(|w| w.fs <= w.w));
        assert_eq!(Window { w: 14, fs: 3 }.key(), "w14_fs3");
    }
}

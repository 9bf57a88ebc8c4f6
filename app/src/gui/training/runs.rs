//! Training runs as records: the run files (`MODEL.run.json`) in the model's
//! folder, listed on a worker every few seconds, their loss curves overlaid for the ones
//! ticked (log scale at will: how the thesis chose lr, K and the hidden size), and the
//! sweep launcher's grid of values (lr x K x hidden) turned into queued runs.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use egui::Ui;
use egui_plot::{Legend, Line, PlotPoints};

use crate::gui::plots;
use ringside_trainer::model::RunRecord;
use ringside_trainer::train::TrainConfig;

use crate::gui::jobs::{BackgroundJob, Polled};

/// How often the folder is read again.
const RESCAN_EVERY: Duration = Duration::from_secs(3);

/// One run file.
#[derive(Clone, Debug, PartialEq)]
pub struct RunEntry {
    /// The run file.
    pub path: PathBuf,
    /// Its model's name.
    pub name: String,
    /// The record.
    pub record: RunRecord,
}

impl RunEntry {
    /// A number from the record's training settings (`optimizer.learning_rate`, ...).
    fn setting(&self, path: &[&str]) -> Option<f64> {
        path.iter()
            .try_fold(&self.record.training, |v, k| v.get(k))?
            .as_f64()
    }
}

/// The run files in `dir`, by name (unreadable ones left out).
#[must_use]
pub fn list_runs(dir: &Path) -> Vec<RunEntry> {
    let Ok(read) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut runs: Vec<RunEntry> = read
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().ends_with(".run.json"))
        })
        .filter_map(|path| {
            let record: RunRecord = serde_json::from_slice(&std::fs::read(&path).ok()?).ok()?;
            let name = path
                .file_name()?
                .to_string_lossy()
                .trim_end_matches(".run.json")
                .to_owned();
            Some(RunEntry { path, name, record })
        })
        .collect();
    runs.sort_by(|a, b| a.name.cmp(&b.name));
    runs
}

/// The runs list of the Train tab.
#[derive(Default)]
pub struct RunsPanel {
    dir: Option<PathBuf>,
    scanned: Option<Instant>,
    scan: Option<BackgroundJob<Vec<RunEntry>>>,
    /// The runs found.
    pub runs: Vec<RunEntry>,
    /// The run files whose curves are drawn.
    pub ticked: BTreeSet<PathBuf>,
    /// Losses on a log scale.
    pub log_scale: bool,
}

impl RunsPanel {
    /// Reads `dir` again when it changed or a few seconds passed (on a worker).
    pub fn refresh(&mut self, dir: &Path, ctx: &egui::Context) {
        if let Some(scan) = self.scan.as_ref() {
            match scan.poll() {
                Polled::Message(runs) => {
                    self.runs = runs;
                    self.scan = None;
                }
                Polled::Finished => self.scan = None,
                Polled::Empty => return,
            }
        }
        let stale = self.dir.as_deref() != Some(dir)
            || self.scanned.is_none_or(|t| t.elapsed() >= RESCAN_EVERY);
        if stale {
            self.dir = Some(dir.to_owned());
            self.scanned = Some(Instant::now());
            let (dir, wake) = (dir.to_owned(), ctx.clone());
            self.scan = BackgroundJob::spawn(
                "ringside-runs",
                move || wake.request_repaint(),
                move |out| out.send(list_runs(&dir)),
            )
            .ok();
        }
        ctx.request_repaint_after(RESCAN_EVERY);
    }
}

/// The runs table (tick to draw) and the overlaid loss curves.
pub fn runs_ui(ui: &mut Ui, panel: &mut RunsPanel) {
    let dir = panel
        .dir
        .as_ref()
        .map_or_else(String::new, |d| d.display().to_string());
    ui.heading("Runs");
    if panel.runs.is_empty() {
        ui.weak(format!("No run records (MODEL.run.json) in {dir} yet."));
        return;
    }
    ui.label(format!(
        "{} in {dir}",
        super::plural(panel.runs.len(), "run", "runs")
    ));
    egui::Grid::new("runs_table").striped(true).show(ui, |ui| {
        for h in [
            "",
            "run",
            "epochs",
            "K",
            "hidden",
            "lr",
            "validation",
            "kept",
            "time",
        ] {
            ui.strong(h);
        }
        ui.end_row();
        for run in &panel.runs {
            let mut on = panel.ticked.contains(&run.path);
            if ui.checkbox(&mut on, "").changed() {
                if on {
                    panel.ticked.insert(run.path.clone());
                } else {
                    panel.ticked.remove(&run.path);
                }
            }
            ui.label(&run.name);
            ui.label(format!("{}", run.record.epochs));
            let number = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v}"));
            ui.label(number(run.setting(&["experts"])));
            ui.label(number(run.setting(&["hidden"])));
            ui.label(
                run.setting(&["optimizer", "learning_rate"])
                    .map_or("-".to_owned(), |v| format!("{v:.0e}")),
            );
            ui.label(
                run.record
                    .history
                    .last()
                    .and_then(|e| e.validation_loss)
                    .map_or("-".to_owned(), |v| format!("{v:.5}")),
            );
            ui.label(
                run.record
                    .kept
                    .as_ref()
                    .map_or("-".to_owned(), |k| format!("epoch {}", k.epoch)),
            );
            ui.label(
                run.record
                    .wall_time_s
                    .map_or("-".to_owned(), |s| format!("{s:.0} s")),
            );
            ui.end_row();
        }
    });
    ui.checkbox(&mut panel.log_scale, "Log scale (log10 of the loss)");
    let log = panel.log_scale;
    let y = |v: f64| if log { v.max(1e-12).log10() } else { v };
    plots::panel_plot("runs_losses")
        .height(180.0)
        .legend(Legend::default())
        .show(ui, |plot| {
            let ticked: Vec<_> = panel
                .runs
                .iter()
                .filter(|r| panel.ticked.contains(&r.path))
                .collect();
            for (i, run) in ticked.iter().enumerate() {
                let points = |f: &dyn Fn(&ringside_trainer::model::EpochRecord) -> Option<f64>| {
                    run.record
                        .history
                        .iter()
                        .filter_map(|e| f(e).map(|v| [e.epoch as f64, y(v)]))
                        .collect::<Vec<[f64; 2]>>()
                };
                let (train, validation) = plots::loss_colors(i, ticked.len());
                plot.line(
                    Line::new(
                        format!("{} validation", run.name),
                        PlotPoints::from(points(&|e| e.validation_loss)),
                    )
                    .color(validation),
                );
                plot.line(
                    Line::new(
                        format!("{} train", run.name),
                        PlotPoints::from(points(&|e| Some(e.train_loss))),
                    )
                    .color(train)
                    .style(plots::TRAIN_STYLE),
                );
            }
        });
}

/// Numbers in a comma-separated list (`"0.001, 3e-4"`), or what is wrong with it.
pub fn parse_list<T: std::str::FromStr>(text: &str, what: &str) -> Result<Vec<T>, String> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse()
                .map_err(|_| format!("{what}: `{s}` is not a number"))
        })
        .collect::<Result<Vec<T>, String>>()
        .and_then(|v| {
            if v.is_empty() {
                Err(format!("{what}: give at least one value"))
            } else {
                Ok(v)
            }
        })
}

/// Every combination of the sweep's values, each a config from `base` and the model path
/// it writes: `OUT` with `.lrL_kK_hH` before the extension.
pub fn sweep_runs(
    base: &TrainConfig,
    out: &Path,
    learning_rates: &[f64],
    experts: &[usize],
    hidden: &[usize],
) -> Result<Vec<(TrainConfig, PathBuf)>, String> {
    let mut runs = Vec::new();
    for &lr in learning_rates {
        for &k in experts {
            for &h in hidden {
                let mut c = base.clone();
                c.optimizer.learning_rate = lr;
                c.experts = k;
                c.hidden = h;
                c.validate()
                    .map_err(|e| format!("lr {lr}, K {k}, hidden {h}: {e}"))?;
                let stem = out
                    .file_stem()
                    .map_or_else(|| "model".to_owned(), |s| s.to_string_lossy().into_owned());
                let path = out.with_file_name(format!("{stem}.lr{lr}_k{k}_h{h}.safetensors"));
                runs.push((c, path));
            }
        }
    }
    Ok(runs)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two learning rates, two expert counts and one hidden size are four runs, each
    /// named by its values; a bad value is named.
    #[test]
    fn a_sweep_is_every_combination_named_by_its_values() {
        let lr: Vec<f64> = parse_list("0.001, 3e-4", "lr").unwrap();
        let k: Vec<usize> = parse_list("4,8", "K").unwrap();
        let h: Vec<usize> = parse_list("64", "hidden").unwrap();
        let runs = sweep_runs(
            &TrainConfig::quick(),
            Path::new("/d/take.model.safetensors"),
            &lr,
            &k,
            &h,
        )
        .unwrap();
        assert_eq!(runs.len(), 4);
        assert_eq!(
            runs[1].1,
            Path::new("/d/take.model.lr0.001_k8_h64.safetensors")
        );
        assert_eq!(runs[3].0.experts, 8);
        assert!((runs[3].0.optimizer.learning_rate - 3e-4).abs() < 1e-12);
        assert_eq!(
            parse_list::<usize>("4, x", "K").unwrap_err(),
            "K: `x` is not a number"
        );
        assert!(parse_list::<usize>(" ", "K").is_err());
    }
}

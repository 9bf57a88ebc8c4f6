//! `ringside sweep`: the thesis' (w, fs) tables in one command. Every window of the punch
//! table (18 rows) and the stepping table (8 rows) is a cell: rows cut with that window from
//! the training takes (synthesized sparring or labelled takes), a model trained on them, and
//! the protocols run on a take none of the rows came from. Finished cells are kept in the
//! sweep folder and skipped on a rerun; Ctrl-C ends the cell under way without keeping it.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Context as _;
use clap::Args;
use ringside_core::features::dataset::DatasetParams;
use ringside_trainer::evaluate::EvalSettings;
use ringside_trainer::sweep::{
    CellResult, SweepPlan, SweepStore, SweepTakes, Table, Window, cells, run_cell, table_text,
};
use ringside_trainer::train::{Event, Flow, TrainConfig};

/// Arguments of `ringside sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The sweep folder: its plan, finished cells, their models, the tables.
    #[arg(long)]
    pub out: PathBuf,
    /// Which tables: punch, stepping or both.
    #[arg(long, default_value = "both")]
    pub table: String,
    /// Only these windows of the tables, as W:FS pairs (`14:3,10:2`).
    #[arg(long, value_delimiter = ',')]
    pub windows: Vec<String>,
    /// Minutes of synthesized sparring to train on (ignored with --takes).
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Seed of the synthesized training take; the held-out take uses the next seed.
    #[arg(long, default_value_t = 21)]
    pub seed: u64,
    /// Minutes of the synthesized held-out take.
    #[arg(long, default_value_t = 3.0)]
    pub held_minutes: f64,
    /// Labelled takes to train on instead of synthesized sparring.
    #[arg(long, num_args = 1.., requires = "held")]
    pub takes: Vec<PathBuf>,
    /// The labelled take the protocols run on (with --takes); none of its frames is trained on.
    #[arg(long, requires = "takes")]
    pub held: Option<PathBuf>,
    /// Training settings: thesis, mann or quick.
    #[arg(long, default_value = "thesis")]
    pub preset: String,
    /// Epochs per cell.
    #[arg(long, default_value_t = 20)]
    pub epochs: usize,
    /// Train on the takes as recorded only, without their left/right mirror images.
    #[arg(long)]
    pub no_mirror: bool,
    /// Print the cells (index, w:fs) the other flags choose, one per line, and exit: what a
    /// cluster scheduler (a Slurm array, Ray) needs to hand out `--cell N`.
    #[arg(long, conflicts_with = "cell")]
    pub list_cells: bool,
    /// Run only cell N (0-based, as `--list-cells` numbers them). Runs of different cells
    /// may share the sweep folder at once; each keeps its cell in `cells/`, and the tables
    /// are written with every cell finished so far.
    #[arg(long)]
    pub cell: Option<usize>,
}

impl SweepArgs {
    fn tables(&self) -> anyhow::Result<Vec<Table>> {
        match self.table.as_str() {
            "both" => Ok(Table::ALL.to_vec()),
            name => Table::from_name(name)
                .map(|t| vec![t])
                .with_context(|| format!("--table `{name}`: expected punch, stepping or both")),
        }
    }

    /// The samplings to run: the tables', narrowed to `--windows` (each as its
    /// [`Window::effective`] sampling, once).
    fn windows(&self, tables: &[Table]) -> anyhow::Result<Vec<Window>> {
        if self.windows.is_empty() {
            return Ok(cells(tables));
        }
        let rows: Vec<Window> = tables.iter().flat_map(|t| t.windows()).collect();
        let mut chosen = Vec::new();
        for text in &self.windows {
            let parsed = text.split_once(':').and_then(|(w, fs)| {
                Some(Window {
                    w: w.trim().parse().ok()?,
                    fs: fs.trim().parse().ok()?,
                })
            });
            let window =
                parsed.with_context(|| format!("--windows `{text}`: expected W:FS, e.g. 14:3"))?;
            if !rows.contains(&window) {
                anyhow::bail!(
                    "--windows {text}: not a row of the chosen tables (w 6 to 16 in steps of 2; fs 1 to 3 for punches, 1 or 2 for stepping)"
                );
            }
            if !chosen.contains(&window.effective()) {
                chosen.push(window.effective());
            }
        }
        Ok(chosen)
    }
}

/// A labelled take a sweep reads, with its name.
struct SweepTake {
    name: String,
    take: super::LabelledTake,
}

/// Synthesizes (once) and labels a sparring take in the sweep folder's `data/`.
fn synthesized(dir: &Path, minutes: f64, seed: u64) -> anyhow::Result<PathBuf> {
    let path = dir
        .join("data")
        .join(format!("sparring_{minutes}min_seed{seed}.bvh"));
    let take_file = ringside_core::io::take::take_path(&path);
    if path.is_file() && take_file.is_file() {
        return Ok(path);
    }
    let params = ringside_core::synth::SynthParams {
        minutes,
        seed,
        ..ringside_core::synth::SynthParams::default()
    };
    let data = dir.join("data");
    std::fs::create_dir_all(&data).with_context(|| format!("creating {}", data.display()))?;
    let take = ringside_core::synth::synthesize(&params)
        .map_err(|e| anyhow::anyhow!("synthesizing {minutes} minutes (seed {seed}): {e}"))?;
    ringside_core::synth::write_take(&take, &path, false)
        .with_context(|| format!("writing {}", path.display()))?;
    let opened = ringside_core::io::take::open_take(&path, &ringside_core::LoadOptions::default())?;
    let mut labels = opened.take;
    super::annotate::label_take(&opened.capture, opened.fingerprint, &mut labels)?;
    ringside_core::io::take::save_take(&take_file, &labels)?;
    println!(
        "synthesized and labelled {} ({minutes} min, seed {seed}: {} labels)",
        path.display(),
        labels.labels.len()
    );
    Ok(path)
}

fn open(path: &Path) -> anyhow::Result<SweepTake> {
    Ok(SweepTake {
        name: path.display().to_string(),
        take: super::open_labelled(path)?,
    })
}

fn cell_line(c: &CellResult) -> String {
    let u = &c.uniform.all;
    format!(
        "PA {:.1} %, PE {} cm (uniform targets); SPE {:.1} cm, FSE {:.3} cm stepping, {:.3} cm punching; trained {:.0} s, evaluated {:.0} s{}",
        u.accuracy_percent,
        u.error_cm.map_or("-".to_owned(), |e| format!("{e:.2}")),
        c.step_mean(|s| s.spe_cm),
        c.step_mean(|s| s.fse_cm),
        c.punch_fse_cm,
        c.train_seconds,
        c.evaluate_seconds,
        if c.diverged_trials > 0 {
            format!(", {} trials hit the divergence guard", c.diverged_trials)
        } else {
            String::new()
        }
    )
}

fn minutes_text(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else {
        format!("{:.0} min", s / 60.0)
    }
}
/// The training of every cell: the preset with `--epochs`, no checkpoints (a cell is short
/// and its result is kept whole or not at all); the synthesized takes' lengths checked.
fn cell_training(args: &SweepArgs) -> anyhow::Result<TrainConfig> {
    let mut training = TrainConfig::preset(&args.preset)
        .with_context(|| format!("--preset `{}`: expected thesis, mann or quick", args.preset))?;
    if args.epochs == 0 || args.epochs > 10_000 {
        anyhow::bail!("--epochs {}: expected 1 to 10000", args.epochs);
    }
    training.epochs = args.epochs;
    training.checkpoint_every = 0;
    training.checkpoint_path = None;
    if args.takes.is_empty() {
        for (flag, m) in [
            ("--minutes", args.minutes),
            ("--held-minutes", args.held_minutes),
        ] {
            if !(m.is_finite() && (0.1..=600.0).contains(&m)) {
                anyhow::bail!("{flag} {m}: expected 0.1 to 600 minutes");
            }
        }
    }
    Ok(training)
}

/// The training takes and the held-out take: the ones given, or two synthesized into the
/// output folder (seeds `--seed` and the next).
fn sweep_takes(args: &SweepArgs) -> anyhow::Result<(Vec<PathBuf>, PathBuf)> {
    if args.takes.is_empty() {
        let next = args.seed.checked_add(1).context("--seed: too large")?;
        Ok((
            vec![synthesized(&args.out, args.minutes, args.seed)?],
            synthesized(&args.out, args.held_minutes, next)?,
        ))
    } else {
        let held = args.held.clone().context("--takes needs --held TAKE")?;
        Ok((args.takes.clone(), held))
    }
}

/// Each table with the rows finished so far, beside the thesis' best.
fn print_tables(tables: &[Table], finished: &[CellResult]) {
    for &t in tables {
        println!(
            "{} table ({} of {} rows):",
            t.name(),
            t.windows()
                .iter()
                .filter(|w| finished.iter().any(|c| c.window == w.effective()))
                .count(),
            t.windows().len()
        );
        print!("{}", table_text(t, finished));
        println!("({})\n", t.thesis_best());
    }
}

/// The training takes and the held-out take, opened. Refuses a table that would replace
/// a file the sweep reads, and a held-out take that is also a training take.
fn sweep_inputs(args: &SweepArgs, tables: &[Table]) -> anyhow::Result<(Vec<SweepTake>, SweepTake)> {
    let (train_paths, held_path) = sweep_takes(args)?;
    let inputs: Vec<(&str, PathBuf)> = train_paths
        .iter()
        .chain([&held_path])
        .flat_map(|t| {
            [
                ("a capture the sweep reads", t.clone()),
                (
                    "a take file the sweep reads",
                    ringside_core::io::take::take_path(t),
                ),
            ]
        })
        .collect();
    for t in tables {
        super::outputs::refuse_overwrite(
            &args.out.join(format!("{}_table.csv", t.name())),
            "the sweep's table",
            &inputs,
        )?;
    }
    let opened: Vec<SweepTake> = train_paths
        .iter()
        .map(|p| open(p))
        .collect::<anyhow::Result<_>>()?;
    let held = open(&held_path)?;
    if opened
        .iter()
        .any(|t| t.take.fingerprint == held.take.fingerprint)
    {
        anyhow::bail!(
            "--held {}: it is also a training take; the protocols must run on a take the models never saw",
            held_path.display()
        );
    }
    Ok((opened, held))
}

/// Where a cell's training stands, for its progress line: the cell's and the sweep's ETA
/// (the cells after it at the mean of those run so far, or at this one's estimate).
struct CellProgress<'a> {
    cell_start: Instant,
    batches_done: usize,
    epochs: usize,
    cells_after: usize,
    run_seconds: &'a [f64],
}

impl CellProgress<'_> {
    fn print(&self, label: &str, epoch: usize, batch: usize, batches: usize, loss: f64) {
        let epochs = self.epochs;
        let per = self.cell_start.elapsed().as_secs_f64() / self.batches_done as f64;
        let cell_left = per * ((epochs - epoch) * batches - batch) as f64;
        let cell_total = self.cell_start.elapsed().as_secs_f64() + cell_left;
        let mean = if self.run_seconds.is_empty() {
            cell_total
        } else {
            self.run_seconds.iter().sum::<f64>() / self.run_seconds.len() as f64
        };
        let sweep_left = cell_left + mean * self.cells_after as f64;
        print!(
            "\r{label}: epoch {}/{epochs} batch {batch}/{batches} loss {loss:.4}; cell ETA {}, sweep ETA {}   ",
            epoch + 1,
            minutes_text(cell_left),
            minutes_text(sweep_left)
        );
        let _ = std::io::stdout().flush();
    }
}

/// Runs `ringside sweep`.
pub fn run(args: &SweepArgs) -> anyhow::Result<ExitCode> {
    let tables = args.tables()?;
    let all_windows = args.windows(&tables)?;
    if args.list_cells {
        for (i, w) in all_windows.iter().enumerate() {
            println!("{i} {}:{}", w.w, w.fs);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let windows = match args.cell {
        None => all_windows.clone(),
        Some(n) => vec![*all_windows.get(n).with_context(|| {
            format!(
                "--cell {n}: the chosen tables have cells 0 to {} (see --list-cells)",
                all_windows.len().saturating_sub(1)
            )
        })?],
    };
    let training = cell_training(args)?;
    super::outputs::check_writable(&args.out.join("sweep.json"))?;
    let (opened, held) = sweep_inputs(args, &tables)?;
    let plan = SweepPlan {
        training,
        dataset: DatasetParams {
            mirror: !args.no_mirror,
            ..DatasetParams::default()
        },
        evaluation: EvalSettings::default(),
        training_takes: opened
            .iter()
            .map(|t| Some(t.take.fingerprint.clone()))
            .collect(),
        held_out_take: Some(held.take.fingerprint.clone()),
    };
    let store = SweepStore::open(&args.out, &plan)?;
    let labelled: Vec<_> = opened.iter().map(|t| t.take.as_labelled(&t.name)).collect();
    let held_labelled = held.take.as_labelled(&held.name);
    let takes = SweepTakes {
        training: &labelled,
        held_out: &held_labelled,
    };

    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("installing the Ctrl-C handler")?;

    let mut finished: Vec<CellResult> = Vec::new();
    let mut todo = Vec::new();
    for &w in &windows {
        match store.finished(w)? {
            Some(c) => finished.push(c),
            None => todo.push(w),
        }
    }
    println!(
        "sweep of {} cells in {}: {} finished before, {} to run ({} epochs of the {} preset each; protocols on {})",
        windows.len(),
        args.out.display(),
        finished.len(),
        todo.len(),
        args.epochs,
        args.preset,
        held.name
    );
    let started = Instant::now();
    let mut run_seconds: Vec<f64> = Vec::new();
    for (i, &window) in todo.iter().enumerate() {
        let cell_start = Instant::now();
        let model_path = store.model_path(window);
        let label = format!("[{}/{}] {window}", i + 1, todo.len());
        let (epochs, mut batches_done) = (args.epochs, 0usize);
        let result = run_cell(window, takes, &plan, &model_path, |event| {
            if let Event::Batch {
                epoch,
                batch,
                batches,
                loss,
            } = event
            {
                batches_done += 1;
                if batch % 50 == 0 {
                    let progress = CellProgress {
                        cell_start,
                        batches_done,
                        epochs,
                        cells_after: todo.len() - i - 1,
                        run_seconds: &run_seconds,
                    };
                    progress.print(&label, *epoch, *batch, *batches, *loss);
                }
            }
            if interrupted.load(Ordering::SeqCst) {
                Flow::Stop
            } else {
                Flow::Continue
            }
        })?;
        let Some(cell) = result else {
            break;
        };
        store.save(&cell)?;
        println!("\r{label}: {}", cell_line(&cell));
        run_seconds.push(cell_start.elapsed().as_secs_f64());
        finished.push(cell);
        if interrupted.load(Ordering::SeqCst) {
            break;
        }
    }
    // The tables hold every cell finished so far, also those other runs sharing the
    // folder finished (`--cell`).
    for &w in &all_windows {
        if !finished.iter().any(|c| c.window == w)
            && let Some(c) = store.finished(w)?
        {
            finished.push(c);
        }
    }
    finished.sort_by_key(|c| c.window);
    println!();
    print_tables(&tables, &finished);
    for path in store.write_tables(&plan, &tables, &finished)? {
        println!("wrote {}", path.display());
    }
    if interrupted.load(Ordering::SeqCst) {
        println!(
            "interrupted after {}: {} of {} cells finished and kept; rerun the same command to continue",
            minutes_text(started.elapsed().as_secs_f64()),
            finished.len(),
            all_windows.len()
        );
        return Ok(ExitCode::from(130));
    }
    println!(
        "{} cells run in {}",
        run_seconds.len(),
        minutes_text(started.elapsed().as_secs_f64())
    );
    Ok(ExitCode::SUCCESS)
}

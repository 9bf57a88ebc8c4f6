//! `ringside dataset`: cut the thesis' X/G/Y rows from labelled takes and write a dataset
//! folder (header.json and `.npy` matrices).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use ringside_core::features::dataset::{DatasetBuilder, DatasetFiles, DatasetParams, EdgeMode};

/// Arguments of `ringside dataset`.
#[derive(Debug, Args)]
pub struct DatasetArgs {
    /// Captures whose take files hold labels (`ringside annotate` makes them); a folder
    /// stands for every labelled capture in it, a `.txt` or `.list` file for the captures
    /// it lists (one per line, relative to its folder; `#` starts a comment).
    #[arg(required = true)]
    pub takes: Vec<PathBuf>,
    /// Trajectory half-width, frames.
    #[arg(long, default_value_t = 14)]
    pub w: usize,
    /// Sample step, frames.
    #[arg(long, default_value_t = 3)]
    pub fs: usize,
    /// Add the left/right mirrored copy of every take.
    #[arg(long)]
    pub mirror: bool,
    /// Pad take ends by mirroring time instead of skipping their frames.
    #[arg(long)]
    pub pad: bool,
    /// Fraction of each take kept for validation (its last block).
    #[arg(long, default_value_t = 0.1)]
    pub validation: f64,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// The captures `arguments` name: themselves, a folder's labelled captures (sorted by
/// name; captures without a take file are skipped with a note), a list file's lines. A
/// capture named twice is refused (its rows would count twice).
pub fn expand_takes(arguments: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    use ringside_core::io::take::take_path;
    let mut out: Vec<PathBuf> = Vec::new();
    for arg in arguments {
        let ext = arg
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        if arg.is_dir() {
            let mut found = Vec::new();
            let mut unlabelled = 0;
            let entries = std::fs::read_dir(arg)
                .map_err(|e| anyhow::anyhow!("{}: cannot list the folder: {e}", arg.display()))?;
            for entry in entries {
                let path = entry
                    .map_err(|e| anyhow::anyhow!("{}: cannot list the folder: {e}", arg.display()))?
                    .path();
                if path.is_file() && ringside_core::CaptureFormat::from_path(&path).is_some() {
                    if take_path(&path).is_file() {
                        found.push(path);
                    } else {
                        unlabelled += 1;
                    }
                }
            }
            found.sort();
            if unlabelled > 0 {
                eprintln!(
                    "note: {}: {unlabelled} captures without a take file left out (label them with `ringside annotate`)",
                    arg.display()
                );
            }
            if found.is_empty() {
                anyhow::bail!(
                    "{}: no labelled capture in the folder (a capture with its take file beside it)",
                    arg.display()
                );
            }
            out.extend(found);
        } else if matches!(ext.as_deref(), Some("txt" | "list")) {
            let text = super::read_text_file(arg)?;
            let base = arg.parent().unwrap_or_else(|| std::path::Path::new("."));
            let before = out.len();
            for (n, line) in text.lines().enumerate() {
                let line = line.split('#').next().unwrap_or("").trim();
                if line.is_empty() {
                    continue;
                }
                let path = base.join(line);
                if !path.is_file() {
                    anyhow::bail!(
                        "{} line {}: `{line}` is not a file ({})",
                        arg.display(),
                        n + 1,
                        path.display()
                    );
                }
                out.push(path);
            }
            if out.len() == before {
                anyhow::bail!("{}: the list names no capture", arg.display());
            }
        } else {
            out.push(arg.clone());
        }
    }
    for (i, a) in out.iter().enumerate() {
        if let Some(b) = out[..i].iter().find(|b| super::outputs::same_file(a, b)) {
            anyhow::bail!(
                "{} is named twice (also as {}); its rows would count twice",
                a.display(),
                b.display()
            );
        }
    }
    Ok(out)
}

/// Runs `ringside dataset`.
pub fn run(args: &DatasetArgs) -> anyhow::Result<ExitCode> {
    let take_paths = expand_takes(&args.takes)?;
    let params = DatasetParams {
        window_frames: args.w,
        step_frames: args.fs,
        mirror: args.mirror,
        edges: if args.pad {
            EdgeMode::Mirror
        } else {
            EdgeMode::Skip
        },
        validation_fraction: args.validation,
        ..DatasetParams::default()
    };
    let inputs: Vec<(&str, PathBuf)> = take_paths
        .iter()
        .flat_map(|t| {
            [
                ("a source capture", t.clone()),
                ("a source take file", ringside_core::io::take::take_path(t)),
            ]
        })
        .collect();
    for name in ringside_core::features::dataset::FILES
        .iter()
        .chain(&["header.json"])
    {
        super::outputs::refuse_overwrite(&args.out.join(name), "--out", &inputs)?;
    }
    // One take in memory at a time: its rows go to the folder's files as they are cut.
    let started = std::time::Instant::now();
    let mut builder: Option<DatasetBuilder<DatasetFiles>> = None;
    // The next take is read and cleaned on a thread of its own while this one's rows are
    // cut: two takes in memory at most.
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let (next, opened) = std::sync::mpsc::sync_channel(0);
        scope.spawn(|| {
            for path in &take_paths {
                let take = super::open_labelled(path);
                let failed = take.is_err();
                // A closed channel means the cutting stopped at an error.
                if next.send((path, take)).is_err() || failed {
                    break;
                }
            }
            drop(next);
        });
        for (i, (path, take)) in opened.iter().enumerate() {
            let take = take?;
            let name = path.display().to_string();
            let labelled = take.as_labelled(&name);
            if builder.is_none() {
                // Nothing is made on disk before the first take has opened; a folder made
                // here goes again if the dataset fails.
                builder = Some(DatasetBuilder::for_skeleton_of(
                    &labelled,
                    &params,
                    |dims| DatasetFiles::create(&args.out, dims),
                )?);
            }
            let Some(b) = builder.as_mut() else {
                anyhow::bail!("the dataset could not be started");
            };
            b.add(&labelled)?;
            if take_paths.len() > 1 {
                let (train, validation) = b.rows();
                eprintln!(
                    "[{}/{}] {name}: {} rows so far ({:.1} s)",
                    i + 1,
                    take_paths.len(),
                    train + validation,
                    started.elapsed().as_secs_f64()
                );
            }
        }
        Ok(())
    })?;
    let builder = builder.ok_or_else(|| anyhow::anyhow!("a dataset needs at least one take"))?;
    let h = DatasetFiles::finish(builder)?;
    println!(
        "{} takes{}: {} rows ({} train, {} validation); X {} columns, G {}, Y {}",
        take_paths.len(),
        if args.mirror {
            " (and their mirror images)"
        } else {
            ""
        },
        h.train_rows + h.validation_rows,
        h.train_rows,
        h.validation_rows,
        h.x_columns.len(),
        h.g_columns.len(),
        h.y_columns.len()
    );
    println!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

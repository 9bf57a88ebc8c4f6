//! `ringside export`: a trained model handed to a game engine, as an ONNX graph with its
//! feature sheet beside it; a take (or a recording) as binary glTF.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, Subcommand};

use ringside_trainer::export::onnx::{OPSET, write_onnx};
use ringside_trainer::model::Model;

/// Arguments of `ringside export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// What to write.
    #[command(subcommand)]
    pub format: ExportFormat,
}

/// Export formats.
#[derive(Debug, Subcommand)]
pub enum ExportFormat {
    /// The network as ONNX (opset 15) for Unity Sentis, Unreal NNE or ONNX Runtime: raw x
    /// and g in, raw y and the expert weights out, the feature layout as metadata and in
    /// OUT.json beside it.
    Onnx {
        /// The model file.
        model: PathBuf,
        /// The ONNX file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// A take as binary glTF (.glb): the skeleton as a skin, the motion as one animation
    /// at the take's frame rate, in metres with +Y up. The take file's cleanup and trim
    /// apply, as in every command; `--raw` writes the capture as loaded.
    Gltf {
        /// The take (BVH, MVNX, glTF or FBX, or a Drive or `evaluate --record` recording).
        take: PathBuf,
        /// The .glb file to write.
        #[arg(long)]
        out: PathBuf,
        /// The capture as loaded (metres, Y up, 60 Hz), without the take file's cleanup.
        #[arg(long)]
        raw: bool,
    },
}

/// Runs `ringside export`.
pub fn run(args: &ExportArgs) -> anyhow::Result<ExitCode> {
    match &args.format {
        ExportFormat::Onnx { model, out } => {
            let loaded = Model::load(model)?;
            super::outputs::refuse_overwrite(out, "--out", &[("the model", model.clone())])?;
            let sheet = write_onnx(&loaded, out)
                .with_context(|| format!("exporting {} to {}", model.display(), out.display()))?;
            let d = loaded.network.dims;
            println!(
                "{}: ONNX opset {OPSET}, inputs x [batch, {}] and g [batch, {}], outputs y \
                 [batch, {}] and alpha [batch, {}]; {} parameters",
                out.display(),
                d.x,
                d.g,
                d.y,
                d.experts,
                loaded.network.parameter_count()
            );
            println!("{}: the feature layout (columns, frames)", sheet.display());
            Ok(ExitCode::SUCCESS)
        }
        ExportFormat::Gltf { take, out, raw } => gltf(take, out, *raw),
    }
}

/// `ringside export gltf`.
fn gltf(take: &Path, out: &Path, raw: bool) -> anyhow::Result<ExitCode> {
    super::outputs::refuse_overwrite(out, "--out", &[("the take", take.to_path_buf())])?;
    let opened = ringside_core::io::take::open_take(take, &ringside_core::LoadOptions::default())?;
    let (clip, what) = if raw || !opened.existed {
        for notice in &opened.notices {
            eprintln!("warning: {}: {notice}", take.display());
        }
        (opened.capture.clip, "the capture as loaded")
    } else {
        // The checks every command that reads a take file makes (one made for another
        // capture is refused).
        let (clip, _) = super::checked_working_clip(take, &opened)?;
        (clip, "with the take file's cleanup")
    };
    let name = take
        .file_stem()
        .map_or_else(|| "take".to_owned(), |s| s.to_string_lossy().into_owned());
    let bytes = ringside_core::io::gltf_write::clip_to_glb(&clip, &name);
    ringside_core::io::atomic::write_atomic(out, &bytes)
        .with_context(|| format!("{}: cannot write", out.display()))?;
    println!(
        "{}: {} joints, {} frames at {:.0} Hz ({what}), {} bytes",
        out.display(),
        clip.joint_count(),
        clip.frame_count(),
        clip.fps(),
        bytes.len()
    );
    Ok(ExitCode::SUCCESS)
}

//! `ringside export`: a trained model handed to a game engine, as an ONNX graph with its
//! feature sheet beside it.

use std::path::PathBuf;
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
    }
}

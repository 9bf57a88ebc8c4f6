//! `ringside train --trace DIR`: the run's starting weights, each epoch's row order and every
//! batch's loss, written so that another trainer (the `PyTorch` package in `trainer/python`)
//! can start from the same weights, take the same batches and be compared step by step.
//!
//! The folder holds `start.safetensors` (a model file of the weights before the first step),
//! `order.npy` (epochs x training rows, int64: the rows each epoch's batches take, in
//! turn), `losses.npy` (1 x steps, float64: each batch's loss) and `config.json` (the
//! training settings and the batches per epoch).

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use ringside_core::features::dataset::DatasetHeader;
use ringside_core::io::atomic::write_atomic;
use ringside_core::io::npy::npy_bytes;
use ringside_trainer::train::{Event, TrainConfig, model_of};

/// What a traced run has recorded so far.
pub struct Trace {
    dir: PathBuf,
    orders: Vec<i64>,
    epochs: usize,
    rows: usize,
    losses: Vec<f64>,
    batches_per_epoch: usize,
}

impl Trace {
    /// A trace into `dir`, made when missing.
    pub fn create(dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--trace {}: cannot make the folder", dir.display()))?;
        Ok(Self {
            dir: dir.to_owned(),
            orders: Vec::new(),
            epochs: 0,
            rows: 0,
            losses: Vec::new(),
            batches_per_epoch: 0,
        })
    }

    /// Records what `event` says of the run (the starting weights are written at once).
    pub fn record(
        &mut self,
        event: &Event,
        config: &TrainConfig,
        header: &DatasetHeader,
    ) -> anyhow::Result<()> {
        match event {
            Event::Started(net) => {
                let path = self.dir.join("start.safetensors");
                model_of(net, config, header, 0, (None, None))
                    .save(&path)
                    .with_context(|| format!("--trace: writing {}", path.display()))?;
            }
            Event::Shuffled { order, .. } => {
                self.rows = order.len();
                self.epochs += 1;
                self.orders.extend(order.iter().map(|&i| i as i64));
            }
            Event::Batch { loss, batches, .. } => {
                self.losses.push(*loss);
                self.batches_per_epoch = *batches;
            }
            _ => {}
        }
        Ok(())
    }

    /// Writes the orders, the losses and the settings, each file atomically; returns the
    /// folder.
    pub fn finish(self, config: &TrainConfig) -> anyhow::Result<PathBuf> {
        let settings = serde_json::json!({
            "training": config,
            "batches_per_epoch": self.batches_per_epoch,
            "steps": self.losses.len(),
        });
        let files = [
            ("order.npy", npy_bytes(&self.orders, self.epochs, self.rows)),
            ("losses.npy", npy_bytes(&self.losses, 1, self.losses.len())),
            ("config.json", serde_json::to_vec_pretty(&settings)?),
        ];
        for (name, bytes) in files {
            let path = self.dir.join(name);
            write_atomic(&path, &bytes)
                .with_context(|| format!("--trace: writing {}", path.display()))?;
        }
        Ok(self.dir)
    }
}

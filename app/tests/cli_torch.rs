//! The `PyTorch` trainer (`trainer/python`, `python -m ringside_torch`) against `ringside
//! train`: from the starting weights and row orders `ringside train --trace` writes, 200
//! steps give every batch's loss within 1e-4 relative of Ringside's and every final weight
//! within 1e-4; two processes under `torchrun` (gloo) give what one gives, within the same
//! tolerance; the model file it writes drives in `ringside evaluate` and exports to ONNX;
//! a dataset whose header disagrees with its files is refused naming the file.
//!
//! Needs a Python with torch and numpy (`RINGSIDE_TORCH_PYTHON`, default `python3`); skips
//! with a message without one, and fails under `RINGSIDE_REQUIRE_TORCH=1`, as in CI.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use ringside_trainer::model::Model;
use ringside_trainer::network::param;

/// Steps compared.
const STEPS: &str = "200";
/// Relative tolerance of each batch's loss, and absolute tolerance of each weight.
const TOLERANCE: f64 = 1e-4;

fn ringside(args: &[&str], dir: &Path) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("ringside runs");
    succeeded(&out, &format!("ringside {args:?}"));
    out
}

fn torch(python: &Path, args: &[&str], dir: &Path) -> Output {
    Command::new(python)
        .args(args)
        .current_dir(dir)
        .env(
            "PYTHONPATH",
            ringside_tests::repo_root().join("trainer/python"),
        )
        .output()
        .expect("python runs")
}

fn succeeded(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A little-endian float64 `.npy` file's values (any header length, C order).
fn f64_npy(path: &Path) -> Vec<f64> {
    let bytes = std::fs::read(path).expect("the losses file");
    assert!(
        bytes.starts_with(b"\x93NUMPY"),
        "{}: not .npy",
        path.display()
    );
    let header_len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let header = String::from_utf8_lossy(&bytes[10..10 + header_len]);
    assert!(header.contains("'<f8'"), "{}: {header}", path.display());
    bytes[10 + header_len..]
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect()
}

/// The largest relative difference of two loss curves of the same length.
fn worst_loss_gap(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "both ran the same steps");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / x.abs().max(1e-12))
        .fold(0.0, f64::max)
}

/// The largest absolute difference of any weight of two model files, with its tensor.
fn worst_weight_gap(a: &Path, b: &Path) -> (f64, &'static str) {
    let (a, b) = (
        Model::load(a).expect("loads"),
        Model::load(b).expect("loads"),
    );
    let mut worst = (0.0, "");
    for ((x, y), name) in a
        .network
        .params
        .iter()
        .zip(&b.network.params)
        .zip(param::NAMES)
    {
        for (p, q) in x.iter().zip(y) {
            let gap = f64::from((p - q).abs());
            if gap > worst.0 {
                worst = (gap, name);
            }
        }
    }
    worst
}

fn dataset(dir: &Path) -> PathBuf {
    ringside(
        &[
            "synth",
            "--minutes",
            "2",
            "--seed",
            "4310",
            "--out",
            "t.bvh",
        ],
        dir,
    );
    ringside(&["annotate", "t.bvh"], dir);
    ringside(&["dataset", "t.bvh", "--mirror", "--out", "ds"], dir);
    dir.join("ds")
}

#[test]
fn pytorch_trains_what_ringside_trains_and_its_model_drives() {
    let Some(python) = ringside_tests::external_tool(
        "pytorch_trains_what_ringside_trains_and_its_model_drives",
        "RINGSIDE_TORCH_PYTHON",
        "python3",
        &["-c", "import torch, numpy"],
        "RINGSIDE_REQUIRE_TORCH",
    ) else {
        return;
    };
    let dir = ringside_tests::temp_folder("torch-parity");
    dataset(&dir);
    ringside(
        &[
            "train",
            "ds",
            "--no-check",
            "--keep",
            "last",
            "--max-steps",
            STEPS,
            "--trace",
            "trace",
            "--out",
            "ringside.safetensors",
        ],
        &dir,
    );
    let train = |out: &str, losses: &str, launcher: &[&str]| {
        let mut args: Vec<&str> = launcher.to_vec();
        args.extend([
            "ringside_torch",
            "train",
            "ds",
            "--like",
            "trace",
            "--max-steps",
            STEPS,
            "--threads",
            "1",
            "--out",
            out,
            "--losses-out",
            losses,
        ]);
        succeeded(&torch(&python, &args, &dir), &format!("training {out}"));
    };
    train("torch.safetensors", "torch_losses.npy", &["-m"]);
    train(
        "ddp.safetensors",
        "ddp_losses.npy",
        &[
            "-m",
            "torch.distributed.run",
            "--nproc-per-node",
            "2",
            "--master-port",
            "29517",
            "-m",
        ],
    );

    let ours = f64_npy(&dir.join("trace/losses.npy"));
    let theirs = f64_npy(&dir.join("torch_losses.npy"));
    let ddp = f64_npy(&dir.join("ddp_losses.npy"));
    assert_eq!(ours.len(), 200, "Ringside traced 200 steps");
    let gap = worst_loss_gap(&ours, &theirs);
    assert!(gap <= TOLERANCE, "losses: PyTorch against Ringside {gap:e}");
    let gap = worst_loss_gap(&theirs, &ddp);
    assert!(gap <= TOLERANCE, "losses: 2 processes against 1 {gap:e}");
    for (a, b, what) in [
        (
            "ringside.safetensors",
            "torch.safetensors",
            "PyTorch against Ringside",
        ),
        (
            "torch.safetensors",
            "ddp.safetensors",
            "2 processes against 1",
        ),
    ] {
        let (gap, tensor) = worst_weight_gap(&dir.join(a), &dir.join(b));
        assert!(gap <= TOLERANCE, "weights, {what}: {gap:e} in {tensor}");
    }
    // The model learnt: 200 steps took the loss well below where it started.
    let (first, last) = (theirs[0], theirs[theirs.len() - 1]);
    assert!(last < 0.5 * first, "loss {first} -> {last}");

    // Ringside opens the PyTorch model unchanged: it drives and it exports.
    let out = ringside(
        &[
            "evaluate",
            "torch.safetensors",
            "t.bvh",
            "--max-punches",
            "2",
            "--grid",
            "1",
            "--random-targets",
            "0",
        ],
        &dir,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("dataset targets") && text.contains("stepping forward"),
        "{text}"
    );
    ringside(
        &["export", "onnx", "torch.safetensors", "--out", "torch.onnx"],
        &dir,
    );
    let model = Model::load(&dir.join("torch.safetensors")).expect("loads");
    assert_eq!(model.header.epochs, 1, "one (partial) epoch");
    assert!(
        model.header.training["trainer"]
            .as_str()
            .is_some_and(|t| t.starts_with("ringside_torch"))
    );

    // A header that disagrees with its files is refused, naming the file.
    let header_path = dir.join("ds/header.json");
    let mut header: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&header_path).expect("header")).expect("JSON");
    header["train_rows"] = serde_json::json!(header["train_rows"].as_u64().expect("rows") + 1);
    std::fs::write(&header_path, serde_json::to_vec(&header).expect("JSON")).expect("written");
    let out = torch(
        &python,
        &[
            "-m",
            "ringside_torch",
            "train",
            "ds",
            "--out",
            "bad.safetensors",
        ],
        &dir,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("X_train.npy") && err.contains("the header needs"),
        "{err}"
    );
    assert!(!dir.join("bad.safetensors").exists());
}

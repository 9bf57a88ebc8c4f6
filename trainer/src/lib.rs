//! Ringside trainer: the Mode-Adaptive Neural Network (a gating network blending 8 expert
//! networks), its training, its model files, the live boxing controller built on it, and
//! the protocols that measure that controller. This crate never depends on egui.
//!
//! Layers, each importing only the ones above it:
//! - [`numerics`]: the matrix kernels, their thread pool and SIMD dispatch, bf16 rounding.
//! - [`nn`]: the network's forward pass and hand-written backprop, the `AdamW` optimizer
//!   with warm restarts (f32 or bf16 moments), the allocation-free one-frame predictor and
//!   the batched one that runs many characters' frames in one pass, row for row the same.
//! - [`model`]: the model file (safetensors with the dataset's header and the run record;
//!   the closed-loop scores it records are plain data).
//! - [`control`]: the controller's memory and settings, the controller with its divergence
//!   guard, the foot lock, recovery from a refused prediction.
//! - [`protocols`]: a trial's start, the thesis' protocols (PA, PE, SPE, FSE), the soak,
//!   the closed-loop check between epochs, expert activations over a take, the (w, fs) sweep.
//! - [`train`]: the training loop, which checks its epochs through the protocols, on rows
//!   in memory or read batch by batch from the dataset's files.
//! - [`export`]: a model as an ONNX graph for game engines (beside [`model`], importing
//!   only it and the network).
//!
//! Data flow: a dataset from `ringside_core` (X, G, Y matrices) is normalized and fed to
//! [`train::train`], which runs [`network::Mann`] forward, then backward and one
//! [`optimizer::AdamW`] step together; every few epochs [`closed_loop`] drives the network
//! as a [`controller::Controller`] and the best epoch that passes a long soak is kept. The
//! result is a [`model::Model`], one safetensors file, which the controller loads and runs
//! through [`predictor::Predictor::predict`], one frame at a time, or, for many characters
//! at once (`ringside serve`), through [`batch_predictor::BatchPredictor::predict`].

pub mod control;
pub mod export;
pub mod model;
pub mod nn;
pub mod numerics;
pub mod protocols;
pub mod train;

// Every module keeps its short path (`ringside_trainer::controller`, `crate::gemm`).
pub use control::{control_settings, control_state, controller, foot_lock, recovery};
pub use nn::{batch_predictor, layers, network, optimizer, predictor};
pub use numerics::{bf16, gemm};
pub use protocols::{closed_loop, evaluate, gating, soak, sweep, trial};

// Link the BLAS implementation when the `openblas` feature is on.
#[cfg(feature = "openblas")]
extern crate blas_src;

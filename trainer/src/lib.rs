//! Ringside trainer: the Mode-Adaptive Neural Network (gating network plus blended experts),
//! its hand-written backprop, the `AdamW` optimizer with cosine warm restarts (f32 moments, or
//! bf16 ones rounded stochastically: [`bf16`]), the training loop and model files.
//!
//! Data flow: a dataset from `ringside_core` (X, G, Y matrices) is normalized and fed to
//! [`train::train`], which runs [`network::Mann`] forward, then backward and one
//! [`optimizer::AdamW`] step together (`Mann::backward_and_step`: the expert weight gradients
//! are consumed as they are made);
//! the result is a [`model::Model`] saved as one safetensors file. The live controller loads
//! that model and calls [`predictor::Predictor::predict`] (from [`model::Model::predictor_on`],
//! one frame without allocating, on one core or several, f32 or bf16 expert weights);
//! [`controller::Controller`] wraps it into the live boxing controller (inputs from the same
//! row builder as training, the user's stepping and punch requests blended in, planted feet
//! held on the floor and carried over it by [`foot_lock`], the prediction fed back, a refused
//! prediction answered by a restart from the nearest recorded pose, [`recovery`]), which
//! [`evaluate`] drives through the thesis' protocols (PA, PE, SPE, FSE). The large
//! training products run on [`gemm`]'s kernels. [`gating`] runs a model over a recorded take
//! to show what each expert is active for. This crate never depends on egui.

pub mod bf16;
pub mod closed_loop;
pub mod controller;
pub mod evaluate;
pub mod foot_lock;
pub mod gating;
pub mod gemm;
pub mod model;
pub mod network;
pub mod optimizer;
pub mod predictor;
pub mod recovery;
pub mod soak;
pub mod sweep;
pub mod train;

// Link the BLAS implementation when the `openblas` feature is on.
#[cfg(feature = "openblas")]
extern crate blas_src;

//! Ringside trainer: the Mode-Adaptive Neural Network (gating network plus blended experts),
//! its hand-written backprop, the `AdamWR` optimizer, the training loop and model files.
//!
//! Data flow: a dataset from `ringside_core` (X, G, Y matrices) goes into training, which
//! produces a model file; the live controller loads that model. This crate never depends on
//! egui. The network lands with the trainer issue; for now the crate only fixes its place in
//! the workspace (app -> trainer -> core).

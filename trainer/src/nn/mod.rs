//! The network layer, on [`crate::numerics`]: its layers, each defined once for training and
//! inference ([`layers`]), the Mode-Adaptive Neural Network with its batched forward pass and
//! hand-written backprop ([`network`]), the `AdamW` optimizer with warm
//! restarts ([`optimizer`]), the allocation-free one-frame predictor ([`predictor`]), and
//! the batched one for many characters at once ([`batch_predictor`]), row for row the same.

pub mod batch_predictor;
pub mod layers;
pub mod network;
pub mod optimizer;
pub mod predictor;

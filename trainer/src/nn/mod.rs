//! The network layer, on [`crate::numerics`]: the Mode-Adaptive Neural Network with its
//! forward pass and hand-written backprop ([`network`]), the `AdamW` optimizer with warm
//! restarts ([`optimizer`]), the allocation-free one-frame predictor ([`predictor`]), and
//! the batched one for many characters at once ([`batch_predictor`]), row for row the same.

pub mod batch_predictor;
pub mod network;
pub mod optimizer;
pub mod predictor;

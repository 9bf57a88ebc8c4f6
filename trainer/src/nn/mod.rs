//! The network layer, on [`crate::numerics`]: the Mode-Adaptive Neural Network with its
//! forward pass and hand-written backprop ([`network`]), the `AdamW` optimizer with warm
//! restarts ([`optimizer`]), and the allocation-free one-frame predictor ([`predictor`]).

pub mod network;
pub mod optimizer;
pub mod predictor;

//! What drives the controller to measure it, on [`crate::control`]: a trial's settings and
//! start ([`trial`]), the thesis' protocols ([`evaluate`]), free driving ([`soak`]), the
//! check between training epochs ([`closed_loop`]), expert activations over a take
//! ([`gating`]) and the (w, fs) tables ([`sweep`]).

pub mod closed_loop;
pub mod evaluate;
pub mod gating;
pub mod soak;
pub mod sweep;
pub mod trial;

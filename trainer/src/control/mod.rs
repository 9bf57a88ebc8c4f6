//! The live controller, on a [`crate::model::Model`]: its memory ([`control_state`]), its
//! settings ([`control_settings`]), the frame-by-frame controller with its divergence guard
//! ([`controller`]), planted feet held on the floor ([`foot_lock`]) and the restart from a
//! recorded pose after a refused prediction ([`recovery`]).

pub mod control_settings;
pub mod control_state;
pub mod controller;
pub mod foot_lock;
pub mod recovery;

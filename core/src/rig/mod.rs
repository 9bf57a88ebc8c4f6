//! The rig: skeletons (joints, offsets, channels), the roles joints play, body sides, and
//! clips (a skeleton with its motion).

pub mod clip;
pub mod roles;
pub mod side;
pub mod skeleton;

//! Kinematics: forward kinematics (local rotations to world positions), the two-bone IK
//! solver, and the character-local frame every feature lives in.

pub mod fk;
pub mod ik;
pub mod local_frame;

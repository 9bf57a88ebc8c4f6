//! Kinematics: forward kinematics (local rotations to world positions), the two-bone IK
//! solver, joint rotations from joint positions (FK inverted, for motion out), and the
//! character-local frame every feature lives in.

pub mod fk;
pub mod from_positions;
pub mod ik;
pub mod local_frame;

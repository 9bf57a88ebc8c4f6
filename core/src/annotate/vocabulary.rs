//! The vocabulary labels and the synthesizer's truth share: kinds of punch and directions
//! of step.

use serde::{Deserialize, Serialize};

/// The four punch kinds (jab and cross are the straight punches of the lead and rear hand).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PunchKind {
    /// Straight lead-hand punch.
    Jab,
    /// Straight rear-hand punch.
    Cross,
    /// Horizontal arc, elbow up.
    Hook,
    /// Rising punch from below.
    Uppercut,
}

/// Direction class of a step in character-local space.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StepDirection {
    /// Towards +Z.
    Forward,
    /// Towards -Z.
    Back,
    /// Towards +X.
    Left,
    /// Towards -X.
    Right,
    /// A turn about the other foot.
    Pivot,
}

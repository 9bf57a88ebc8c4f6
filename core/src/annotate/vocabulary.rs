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

impl PunchKind {
    /// Every kind, in table order.
    pub const ALL: [Self; 4] = [Self::Jab, Self::Cross, Self::Hook, Self::Uppercut];

    /// Position in [`Self::ALL`].
    #[must_use]
    pub fn index(self) -> usize {
        match self {
            Self::Jab => 0,
            Self::Cross => 1,
            Self::Hook => 2,
            Self::Uppercut => 3,
        }
    }

    /// Lower-case name, as in files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Jab => "jab",
            Self::Cross => "cross",
            Self::Hook => "hook",
            Self::Uppercut => "uppercut",
        }
    }
}

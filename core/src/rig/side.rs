//! Left and right: which hand punches, which foot steps.

use serde::{Deserialize, Serialize};

use crate::rig::roles::JointRole;

/// A side of the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Side {
    /// The character's left.
    Left,
    /// The character's right.
    Right,
}

impl Side {
    /// Both sides, left first.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// The other side.
    #[must_use]
    pub fn other(self) -> Self {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }

    /// `+1` for left (`+X` in character space, which faces `+Z`), `-1` for right.
    #[must_use]
    pub fn sign(self) -> f32 {
        match self {
            Side::Left => 1.0,
            Side::Right => -1.0,
        }
    }

    /// Index 0 for left, 1 for right.
    #[must_use]
    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }

    /// The arm roles of this side: upper arm, forearm, hand.
    #[must_use]
    pub fn arm(self) -> [JointRole; 3] {
        match self {
            Side::Left => [
                JointRole::LeftUpperArm,
                JointRole::LeftForeArm,
                JointRole::LeftHand,
            ],
            Side::Right => [
                JointRole::RightUpperArm,
                JointRole::RightForeArm,
                JointRole::RightHand,
            ],
        }
    }

    /// The leg roles of this side: upper leg, lower leg, foot, toe.
    #[must_use]
    pub fn leg(self) -> [JointRole; 4] {
        match self {
            Side::Left => [
                JointRole::LeftUpperLeg,
                JointRole::LeftLowerLeg,
                JointRole::LeftFoot,
                JointRole::LeftToe,
            ],
            Side::Right => [
                JointRole::RightUpperLeg,
                JointRole::RightLowerLeg,
                JointRole::RightFoot,
                JointRole::RightToe,
            ],
        }
    }
}

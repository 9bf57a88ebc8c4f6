//! The ground truth written beside every synthesized take (`FILE.truth.json`).

use serde::{Deserialize, Serialize};

use super::params::ArtifactParams;
use crate::annotate::vocabulary::{PunchKind, StepDirection};
use crate::rig::side::Side;

/// One punch as scripted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthPunch {
    /// Punching hand.
    pub hand: Side,
    /// Kind of punch.
    pub kind: PunchKind,
    /// First frame of the outward motion.
    pub start: usize,
    /// Frame the wrist reaches the target.
    pub apex: usize,
    /// Frame the wrist is back in guard.
    pub end: usize,
    /// Target, world metres.
    pub target_world: [f32; 3],
    /// Target in the character-local frame of the apex frame, metres.
    pub target_local: [f32; 3],
    /// Target in the character-local frame of the start frame, metres: where it was asked
    /// for, as a user or an evaluation's target set asks (the shoulders turn with the
    /// punch, a cross's by about 0.45 rad; files before it have none).
    #[serde(default)]
    pub target_start_local: [f32; 3],
    /// Peak wrist speed during the punch in the clean take, m/s.
    pub peak_wrist_speed_m_s: f32,
    /// A too-slow half punch (the keep-or-drop dilemma).
    pub half: bool,
    /// Aiming over a target volume: how far the aimed point lay beyond the arm's reach
    /// once the upper body had bent towards it, metres (0: within reach; files before it
    /// have none).
    #[serde(default)]
    pub beyond_reach_m: f32,
}

/// One foot leaving the floor and landing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthStep {
    /// Stepping foot.
    pub foot: Side,
    /// Last frame in contact before the swing.
    pub lift: usize,
    /// First frame in contact after the swing.
    pub land: usize,
    /// Horizontal displacement of the ankle, world metres (x, z).
    pub displacement_m: [f32; 2],
    /// Direction class in the character-local frame at lift.
    pub direction: StepDirection,
}

/// Per-frame contacts of the four foot effectors, one string per effector with one
/// character per frame (`1` planted, `0` not): compact, and still readable frame by frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthContacts {
    /// Effector names, in the order of `frames`.
    pub labels: [String; 4],
    /// Per effector, `frames` characters of `0`/`1`.
    pub frames: [String; 4],
}

impl TruthContacts {
    /// Whether `effector` (index into `labels`) is planted at `frame`.
    #[must_use]
    pub fn planted(&self, effector: usize, frame: usize) -> bool {
        self.frames[effector].as_bytes().get(frame) == Some(&b'1')
    }
}

/// Everything known about a synthesized take.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// Schema version of this file.
    pub version: u32,
    /// Frame rate, Hz.
    pub fps: f64,
    /// Frames in the take.
    pub frames: usize,
    /// Seed it was made from.
    pub seed: u64,
    /// Boxer height, metres.
    pub height_m: f32,
    /// Artifacts of the take this truth sits beside.
    pub artifacts: ArtifactParams,
    /// Every punch, in start order.
    pub punches: Vec<TruthPunch>,
    /// Every foot swing, in lift order.
    pub steps: Vec<TruthStep>,
    /// Per-frame foot contacts (heel = ankle, toe) of each foot.
    pub contacts: TruthContacts,
}

/// How many whole punches of a take were aimed more than [`ReachShortfall::SHORT_M`] beyond
/// reach, of how many, and the farthest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReachShortfall {
    /// Whole (not half) punches counted.
    pub whole: usize,
    /// Of those, aimed more than [`Self::SHORT_M`] beyond reach.
    pub short: usize,
    /// The farthest any was aimed beyond reach, metres.
    pub farthest_m: f32,
}

impl ReachShortfall {
    /// Beyond reach by more than this counts as short, metres.
    pub const SHORT_M: f32 = 0.03;
}

impl Truth {
    /// What the reach clamp cut short among the whole punches of `hand` (both: `None`).
    #[must_use]
    pub fn reach_shortfall(&self, hand: Option<Side>) -> ReachShortfall {
        let whole = self
            .punches
            .iter()
            .filter(|p| !p.half && hand.is_none_or(|h| p.hand == h));
        whole.fold(
            ReachShortfall {
                whole: 0,
                short: 0,
                farthest_m: 0.0,
            },
            |r, p| ReachShortfall {
                whole: r.whole + 1,
                short: r.short + usize::from(p.beyond_reach_m > ReachShortfall::SHORT_M),
                farthest_m: r.farthest_m.max(p.beyond_reach_m),
            },
        )
    }
}

/// Current schema version of truth files.
pub const TRUTH_VERSION: u32 = 1;

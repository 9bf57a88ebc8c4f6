//! Labels: punches and steps as intervals on four tracks, each auto or manual.

use serde::{Deserialize, Serialize};

use crate::annotate::vocabulary::{PunchKind, StepDirection};
use crate::rig::side::Side;

/// The four label tracks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Track {
    /// Punches of the left hand.
    LeftPunch,
    /// Punches of the right hand.
    RightPunch,
    /// Steps of the left foot.
    LeftStep,
    /// Steps of the right foot.
    RightStep,
}

impl Track {
    /// All tracks in display order.
    pub const ALL: [Track; 4] = [
        Track::LeftPunch,
        Track::RightPunch,
        Track::LeftStep,
        Track::RightStep,
    ];

    /// The punch track of a hand.
    #[must_use]
    pub fn punch(hand: Side) -> Self {
        match hand {
            Side::Left => Track::LeftPunch,
            Side::Right => Track::RightPunch,
        }
    }

    /// The step track of a foot.
    #[must_use]
    pub fn step(foot: Side) -> Self {
        match foot {
            Side::Left => Track::LeftStep,
            Side::Right => Track::RightStep,
        }
    }

    /// True for punch tracks.
    #[must_use]
    pub fn is_punch(self) -> bool {
        matches!(self, Track::LeftPunch | Track::RightPunch)
    }

    /// The hand or foot.
    #[must_use]
    pub fn side(self) -> Side {
        match self {
            Track::LeftPunch | Track::LeftStep => Side::Left,
            Track::RightPunch | Track::RightStep => Side::Right,
        }
    }

    /// The same kind of track on the other side.
    #[must_use]
    pub fn mirrored(self) -> Self {
        match self {
            Track::LeftPunch => Track::RightPunch,
            Track::RightPunch => Track::LeftPunch,
            Track::LeftStep => Track::RightStep,
            Track::RightStep => Track::LeftStep,
        }
    }
}

/// Who made a label.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Origin {
    /// The detector; replaced when annotation re-runs.
    Auto,
    /// The user (or a corrected auto label); never replaced automatically.
    Manual,
    /// Asked of the controller while its motion was recorded (a punch at a target, a
    /// step while stepping was asked); kept like a manual label.
    Requested,
}

impl Origin {
    /// True for labels re-annotation keeps (manual and requested ones).
    #[must_use]
    pub fn is_kept(self) -> bool {
        self != Self::Auto
    }
}

/// One punch or step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Label {
    /// Stable identity for edits and undo.
    pub id: u64,
    /// Which track.
    pub track: Track,
    /// First frame (punch: motion starts; step: last contact before the swing).
    pub start: usize,
    /// Last frame (punch: back in guard; step: first contact after the swing).
    pub end: usize,
    /// Punch apex (full extension); for steps the middle of the swing.
    pub apex: usize,
    /// Punch target in the character-local frame of the apex, metres.
    #[serde(default)]
    pub target_local: Option<[f32; 3]>,
    /// Punch target in world space, metres.
    #[serde(default)]
    pub target_world: Option<[f32; 3]>,
    /// Punch kind, when known.
    #[serde(default)]
    pub punch_kind: Option<PunchKind>,
    /// Step direction, for steps.
    #[serde(default)]
    pub step_direction: Option<StepDirection>,
    /// Step displacement (x, z), world metres.
    #[serde(default)]
    pub displacement_m: Option<[f32; 2]>,
    /// Peak speed (punch: wrist relative to the shoulder), m/s.
    #[serde(default)]
    pub peak_speed_m_s: f32,
    /// Detector confidence in [0, 1] (1 for manual labels).
    #[serde(default)]
    pub confidence: f32,
    /// Auto, manual or requested.
    pub origin: Origin,
}

impl Label {
    /// Checks the label's own fields: frames in order (start <= apex <= end), every number
    /// finite, targets and displacements within 100 m, speed not negative, confidence in
    /// [0, 1]. Returns the field and what is wrong.
    pub fn validate(&self) -> Result<(), crate::ParamError> {
        use crate::ParamError;
        if !(self.start <= self.apex && self.apex <= self.end) {
            return Err(ParamError::new(
                "start, apex, end",
                format!("{}, {}, {}", self.start, self.apex, self.end),
                "in order (start <= apex <= end)",
            ));
        }
        let near = |field: &str, values: &[f32]| {
            if values.iter().all(|v| v.is_finite() && v.abs() <= 100.0) {
                Ok(())
            } else {
                Err(ParamError::new(
                    field,
                    format!("{values:?}"),
                    "finite metres within 100 m",
                ))
            }
        };
        if let Some(t) = &self.target_local {
            near("target_local", t)?;
        }
        if let Some(t) = &self.target_world {
            near("target_world", t)?;
        }
        if let Some(d) = &self.displacement_m {
            near("displacement_m", d)?;
        }
        if !(self.peak_speed_m_s.is_finite() && (0.0..=1000.0).contains(&self.peak_speed_m_s)) {
            return Err(ParamError::new(
                "peak_speed_m_s",
                self.peak_speed_m_s,
                "in [0, 1000] m/s",
            ));
        }
        crate::param_check::within("confidence", self.confidence, 0.0, 1.0)
    }

    /// A label of `track` over `start..=end` (apex at the middle) made by `origin`, with no
    /// target, kind, direction or displacement yet (id 0: the label set gives ids).
    #[must_use]
    pub fn span(track: Track, start: usize, end: usize, origin: Origin) -> Self {
        Self {
            id: 0,
            track,
            start,
            end,
            apex: usize::midpoint(start, end),
            target_local: None,
            target_world: None,
            punch_kind: None,
            step_direction: None,
            displacement_m: None,
            peak_speed_m_s: 0.0,
            confidence: 1.0,
            origin,
        }
    }

    /// Number of frames covered (`end - start + 1`).
    #[must_use]
    pub fn duration_frames(&self) -> usize {
        self.end.saturating_sub(self.start) + 1
    }

    /// True when `frame` lies in `start..=end`.
    #[must_use]
    pub fn contains(&self, frame: usize) -> bool {
        (self.start..=self.end).contains(&frame)
    }

    /// Interval intersection over union with another label (frames, inclusive ends).
    #[must_use]
    pub fn iou(&self, other: &Label) -> f64 {
        interval_iou((self.start, self.end), (other.start, other.end))
    }
}

/// Intersection over union of two inclusive frame intervals.
#[must_use]
pub fn interval_iou(a: (usize, usize), b: (usize, usize)) -> f64 {
    let lo = a.0.max(b.0);
    let hi = a.1.min(b.1);
    let inter = if hi >= lo { hi - lo + 1 } else { 0 };
    let union = (a.1 - a.0 + 1) + (b.1 - b.0 + 1) - inter;
    inter as f64 / union as f64
}

//! Thresholds of automatic annotation: punches from wrist motion, steps from foot contacts.

use serde::{Deserialize, Serialize};

use crate::param_check::{
    MAX_WINDOW_FRAMES, ParamError, count_within, frame_range, positive, within,
};

/// Punch detection thresholds (per hand, wrist relative to the shoulder, character-local).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PunchParams {
    /// Peak wrist speed relative to the shoulder on the way out, m/s (1.6).
    pub speed_threshold_m_s: f32,
    /// Keep punches slower than `speed_threshold_m_s` but above `slow_speed_threshold_m_s`.
    pub keep_slow_punches: bool,
    /// Lower speed bound for slow punches, m/s (0.3).
    pub slow_speed_threshold_m_s: f32,
    /// Shoulder-to-wrist distance over arm length at the apex, at least (0.6).
    pub extension_threshold: f32,
    /// The apex must be this much more extended than the start (0.08 of arm length).
    pub extension_gain: f32,
    /// Start and end are where the wrist's speed settles below this, m/s (0.35).
    pub settle_speed_m_s: f32,
    /// Shortest punch, frames (10).
    pub min_duration_frames: usize,
    /// Longest punch, frames (60).
    pub max_duration_frames: usize,
    /// Smallest gap between two punches of one hand, frames (2).
    pub min_gap_frames: usize,
    /// Half-width of the speed's central difference, frames (1).
    pub speed_window_frames: usize,
}

impl Default for PunchParams {
    fn default() -> Self {
        Self {
            speed_threshold_m_s: 1.6,
            keep_slow_punches: false,
            slow_speed_threshold_m_s: 0.3,
            extension_threshold: 0.6,
            extension_gain: 0.08,
            settle_speed_m_s: 0.35,
            min_duration_frames: 10,
            max_duration_frames: 60,
            min_gap_frames: 2,
            speed_window_frames: 1,
        }
    }
}

impl PunchParams {
    /// Checks every field; the error names it, its value and what it allows.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (name, v) in [
            ("punch.speed_threshold_m_s", self.speed_threshold_m_s),
            (
                "punch.slow_speed_threshold_m_s",
                self.slow_speed_threshold_m_s,
            ),
            ("punch.settle_speed_m_s", self.settle_speed_m_s),
        ] {
            positive(name, v)?;
        }
        if self.slow_speed_threshold_m_s > self.speed_threshold_m_s {
            return Err(ParamError::new(
                "punch.slow_speed_threshold_m_s",
                self.slow_speed_threshold_m_s,
                format!("at most speed_threshold_m_s ({})", self.speed_threshold_m_s),
            ));
        }
        within(
            "punch.extension_threshold",
            self.extension_threshold,
            0.0,
            1.5,
        )?;
        within("punch.extension_gain", self.extension_gain, 0.0, 1.0)?;
        frame_range(
            "punch.min_duration_frames",
            self.min_duration_frames,
            "max_duration_frames",
            self.max_duration_frames,
        )?;
        count_within(
            "punch.max_duration_frames",
            self.max_duration_frames,
            1,
            MAX_WINDOW_FRAMES,
        )?;
        count_within(
            "punch.min_gap_frames",
            self.min_gap_frames,
            0,
            MAX_WINDOW_FRAMES,
        )?;
        count_within(
            "punch.speed_window_frames",
            self.speed_window_frames,
            1,
            MAX_WINDOW_FRAMES,
        )
    }

    /// The lowest peak speed a kept punch may have.
    #[must_use]
    pub fn lowest_speed(&self) -> f32 {
        if self.keep_slow_punches {
            self.slow_speed_threshold_m_s
        } else {
            self.speed_threshold_m_s
        }
    }
}

/// Step detection thresholds (from the heel contact track of each foot).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepParams {
    /// Smallest horizontal displacement of the ankle, metres (0.03).
    pub min_displacement_m: f32,
    /// Shortest swing, frames (4).
    pub min_duration_frames: usize,
    /// Longest swing, frames (90).
    pub max_duration_frames: usize,
    /// A heading change above this during the swing makes it a pivot, degrees (12).
    pub pivot_angle_deg: f32,
}

impl Default for StepParams {
    fn default() -> Self {
        Self {
            min_displacement_m: 0.03,
            min_duration_frames: 4,
            max_duration_frames: 90,
            pivot_angle_deg: 12.0,
        }
    }
}

impl StepParams {
    /// Checks every field; the error names it, its value and what it allows.
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(self.min_displacement_m.is_finite() && self.min_displacement_m >= 0.0) {
            return Err(ParamError::new(
                "step.min_displacement_m",
                self.min_displacement_m,
                "a number >= 0",
            ));
        }
        frame_range(
            "step.min_duration_frames",
            self.min_duration_frames,
            "max_duration_frames",
            self.max_duration_frames,
        )?;
        count_within(
            "step.max_duration_frames",
            self.max_duration_frames,
            1,
            MAX_WINDOW_FRAMES,
        )?;
        within("step.pivot_angle_deg", self.pivot_angle_deg, 0.1, 180.0)
    }
}

/// All annotation settings.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnnotationParams {
    /// Punch thresholds.
    pub punch: PunchParams,
    /// Step thresholds.
    pub step: StepParams,
    /// Half-width of the facing smoothing of the character-local frame, frames (0).
    pub facing_smoothing_frames: usize,
}

impl AnnotationParams {
    /// Checks both parts.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.punch.validate()?;
        self.step.validate()?;
        count_within(
            "facing_smoothing_frames",
            self.facing_smoothing_frames,
            0,
            MAX_WINDOW_FRAMES,
        )
    }
}

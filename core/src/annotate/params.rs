//! Thresholds of automatic annotation: punches from wrist motion, steps from foot contacts.

use serde::{Deserialize, Serialize};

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
    /// Checks every field; the message names it.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("speed_threshold_m_s", self.speed_threshold_m_s),
            ("slow_speed_threshold_m_s", self.slow_speed_threshold_m_s),
            ("settle_speed_m_s", self.settle_speed_m_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("punch.{name} must be a positive number, got {v}"));
            }
        }
        if self.slow_speed_threshold_m_s > self.speed_threshold_m_s {
            return Err(format!(
                "punch.slow_speed_threshold_m_s ({}) must not exceed speed_threshold_m_s ({})",
                self.slow_speed_threshold_m_s, self.speed_threshold_m_s
            ));
        }
        if !(self.extension_threshold.is_finite()
            && (0.0..=1.5).contains(&self.extension_threshold))
        {
            return Err(format!(
                "punch.extension_threshold must be in [0, 1.5], got {}",
                self.extension_threshold
            ));
        }
        if !(self.extension_gain.is_finite() && (0.0..=1.0).contains(&self.extension_gain)) {
            return Err(format!(
                "punch.extension_gain must be in [0, 1], got {}",
                self.extension_gain
            ));
        }
        if self.min_duration_frames == 0 || self.min_duration_frames > self.max_duration_frames {
            return Err(format!(
                "punch.min_duration_frames ({}) must be at least 1 and at most max_duration_frames ({})",
                self.min_duration_frames, self.max_duration_frames
            ));
        }
        if self.speed_window_frames == 0 {
            return Err("punch.speed_window_frames must be at least 1".to_owned());
        }
        Ok(())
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
    /// Checks every field; the message names it.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.min_displacement_m.is_finite() && self.min_displacement_m >= 0.0) {
            return Err(format!(
                "step.min_displacement_m must be >= 0, got {}",
                self.min_displacement_m
            ));
        }
        if self.min_duration_frames == 0 || self.min_duration_frames > self.max_duration_frames {
            return Err(format!(
                "step.min_duration_frames ({}) must be at least 1 and at most max_duration_frames ({})",
                self.min_duration_frames, self.max_duration_frames
            ));
        }
        if !(self.pivot_angle_deg.is_finite() && self.pivot_angle_deg > 0.0) {
            return Err(format!(
                "step.pivot_angle_deg must be positive, got {}",
                self.pivot_angle_deg
            ));
        }
        Ok(())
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
    pub fn validate(&self) -> Result<(), String> {
        self.punch.validate()?;
        self.step.validate()
    }
}

//! Parameter checks shared by every settings struct (cleanup, contacts, annotation,
//! synthesis): one error type that names the field, the value given and what is allowed.

use std::fmt::Display;

/// A setting outside what its algorithm accepts.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field} must be {allowed}, got {value}")]
pub struct ParamError {
    /// The field, with its section (`contacts.height_on_m`).
    pub field: String,
    /// The value given, as text.
    pub value: String,
    /// What the field allows (`a positive number`, `in [0, 50]`, `at most max_duration_frames (60)`).
    pub allowed: String,
}

impl ParamError {
    /// A refusal of `value` for `field`, which allows `allowed`.
    #[must_use]
    pub fn new(field: impl Into<String>, value: impl Display, allowed: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// `v` is finite and above zero.
pub fn positive(field: &str, v: f32) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(field, v, "a positive number"))
    }
}

/// `v` is finite and within `lo..=hi`.
pub fn within(field: &str, v: f32, lo: f32, hi: f32) -> Result<(), ParamError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ParamError::new(field, v, format!("in [{lo}, {hi}]")))
    }
}

/// [`within`] a range kept as a constant (`ControlSettings::SPEED_FEEDBACK`, ...).
pub fn within_range(
    field: &str,
    v: f32,
    range: &std::ops::RangeInclusive<f32>,
) -> Result<(), ParamError> {
    within(field, v, *range.start(), *range.end())
}

/// A count (frames, samples) within `lo..=hi`: windows of `usize::MAX` frames or 0-frame
/// filters are refused before an algorithm allocates or divides by them.
pub fn count_within(field: &str, v: usize, lo: usize, hi: usize) -> Result<(), ParamError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ParamError::new(field, v, format!("in [{lo}, {hi}]")))
    }
}

/// The longest window any frame-count setting may have: 10 minutes at 60 Hz.
pub const MAX_WINDOW_FRAMES: usize = 36_000;

/// A frame count `min` of at least 1 and at most its partner `max` (`max_name`).
pub fn frame_range(field: &str, min: usize, max_name: &str, max: usize) -> Result<(), ParamError> {
    if min >= 1 && min <= max {
        Ok(())
    } else {
        Err(ParamError::new(
            field,
            min,
            format!("at least 1 and at most {max_name} ({max})"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_field_value_and_range() {
        assert_eq!(
            positive("contacts.height_on_m", -0.5)
                .unwrap_err()
                .to_string(),
            "contacts.height_on_m must be a positive number, got -0.5"
        );
        assert_eq!(
            within("contacts.rest_percentile", 70.0, 0.0, 50.0)
                .unwrap_err()
                .to_string(),
            "contacts.rest_percentile must be in [0, 50], got 70"
        );
        assert!(within("x", f32::NAN, 0.0, 1.0).is_err());
        assert!(within("x", 1.0, 0.0, 1.0).is_ok());
        assert_eq!(
            frame_range("step.min_duration_frames", 0, "max_duration_frames", 90)
                .unwrap_err()
                .to_string(),
            "step.min_duration_frames must be at least 1 and at most max_duration_frames (90), got 0"
        );
        assert!(frame_range("f", 90, "max", 90).is_ok());
    }
}

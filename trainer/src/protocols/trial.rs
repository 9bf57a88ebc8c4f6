//! What every protocol trial starts from: the protocol settings ([`EvalSettings`]), the
//! recorded start state with the skeleton and the poses to recover from ([`TrialStart`]),
//! and the controller one trial drives ([`controller`]). The protocols ([`crate::evaluate`])
//! and the soak ([`crate::soak`]) both build on it.

use std::sync::Arc;

use glam::Vec3;
use ringside_core::annotate::TargetVolume;
use serde::{Deserialize, Serialize};

use crate::controller::{ControlSettings, Controller, ControllerError, ControllerState};
use crate::model::Model;
use crate::recovery::RecoveryPoses;

/// Protocol settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EvalSettings {
    /// A punch counts when its wrist comes this close to the target, metres (0.10).
    pub p_threshold_m: f32,
    /// Uniform targets per axis and hand over the box of that hand's dataset targets (4:
    /// 64 per hand, as the thesis' PA values in 1/128 steps show).
    pub grid: usize,
    /// At most this many dataset targets are punched, evenly spaced through the list
    /// (`None`: all).
    pub max_dataset_punches: Option<usize>,
    /// Stepping speed, m/s.
    pub step_speed_m_s: f32,
    /// Frames of each stepping trial (300, 5 s).
    pub step_frames: usize,
    /// Frames of free driving (0: no soak).
    pub soak_frames: usize,
    /// Seed of the soak's commands.
    pub soak_seed: u64,
    /// How the controller runs (input clamp, foot lock, stepping blend, speed correction).
    pub control: ControlSettings,
    /// Keep each stepping trial's driven poses (for writing them out).
    pub keep_poses: bool,
    /// Run the network with bf16 expert weights (see [`crate::predictor::Precision`]).
    #[serde(default)]
    pub bf16_weights: bool,
    /// The fixed target volume per hand, character-local (the thesis' box,
    /// [`TargetVolume::THESIS`]); `None` skips its two protocols.
    pub volume: Option<TargetVolume>,
    /// Random targets per hand drawn in [`Self::volume`] (64, as many as the 4 x 4 x 4 grid;
    /// 0: none).
    pub random_per_hand: usize,
    /// Seed of the random targets.
    pub random_seed: u64,
    /// Targets from a file (hand, character-local), punched as their own protocol.
    pub target_set: Vec<(usize, Vec3)>,
}

impl Default for EvalSettings {
    fn default() -> Self {
        Self {
            p_threshold_m: 0.10,
            grid: 4,
            max_dataset_punches: None,
            step_speed_m_s: 0.5,
            step_frames: 300,
            soak_frames: 0,
            soak_seed: 1,
            control: ControlSettings::default(),
            keep_poses: false,
            bf16_weights: false,
            volume: Some(TargetVolume::THESIS),
            random_per_hand: 64,
            random_seed: 1,
            target_set: Vec::new(),
        }
    }
}

impl EvalSettings {
    /// Uniform targets per axis and hand (`--grid`, the Evaluate tab's slider).
    pub const GRID: std::ops::RangeInclusive<usize> = 1..=10;
    /// Punches at the take's own targets at most (`--max-punches`, the slider).
    pub const MAX_DATASET_PUNCHES: std::ops::RangeInclusive<usize> = 1..=100_000;
    /// Stepping speed, m/s (`--speed`, the slider).
    pub const STEP_SPEED_M_S: std::ops::RangeInclusive<f32> = 0.05..=10.0;
    /// Soak length, minutes (`--soak`, the slider; 0: none).
    pub const SOAK_MINUTES: std::ops::RangeInclusive<f32> = 0.0..=600.0;
    /// Hit threshold, metres (`--threshold`, the slider in cm).
    pub const THRESHOLD_M: std::ops::RangeInclusive<f32> = 0.01..=1.0;
    /// Seeded random targets per hand (`--random-targets`; 0: none).
    pub const RANDOM_PER_HAND: std::ops::RangeInclusive<usize> = 0..=1000;

    /// Checks every field against the ranges above (and the controller settings); the
    /// error names the field, its value and what it allows.
    pub fn validate(&self) -> Result<(), ringside_core::ParamError> {
        use ringside_core::param_check::{count_within, within};
        let count = |field: &str, v: usize, r: &std::ops::RangeInclusive<usize>| {
            count_within(field, v, *r.start(), *r.end())
        };
        let real = |field: &str, v: f32, r: &std::ops::RangeInclusive<f32>| {
            within(field, v, *r.start(), *r.end())
        };
        count("grid", self.grid, &Self::GRID)?;
        if let Some(n) = self.max_dataset_punches {
            count("max_dataset_punches", n, &Self::MAX_DATASET_PUNCHES)?;
        }
        real("step_speed_m_s", self.step_speed_m_s, &Self::STEP_SPEED_M_S)?;
        let max_soak = (*Self::SOAK_MINUTES.end() * 3600.0) as usize;
        count("soak_frames", self.soak_frames, &(0..=max_soak))?;
        real("p_threshold_m", self.p_threshold_m, &Self::THRESHOLD_M)?;
        count(
            "random_per_hand",
            self.random_per_hand,
            &Self::RANDOM_PER_HAND,
        )?;
        count("step_frames", self.step_frames, &(1..=36_000))?;
        self.control.validate()
    }
}

/// Where every trial starts: the recorded state, the skeleton's parents, and the recorded
/// states a controller restarts from when a prediction is refused.
#[derive(Clone, Copy, Debug)]
pub struct TrialStart<'a> {
    /// The state every trial starts from.
    pub state: &'a ControllerState,
    /// Parent of every joint of the skeleton.
    pub parents: &'a [Option<usize>],
    /// Recorded states to restart from (none: the controller only coasts).
    pub recovery: Option<&'a Arc<RecoveryPoses>>,
}

/// A controller for one trial: from `start`, on one core, with the settings' controller
/// settings.
pub fn controller<'m>(
    model: &'m Model,
    start: &TrialStart<'_>,
    settings: &EvalSettings,
) -> Result<Controller<'m>, ControllerError> {
    let precision = crate::predictor::Precision::bf16_if(settings.bf16_weights);
    let mut c =
        Controller::with_precision(model, start.state.clone(), start.parents, 1, precision)?
            .with_recovery(start.recovery.cloned());
    c.settings = settings.control;
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::EvalSettings;

    type Edit = fn(&mut EvalSettings);

    /// The defaults and the training check's settings pass; each field out of its range is
    /// refused by name, at the first value past either end.
    #[test]
    fn eval_settings_are_checked_field_by_field() {
        assert_eq!(EvalSettings::default().validate(), Ok(()));
        assert_eq!(crate::closed_loop::between_epochs().validate(), Ok(()));
        let cases: [(Edit, &str); 8] = [
            (|s| s.grid = 0, "grid"),
            (|s| s.grid = 11, "grid"),
            (|s| s.max_dataset_punches = Some(0), "max_dataset_punches"),
            (|s| s.step_speed_m_s = f32::NAN, "step_speed_m_s"),
            (|s| s.soak_frames = 600 * 3600 + 1, "soak_frames"),
            (|s| s.p_threshold_m = 0.0, "p_threshold_m"),
            (|s| s.random_per_hand = 1001, "random_per_hand"),
            (|s| s.control.tau = -1.0, "tau"),
        ];
        for (edit, field) in cases {
            let mut s = EvalSettings::default();
            edit(&mut s);
            let e = s.validate().expect_err(field);
            assert_eq!(e.field, field, "{e}");
        }
    }
}

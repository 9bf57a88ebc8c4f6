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

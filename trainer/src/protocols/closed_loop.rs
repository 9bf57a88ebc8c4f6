//! Closed-loop checks: the evaluation protocols run from a labelled take, in full
//! (`ringside evaluate`) or in a short fixed form between training epochs, where they pick
//! the model to keep. The validation loss is one step ahead from recorded inputs; the
//! controller feeds itself its own predictions for hundreds of frames, and only a check like
//! this sees how that goes.

pub use crate::model::ClosedLoopScores;
use glam::Vec3;
use ringside_core::annotate::{Label, Track};
use ringside_core::cleanup::contacts::ContactTrack;
use ringside_core::features::FeatureLayout;
use ringside_core::features::dataset::{DatasetError, EdgeMode, LabelledClip};
use serde::{Deserialize, Serialize};

use crate::control_settings::ControlSettings;
use crate::controller::{ControllerError, ControllerState};
use std::sync::Arc;

use crate::evaluate::{EvalSettings, Evaluation, StepTrial, TrialStart};
use crate::model::Model;
use crate::recovery::RecoveryPoses;
use crate::soak::SoakReport;

/// Why a closed-loop check could not be set up.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckError {
    /// The take could not give rows.
    #[error(transparent)]
    Take(#[from] DatasetError),
    /// The controller could not start on it.
    #[error(transparent)]
    Controller(#[from] ControllerError),
}

/// Which part of a take a check reads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CheckPart {
    /// The whole take (a take the model never saw): start at the given frame (clamped to
    /// what the features allow), every punch target.
    Whole {
        /// Start frame.
        start: usize,
    },
    /// The take's last `fraction`, which a dataset of it held out for validation: start
    /// there, punch targets of the labels there.
    HeldOut {
        /// The dataset's validation fraction.
        fraction: f64,
    },
}

/// A closed-loop check ready to run on any model of its feature layout.
#[derive(Clone, Debug)]
pub struct ClosedLoopCheck {
    /// The take's name.
    pub name: String,
    /// Where every trial starts.
    pub start: ControllerState,
    /// The frame of the take it starts at.
    pub start_frame: usize,
    /// Parent of every joint of the take's skeleton.
    pub parents: Vec<Option<usize>>,
    /// Punch targets (hand, character-local).
    pub targets: Vec<(usize, Vec3)>,
    /// The take's contacts (the feet's resting heights).
    pub contacts: ContactTrack,
    /// Protocol settings.
    pub settings: EvalSettings,
    /// Recorded states of the take a controller restarts from when a prediction is refused.
    pub recovery: Option<Arc<RecoveryPoses>>,
}

/// The short fixed protocol run between epochs: up to 16 dataset punches, a 2 x 2 x 2
/// uniform grid per hand over the take's targets and another over the fixed volume,
/// 150 frames of stepping each way and a 60-second soak (about 5,000 controller frames;
/// a 300-frame soak missed drives that fell apart after minutes).
#[must_use]
pub fn between_epochs() -> EvalSettings {
    EvalSettings {
        grid: 2,
        max_dataset_punches: Some(16),
        step_frames: 150,
        soak_frames: 3600,
        random_per_hand: 0,
        ..EvalSettings::default()
    }
}

/// Punch targets of `labels` (hand, character-local) whose label starts at or after `from`.
#[must_use]
pub fn punch_targets(labels: &[Label], from: usize) -> Vec<(usize, Vec3)> {
    labels
        .iter()
        .filter(|l| l.track.is_punch() && l.start >= from)
        .filter_map(|l| {
            let hand = usize::from(l.track == Track::RightPunch);
            l.target_local.map(|t| (hand, Vec3::from(t)))
        })
        .collect()
}

impl ClosedLoopCheck {
    /// A check on a labelled take for models of `layout`.
    pub fn from_take(
        take: &LabelledClip<'_>,
        layout: &FeatureLayout,
        part: CheckPart,
        settings: EvalSettings,
    ) -> Result<Self, CheckError> {
        let recorded = take.recorded(EdgeMode::Skip)?;
        let rows = recorded.row_frames(layout);
        let (want, from) = match part {
            CheckPart::Whole { start } => (start, 0),
            CheckPart::HeldOut { fraction } => {
                let held = (rows.len() as f64 * fraction.clamp(0.0, 1.0)).round() as usize;
                let from = rows.end.saturating_sub(held.max(1));
                (from, from)
            }
        };
        let (start, start_frame) = ControllerState::start_at(&recorded, layout, want)?;
        let mut targets = punch_targets(take.labels, from);
        if targets.is_empty() {
            // A held-out block without punches: the take's targets are the best there is.
            targets = punch_targets(take.labels, 0);
        }
        Ok(Self {
            name: take.name.to_owned(),
            start,
            start_frame,
            parents: take.clip.skeleton.parents(),
            targets,
            contacts: take.contacts.clone(),
            settings,
            recovery: RecoveryPoses::from_take(&recorded, layout).map(Arc::new),
        })
    }

    /// Where its trials start.
    #[must_use]
    pub fn trial_start(&self) -> TrialStart<'_> {
        TrialStart {
            state: &self.start,
            parents: &self.parents,
            recovery: self.recovery.as_ref(),
        }
    }

    /// Runs the protocols on `model`.
    pub fn run(&self, model: &Model) -> Result<Evaluation, ControllerError> {
        self.run_with_progress(model, &mut |_, _| {})
    }

    /// [`Self::run`], calling `progress(done, total)` after every trial.
    pub fn run_with_progress(
        &self,
        model: &Model,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Evaluation, ControllerError> {
        crate::evaluate::evaluate_with_progress(
            model,
            &self.trial_start(),
            &self.targets,
            &self.contacts,
            &self.settings,
            progress,
        )
    }

    /// The same check driving the controller with `control`.
    #[must_use]
    pub fn with_control(&self, control: ControlSettings) -> Self {
        let mut check = self.clone();
        check.settings.control = control;
        check
    }

    /// Drives `frames` frames of the soak alone (its seed and commands as the check's).
    pub fn long_soak(&self, model: &Model, frames: usize) -> Result<SoakReport, ControllerError> {
        let settings = EvalSettings {
            soak_frames: frames,
            ..self.settings.clone()
        };
        crate::soak::soak(
            model,
            &self.trial_start(),
            &self.targets,
            &self.contacts,
            &settings,
        )
    }

    /// Runs the protocols and sums them up for a training record.
    pub fn scores(&self, model: &Model, epoch: usize) -> Result<ClosedLoopScores, ControllerError> {
        Ok(ClosedLoopScores::of(&self.run(model)?, epoch))
    }
}

/// The most the network's own feet may skate in the check's worst stepping trial, cm,
/// before the foot lock: above it the lock carries the legs rather than correcting them
/// (the thesis measured 0.285-0.67 cm).
pub const NETWORK_FSE_GOAL_CM: f64 = 0.7;

/// The share of the asked distance each stepping trial must cover.
pub const STEP_SHARE_GOAL: [f64; 2] = [0.9, 1.1];

impl ClosedLoopScores {
    /// The figures that miss the stepping goals: the network's FSE above
    /// [`NETWORK_FSE_GOAL_CM`], and the range of shares of the way when a trial lies
    /// outside [`STEP_SHARE_GOAL`] (neither for records that lack the figures).
    fn step_misses(&self) -> (Option<f64>, Option<[f64; 2]>) {
        let [min, max] = STEP_SHARE_GOAL;
        (
            self.network_fse_cm
                .filter(|f| f.is_nan() || *f > NETWORK_FSE_GOAL_CM),
            self.step_share_range
                .filter(|[lo, hi]| lo.is_nan() || hi.is_nan() || *lo < min || *hi > max),
        )
    }

    /// The stepping goals it misses, one sentence each: the network's own feet within
    /// [`NETWORK_FSE_GOAL_CM`] and every trial's share of the way within [`STEP_SHARE_GOAL`]
    /// (none for records that lack the figures).
    #[must_use]
    pub fn missed_step_goals(&self) -> Vec<String> {
        let (fse, share) = self.step_misses();
        let [min, max] = STEP_SHARE_GOAL;
        fse.map(|f| format!("the network's feet skate {f:.2} cm (at most {NETWORK_FSE_GOAL_CM})"))
            .into_iter()
            .chain(share.map(|[lo, hi]| {
                format!(
                    "stepping {:.0}-{:.0} % of the way ({:.0}-{:.0})",
                    lo * 100.0,
                    hi * 100.0,
                    min * 100.0,
                    max * 100.0
                )
            }))
            .collect()
    }

    /// Whether it beats `other`: fewer missed stepping goals, or as many and a lower score.
    #[must_use]
    pub fn beats(&self, other: &Self) -> bool {
        self.cmp_rank(other).is_lt()
    }

    /// Missed stepping goals, then score: the order candidates are tried in.
    #[must_use]
    pub fn rank(&self) -> (usize, f64) {
        let (fse, share) = self.step_misses();
        (
            usize::from(fse.is_some()) + usize::from(share.is_some()),
            self.score,
        )
    }

    /// [`Self::rank`] as an ordering, for sorting.
    #[must_use]
    pub fn cmp_rank(&self, other: &Self) -> std::cmp::Ordering {
        let (a, b) = (self.rank(), other.rank());
        a.0.cmp(&b.0).then(a.1.total_cmp(&b.1))
    }

    /// The figures of an evaluation after `epoch` epochs.
    #[must_use]
    pub fn of(e: &Evaluation, epoch: usize) -> Self {
        Self {
            epoch,
            score: e.closed_loop_score(),
            dataset_pa: e.dataset_score.all.accuracy_percent,
            uniform_pa: e.grid_score.all.accuracy_percent,
            pe_cm: e.every_punch_score().error_cm.unwrap_or(0.0),
            spe_cm: e.step_mean(|s| s.spe_cm),
            fse_cm: e.step_mean(|s| s.fse_cm),
            step_progress: e.step_mean(StepTrial::share),
            step_share_range: e.steps.iter().map(StepTrial::share).fold(None, |r, x| {
                Some(r.map_or([x, x], |[lo, hi]: [f64; 2]| [lo.min(x), hi.max(x)]))
            }),
            network_fse_cm: e.steps.iter().map(|s| s.network_fse_cm).reduce(f64::max),
            diverged_trials: e.diverged_trials().len(),
            fallen_apart_trials: e.fallen_apart_trials(),
            feet_on_floor: e.soak.as_ref().map_or(1.0, |s| s.feet_on_floor_share),
        }
    }

    /// One line for a terminal.
    #[must_use]
    pub fn line(&self) -> String {
        format!(
            "closed loop: score {:.1} (PA {:.0} % dataset, {:.0} % uniform, PE {:.1} cm; SPE {:.1} cm, {} of the way, FSE {:.2} cm{}; feet down {:.0} %{})",
            self.score,
            self.dataset_pa,
            self.uniform_pa,
            self.pe_cm,
            self.spe_cm,
            match self.step_share_range {
                Some([lo, hi]) => format!("{:.0}-{:.0} %", lo * 100.0, hi * 100.0),
                None => format!("{:.0} %", self.step_progress * 100.0),
            },
            self.fse_cm,
            self.network_fse_cm
                .map_or_else(String::new, |f| format!(", the network's {f:.2} cm")),
            self.feet_on_floor * 100.0,
            if self.diverged_trials > 0 {
                format!(
                    "; {} trials diverged, {} of them fell apart",
                    self.diverged_trials, self.fallen_apart_trials
                )
            } else {
                String::new()
            }
        )
    }
}

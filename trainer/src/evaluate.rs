//! The thesis' evaluation protocols (DESIGN.md section 6) run through the live controller:
//! punches at the dataset's targets and at a uniform grid per hand (Punch Accuracy and
//! Punch Error), and stepping forward and backward along the character's Z for 300 frames
//! (Stepping Path Error and Foot Skating Error of the driven motion).
//!
//! Every trial starts afresh from the same recorded state, so trials do not disturb each
//! other.

use glam::Vec3;
use ringside_core::contacts::ContactTrack;
use ringside_core::metrics::foot_skating_on_tracks;
use serde::{Deserialize, Serialize};

use crate::controller::{ControlInput, Controller, ControllerState};
use crate::model::Model;

/// Protocol settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EvalSettings {
    /// A punch counts when its wrist comes this close to the target, metres (0.10).
    pub p_threshold_m: f32,
    /// Grid targets per axis and hand (3: 9 targets per hand).
    pub grid: usize,
    /// Grid extent, character-local metres: sideways half-width, lowest and highest height,
    /// distance ahead.
    pub grid_half_width_m: f32,
    /// Lowest grid height, metres.
    pub grid_low_m: f32,
    /// Highest grid height, metres.
    pub grid_high_m: f32,
    /// Grid distance in front of the hips, metres.
    pub grid_ahead_m: f32,
    /// Stepping speed, m/s.
    pub step_speed_m_s: f32,
    /// Frames of each stepping trial (300, 5 s).
    pub step_frames: usize,
}

impl Default for EvalSettings {
    fn default() -> Self {
        Self {
            p_threshold_m: 0.10,
            grid: 3,
            grid_half_width_m: 0.25,
            grid_low_m: 1.3,
            grid_high_m: 1.7,
            grid_ahead_m: 0.55,
            step_speed_m_s: 0.5,
            step_frames: 300,
        }
    }
}

/// One punch trial.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PunchTrial {
    /// 0 left, 1 right.
    pub hand: usize,
    /// Target in the start frame's character-local space, metres.
    pub target_local: [f32; 3],
    /// Closest wrist-to-target distance while the punch ran, metres.
    pub closest_m: f32,
    /// Frames the punch ran.
    pub frames: usize,
}

/// Punch Accuracy and Punch Error of a set of trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PunchScore {
    /// Trials.
    pub punches: usize,
    /// `PA = B / Z * 100`: the share of punches whose closest approach is within the
    /// threshold, percent.
    pub accuracy_percent: f64,
    /// `PE = 1/B sum l2(w_n, p_n)` over those punches, cm (`None` when none counts).
    pub error_cm: Option<f64>,
}

/// PA and PE of closest approaches (metres) with threshold `threshold_m`.
#[must_use]
pub fn punch_score(closest_m: &[f32], threshold_m: f32) -> PunchScore {
    let hits: Vec<f64> = closest_m
        .iter()
        .filter(|d| **d < threshold_m)
        .map(|d| f64::from(*d) * 100.0)
        .collect();
    PunchScore {
        punches: closest_m.len(),
        accuracy_percent: if closest_m.is_empty() {
            0.0
        } else {
            hits.len() as f64 / closest_m.len() as f64 * 100.0
        },
        error_cm: (!hits.is_empty()).then(|| hits.iter().sum::<f64>() / hits.len() as f64),
    }
}

/// `SPE = 1/N sum_f l2(g_f, e_f)`: mean horizontal distance between the goal path and the
/// root, cm.
#[must_use]
pub fn stepping_path_error(goal: &[Vec3], actual: &[Vec3]) -> f64 {
    let n = goal.len().min(actual.len());
    if n == 0 {
        return 0.0;
    }
    let sum: f64 = goal
        .iter()
        .zip(actual)
        .map(|(g, e)| f64::from(Vec3::new(g.x - e.x, 0.0, g.z - e.z).length()))
        .sum();
    sum / n as f64 * 100.0
}

/// One stepping trial.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepTrial {
    /// +1 forward, -1 backward (along the start frame's facing).
    pub direction: f32,
    /// Stepping Path Error, cm.
    pub spe_cm: f64,
    /// Foot Skating Error of the driven motion, cm.
    pub fse_cm: f64,
    /// How far the root got along the asked direction, metres (the goal is speed x time).
    pub progress_m: f32,
}

/// Everything the protocols measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Punches at the dataset's targets.
    pub dataset_punches: Vec<PunchTrial>,
    /// Their score.
    pub dataset_score: PunchScore,
    /// Punches at the grid, both hands.
    pub grid_punches: Vec<PunchTrial>,
    /// Their score.
    pub grid_score: PunchScore,
    /// Forward and backward stepping.
    pub steps: Vec<StepTrial>,
}

/// Runs the protocols from `start`. `dataset_targets` are punch targets in character-local
/// space (hand, target), as the take's labels give them; `contacts` gives the resting
/// heights of the foot effectors for the skating measure.
pub fn evaluate(
    model: &Model,
    start: &ControllerState,
    parents: &[Option<usize>],
    dataset_targets: &[(usize, Vec3)],
    contacts: &ContactTrack,
    settings: &EvalSettings,
) -> Result<Evaluation, String> {
    let layout = &model.header.dataset.layout;
    let hands = layout.effectors.hands;
    let lf = start.current;
    let punch = |hand: usize, local: Vec3| -> Result<PunchTrial, String> {
        let mut c = Controller::new(model, start.clone(), parents, 1)?;
        let target = lf.point_to_world(local);
        c.step(&ControlInput {
            velocity: Vec3::ZERO,
            punch: Some((hand, target)),
        });
        let mut closest = (c.pose().positions[hands[hand]] - target).length();
        let mut frames = 1;
        while c.punching(hand) {
            c.step(&ControlInput::default());
            closest = closest.min((c.pose().positions[hands[hand]] - target).length());
            frames += 1;
        }
        Ok(PunchTrial {
            hand,
            target_local: local.to_array(),
            closest_m: closest,
            frames,
        })
    };
    let dataset_punches = dataset_targets
        .iter()
        .map(|&(hand, local)| punch(hand, local))
        .collect::<Result<Vec<_>, _>>()?;
    let n = settings.grid.max(1);
    let at = |i: usize, lo: f32, hi: f32| {
        if n == 1 {
            0.5 * (lo + hi)
        } else {
            lo + (hi - lo) * i as f32 / (n - 1) as f32
        }
    };
    let mut grid_punches = Vec::new();
    for hand in 0..2 {
        for i in 0..n {
            for k in 0..n {
                let local = Vec3::new(
                    at(i, -settings.grid_half_width_m, settings.grid_half_width_m),
                    at(k, settings.grid_low_m, settings.grid_high_m),
                    settings.grid_ahead_m,
                );
                grid_punches.push(punch(hand, local)?);
            }
        }
    }
    let score = |trials: &[PunchTrial]| {
        let closest: Vec<f32> = trials.iter().map(|t| t.closest_m).collect();
        punch_score(&closest, settings.p_threshold_m)
    };
    let mut steps = Vec::new();
    for direction in [1.0_f32, -1.0] {
        let mut c = Controller::new(model, start.clone(), parents, 1)?;
        let velocity = lf.facing() * (settings.step_speed_m_s * direction);
        let dt = start.frame_time_s as f32;
        let mut goal = Vec::with_capacity(settings.step_frames);
        let mut actual = Vec::with_capacity(settings.step_frames);
        let mut tracks: Vec<Vec<Vec3>> = vec![Vec::new(); 4];
        let mut planted = vec![Vec::new(); 4];
        for f in 0..settings.step_frames {
            c.step(&ControlInput {
                velocity,
                punch: None,
            });
            let pose = c.pose();
            goal.push(lf.origin + velocity * (dt * (f + 1) as f32));
            actual.push(pose.local.origin);
            for (e, &j) in layout.effectors.feet.iter().enumerate() {
                tracks[e].push(pose.positions[j]);
                planted[e].push(pose.contacts[e]);
            }
        }
        let driven = ContactTrack {
            planted,
            ..contacts.clone()
        };
        let skating = foot_skating_on_tracks(&tracks, start.frame_time_s, &driven);
        let end = actual.last().copied().unwrap_or(lf.origin);
        steps.push(StepTrial {
            direction,
            spe_cm: stepping_path_error(&goal, &actual),
            fse_cm: skating.fse_cm,
            progress_m: (end - lf.origin).dot(lf.facing() * direction),
        });
    }
    Ok(Evaluation {
        dataset_score: score(&dataset_punches),
        dataset_punches,
        grid_score: score(&grid_punches),
        grid_punches,
        steps,
    })
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::{punch_score, stepping_path_error};

    #[test]
    fn punch_accuracy_and_error_follow_the_thesis() {
        // Four punches, two within 10 cm (4 and 8 cm): PA 50 %, PE 6 cm.
        let s = punch_score(&[0.04, 0.25, 0.08, 0.10], 0.10);
        assert_eq!(s.punches, 4);
        assert!((s.accuracy_percent - 50.0).abs() < 1e-9);
        assert!((s.error_cm.unwrap() - 6.0).abs() < 1e-5);
        let none = punch_score(&[0.3], 0.10);
        assert_eq!(none.accuracy_percent, 0.0);
        assert!(none.error_cm.is_none());
    }

    #[test]
    fn the_stepping_path_error_is_the_mean_distance_in_cm() {
        // 3 cm and 4 cm off (heights ignored): 3.5 cm.
        let goal = [Vec3::ZERO, Vec3::new(0.0, 0.0, 1.0)];
        let actual = [Vec3::new(0.03, 0.9, 0.0), Vec3::new(0.0, 0.0, 1.04)];
        assert!((stepping_path_error(&goal, &actual) - 3.5).abs() < 1e-4);
    }
}

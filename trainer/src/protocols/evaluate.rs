//! The thesis' evaluation protocols run through the live controller:
//! punches at the dataset's targets, at a uniform grid per hand spanning that hand's
//! targets, at a uniform grid and at seeded random targets in a fixed volume per hand (the
//! thesis' real-data box by default, so a narrow dataset cannot make its own evaluation
//! easy), and at a target set from a file (Punch Accuracy and Punch Error, over all punches
//! and over the hits, per hand),
//! stepping forward and backward along the character's Z (Stepping Path Error and Foot
//! Skating Error of the driven motion), and an optional free-driving soak.
//!
//! Every trial starts afresh from the same recorded state, so trials do not disturb each
//! other. A trial whose controller refused a diverged prediction says so
//! ([`Evaluation::diverged_trials`]); its figures describe the guarded motion.

use glam::Vec3;
use ringside_core::cleanup::contacts::ContactTrack;
use ringside_core::cleanup::metrics::foot_skating_on_tracks;
use serde::{Deserialize, Serialize};

use crate::controller::{ControlInput, Controller, ControllerError};
use crate::model::Model;
use crate::soak::{SoakReport, soak};
pub use crate::trial::{EvalSettings, TrialStart, controller};

fn yes() -> bool {
    true
}

/// One punch trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PunchTrial {
    /// 0 left, 1 right.
    pub hand: usize,
    /// Target in the start frame's character-local space, metres.
    pub target_local: [f32; 3],
    /// Closest wrist-to-target distance while the punch ran, metres.
    pub closest_m: f32,
    /// Frames the punch ran.
    pub frames: usize,
    /// Frames whose prediction the controller refused as diverged.
    #[serde(default)]
    pub guard_events: usize,
    /// Every refusal was followed by accepted predictions within 30 frames.
    #[serde(default = "yes")]
    pub recovered: bool,
    /// Foot Skating Error of the feet while the punch ran, cm (the thesis' punch table
    /// reports it beside PA and PE).
    #[serde(default)]
    pub fse_cm: f64,
    /// The frame (from 0, the first driven) of the closest approach.
    #[serde(default)]
    pub closest_frame: usize,
    /// The target in world space, metres.
    #[serde(default)]
    pub target_world: [f32; 3],
    /// The driven poses (world joint positions per frame), kept when
    /// [`EvalSettings::keep_poses`] asks for them.
    #[serde(skip)]
    pub poses: Vec<Vec<Vec3>>,
}

/// The feet of a driven trial, frame by frame, for its Foot Skating Error: as shown (the
/// foot lock's) and as the network put them.
struct FeetTrack {
    tracks: Vec<Vec<Vec3>>,
    network: Vec<Vec<Vec3>>,
    planted: Vec<Vec<bool>>,
}

impl FeetTrack {
    fn new() -> Self {
        Self {
            tracks: vec![Vec::new(); 4],
            network: vec![Vec::new(); 4],
            planted: vec![Vec::new(); 4],
        }
    }

    fn push(&mut self, c: &Controller<'_>, feet: &[usize; 4]) {
        let pose = c.pose();
        let predicted = c.state.past.back().unwrap_or(pose);
        for (e, &j) in feet.iter().enumerate() {
            self.tracks[e].push(pose.positions[j]);
            self.network[e].push(predicted.positions[j]);
            self.planted[e].push(pose.contacts[e]);
        }
    }

    /// FSE in cm of the shown feet and of the network's, with the recorded take's resting
    /// foot heights and the driven contacts.
    fn fse_cm(self, contacts: &ContactTrack, frame_time_s: f64) -> (f64, f64) {
        let driven = ContactTrack {
            planted: self.planted,
            ..contacts.clone()
        };
        let fse =
            |tracks: &[Vec<Vec3>]| foot_skating_on_tracks(tracks, frame_time_s, &driven).fse_cm;
        (fse(&self.tracks), fse(&self.network))
    }
}

/// Punch Accuracy and Punch Error of a set of trials.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PunchScore {
    /// Trials.
    pub punches: usize,
    /// Trials whose closest approach is within the threshold.
    pub hits: usize,
    /// `PA = B / Z * 100`: the share of hits, percent.
    pub accuracy_percent: f64,
    /// `PE`: the mean closest distance over all punches, cm (the thesis' PE, which lies above
    /// its threshold); `None` without punches.
    pub error_cm: Option<f64>,
    /// The mean closest distance over the hits, cm (`None` without hits).
    pub hit_error_cm: Option<f64>,
}

/// PA and PE of closest approaches (metres) with threshold `threshold_m`.
#[must_use]
pub fn punch_score(closest_m: &[f32], threshold_m: f32) -> PunchScore {
    let mean_cm = |d: &[f64]| (!d.is_empty()).then(|| d.iter().sum::<f64>() / d.len() as f64);
    let all: Vec<f64> = closest_m.iter().map(|d| f64::from(*d) * 100.0).collect();
    let hits: Vec<f64> = closest_m
        .iter()
        .filter(|d| **d < threshold_m)
        .map(|d| f64::from(*d) * 100.0)
        .collect();
    PunchScore {
        punches: closest_m.len(),
        hits: hits.len(),
        accuracy_percent: if closest_m.is_empty() {
            0.0
        } else {
            hits.len() as f64 / closest_m.len() as f64 * 100.0
        },
        error_cm: mean_cm(&all),
        hit_error_cm: mean_cm(&hits),
    }
}

/// Scores of a set of trials: both hands, then left and right.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandScores {
    /// Both hands.
    pub all: PunchScore,
    /// Left hand only.
    pub left: PunchScore,
    /// Right hand only.
    pub right: PunchScore,
}

impl HandScores {
    /// The scores of `trials` with threshold `threshold_m`.
    #[must_use]
    pub fn of(trials: &[PunchTrial], threshold_m: f32) -> Self {
        let closest = |hand: Option<usize>| -> Vec<f32> {
            trials
                .iter()
                .filter(|t| hand.is_none_or(|h| t.hand == h))
                .map(|t| t.closest_m)
                .collect()
        };
        Self {
            all: punch_score(&closest(None), threshold_m),
            left: punch_score(&closest(Some(0)), threshold_m),
            right: punch_score(&closest(Some(1)), threshold_m),
        }
    }
}

/// `n x n x n` targets per hand spanning the box of that hand's `targets` (character-local;
/// `n = 1` gives the box's centre). A hand without targets takes the other hand's box
/// mirrored in x; without any target there is no grid.
#[must_use]
pub fn uniform_targets(targets: &[(usize, Vec3)], n: usize) -> Vec<(usize, Vec3)> {
    let bounds = |hand: usize| {
        targets
            .iter()
            .filter(|t| t.0 == hand)
            .fold(None, |b: Option<(Vec3, Vec3)>, &(_, p)| {
                Some(b.map_or((p, p), |(lo, hi)| (lo.min(p), hi.max(p))))
            })
    };
    let mirror =
        |(lo, hi): (Vec3, Vec3)| (Vec3::new(-hi.x, lo.y, lo.z), Vec3::new(-lo.x, hi.y, hi.z));
    let (left, right) = (bounds(0), bounds(1));
    let boxes = [left.or(right.map(mirror)), right.or(left.map(mirror))];
    let n = n.max(1);
    let at = |i: usize, lo: f32, hi: f32| {
        if n == 1 {
            0.5 * (lo + hi)
        } else {
            lo + (hi - lo) * i as f32 / (n - 1) as f32
        }
    };
    let mut out = Vec::with_capacity(2 * n * n * n);
    for (hand, b) in boxes.iter().enumerate() {
        let Some((lo, hi)) = *b else { continue };
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    out.push((
                        hand,
                        Vec3::new(at(i, lo.x, hi.x), at(j, lo.y, hi.y), at(k, lo.z, hi.z)),
                    ));
                }
            }
        }
    }
    out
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepTrial {
    /// +1 forward, -1 backward (along the start frame's facing).
    pub direction: f32,
    /// Stepping Path Error, cm.
    pub spe_cm: f64,
    /// Foot Skating Error of the driven motion, cm.
    pub fse_cm: f64,
    /// Foot Skating Error of the network's own feet, before the foot lock, cm.
    #[serde(default)]
    pub network_fse_cm: f64,
    /// How far the root got along the asked direction, metres.
    pub progress_m: f32,
    /// How far it was asked to go (speed x time), metres.
    #[serde(default)]
    pub asked_m: f32,
    /// Frames whose prediction the controller refused as diverged.
    #[serde(default)]
    pub guard_events: usize,
    /// Every refusal was followed by accepted predictions within 30 frames.
    #[serde(default = "yes")]
    pub recovered: bool,
    /// The driven poses (world joint positions per frame), kept when
    /// [`EvalSettings::keep_poses`] asks for them.
    #[serde(skip)]
    pub poses: Vec<Vec<Vec3>>,
    /// The root's path on the floor (x, z world metres), one point per frame.
    #[serde(default)]
    pub path_m: Vec<[f32; 2]>,
    /// Where it started and the asked direction (x, z), for the goal path.
    #[serde(default)]
    pub from_m: [f32; 2],
    /// The asked velocity (x, z), m/s.
    #[serde(default)]
    pub velocity_m_s: [f32; 2],
    /// Seconds per frame of `path_m`.
    #[serde(default)]
    pub frame_time_s: f64,
}

impl StepTrial {
    /// The share of the asked distance it covered (1: all of it).
    #[must_use]
    pub fn share(&self) -> f64 {
        f64::from(self.progress_m) / f64::from(self.asked_m.max(1e-6))
    }
}

/// The punches of one protocol and their scores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetTrials {
    /// One trial per target.
    pub punches: Vec<PunchTrial>,
    /// Their scores.
    pub score: HandScores,
}

/// Everything the protocols measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Punches at the dataset's targets.
    pub dataset_punches: Vec<PunchTrial>,
    /// Their scores.
    pub dataset_score: HandScores,
    /// Punches at the uniform targets over the box of the take's targets, both hands.
    pub grid_punches: Vec<PunchTrial>,
    /// Their scores.
    pub grid_score: HandScores,
    /// Punches at the uniform grid over the fixed volume ([`EvalSettings::volume`]).
    #[serde(default)]
    pub volume: Option<TargetTrials>,
    /// Punches at random targets in the fixed volume.
    #[serde(default)]
    pub random: Option<TargetTrials>,
    /// Punches at the file's targets ([`EvalSettings::target_set`]).
    #[serde(default)]
    pub target_set: Option<TargetTrials>,
    /// Forward and backward stepping.
    pub steps: Vec<StepTrial>,
    /// Free driving, when asked for.
    pub soak: Option<SoakReport>,
    /// The hit threshold the scores use, metres.
    pub threshold_m: f32,
}

impl Evaluation {
    /// The trials whose controller refused diverged predictions, by name, with the count.
    #[must_use]
    pub fn diverged_trials(&self) -> Vec<(String, usize)> {
        self.guarded_trials()
            .into_iter()
            .map(|(name, events, _)| (name, events))
            .collect()
    }

    /// The trials (as [`Self::diverged_trials`] names them) whose controller refused a
    /// prediction and did not get back to accepted ones within
    /// [`crate::controller::RECOVERY_LIMIT_FRAMES`].
    #[must_use]
    pub fn unrecovered_trials(&self) -> Vec<(String, usize)> {
        self.guarded_trials()
            .into_iter()
            .filter(|(_, _, recovered)| !recovered)
            .map(|(name, events, _)| (name, events))
            .collect()
    }

    /// Every trial whose controller refused a prediction: its name, the refused frames and
    /// whether each refusal was recovered within the limit.
    fn guarded_trials(&self) -> Vec<(String, usize, bool)> {
        let hand = |h: usize| if h == 0 { "left" } else { "right" };
        let punches = |what: &str, trials: &[PunchTrial]| -> Vec<(String, usize, bool)> {
            trials
                .iter()
                .enumerate()
                .filter(|(_, t)| t.guard_events > 0)
                .map(|(i, t)| {
                    (
                        format!("{what} punch {i} ({})", hand(t.hand)),
                        t.guard_events,
                        t.recovered,
                    )
                })
                .collect()
        };
        let mut out = punches("dataset", &self.dataset_punches);
        out.extend(punches("uniform", &self.grid_punches));
        for (what, trials) in self.target_protocols() {
            out.extend(punches(what, &trials.punches));
        }
        out.extend(self.steps.iter().filter(|s| s.guard_events > 0).map(|s| {
            let way = if s.direction > 0.0 {
                "forward"
            } else {
                "backward"
            };
            (format!("stepping {way}"), s.guard_events, s.recovered)
        }));
        if let Some(s) = &self.soak
            && s.guard.events > 0
        {
            out.push(("soak".to_owned(), s.guard.events, s.guard.recovered()));
        }
        out
    }

    /// Trials that fell apart: unrecovered ones ([`Self::unrecovered_trials`]), and the soak
    /// when more than 0.1 % of its frames were in recovery.
    #[must_use]
    pub fn fallen_apart_trials(&self) -> usize {
        let soak = self.soak.as_ref().is_some_and(|s| {
            s.guard.recovered()
                && s.guard.frames_in_recovery() as f64
                    > crate::soak::RECOVERY_SHARE_GOAL * s.frames.max(1) as f64
        });
        self.unrecovered_trials().len() + usize::from(soak)
    }

    /// The names of figures that are not finite (none, unless the guard failed).
    #[must_use]
    pub fn non_finite_figures(&self) -> Vec<String> {
        let mut out = Vec::new();
        let protocols = self.target_protocols();
        let extra = protocols.iter().map(|(what, t)| (*what, &t.punches));
        for (what, trials) in [
            ("dataset", &self.dataset_punches),
            ("uniform", &self.grid_punches),
        ]
        .into_iter()
        .chain(extra)
        {
            if let Some(i) = trials.iter().position(|t| !t.closest_m.is_finite()) {
                out.push(format!("{what} punch {i}: closest distance"));
            }
        }
        for s in &self.steps {
            if !(s.spe_cm.is_finite() && s.fse_cm.is_finite() && s.progress_m.is_finite()) {
                out.push(format!("stepping {:+}", s.direction));
            }
        }
        out
    }

    /// The protocols beyond the take's own targets that ran, by name: `volume`, `random`,
    /// `target set`.
    #[must_use]
    pub fn target_protocols(&self) -> Vec<(&'static str, &TargetTrials)> {
        [
            ("volume", &self.volume),
            ("random", &self.random),
            ("target set", &self.target_set),
        ]
        .into_iter()
        .filter_map(|(what, t)| Some((what, t.as_ref()?)))
        .collect()
    }

    /// Every punch trial of every protocol.
    pub fn every_punch(&self) -> impl Iterator<Item = &PunchTrial> {
        let extra: Vec<&PunchTrial> = self
            .target_protocols()
            .into_iter()
            .flat_map(|(_, t)| &t.punches)
            .collect();
        self.dataset_punches
            .iter()
            .chain(&self.grid_punches)
            .chain(extra)
    }

    /// PA and PE over every punch of every protocol together.
    #[must_use]
    pub fn every_punch_score(&self) -> PunchScore {
        let all: Vec<f32> = self.every_punch().map(|t| t.closest_m).collect();
        punch_score(&all, self.threshold_m)
    }

    /// The Foot Skating Error over every frame of every punch trial, cm; 0 without punches.
    #[must_use]
    pub fn punch_fse_cm(&self) -> f64 {
        let trials = || self.every_punch();
        let frames: usize = trials().map(|t| t.frames).sum();
        if frames == 0 {
            return 0.0;
        }
        trials().map(|t| t.fse_cm * t.frames as f64).sum::<f64>() / frames as f64
    }

    /// The mean of `f` over the stepping trials (0 without any).
    #[must_use]
    pub fn step_mean(&self, f: impl Fn(&StepTrial) -> f64) -> f64 {
        if self.steps.is_empty() {
            0.0
        } else {
            self.steps.iter().map(f).sum::<f64>() / self.steps.len() as f64
        }
    }

    /// The closed-loop score, lower is better:
    /// `(100 - PA) + SPE + 10 FSE + 100 D`, with PA the Punch Accuracy over every punch
    /// (every protocol), percent; SPE and FSE the means over the stepping trials, cm; D the
    /// number of trials that fell apart: a refused prediction not recovered within 30
    /// frames, or a soak with more than 0.1 % of its frames in recovery (a refusal the
    /// controller recovers from at once costs nothing more). A perfect controller scores 0;
    /// one that stands still misses every punch and scores about 100 + 125 (the SPE of
    /// 2.5 m of goal path left behind).
    #[must_use]
    pub fn closed_loop_score(&self) -> f64 {
        let pa = self.every_punch_score().accuracy_percent;
        let score = (100.0 - pa)
            + self.step_mean(|s| s.spe_cm)
            + 10.0 * self.step_mean(|s| s.fse_cm)
            + 100.0 * self.fallen_apart_trials() as f64;
        if score.is_finite() {
            score
        } else {
            f64::INFINITY
        }
    }
}

/// Runs the protocols from `start`. `dataset_targets` are punch targets in character-local
/// space (hand, target), as the take's labels give them; `contacts` gives the resting
/// heights of the foot effectors for the skating measure.
pub fn evaluate(
    model: &Model,
    start: &TrialStart<'_>,
    dataset_targets: &[(usize, Vec3)],
    contacts: &ContactTrack,
    settings: &EvalSettings,
) -> Result<Evaluation, ControllerError> {
    evaluate_with_progress(
        model,
        start,
        dataset_targets,
        contacts,
        settings,
        &mut |_, _| {},
    )
}

/// What every trial of an evaluation starts from and is driven with.
struct Trials<'a> {
    model: &'a Model,
    trial_start: &'a TrialStart<'a>,
    contacts: &'a ContactTrack,
    settings: &'a EvalSettings,
}

impl Trials<'_> {
    /// One punch by `hand` at the character-local `local`, from the start state, until it
    /// ends.
    fn punch(&self, (hand, local): (usize, Vec3)) -> Result<PunchTrial, ControllerError> {
        let (model, settings) = (self.model, self.settings);
        let layout = &model.header.dataset.layout;
        let hands = layout.effectors.hands;
        let start = self.trial_start.state;
        let mut c = controller(model, self.trial_start, settings)?;
        let target = start.current.point_to_world(local);
        c.step(&ControlInput {
            velocity: Vec3::ZERO,
            punch: Some((hand, target)),
            facing: None,
        });
        let mut closest = (c.pose().positions[hands[hand]] - target).length();
        let mut closest_frame = 0;
        let mut feet = FeetTrack::new();
        feet.push(&c, &layout.effectors.feet);
        let mut poses = Vec::new();
        if settings.keep_poses {
            poses.push(c.pose().positions.clone());
        }
        let mut frames = 1;
        while c.punching(hand) {
            c.step(&ControlInput::default());
            let d = (c.pose().positions[hands[hand]] - target).length();
            if d < closest {
                (closest, closest_frame) = (d, frames);
            }
            feet.push(&c, &layout.effectors.feet);
            if settings.keep_poses {
                poses.push(c.pose().positions.clone());
            }
            frames += 1;
        }
        Ok(PunchTrial {
            hand,
            target_local: local.to_array(),
            closest_m: closest,
            frames,
            guard_events: c.guard_report.events,
            recovered: c.guard_report.recovered(),
            fse_cm: feet.fse_cm(self.contacts, start.frame_time_s).0,
            closest_frame,
            target_world: target.to_array(),
            poses,
        })
    }

    /// Stepping forward (`direction` 1) or backward (-1) at the asked speed for
    /// `settings.step_frames` frames from the start state.
    fn step(&self, direction: f32) -> Result<StepTrial, ControllerError> {
        let (model, settings) = (self.model, self.settings);
        let layout = &model.header.dataset.layout;
        let start = self.trial_start.state;
        let lf = start.current;
        let mut c = controller(model, self.trial_start, settings)?;
        let velocity = lf.facing() * (settings.step_speed_m_s * direction);
        let dt = start.frame_time_s as f32;
        let mut goal = Vec::with_capacity(settings.step_frames);
        let mut actual = Vec::with_capacity(settings.step_frames);
        let mut feet = FeetTrack::new();
        let mut poses = Vec::new();
        for f in 0..settings.step_frames {
            c.step(&ControlInput {
                velocity,
                punch: None,
                facing: None,
            });
            let pose = c.pose();
            if settings.keep_poses {
                poses.push(pose.positions.clone());
            }
            goal.push(lf.origin + velocity * (dt * (f + 1) as f32));
            actual.push(pose.local.origin);
            feet.push(&c, &layout.effectors.feet);
        }
        let end = actual.last().copied().unwrap_or(lf.origin);
        let (fse_cm, network_fse_cm) = feet.fse_cm(self.contacts, start.frame_time_s);
        Ok(StepTrial {
            direction,
            spe_cm: stepping_path_error(&goal, &actual),
            fse_cm,
            network_fse_cm,
            progress_m: (end - lf.origin).dot(lf.facing() * direction),
            asked_m: settings.step_speed_m_s * dt * settings.step_frames as f32,
            guard_events: c.guard_report.events,
            recovered: c.guard_report.recovered(),
            poses,
            path_m: actual.iter().map(|p| [p.x, p.z]).collect(),
            from_m: [lf.origin.x, lf.origin.z],
            velocity_m_s: [velocity.x, velocity.z],
            frame_time_s: start.frame_time_s,
        })
    }
}

/// [`evaluate`], calling `progress(done, total)` after every trial.
pub fn evaluate_with_progress(
    model: &Model,
    trial_start: &TrialStart<'_>,
    dataset_targets: &[(usize, Vec3)],
    contacts: &ContactTrack,
    settings: &EvalSettings,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Evaluation, ControllerError> {
    let driven = Trials {
        model,
        trial_start,
        contacts,
        settings,
    };
    let punch = |t: &(usize, Vec3)| driven.punch(*t);
    let chosen: Vec<(usize, Vec3)> = match settings.max_dataset_punches {
        Some(m) if m < dataset_targets.len() => (0..m)
            .map(|i| dataset_targets[i * dataset_targets.len() / m])
            .collect(),
        _ => dataset_targets.to_vec(),
    };
    let grid_targets = uniform_targets(dataset_targets, settings.grid);
    let volume_targets = settings.volume.map(|v| v.grid(settings.grid));
    let random_targets = settings
        .volume
        .filter(|_| settings.random_per_hand > 0)
        .map(|v| v.random(settings.random_per_hand, settings.random_seed));
    let set_targets = (!settings.target_set.is_empty()).then(|| settings.target_set.clone());
    let extra_targets = [&volume_targets, &random_targets, &set_targets]
        .iter()
        .map(|t| t.as_ref().map_or(0, Vec::len))
        .sum::<usize>();
    let total = chosen.len()
        + grid_targets.len()
        + extra_targets
        + 2
        + usize::from(settings.soak_frames > 0);
    // The soak drives one controller for minutes: on a second core it runs beside the
    // trials (each protocol is independent of the others; the figures are the same).
    let beside = settings.soak_frames > 0
        && std::thread::available_parallelism().map_or(1, std::num::NonZero::get) > 1;
    let run_soak = || soak(model, trial_start, dataset_targets, contacts, settings);
    std::thread::scope(|scope| {
        let soak_thread = beside.then(|| scope.spawn(run_soak));
        let mut done = 0;
        let mut trials = |targets: &[(usize, Vec3)], done: &mut usize| {
            targets
                .iter()
                .map(|t| {
                    let trial = punch(t);
                    *done += 1;
                    progress(*done, total);
                    trial
                })
                .collect::<Result<Vec<_>, _>>()
        };
        let dataset_punches = trials(&chosen, &mut done)?;
        let grid_punches = trials(&grid_targets, &mut done)?;
        let threshold = settings.p_threshold_m;
        let mut protocol = |targets: Option<Vec<(usize, Vec3)>>| {
            targets
                .map(|t| {
                    let punches = trials(&t, &mut done)?;
                    Ok::<_, ControllerError>(TargetTrials {
                        score: HandScores::of(&punches, threshold),
                        punches,
                    })
                })
                .transpose()
        };
        let volume = protocol(volume_targets)?;
        let random = protocol(random_targets)?;
        let target_set = protocol(set_targets)?;
        let mut steps = Vec::new();
        for direction in [1.0_f32, -1.0] {
            steps.push(driven.step(direction)?);
            done += 1;
            progress(done, total);
        }
        let soak = match soak_thread {
            // A soak that panicked panics here, as it would have run in turn.
            Some(t) => Some(t.join().unwrap_or_else(|e| std::panic::resume_unwind(e))?),
            None => (settings.soak_frames > 0).then(run_soak).transpose()?,
        };
        if soak.is_some() {
            progress(total, total);
        }
        Ok(Evaluation {
            dataset_score: HandScores::of(&dataset_punches, threshold),
            dataset_punches,
            grid_score: HandScores::of(&grid_punches, threshold),
            grid_punches,
            volume,
            random,
            target_set,
            steps,
            soak,
            threshold_m: threshold,
        })
    })
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::{punch_score, stepping_path_error, uniform_targets};

    #[test]
    fn punch_accuracy_and_error_follow_the_thesis() {
        // Four punches, two within 10 cm (4 and 8 cm): PA 50 %; PE over all punches
        // (4 + 25 + 8 + 10) / 4 = 11.75 cm, over the hits 6 cm.
        let s = punch_score(&[0.04, 0.25, 0.08, 0.10], 0.10);
        assert_eq!((s.punches, s.hits), (4, 2));
        assert!((s.accuracy_percent - 50.0).abs() < 1e-9);
        assert!((s.error_cm.unwrap() - 11.75).abs() < 1e-5);
        assert!((s.hit_error_cm.unwrap() - 6.0).abs() < 1e-5);
        let none = punch_score(&[0.3], 0.10);
        assert_eq!(none.accuracy_percent, 0.0);
        assert!((none.error_cm.unwrap() - 30.0).abs() < 1e-5);
        assert!(none.hit_error_cm.is_none());
        assert!(punch_score(&[], 0.10).error_cm.is_none());
    }

    #[test]
    fn the_uniform_grid_spans_each_hands_targets() {
        // Left targets span x -0.3..-0.1, y 1.2..1.6, z 0.4..0.7; right has one target.
        let targets = [
            (0, Vec3::new(-0.3, 1.6, 0.4)),
            (0, Vec3::new(-0.1, 1.2, 0.7)),
            (0, Vec3::new(-0.2, 1.4, 0.5)),
            (1, Vec3::new(0.2, 1.5, 0.6)),
        ];
        let grid = uniform_targets(&targets, 4);
        assert_eq!(grid.len(), 128);
        let left: Vec<Vec3> = grid.iter().filter(|t| t.0 == 0).map(|t| t.1).collect();
        assert_eq!(left.len(), 64);
        // The corners are the box's; the steps are a third of each side.
        assert!((left[0] - Vec3::new(-0.3, 1.2, 0.4)).length() < 1e-6);
        assert!((left[63] - Vec3::new(-0.1, 1.6, 0.7)).length() < 1e-6);
        assert!((left[1] - Vec3::new(-0.3, 1.2, 0.5)).length() < 1e-6);
        assert!((left[4] - Vec3::new(-0.3, 1.2 + 0.4 / 3.0, 0.4)).length() < 1e-6);
        // One right target: a degenerate box, every grid point on it.
        assert!(
            grid.iter()
                .filter(|t| t.0 == 1)
                .all(|t| (t.1 - Vec3::new(0.2, 1.5, 0.6)).length() < 1e-6)
        );
        // Without right targets the right hand takes the left box mirrored.
        let mirrored = uniform_targets(&targets[..3], 2);
        assert_eq!(mirrored.len(), 16);
        assert!((mirrored[8].1 - Vec3::new(0.1, 1.2, 0.4)).length() < 1e-6);
        assert!((mirrored[15].1 - Vec3::new(0.3, 1.6, 0.7)).length() < 1e-6);
        assert!(uniform_targets(&[], 4).is_empty());
        // n = 1: the centre.
        let centre = uniform_targets(&targets[..2], 1);
        assert!((centre[0].1 - Vec3::new(-0.2, 1.4, 0.55)).length() < 1e-6);
    }

    #[test]
    fn the_stepping_path_error_is_the_mean_distance_in_cm() {
        // 3 cm and 4 cm off (heights ignored): 3.5 cm.
        let goal = [Vec3::ZERO, Vec3::new(0.0, 0.0, 1.0)];
        let actual = [Vec3::new(0.03, 0.9, 0.0), Vec3::new(0.0, 0.0, 1.04)];
        assert!((stepping_path_error(&goal, &actual) - 3.5).abs() < 1e-4);
    }
}

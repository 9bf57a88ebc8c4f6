//! Free driving (the soak): scripted random commands, steps in every direction at
//! 0.3-1.0 m/s, punches at the take's targets, idle gaps, then up to five quiet seconds; and what a
//! user would see go wrong: diverged frames, stretched bones, feet off the floor, the pelvis
//! leaving its range, one expert taking over, and how long the boxer needs to settle.

use glam::Vec3;
use ringside_core::cleanup::contacts::ContactTrack;
use ringside_core::rig::name_roles::mirror_partners;
use ringside_core::rng::Rng;
use serde::{Deserialize, Serialize};

use crate::controller::{ControlInput, Controller, ControllerError, GuardReport};
use crate::model::Model;
use crate::trial::{EvalSettings, TrialStart, controller};

/// Frames at the start of a long soak, and at least at its end, in which nothing is asked
/// (2 s at 60 Hz).
pub const QUIET_FRAMES: usize = 120;

/// Quiet frames at the end of a soak of at least ten times as many (5 s at 60 Hz): room to
/// measure a settle that takes longer than the 2-second goal, rather than report "never"
/// for one that takes 2.1 s.
pub const SETTLE_WINDOW_FRAMES: usize = 300;

/// The quiet frames that end a soak of `frames` frames.
#[must_use]
pub fn quiet_tail(frames: usize) -> usize {
    QUIET_FRAMES.max(SETTLE_WINDOW_FRAMES.min(frames / 10))
}

/// A soak of at least twice as many frames also stops asking for [`SETTLE_WINDOW_FRAMES`]
/// before every multiple of this (2 minutes at 60 Hz) and measures the settle there: a
/// 10-minute soak measures it five times, after five different last commands, not once.
/// (Once, the settle was one draw: seed 9595's model settled in 0.98 s from one take and
/// 2.42 s from another with the same settings.)
pub const SETTLE_BREAK_EVERY_FRAMES: usize = 7200;

/// Whether frame `f` of a soak of `frames` frames, before its quiet tail `active`, falls in
/// a settle break.
fn in_settle_break(f: usize, frames: usize, active: usize) -> bool {
    let every = SETTLE_BREAK_EVERY_FRAMES;
    frames >= 2 * every
        && f < active
        && (f + 1).next_multiple_of(every) <= active
        && f % every >= every - SETTLE_WINDOW_FRAMES
}

/// A pose this close to a guard (mean joint distance, character-local, metres) is in it.
const SETTLED_M: f32 = 0.08;

/// The last frames of a long soak's quiet lead-in (1 s at 60 Hz) whose poses are its guard:
/// a boxer asked nothing does not freeze (hands and feet keep moving, 10-26 cm at the wrists
/// on a thesis-preset model), so the guard is that resting motion, not one frame of it.
pub const GUARD_FRAMES: usize = 60;

/// Frames a pose must stay in a guard to count as back in it (0.5 s at 60 Hz).
pub const SETTLE_HOLD_FRAMES: usize = 30;

/// What a soak measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SoakReport {
    /// Frames driven.
    pub frames: usize,
    /// Commands given (step segments and punches).
    pub commands: usize,
    /// Diverged predictions the controller refused.
    pub guard: GuardReport,
    /// Largest bone-length error of any frame against the start pose, metres.
    pub worst_bone_error_m: f32,
    /// Share of frames whose lowest foot effector is within 3 cm of its resting height.
    pub feet_on_floor_share: f64,
    /// Lowest and highest height of the skeleton's root joint (the pelvis), metres.
    pub pelvis_height_m: [f32; 2],
    /// The pelvis height of the start pose, metres.
    pub start_pelvis_height_m: f32,
    /// Lowest and highest pelvis height as the network predicted it, before the
    /// controller's pelvis hold, metres (the same as `pelvis_height_m` without the hold).
    #[serde(default)]
    pub network_pelvis_height_m: Option<[f32; 2]>,
    /// Longest run of frames in which one expert's activation stayed above 0.99, seconds,
    /// and that expert.
    pub longest_pinned_expert_s: f32,
    /// The expert of that run.
    pub pinned_expert: Option<usize>,
    /// Seconds after the last command until the pose comes within 8 cm (mean over joints,
    /// character-local) of a guard pose and stays there for [`SETTLE_HOLD_FRAMES`] (the
    /// guard: the poses of the last [`GUARD_FRAMES`] of a long soak's first two quiet
    /// seconds, how the boxer rests when asked nothing; the start pose in a short soak), or
    /// of their mirror images for a
    /// model trained on mirrored takes (which has learnt both stances); `None` when it does
    /// not settle before the end. The slowest of [`Self::settles_s`]; the fields below are
    /// of that same wait.
    pub settle_s: Option<f32>,
    /// Every settle measured: after each settle break ([`SETTLE_BREAK_EVERY_FRAMES`]) and
    /// at the end, seconds (`None`: not back in guard before commands resumed or the soak
    /// ended).
    #[serde(default)]
    pub settles_s: Vec<Option<f32>>,
    /// The pose it settled into was a guard pose's mirror image (the other stance).
    #[serde(default)]
    pub settled_mirrored: bool,
    /// The closest the pose came to a guard after the last command (mean joint distance,
    /// metres, as for `settle_s`) and when, seconds after it: how far a boxer that never
    /// settles stayed from it.
    #[serde(default)]
    pub closest_to_guard: Option<(f32, f32)>,
    /// At that closest pose, the [`FARTHEST_JOINTS`] joints farthest from the guard, by name,
    /// with their distances (metres, character-local): what kept the boxer out of it.
    #[serde(default)]
    pub farthest_from_guard: Vec<(String, f32)>,
}

/// How many joints [`SoakReport::farthest_from_guard`] names.
pub const FARTHEST_JOINTS: usize = 3;

/// The goals of a soak: the share of frames with a foot on the floor, at least.
pub const FEET_ON_FLOOR_GOAL: f64 = 0.95;
/// ... the share of frames in recovery, at most (0.1 %).
pub const RECOVERY_SHARE_GOAL: f64 = 0.001;
/// ... seconds to be back in guard after the last command, at most.
pub const SETTLE_GOAL_S: f32 = 2.0;

impl SoakReport {
    /// The pelvis heights as text: `pelvis 0.87-0.90 m (the network's 0.86-0.97 m; start
    /// 0.89 m)`, the network's where the pelvis hold moved it.
    #[must_use]
    pub fn pelvis_text(&self) -> String {
        let [lo, hi] = self.pelvis_height_m;
        let own = match self.network_pelvis_height_m {
            Some([a, b]) if (a - lo).abs() >= 0.005 || (b - hi).abs() >= 0.005 => {
                format!("the network's {a:.2}-{b:.2} m; ")
            }
            _ => String::new(),
        };
        format!(
            "pelvis {lo:.2}-{hi:.2} m ({own}start {:.2} m)",
            self.start_pelvis_height_m
        )
    }

    /// The settle as text: `back in guard 1.02 s after the last command` (the slowest of
    /// several breaks with each one's time), or `not back in guard ...` with how close it
    /// came.
    #[must_use]
    pub fn settle_text(&self) -> String {
        let each = if self.settles_s.len() > 1 {
            let times: Vec<String> = self
                .settles_s
                .iter()
                .map(|t| t.map_or_else(|| "never".to_owned(), |t| format!("{t:.2}")))
                .collect();
            format!(
                " (the slowest of {} quiet breaks: {} s)",
                times.len(),
                times.join(", ")
            )
        } else {
            String::new()
        };
        match self.settle_s {
            Some(t) => format!(
                "back in guard {t:.2} s after the last command{}{each}",
                if self.settled_mirrored {
                    " (in the mirrored stance)"
                } else {
                    ""
                }
            ),
            None => format!(
                "not back in guard before commands resumed or the soak ended{each}{}",
                self.closest_text()
                    .map_or(String::new(), |t| format!("; {t}"))
            ),
        }
    }

    /// How close the pose came to a guard after the last command, when, and the joints
    /// farthest from it there, as text (`closest 5.7 cm, 4.17 s after the last command,
    /// farthest there RightToe 28 cm, ...; in guard within 8 cm`); `None` before any
    /// frame after the last command.
    #[must_use]
    pub fn closest_text(&self) -> Option<String> {
        let (d, t) = self.closest_to_guard?;
        let farthest: Vec<String> = self
            .farthest_from_guard
            .iter()
            .map(|(name, d)| format!("{name} {:.0} cm", d * 100.0))
            .collect();
        Some(format!(
            "closest {:.1} cm, {t:.2} s after the last command, farthest there {}; in guard within {:.0} cm",
            d * 100.0,
            farthest.join(", "),
            SETTLED_M * 100.0
        ))
    }

    /// The goals this soak missed, each as a sentence (empty: it passed): every refusal
    /// recovered within [`crate::controller::RECOVERY_LIMIT_FRAMES`], at most 0.1 % of
    /// frames in recovery, a foot on the floor in at least 95 % of frames, back in guard
    /// within 2 s of the last command.
    #[must_use]
    pub fn failures(&self) -> Vec<String> {
        self.missed().into_iter().map(|(_, text)| text).collect()
    }

    /// [`Self::failures`] with the goal each one misses.
    #[must_use]
    pub fn missed(&self) -> Vec<(SoakGoal, String)> {
        let mut out = Vec::new();
        let g = &self.guard;
        if !g.recovered() {
            out.push((
                SoakGoal::Recovery,
                format!(
                    "a refusal took {} frames to recover (at most {})",
                    g.worst_recovery_frames(),
                    crate::controller::RECOVERY_LIMIT_FRAMES
                ),
            ));
        }
        let share = g.frames_in_recovery() as f64 / self.frames.max(1) as f64;
        if share > RECOVERY_SHARE_GOAL {
            out.push((
                SoakGoal::RecoveryShare,
                format!(
                    "{:.2} % of frames in recovery (at most {:.1} %)",
                    share * 100.0,
                    RECOVERY_SHARE_GOAL * 100.0
                ),
            ));
        }
        if self.feet_on_floor_share < FEET_ON_FLOOR_GOAL {
            out.push((
                SoakGoal::FeetOnFloor,
                format!(
                    "a foot on the floor in {:.1} % of frames (at least {:.0} %)",
                    self.feet_on_floor_share * 100.0,
                    FEET_ON_FLOOR_GOAL * 100.0
                ),
            ));
        }
        match self.settle_s {
            Some(t) if t <= SETTLE_GOAL_S => {}
            Some(t) => out.push((
                SoakGoal::BackInGuard,
                format!("back in guard after {t:.2} s (at most {SETTLE_GOAL_S} s)"),
            )),
            None => out.push((
                SoakGoal::BackInGuard,
                format!(
                    "never back in guard after the last command{}",
                    self.closest_text()
                        .map_or(String::new(), |t| format!(" ({t})"))
                ),
            )),
        }
        out
    }
}

/// The goals of a long soak ([`SoakReport::missed`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SoakGoal {
    /// Every refusal recovered within the recovery limit.
    Recovery,
    /// At most 0.1 % of frames in recovery.
    RecoveryShare,
    /// A foot on the floor in at least 95 % of frames.
    FeetOnFloor,
    /// Back in guard within 2 s of the last command.
    BackInGuard,
}

/// The [`FARTHEST_JOINTS`] joints of `pose` farthest from `guard`, farthest first.
fn farthest(pose: &[Vec3], guard: &[Vec3], names: &[String]) -> Vec<(String, f32)> {
    let mut off: Vec<(usize, f32)> = pose
        .iter()
        .zip(guard)
        .map(|(p, q)| (*p - *q).length())
        .enumerate()
        .collect();
    off.sort_by(|a, b| b.1.total_cmp(&a.1));
    off.iter()
        .take(FARTHEST_JOINTS)
        .map(|&(j, d)| {
            (
                names
                    .get(j)
                    .cloned()
                    .unwrap_or_else(|| format!("joint {j}")),
                d,
            )
        })
        .collect()
}

/// The poses that count as the boxer's guard, character-local, and their mirror images.
struct Guard {
    poses: Vec<Vec<Vec3>>,
    mirrored: Vec<Vec<Vec3>>,
}

impl Guard {
    fn new(pose: Vec<Vec3>, mirrored: Option<Vec<Vec3>>) -> Self {
        let mut g = Self {
            poses: Vec::new(),
            mirrored: Vec::new(),
        };
        g.push(pose, mirrored);
        g
    }

    fn push(&mut self, pose: Vec<Vec3>, mirrored: Option<Vec<Vec3>>) {
        self.poses.push(pose);
        self.mirrored.extend(mirrored);
    }

    /// The distance from `pose` to the nearest guard pose (of the mirrored ones when
    /// `mirrored`), and that pose; infinite and `None` when there is none.
    fn nearest(&self, pose: &[Vec3], mirrored: bool) -> (f32, Option<&[Vec3]>) {
        let set = if mirrored {
            &self.mirrored
        } else {
            &self.poses
        };
        set.iter()
            .map(|g| (pose_distance(pose, g), g.as_slice()))
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map_or((f32::INFINITY, None), |(d, g)| (d, Some(g)))
    }
}

/// Mean distance between two poses in their own local frames, metres.
fn pose_distance(a: &[Vec3], b: &[Vec3]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .sum::<f32>()
        / a.len().max(1) as f32
}

/// Drives `settings.soak_frames` frames of scripted random commands (seeded by
/// `settings.soak_seed`) from `trial_start` (the first [`QUIET_FRAMES`] and the last
/// [`quiet_tail`] ask nothing; the first set the guard poses). `targets` are
/// the take's punch targets (hand, character-local); `contacts` gives the feet's resting
/// heights.
pub fn soak(
    model: &Model,
    trial_start: &TrialStart<'_>,
    targets: &[(usize, Vec3)],
    contacts: &ContactTrack,
    settings: &EvalSettings,
) -> Result<SoakReport, ControllerError> {
    let layout = &model.header.dataset.layout;
    let feet = layout.effectors.feet;
    let frames = settings.soak_frames;
    let (start, parents) = (trial_start.state, trial_start.parents);
    let mut c = controller(model, trial_start, settings)?;
    let mut rng = Rng::new(settings.soak_seed);
    let dt = start.frame_time_s as f32;
    let first = c.pose().clone();
    let local = |pose: &crate::controller::PastFrame| -> Vec<Vec3> {
        pose.positions
            .iter()
            .map(|&p| pose.local.point_to_local(p))
            .collect()
    };
    // The guard is where the boxer rests when asked nothing: the pose after the first
    // QUIET_FRAMES of a long soak, which ask nothing (from a start frame caught mid-punch or
    // mid-step the start pose is no guard), else the start pose.
    let lead_in = if frames >= 4 * QUIET_FRAMES {
        QUIET_FRAMES
    } else {
        0
    };
    let mirror_of = |pose: &[Vec3]| -> Option<Vec<Vec3>> {
        model.header.dataset.params.mirror.then(|| {
            mirror_partners(&layout.joint_names)
                .iter()
                .map(|&p| pose[p] * Vec3::new(-1.0, 1.0, 1.0))
                .collect()
        })
    };
    // The guard poses, and for a model trained on mirrored takes (which knows both
    // stances) their mirror images: the start pose until the lead-in's last second.
    let mut guard = Guard::new(local(&first), mirror_of(&local(&first)));
    let rest: Vec<Option<f32>> = parents
        .iter()
        .enumerate()
        .map(|(j, p)| p.map(|p| (first.positions[j] - first.positions[p]).length()))
        .collect();
    let active = frames.saturating_sub(quiet_tail(frames));
    let mut report = SoakReport {
        frames,
        commands: 0,
        guard: GuardReport::default(),
        worst_bone_error_m: 0.0,
        feet_on_floor_share: 0.0,
        pelvis_height_m: [f32::INFINITY, f32::NEG_INFINITY],
        start_pelvis_height_m: first.positions[0].y,
        network_pelvis_height_m: None,
        longest_pinned_expert_s: 0.0,
        pinned_expert: None,
        settle_s: None,
        settles_s: Vec::new(),
        settled_mirrored: false,
        closest_to_guard: None,
        farthest_from_guard: Vec::new(),
    };
    let mut on_floor = 0usize;
    let mut pinned: Option<(usize, usize)> = None;
    let mut longest = 0usize;
    let mut last_command = 0usize;
    // Per frame since the last command: in a guard (its own or the mirrored one), and which.
    let mut guarded: Vec<(bool, bool)> = Vec::new();
    // Since the last command: the closest to a guard, when, and what kept it out.
    let mut closest: Option<(f32, f32)> = None;
    let mut farthest_there = Vec::new();
    let mut script = Script {
        rng: &mut rng,
        targets,
        segment_left: 0,
        velocity: Vec3::ZERO,
    };
    for f in 0..frames {
        let mut input = ControlInput::default();
        if f >= lead_in && f < active && !in_settle_break(f, frames, active) {
            let (scripted, commanded) = script.input(&c, &mut report.commands);
            input = scripted;
            if commanded {
                last_command = f;
            }
        }
        c.step(&input);
        let pose = c.pose();
        if lead_in > 0 && f + GUARD_FRAMES >= lead_in && f < lead_in {
            let now = local(pose);
            let mirrored = mirror_of(&now);
            if f + GUARD_FRAMES == lead_in {
                guard = Guard::new(now, mirrored);
            } else {
                guard.push(now, mirrored);
            }
        }
        for (j, r) in rest.iter().enumerate() {
            if let (Some(r), Some(p)) = (r, parents[j]) {
                let error = ((pose.positions[j] - pose.positions[p]).length() - r).abs();
                report.worst_bone_error_m = report.worst_bone_error_m.max(error);
            }
        }
        let lowest = (0..4)
            .map(|e| pose.positions[feet[e]].y - contacts.rest_height_m[e])
            .fold(f32::INFINITY, f32::min);
        on_floor += usize::from(lowest.abs() <= 0.03);
        let pelvis = pose.positions[0].y;
        report.pelvis_height_m = [
            report.pelvis_height_m[0].min(pelvis),
            report.pelvis_height_m[1].max(pelvis),
        ];
        if let Some(own) = c.network_pelvis_height() {
            let [lo, hi] = report.network_pelvis_height_m.unwrap_or([own, own]);
            report.network_pelvis_height_m = Some([lo.min(own), hi.max(own)]);
        }
        pinned = pinned_run(pinned, &c.alpha);
        if let Some((k, run)) = pinned
            && run > longest
        {
            longest = run;
            report.pinned_expert = Some(k);
        }
        let now = local(pose);
        let (to_guard, nearest) = guard.nearest(&now, false);
        let (to_mirrored, nearest_mirrored) = guard.nearest(&now, true);
        let (in_guard, in_mirrored) = (to_guard <= SETTLED_M, to_mirrored <= SETTLED_M);
        if f == last_command {
            guarded.clear();
            closest = None;
        } else {
            guarded.push((in_guard || in_mirrored, in_mirrored && !in_guard));
            let nearest_now = to_guard.min(to_mirrored);
            if closest.is_none_or(|(d, _)| nearest_now < d) {
                closest = Some((nearest_now, guarded.len() as f32 * dt));
                let nearest = match nearest_mirrored {
                    Some(g) if to_mirrored < to_guard => g,
                    _ => nearest.unwrap_or(&now),
                };
                farthest_there = farthest(&now, nearest, &layout.joint_names);
            }
        }
        // The end of a settle break, or of the soak: how that wait went.
        let break_ends =
            in_settle_break(f, frames, active) && !in_settle_break(f + 1, frames, active);
        if (break_ends || f + 1 == frames) && !guarded.is_empty() {
            let settled = settled_at(&guarded);
            let time = settled.map(|(frame, _)| frame as f32 * dt);
            // The slowest wait so far (never settling is the slowest) is the one reported.
            let slower = report.settles_s.is_empty()
                || match (time, report.settle_s) {
                    (None, Some(_)) => true,
                    (Some(t), Some(worst)) => t > worst,
                    _ => false,
                };
            report.settles_s.push(time);
            if slower {
                report.settle_s = time;
                report.settled_mirrored = settled.is_some_and(|(_, m)| m);
                report.closest_to_guard = closest;
                report.farthest_from_guard.clone_from(&farthest_there);
            }
        }
    }
    report.guard = c.guard_report;
    report.feet_on_floor_share = on_floor as f64 / frames.max(1) as f64;
    report.longest_pinned_expert_s = longest as f32 * dt;
    Ok(report)
}

/// The soak's scripted commands: segments of 20-90 frames, each a step in a random direction
/// at 0.3-1.0 m/s (45 %), a punch at one of the take's targets jittered by up to 5 cm
/// (35 %, when there are targets) or nothing.
struct Script<'a> {
    rng: &'a mut Rng,
    targets: &'a [(usize, Vec3)],
    segment_left: usize,
    velocity: Vec3,
}

impl Script<'_> {
    /// One active frame's input, and whether it commands anything (a new command, or a step
    /// still asked); each new command is counted into `commands`.
    fn input(&mut self, c: &Controller<'_>, commands: &mut usize) -> (ControlInput, bool) {
        let mut input = ControlInput::default();
        let mut commanded = false;
        if self.segment_left == 0 {
            let rng = &mut *self.rng;
            self.segment_left = rng.int(20, 90);
            let roll = rng.unit();
            self.velocity = Vec3::ZERO;
            if roll < 0.45 {
                let angle = rng.range(0.0, std::f32::consts::TAU);
                self.velocity = Vec3::new(angle.cos(), 0.0, angle.sin()) * rng.range(0.3, 1.0);
                *commands += 1;
                commanded = true;
            } else if roll < 0.8 && !self.targets.is_empty() {
                let (hand, target) = self.targets[rng.int(0, self.targets.len() - 1)];
                let jitter = Vec3::new(rng.range(-0.05, 0.05), rng.range(-0.05, 0.05), 0.0);
                input.punch = Some((hand, c.state.current.point_to_world(target + jitter)));
                *commands += 1;
                commanded = true;
            }
        }
        self.segment_left -= 1;
        input.velocity = self.velocity;
        (input, commanded || self.velocity != Vec3::ZERO)
    }
}

/// The expert holding more than 99 % of the blend this frame and for how many frames in a
/// row, from the last frame's run `pinned` and this frame's blend weights `alpha`.
fn pinned_run(pinned: Option<(usize, usize)>, alpha: &[f32]) -> Option<(usize, usize)> {
    let top = alpha
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .filter(|(_, a)| **a > 0.99)
        .map(|(k, _)| k);
    match (pinned, top) {
        (Some((k, run)), Some(t)) if k == t => Some((k, run + 1)),
        (_, Some(t)) => Some((t, 1)),
        (_, None) => None,
    }
}

/// Settled: the first frame after the last command (an index into `guarded`, each frame's
/// in-a-guard and in-the-mirrored-one) from which the pose holds a guard for
/// [`SETTLE_HOLD_FRAMES`] (a boxer bounces in guard; later bounces do not undo the settle),
/// and whether that guard was the mirrored one.
fn settled_at(guarded: &[(bool, bool)]) -> Option<(usize, bool)> {
    let hold = SETTLE_HOLD_FRAMES.min(guarded.len());
    let mut run = 0usize;
    for (i, &(in_a_guard, mirrored)) in guarded.iter().enumerate() {
        run = if in_a_guard { run + 1 } else { 0 };
        if run == hold {
            return Some((i + 1 - run, mirrored));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f32) -> Vec<Vec3> {
        vec![Vec3::new(x, 1.0, 0.0), Vec3::new(x, 0.0, 0.0)]
    }

    #[test]
    fn a_ten_minute_soak_breaks_four_times_to_settle_and_a_short_one_never() {
        let frames = 36_000;
        let active = frames - quiet_tail(frames);
        let breaks: Vec<usize> = (0..frames)
            .filter(|&f| in_settle_break(f, frames, active))
            .collect();
        assert_eq!(breaks.len(), 4 * SETTLE_WINDOW_FRAMES);
        // Each break is the 300 frames before a multiple of two minutes.
        for k in 1..=4 {
            let end = k * SETTLE_BREAK_EVERY_FRAMES;
            assert!(breaks.contains(&(end - SETTLE_WINDOW_FRAMES)));
            assert!(breaks.contains(&(end - 1)));
            assert!(!breaks.contains(&end));
            assert!(!breaks.contains(&(end - SETTLE_WINDOW_FRAMES - 1)));
        }
        // A one-minute soak (the check's between epochs) keeps its one settle at the end.
        assert!((0..3600).all(|f| !in_settle_break(f, 3600, 3600 - quiet_tail(3600))));
    }

    #[test]
    fn the_guard_is_the_nearest_of_its_poses_in_either_stance() {
        let mut g = Guard::new(pose(0.0), Some(pose(1.0)));
        g.push(pose(0.2), Some(pose(1.2)));
        // 0.15 m from the first own-stance pose, 0.05 m from the second: the second.
        let (d, nearest) = g.nearest(&pose(0.25), false);
        assert!((d - 0.05).abs() < 1e-6, "{d}");
        assert_eq!(nearest, Some(pose(0.2).as_slice()));
        let (d, nearest) = g.nearest(&pose(0.95), true);
        assert!((d - 0.05).abs() < 1e-6, "{d}");
        assert_eq!(nearest, Some(pose(1.0).as_slice()));
        // A model without mirrored takes has no mirrored guard.
        let alone = Guard::new(pose(0.0), None);
        assert_eq!(alone.nearest(&pose(0.0), true), (f32::INFINITY, None));
    }

    #[test]
    fn settling_needs_the_hold_in_a_row() {
        let mut run = vec![(true, false); SETTLE_HOLD_FRAMES - 1];
        run.push((false, false));
        run.extend(vec![(true, true); SETTLE_HOLD_FRAMES]);
        // The first run falls one frame short; the second (mirrored) starts at its index.
        assert_eq!(settled_at(&run), Some((SETTLE_HOLD_FRAMES, true)));
        assert_eq!(settled_at(&run[..SETTLE_HOLD_FRAMES]), None);
    }
}

//! The live boxing controller: each frame it builds the network's
//! inputs from its own recent history and predicted future (with the user's stepping and
//! punch requests blended in), runs the trained model, applies the predicted root update
//! and feeds the predicted pose back.
//!
//! Inputs come from [`RowBuilder::build_input`], the builder the training rows came from;
//! [`ControllerState`] is the [`ringside_core::features::FrameSource`] it reads. A controller starts from a frame of
//! a recorded take ([`ControllerState::from_recording`]).

use std::sync::Arc;

use glam::Vec3;
use ringside_core::features::{FeatureLayout, OutputFrame, RowBuilder};
use ringside_core::kinematics::local_frame::{LocalFrame, horizontal, yaw_of};

use crate::foot_lock::{FootLock, Leg};
use crate::model::Model;
use crate::predictor::Precision;
use crate::predictor::Predictor;
use crate::recovery::RecoveryPoses;

pub use crate::control_settings::ControlSettings;
pub use crate::control_state::{ControllerError, ControllerState, FutureSample, PastFrame};

/// Limits past which a prediction counts as diverged: such a frame never reaches the pose
/// (see [`Controller::step`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuardSettings {
    /// Largest root move in one frame, metres (0.15: 9 m/s at 60 Hz, about twice a boxer's
    /// fastest lunge).
    pub max_root_step_m: f32,
    /// Largest turn in one frame, radians (0.5: about 1,700 degrees per second).
    pub max_turn_rad: f32,
    /// A predicted bone counts as stretched when its length is off the skeleton's by more
    /// than this share of it plus 5 cm (2: three times as long). Smaller errors are the
    /// network's ordinary imprecision, which putting the pose back on the skeleton's bone
    /// lengths absorbs (a quick model's raw forearm comes out twice as long when it steps
    /// backward).
    pub max_bone_stretch: f32,
    /// Largest distance of a joint from the root, metres (2.5).
    pub max_reach_m: f32,
}

impl Default for GuardSettings {
    fn default() -> Self {
        Self {
            max_root_step_m: 0.15,
            max_turn_rad: 0.5,
            max_bone_stretch: 2.0,
            max_reach_m: 2.5,
        }
    }
}

/// Why a prediction was refused.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Divergence {
    /// A value was NaN or infinite.
    NonFinite,
    /// The root moved this far in one frame, metres.
    RootJump {
        /// Metres.
        step_m: f32,
    },
    /// The root turned this far in one frame, radians.
    Turn {
        /// Radians.
        turn_rad: f32,
    },
    /// Feature joint `joint`'s bone came out this long against the skeleton's length.
    BoneStretch {
        /// Joint index (the bone ends there).
        joint: usize,
        /// Predicted length, metres.
        length_m: f32,
        /// The skeleton's length, metres.
        rest_m: f32,
    },
    /// Feature joint `joint` came out this far from the root.
    Reach {
        /// Joint index.
        joint: usize,
        /// Metres.
        distance_m: f32,
    },
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::NonFinite => write!(f, "a non-finite prediction"),
            Self::RootJump { step_m } => write!(f, "the root jumped {step_m:.2} m in one frame"),
            Self::Turn { turn_rad } => write!(
                f,
                "the root turned {:.0} degrees in one frame",
                turn_rad.to_degrees()
            ),
            Self::BoneStretch {
                joint,
                length_m,
                rest_m,
            } => write!(
                f,
                "the bone to joint {joint} came out {:.1} cm long (skeleton {:.1} cm)",
                length_m * 100.0,
                rest_m * 100.0
            ),
            Self::Reach { joint, distance_m } => {
                write!(f, "joint {joint} came out {distance_m:.2} m from the root")
            }
        }
    }
}

/// A refusal counts as recovered when accepted predictions resume within this many frames
/// (0.5 s at 60 Hz).
pub const RECOVERY_LIMIT_FRAMES: usize = 30;

/// The frames a controller refused, since it started, and how it recovered.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GuardReport {
    /// Frames whose prediction was replaced by a safe frame.
    pub events: usize,
    /// The first one: controller frame and why.
    pub first: Option<(usize, Divergence)>,
    /// Recoveries: runs of frames from a refused prediction to the next accepted one.
    #[serde(default)]
    pub recoveries: usize,
    /// Frames spent in recovery (from each refusal up to the next accepted prediction).
    #[serde(default)]
    pub recovery_frames: usize,
    /// The longest recovery, frames.
    #[serde(default)]
    pub longest_recovery_frames: usize,
    /// Restarts from a recorded pose (see [`crate::recovery`]).
    #[serde(default)]
    pub restarts: usize,
    /// Frames since the refusal still under way (0: accepting predictions).
    #[serde(default)]
    pub in_recovery_frames: usize,
}

impl GuardReport {
    /// True when every refusal was followed by accepted predictions within
    /// [`RECOVERY_LIMIT_FRAMES`] (so also with no refusal at all); a controller still
    /// refusing is not recovered.
    #[must_use]
    pub fn recovered(&self) -> bool {
        self.in_recovery_frames == 0 && self.longest_recovery_frames <= RECOVERY_LIMIT_FRAMES
    }

    /// The longest recovery so far, counting one still under way.
    #[must_use]
    pub fn worst_recovery_frames(&self) -> usize {
        self.longest_recovery_frames.max(self.in_recovery_frames)
    }

    /// Frames in recovery, counting one still under way.
    #[must_use]
    pub fn frames_in_recovery(&self) -> usize {
        self.recovery_frames + self.in_recovery_frames
    }
}

impl std::fmt::Display for GuardReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.first {
            None => write!(f, "no diverged frame"),
            Some((frame, why)) => {
                write!(
                    f,
                    "{} diverged frame(s) replaced, the first at controller frame {frame}: {why}; ",
                    self.events
                )?;
                if self.in_recovery_frames > 0 {
                    write!(f, "still refusing after {} frames", self.in_recovery_frames)
                } else {
                    write!(
                        f,
                        "{} recoveries, {} frames in recovery, the longest {} frames",
                        self.recoveries, self.recovery_frames, self.longest_recovery_frames
                    )
                }
            }
        }
    }
}

/// What the user asks for this frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlInput {
    /// Wanted root velocity, world, m/s (horizontal; zero stands still).
    pub velocity: Vec3,
    /// A new punch: hand (0 left, 1 right) and world target. Refused while that hand's
    /// punch is still running.
    pub punch: Option<(usize, Vec3)>,
    /// Turn to face this world direction (horizontal; kept until another is asked), at up
    /// to [`MAX_TURN_RAD_S`]; `None` keeps the facing asked last (at the start, the start
    /// frame's). Only with [`ControlSettings::facing_hold`] on.
    pub facing: Option<Vec3>,
}

/// The fastest the held facing turns towards a facing asked, radians per second (1.5:
/// about 86 degrees; the synthesizer's pivots turn 0.3-0.6 rad during a foot swing of
/// 15-25 frames, 0.7-2.4 rad/s).
pub const MAX_TURN_RAD_S: f32 = 1.5;

/// A punch in progress.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ActivePunch {
    target: Vec3,
    frames: usize,
    closest: f32,
}

/// The live controller.
pub struct Controller<'m> {
    /// Parent and length of every bone (from the start pose): predicted poses are put back
    /// on the skeleton, so errors cannot stretch it frame after frame.
    bones: Vec<Option<(usize, f32)>>,
    /// The legs whose planted feet are held (none when the skeleton has no hip-knee-ankle).
    legs: Option<[Leg; 2]>,
    /// Each arm's shoulder joint and reach (upper arm and forearm), for the step-in; none
    /// when a wrist has no grandparent.
    arms: Option<[(usize, f32); 2]>,
    foot_lock: FootLock,
    /// The pose shown and measured: the newest frame of history with its feet held.
    shown: PastFrame,
    predictor: Predictor<'m>,
    builder: RowBuilder,
    /// The memory the next frame is built from.
    pub state: ControllerState,
    /// Blending settings.
    pub settings: ControlSettings,
    punches: [Option<ActivePunch>; 2],
    x: Vec<f32>,
    g: Vec<f32>,
    y: Vec<f32>,
    /// The last prediction, decoded.
    out: OutputFrame,
    /// Gating activations of the last frame (one per expert).
    pub alpha: Vec<f32>,
    /// When a prediction counts as diverged.
    pub guard: GuardSettings,
    /// The frames refused so far.
    pub guard_report: GuardReport,
    /// Recorded states to restart from when a prediction is refused (none: coast only).
    recovery: Option<Arc<RecoveryPoses>>,
    /// The recorded take's lowest and highest pelvis height (see
    /// [`ControlSettings::pelvis_margin_m`]).
    pelvis_range: Option<[f32; 2]>,
    /// The last frame's pelvis height as the network put it, before the pelvis hold, metres.
    network_pelvis_m: Option<f32>,
    /// After a restart, the offset of each joint from where the pose was shown, and the
    /// frames left to fade it out.
    blend: Option<(Vec<Vec3>, usize)>,
    /// Cores and weight precision the predictor runs with.
    threads: usize,
    precision: Precision,
    /// How far the root lags behind the path asked since stepping began (the speed
    /// correction's memory).
    step_path: StepPath,
    /// The world facing held (see [`ControlSettings::facing_hold`]): turning towards
    /// `facing_asked` at up to [`MAX_TURN_RAD_S`] once one was asked; before, the facing the
    /// boxer had when it last stopped stepping (or at the start).
    heading: Vec3,
    /// The world facing asked last ([`ControlInput::facing`]), if any was.
    facing_asked: Option<Vec3>,
    /// Where the wrists rest in guard, character-local (see
    /// [`ControlSettings::guard_hold`]).
    guard_wrists: Option<[Vec3; 2]>,
}

/// Frames over which the shown pose fades from where it was to a restarted state.
const RESTART_BLEND_FRAMES: usize = 10;

impl<'m> Controller<'m> {
    /// A controller for `model` starting from `state` (see
    /// [`ControllerState::from_recording`]) on a skeleton whose joint `j` hangs from
    /// `parents[j]` (parents before children); `threads` cores run the network.
    pub fn new(
        model: &'m Model,
        state: ControllerState,
        parents: &[Option<usize>],
        threads: usize,
    ) -> Result<Self, ControllerError> {
        Self::with_precision(model, state, parents, threads, Precision::F32)
    }

    /// [`Self::new`] with the expert weights held at `precision` (see
    /// [`crate::predictor::Precision`]).
    pub fn with_precision(
        model: &'m Model,
        state: ControllerState,
        parents: &[Option<usize>],
        threads: usize,
        precision: Precision,
    ) -> Result<Self, ControllerError> {
        let layout = model.header.dataset.layout.clone();
        let builder = RowBuilder::new(layout);
        let (dx, dg, dy) = builder.dims();
        let dims = model.network.dims;
        if (dx, dg, dy) != (dims.x, dims.g, dims.y) {
            return Err(ControllerError::Dims {
                network: [dims.x, dims.g, dims.y],
                layout: [dx, dg, dy],
            });
        }
        let joints = builder.layout.joint_names.len();
        let history = ControllerState::history_len(&builder.layout);
        let samples = builder.layout.future_offsets().len();
        if state.past.len() < history
            || state.past.iter().any(|p| p.positions.len() != joints)
            || state.future.len() != samples
        {
            return Err(ControllerError::StartState {
                past: state.past.len(),
                history,
                future: state.future.len(),
                samples,
            });
        }
        if parents.len() != joints
            || parents
                .iter()
                .enumerate()
                .any(|(j, p)| p.is_some_and(|p| p >= j))
        {
            return Err(ControllerError::Skeleton {
                joints: parents.len(),
                feature_joints: joints,
            });
        }
        let pose = &state.past[state.past.len() - 1].positions;
        let bones: Vec<Option<(usize, f32)>> = parents
            .iter()
            .enumerate()
            .map(|(j, p)| p.map(|p| (p, (pose[j] - pose[p]).length())))
            .collect();
        let arm = |wrist: usize| {
            let (elbow, forearm) = bones[wrist]?;
            let (shoulder, upper_arm) = bones[elbow]?;
            Some((shoulder, forearm + upper_arm))
        };
        let [left, right] = builder.layout.effectors.hands;
        let arms = arm(left).zip(arm(right)).map(|(l, r)| [l, r]);
        let feet = builder.layout.effectors.feet;
        let legs = Leg::from_parents(feet[0], feet[1], parents)
            .zip(Leg::from_parents(feet[2], feet[3], parents))
            .map(|(l, r)| [l, r]);
        let heading = state.current.facing();
        Ok(Self {
            bones,
            legs,
            arms,
            foot_lock: FootLock::default(),
            shown: state.past[state.past.len() - 1].clone(),
            predictor: model.predictor_with(threads, precision),
            builder,
            state,
            settings: ControlSettings::default(),
            punches: [None, None],
            x: Vec::with_capacity(dx),
            g: Vec::with_capacity(dg),
            y: vec![0.0; dy],
            out: OutputFrame::default(),
            alpha: vec![0.0; dims.experts],
            guard: GuardSettings::default(),
            guard_report: GuardReport::default(),
            recovery: None,
            pelvis_range: None,
            network_pelvis_m: None,
            blend: None,
            threads,
            precision,
            step_path: StepPath::default(),
            heading,
            facing_asked: None,
            guard_wrists: None,
        })
    }

    /// Drives on with `model` from the state reached (a model trained since, or another of
    /// the same feature layout and widths); refused with the widths when they differ.
    pub fn swap_model(&mut self, model: &'m Model) -> Result<(), ControllerError> {
        let dims = model.network.dims;
        let (dx, dg, dy) = self.builder.dims();
        if (dx, dg, dy) != (dims.x, dims.g, dims.y)
            || model.header.dataset.layout != self.builder.layout
        {
            return Err(ControllerError::Dims {
                network: [dims.x, dims.g, dims.y],
                layout: [dx, dg, dy],
            });
        }
        self.predictor = model.predictor_with(self.threads, self.precision);
        if self.alpha.len() != dims.experts {
            self.alpha = vec![0.0; dims.experts];
        }
        Ok(())
    }

    /// Restarts from the nearest of these recorded states when a prediction is refused
    /// (see [`crate::recovery`]); `None` only coasts.
    #[must_use]
    pub fn with_recovery(mut self, recovery: Option<Arc<RecoveryPoses>>) -> Self {
        self.pelvis_range = recovery.as_ref().and_then(|r| r.pelvis_range());
        self.guard_wrists = recovery.as_ref().and_then(|r| r.guard_wrists());
        self.recovery = recovery;
        self
    }

    /// The world facing the controller holds (see [`ControlSettings::facing_hold`]),
    /// turning towards the one asked last.
    #[must_use]
    pub fn heading(&self) -> Vec3 {
        self.heading
    }

    /// The feature layout the model reads.
    #[must_use]
    pub fn layout(&self) -> &FeatureLayout {
        &self.builder.layout
    }

    /// True while `hand`'s punch runs.
    #[must_use]
    pub fn punching(&self, hand: usize) -> bool {
        self.punches[hand].is_some()
    }

    /// The world target of `hand`'s punch under way.
    #[must_use]
    pub fn punch_target(&self, hand: usize) -> Option<Vec3> {
        self.punches[hand].map(|p| p.target)
    }

    /// The last predicted frame (world joint positions, contacts, punch labels).
    /// With the foot lock on, its feet are the held ones; the network is fed back its own
    /// pose (the private `show` explains why).
    #[must_use]
    pub fn pose(&self) -> &PastFrame {
        &self.shown
    }

    /// The last predicted frame's pelvis height before the pelvis hold (see
    /// [`ControlSettings::pelvis_margin_m`]), metres; `None` before the first prediction.
    #[must_use]
    pub fn network_pelvis_height(&self) -> Option<f32> {
        self.network_pelvis_m
    }

    /// Makes the newest frame of history the pose shown, its planted feet held in place.
    /// The lock is not fed back to the network: tried, it cut a quick model's forward
    /// stepping from 4.37 m to 1.75 m in 5 s (the network reads a held foot as not moving).
    fn show(&mut self) {
        let newest = self
            .state
            .past
            .back()
            .expect("the controller keeps its history");
        self.shown.clone_from(newest);
        if let Some((offsets, left)) = &mut self.blend {
            let w = *left as f32 / (RESTART_BLEND_FRAMES + 1) as f32;
            for (p, o) in self.shown.positions.iter_mut().zip(offsets.iter()) {
                *p += *o * w;
            }
            *left -= 1;
            if *left == 0 {
                self.blend = None;
            }
        }
        let lock = &self.settings.foot_lock;
        if lock.enabled
            && let Some(legs) = &self.legs
        {
            let planted = self.shown.contacts;
            self.foot_lock.apply(
                &mut self.shown.positions,
                planted,
                legs,
                self.state.foot_rest_m,
                lock,
            );
        }
    }

    /// Predicts the next frame. A prediction that is not finite or not plausible (see
    /// [`GuardSettings`]) never reaches the pose: the frame becomes the last pose moved on by
    /// its root velocity, and [`Self::guard_report`] counts it.
    pub fn step(&mut self, input: &ControlInput) {
        self.prepare_step(input);
        // The predictor normalizes the raw inputs and returns the raw outputs.
        self.predictor.input_clamp = self.settings.input_clamp_std;
        self.predictor
            .predict(&self.x, &self.g, &mut self.y, &mut self.alpha);
        self.after_prediction();
    }

    /// The first half of [`Self::step`] for a caller that predicts many controllers' frames
    /// in one batch ([`crate::batch_predictor::BatchPredictor`]): applies `input` and works
    /// out the network's inputs for the next frame, which [`Self::prepared`] gives.
    /// [`Self::finish_step`] takes the prediction.
    pub fn prepare_step(&mut self, input: &ControlInput) {
        self.apply_input(input);
        self.state.inputs(&self.builder, &mut self.x, &mut self.g);
    }

    /// The second half of [`Self::step`]: the raw prediction `y` and expert weights `alpha`
    /// for the inputs [`Self::prepare_step`] gave. With the batched predictor's output this
    /// is the frame [`Self::step`] would have driven, bit for bit.
    ///
    /// # Panics
    /// When `y` or `alpha` is not the network's width.
    pub fn finish_step(&mut self, y: &[f32], alpha: &[f32]) {
        self.y.copy_from_slice(y);
        self.alpha.copy_from_slice(alpha);
        self.after_prediction();
    }

    /// The network's raw inputs (`x`, `g`) [`Self::prepare_step`] worked out, and the input
    /// clamp the settings ask for.
    #[must_use]
    pub fn prepared(&self) -> (&[f32], &[f32], Option<f32>) {
        (&self.x, &self.g, self.settings.input_clamp_std)
    }

    /// Everything of a frame after the network: decode, guard, feed back or recover, show.
    fn after_prediction(&mut self) {
        self.builder.output.decode(&self.y, &mut self.out);
        match self.divergence() {
            None => {
                let r = &mut self.guard_report;
                if r.in_recovery_frames > 0 {
                    r.recoveries += 1;
                    r.recovery_frames += r.in_recovery_frames;
                    r.longest_recovery_frames = r.longest_recovery_frames.max(r.in_recovery_frames);
                    r.in_recovery_frames = 0;
                }
                self.feed_back();
            }
            Some(why) => {
                let r = &mut self.guard_report;
                r.events += 1;
                r.in_recovery_frames += 1;
                r.first.get_or_insert((self.state.frame, why));
                log::trace!("controller frame {}: {why}", self.state.frame);
                if !self.alpha.iter().all(|a| a.is_finite()) {
                    let even = 1.0 / self.alpha.len().max(1) as f32;
                    self.alpha.fill(even);
                }
                self.restart_or_coast();
            }
        }
        self.show();
        self.track_punches();
    }

    /// Why the decoded prediction cannot be used, if it cannot.
    fn divergence(&self) -> Option<Divergence> {
        let out = &self.out;
        if !out.is_finite() {
            return Some(Divergence::NonFinite);
        }
        let g = &self.guard;
        let [dx, dz, dyaw] = out.root_update;
        let step_m = dx.hypot(dz);
        if step_m > g.max_root_step_m {
            return Some(Divergence::RootJump { step_m });
        }
        if dyaw.abs() > g.max_turn_rad {
            return Some(Divergence::Turn { turn_rad: dyaw });
        }
        let p = &out.positions;
        for (joint, bone) in self.bones.iter().enumerate() {
            let distance_m = Vec3::new(p[joint].x, 0.0, p[joint].z).length();
            if distance_m > g.max_reach_m {
                return Some(Divergence::Reach { joint, distance_m });
            }
            if let Some((parent, rest_m)) = *bone {
                let length_m = (p[joint] - p[parent]).length();
                if (length_m - rest_m).abs() > g.max_bone_stretch * rest_m + 0.05 {
                    return Some(Divergence::BoneStretch {
                        joint,
                        length_m,
                        rest_m,
                    });
                }
            }
        }
        None
    }

    /// Replaces a refused prediction: with recorded states to restart from, the nearest one
    /// put where the character stands (the shown pose fading over from where it was);
    /// without, [`Self::coast`].
    fn restart_or_coast(&mut self) {
        let restarted = self
            .recovery
            .as_ref()
            .and_then(|r| r.restart_from(&self.state));
        let Some(mut state) = restarted else {
            self.coast();
            return;
        };
        state.frame += 1;
        let Some(newest) = state.past.back() else {
            self.coast();
            return;
        };
        let offsets = self
            .shown
            .positions
            .iter()
            .zip(&newest.positions)
            .map(|(was, now)| *was - *now)
            .collect();
        self.blend = Some((offsets, RESTART_BLEND_FRAMES));
        self.state = state;
        self.guard_report.restarts += 1;
    }

    /// The safe frame that replaces a refused prediction: the last pose and trajectory moved
    /// on by the root's horizontal velocity, everything else kept.
    fn coast(&mut self) {
        let s = &mut self.state;
        let last = s
            .past
            .back()
            .expect("the controller keeps its history")
            .clone();
        let v = last.root_velocity;
        let shift = horizontal(v) * s.frame_time_s as f32;
        let frame = PastFrame {
            local: s.current,
            positions: last.positions.iter().map(|&p| p + shift).collect(),
            punch: [(0.0, Vec3::ZERO); 2],
            ..last
        };
        for sample in &mut s.future {
            sample.root += shift;
            sample.wrists = sample.wrists.map(|w| w + shift);
        }
        s.past.push_back(frame);
        s.past.pop_front();
        s.current = LocalFrame {
            origin: s.current.origin + shift,
            yaw: s.current.yaw,
        };
        s.frame += 1;
    }

    /// Blends the stepping request into the future root samples and starts, pulls and
    /// labels punches.
    fn apply_input(&mut self, input: &ControlInput) {
        if let Some((hand, target)) = input.punch
            && hand < 2
            && self.punches[hand].is_none()
        {
            self.punches[hand] = Some(ActivePunch {
                target,
                frames: 0,
                closest: f32::INFINITY,
            });
        }
        let hold_facing_now = self.update_heading(input);
        let step_in = self.step_in();
        let velocity = self.corrected_velocity(input.velocity + step_in);
        let s = &mut self.state;
        let sample_time = (s.step_frames as f64 * s.frame_time_s) as f32;
        blend_steps(&mut s.future, velocity, sample_time, self.settings.tau);
        if self.settings.facing_hold > 0.0 && hold_facing_now {
            let (hold, tau) = (self.settings.facing_hold, self.settings.tau);
            let now = s.current.facing();
            hold_facing(&mut s.future, now, self.heading, (hold, tau, sample_time));
        }
        // Only while no step is asked: pulled while stepping too, seed 1515's network
        // skated 0.71 cm stepping backward from take 6565 against 0.46 cm.
        let hold = self.settings.guard_hold;
        let standing = horizontal(input.velocity).length() <= 1e-3;
        if let Some(guard) = self.guard_wrists.filter(|_| hold > 0.0 && standing) {
            for (hand, wrist) in guard.iter().enumerate() {
                if self.punches[hand].is_none() {
                    hold_guard(&mut s.future, hand, *wrist, hold);
                }
            }
        }
        let last = s.past.len() - 1;
        for (hand, punch) in self.punches.iter().enumerate() {
            let Some(p) = punch else { continue };
            pull_wrist(&mut s.future, hand, p.target, self.settings.punch_strength);
            s.past[last].punch[hand] = (1.0, p.target);
        }
    }

    /// Moves the held facing on for this frame's `input` and says whether to hold it (never
    /// while a punch runs): a facing asked (now or before) is turned towards and held;
    /// without one, the facing is held while no step is asked, where the boxer faced when it
    /// stopped stepping. (Held while stepping too, at the start frame's facing, seed 8484
    /// stepped with its rear foot dragging, the shown FSE 0.32 and 0.37 cm from two takes
    /// against 0.15 and 0.13: the network steps "forward" with its shoulders turned up to
    /// 0.6 rad from the way it goes; docs/benchmarks.md, "Holding the facing and the
    /// guard".)
    fn update_heading(&mut self, input: &ControlInput) -> bool {
        if let Some(f) = input.facing.map(horizontal).filter(|f| f.length() > 1e-6) {
            self.facing_asked = Some(f.normalize());
        }
        if let Some(asked) = self.facing_asked {
            let dt = self.state.frame_time_s as f32;
            self.heading = turned_towards(self.heading, asked, MAX_TURN_RAD_S * dt);
        } else if horizontal(input.velocity).length() > 1e-3 {
            self.heading = self.state.current.facing();
            return false;
        }
        // A punch turns the shoulders (the facing) with it: held through it, the quick
        // model's right wrist came within 12.5 cm of a target instead of 7.8.
        self.punches.iter().all(Option::is_none)
    }

    /// The step towards the targets of running punches beyond reach (see
    /// [`ControlSettings::reach_step_m_s`]); zero when off or within reach.
    fn step_in(&self) -> Vec3 {
        let top = self.settings.reach_step_m_s;
        let (Some(arms), Some(pose)) = (self.arms, self.state.past.back()) else {
            return Vec3::ZERO;
        };
        if top <= 0.0 {
            return Vec3::ZERO;
        }
        self.punches
            .iter()
            .zip(arms)
            .filter_map(|(punch, (shoulder, reach))| {
                let p = punch.as_ref()?;
                Some(reach_step(pose.positions[shoulder], reach, p.target, top))
            })
            .sum()
    }

    /// The asked velocity corrected by the root's shortfall over the last half second and
    /// its lag behind the path asked since stepping began (see
    /// [`ControlSettings::speed_feedback`]); standing (nothing asked) is never corrected
    /// and forgets the path.
    fn corrected_velocity(&mut self, asked: Vec3) -> Vec3 {
        let wanted = horizontal(asked);
        let k = self.settings.speed_feedback;
        let past = &self.state.past;
        let n = ((0.5 / self.state.frame_time_s) as usize).clamp(1, past.len().saturating_sub(1));
        if k <= 0.0 || wanted.length() < 1e-3 || past.len() < 2 {
            self.step_path = StepPath::default();
            return asked;
        }
        let (Some(now), Some(then)) = (past.back(), past.get(past.len() - 1 - n)) else {
            return asked;
        };
        let dt = self.state.frame_time_s as f32;
        let moved = now.local.origin - then.local.origin;
        let actual = moved / (n as f32 * dt);
        let path_gain = self.settings.path_feedback;
        let lag = if path_gain > 0.0 {
            self.step_path
                .lag(self.state.frame, now.local.origin, wanted, dt)
        } else {
            Vec3::ZERO
        };
        speed_corrected(wanted, actual, lag * path_gain, k)
    }

    /// Turns the prediction into the next frame of history and the next future.
    fn feed_back(&mut self) {
        let out = &self.out;
        let lf = self.state.current;
        let flat = |p: [f32; 2]| Vec3::new(p[0], 0.0, p[1]);
        // The root update and the pose are in this frame's local frame; the next frame's
        // trajectory is in the next frame's (as the row builder wrote them).
        let [dx, dz, dyaw] = out.root_update;
        let next = LocalFrame {
            origin: lf.point_to_world(Vec3::new(dx, 0.0, dz)),
            yaw: lf.yaw + dyaw,
        };
        let future = out
            .future
            .iter()
            .map(|s| {
                let facing = next.rotation() * flat(s.facing);
                FutureSample {
                    root: next.point_to_world(flat(s.root)),
                    root_velocity: next.rotation() * flat(s.root_velocity),
                    facing: horizontal(facing).normalize_or(next.facing()),
                    wrists: s.wrists.map(|w| next.point_to_world(w)),
                    wrist_velocities: s.wrist_velocities.map(|v| next.rotation() * v),
                }
            })
            .collect();
        let mut pose: Vec<Vec3> = out
            .positions
            .iter()
            .map(|&p| lf.point_to_world(p))
            .collect();
        let velocities: Vec<Vec3> = out.velocities.iter().map(|&v| lf.rotation() * v).collect();
        let (blend, contact_blend) = (self.settings.velocity_blend, self.settings.contact_blend);
        if (blend > 0.0 || contact_blend > 0.0)
            && let Some(last) = self.state.past.back()
        {
            let dt = self.state.frame_time_s as f32;
            let feet = self.builder.layout.effectors.feet;
            for (j, ((p, last), v)) in pose
                .iter_mut()
                .zip(&last.positions)
                .zip(&velocities)
                .enumerate()
            {
                let share = feet.iter().position(|&f| f == j).map_or(blend, |e| {
                    blend.max(contact_blend * out.contacts[e].clamp(0.0, 1.0))
                });
                *p = p.lerp(*last + *v * dt, share);
            }
        }
        for (j, bone) in self.bones.iter().enumerate() {
            if let Some((parent, length)) = *bone {
                let dir = (pose[j] - pose[parent]).normalize_or(Vec3::Y);
                pose[j] = pose[parent] + dir * length;
            }
        }
        self.network_pelvis_m = pose.first().map(|p| p.y);
        if let (Some(margin), Some([lo, hi])) = (self.settings.pelvis_margin_m, self.pelvis_range)
            && let Some(pelvis) = self.network_pelvis_m
        {
            let held = pelvis.clamp(lo - margin, hi + margin);
            if held != pelvis {
                for p in &mut pose {
                    p.y += held - pelvis;
                }
            }
        }
        let planted = out.contacts.map(|c| c > 0.5);
        let frame = PastFrame {
            local: lf,
            root_velocity: self.state.future[0].root_velocity,
            positions: pose,
            velocities,
            // The user raises punch labels (see `apply_input`); the network's own guesses
            // are not fed back, so it never starts a punch by itself.
            punch: [(0.0, Vec3::ZERO); 2],
            contacts: planted,
        };
        let s = &mut self.state;
        s.past.push_back(frame);
        s.past.pop_front();
        s.future = future;
        s.current = next;
        s.frame += 1;
    }

    /// Ends punches whose wrist has passed its closest approach (by 2 cm, after the least
    /// running time) or whose time is up.
    fn track_punches(&mut self) {
        let hands = self.builder.layout.effectors.hands;
        let pose = self.state.past.back().expect("history");
        for (hand, punch) in self.punches.iter_mut().enumerate() {
            let Some(p) = punch else { continue };
            let distance = (pose.positions[hands[hand]] - p.target).length();
            p.frames += 1;
            let passed = p.frames >= self.settings.min_punch_frames && distance > p.closest + 0.02;
            p.closest = p.closest.min(distance);
            if passed || p.frames >= self.settings.punch_frames {
                *punch = None;
            }
        }
    }
}

/// Blends a wanted root velocity (world, horizontal part used) into the future samples:
/// sample `i` of `K` steps `(1 - s_i)` of the predicted way plus `s_i` of the wanted one
/// (`s_i = (i / K)^tau`), and its velocity blends likewise. Sample 0 (now) is kept.
pub fn blend_steps(future: &mut [FutureSample], velocity: Vec3, sample_time: f32, tau: f32) {
    let k = future.len().saturating_sub(1).max(1) as f32;
    let wanted = horizontal(velocity);
    let mut previous_old = future.first().map_or(Vec3::ZERO, |s| s.root);
    for i in 1..future.len() {
        let blend = (i as f32 / k).powf(tau);
        let old = future[i].root;
        let step = (old - previous_old) * (1.0 - blend) + wanted * (sample_time * blend);
        previous_old = old;
        future[i].root = future[i - 1].root + step;
        future[i].root_velocity = future[i].root_velocity * (1.0 - blend) + wanted * blend;
    }
}

/// The fastest turn a facing hold asks of the trajectory, radians per second (3: the
/// synthesizer's pivots reach 2.4 rad/s; asked the whole way at once, or at 6 rad/s, the
/// quick model of the controller tests turned 0.6 rad in one frame, which the guard
/// refuses, 104 times in a 20-second soak).
pub const HOLD_TURN_RAD_S: f32 = 3.0;

/// Turns the future facings towards `heading` (world, horizontal unit) from `now` (the
/// facing now): sample `i` of `K`, `i` samples of `sample_time` seconds ahead, turns
/// `hold (i / K)^tau` of the way (as [`blend_steps`] does the root velocity) towards
/// `heading` as far as [`HOLD_TURN_RAD_S`] reaches from `now` by then.
pub fn hold_facing(
    future: &mut [FutureSample],
    now: Vec3,
    heading: Vec3,
    (hold, tau, sample_time): (f32, f32, f32),
) {
    let k = future.len().saturating_sub(1).max(1) as f32;
    for (i, sample) in future.iter_mut().enumerate().skip(1) {
        let b = (hold * (i as f32 / k).powf(tau)).clamp(0.0, 1.0);
        let reachable = turned_towards(now, heading, HOLD_TURN_RAD_S * sample_time * i as f32);
        sample.facing = horizontal(sample.facing.lerp(reachable, b)).normalize_or(sample.facing);
    }
}

/// `from` (horizontal unit) turned towards `to` about the vertical by at most `max_rad`.
#[must_use]
pub fn turned_towards(from: Vec3, to: Vec3, max_rad: f32) -> Vec3 {
    let delta = (yaw_of(to) - yaw_of(from) + std::f32::consts::PI)
        .rem_euclid(std::f32::consts::TAU)
        - std::f32::consts::PI;
    let yaw = yaw_of(from) + delta.clamp(-max_rad, max_rad);
    Vec3::new(yaw.sin(), 0.0, yaw.cos())
}

/// Pulls `hand`'s future wrist samples towards its guard (`wrist`, in the character-local
/// frame of each sample's root and facing): sample `i` of `K` moves `hold i / K` of the way.
pub fn hold_guard(future: &mut [FutureSample], hand: usize, wrist: Vec3, hold: f32) {
    let k = future.len().saturating_sub(1).max(1) as f32;
    for (i, sample) in future.iter_mut().enumerate().skip(1) {
        let frame = LocalFrame {
            origin: sample.root,
            yaw: yaw_of(sample.facing),
        };
        let pull = (hold * i as f32 / k).clamp(0.0, 1.0);
        let at = frame.point_to_world(wrist);
        sample.wrists[hand] += (at - sample.wrists[hand]) * pull;
    }
}

/// Seconds in which the step-in asks to bring a target beyond reach within reach.
pub const REACH_STEP_TIME_S: f32 = 0.25;

/// The farthest beyond reach a target may lie for the step-in to go after it, metres: a
/// boxer steps in for a target half a metre away, not across the room.
pub const REACH_STEP_MAX_M: f32 = 0.5;

/// The step towards `target` (world) for a shoulder at `shoulder` with an arm of `reach`
/// metres: horizontal, towards the target, fast enough to bring it within 90 % of the arm in
/// [`REACH_STEP_TIME_S`], at most `top` m/s; zero within reach and for a target more than
/// [`REACH_STEP_MAX_M`] beyond it.
#[must_use]
pub fn reach_step(shoulder: Vec3, reach: f32, target: Vec3, top: f32) -> Vec3 {
    let to = target - shoulder;
    let beyond = to.length() - 0.9 * reach;
    if beyond <= 0.0 || beyond > REACH_STEP_MAX_M || !beyond.is_finite() {
        return Vec3::ZERO;
    }
    horizontal(to).normalize_or_zero() * (beyond / REACH_STEP_TIME_S).min(top)
}

/// The most the root may lag behind the asked path before the path is pulled after it,
/// metres (a second of stepping at 0.5 m/s: a root held up by a wall or a punch is not
/// chased across the room afterwards).
pub const MAX_STEP_LAG_M: f32 = 0.5;

/// Seconds over which the speed correction asks to make up the root's lag behind the asked
/// path, at gain 1.
pub const STEP_LAG_TIME_S: f32 = 0.5;

/// Where the root would stand had it stepped exactly as asked since the request began: the
/// speed correction's memory of the asked path, so it makes up the way lost while the
/// boxer gets going and a network that steps slower than asked, not only the last half
/// second's shortfall.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepPath {
    /// The frame the point is for, the point (world, on the floor) and the velocity it
    /// moves on at.
    reference: Option<(usize, Vec3, Vec3)>,
}

impl StepPath {
    /// How far the path asked so far is ahead of `root` at `frame` (horizontal, at most
    /// [`MAX_STEP_LAG_M`]); then the path moves on by `wanted` for `dt` seconds. The path
    /// starts at `root` when it was not kept for `frame` (stepping just began, or the state
    /// was replaced) or when `wanted` is a new request (more than a tenth of its speed,
    /// or 2 cm/s, from the last one): a new request is not asked to make up an old one's
    /// way.
    pub fn lag(&mut self, frame: usize, root: Vec3, wanted: Vec3, dt: f32) -> Vec3 {
        let (root, wanted) = (horizontal(root), horizontal(wanted));
        let reference = match self.reference {
            Some((f, p, v)) if f == frame && (wanted - v).length() <= 0.02 + 0.1 * v.length() => p,
            _ => root,
        };
        let lag = (reference - root).clamp_length_max(MAX_STEP_LAG_M);
        self.reference = Some((frame + 1, root + lag + wanted * dt, wanted));
        lag
    }
}

/// The velocity to ask of the trajectory when `wanted` (horizontal) is asked, the root
/// moved at `actual` and lags `lag` behind the asked path (see [`StepPath`]; zero without
/// the path term): `wanted + k (wanted - actual) + k lag / STEP_LAG_TIME_S` on the floor,
/// at most 1.5 times as fast as `wanted` without a lag, twice with one. The first term
/// alone leaves a network that steps at a share `g` of what it is asked at
/// `(1 + k) g / (1 + k g)` of the way (79 % for g = 0.63, k = 1.5); the lag term,
/// integrating that shortfall, brings it to the asked velocity.
#[must_use]
pub fn speed_corrected(wanted: Vec3, actual: Vec3, lag: Vec3, k: f32) -> Vec3 {
    let (wanted, actual, lag) = (horizontal(wanted), horizontal(actual), horizontal(lag));
    let corrected = wanted + (wanted - actual) * k + lag * (k / STEP_LAG_TIME_S);
    let limit = if lag == Vec3::ZERO { 1.5 } else { 2.0 };
    corrected.clamp_length_max(limit * wanted.length())
}

/// Pulls `hand`'s future wrist samples towards a punch target: sample `i` of `K` moves
/// `min(1, strength i / K)` of the way.
pub fn pull_wrist(future: &mut [FutureSample], hand: usize, target: Vec3, strength: f32) {
    let k = future.len().saturating_sub(1).max(1) as f32;
    for (i, sample) in future.iter_mut().enumerate().skip(1) {
        let pull = (strength * i as f32 / k).min(1.0);
        sample.wrists[hand] += (target - sample.wrists[hand]) * pull;
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::{
        FutureSample, StepPath, blend_steps, hold_facing, hold_guard, pull_wrist, reach_step,
        speed_corrected, turned_towards,
    };

    fn standing(samples: usize) -> Vec<FutureSample> {
        vec![
            FutureSample {
                facing: Vec3::Z,
                wrists: [Vec3::new(-0.2, 1.3, 0.2), Vec3::new(0.2, 1.3, 0.2)],
                ..FutureSample::default()
            };
            samples
        ]
    }

    /// A standing boxer asked for 1 m/s along +X: with tau 1 the samples step 0, 1/4, 2/4,
    /// 3/4, 4/4 of 5 cm (0.05 s per sample), so the last is 12.5 cm ahead; now is kept.
    #[test]
    fn a_stepping_request_bends_the_future_towards_it() {
        let mut future = standing(5);
        blend_steps(&mut future, Vec3::new(1.0, 0.7, 0.0), 0.05, 1.0);
        let expected = [0.0, 0.0125, 0.0375, 0.075, 0.125];
        for (s, x) in future.iter().zip(expected) {
            assert!(
                (s.root - Vec3::new(x, 0.0, 0.0)).length() < 1e-6,
                "{:?}",
                s.root
            );
        }
        assert!((future[4].root_velocity - Vec3::X).length() < 1e-6);
        assert!((future[2].root_velocity - Vec3::X * 0.5).length() < 1e-6);
        // Asking to stand damps a predicted path: sample 1 keeps 3/4 of its step.
        let mut moving = future.clone();
        blend_steps(&mut moving, Vec3::ZERO, 0.05, 1.0);
        assert!((moving[1].root - future[1].root * 0.75).length() < 1e-6);
    }

    /// A punch pulls the far samples of its hand all the way (strength 1) and leaves the
    /// other hand and now alone.
    /// A root 0.1 m/s short of a 0.5 m/s request asks 0.55 m/s at gain 0.5, and 0.1 m
    /// behind the path 0.1 m/s more; a root that stands asks at most twice the request; a
    /// root ahead asks less.
    #[test]
    fn the_speed_correction_makes_up_half_the_shortfall() {
        let asked = Vec3::new(0.0, 0.0, 0.5);
        let v = speed_corrected(asked, Vec3::new(0.0, 0.3, 0.4), Vec3::ZERO, 0.5);
        assert!((v - Vec3::new(0.0, 0.0, 0.55)).length() < 1e-6, "{v}");
        let v = speed_corrected(
            asked,
            Vec3::new(0.0, 0.3, 0.4),
            Vec3::new(0.0, 0.0, 0.1),
            0.5,
        );
        assert!((v - Vec3::new(0.0, 0.0, 0.65)).length() < 1e-6, "{v}");
        let v = speed_corrected(asked, Vec3::ZERO, Vec3::ZERO, 2.0);
        assert!((v.length() - 0.75).abs() < 1e-6, "{v}");
        let v = speed_corrected(asked, Vec3::ZERO, Vec3::new(0.0, 0.0, 0.5), 2.0);
        assert!((v.length() - 1.0).abs() < 1e-6, "{v}");
        let v = speed_corrected(asked, Vec3::new(0.0, 0.0, 0.7), Vec3::ZERO, 0.5);
        assert!((v.z - 0.4).abs() < 1e-6, "{v}");
        assert_eq!(speed_corrected(asked, asked, Vec3::Z, 0.0), asked);
    }

    /// A stand-in for a network that steps at `gain` of the asked velocity, reaching it
    /// with a 0.3 s time constant, driven for 5 s at 0.5 m/s (the evaluation's stepping
    /// trial) with the correction at 1.5: the share of the asked way it covers, without
    /// and with the lag term.
    fn share_of_the_way(gain: f32, with_lag: bool) -> f32 {
        let (dt, wanted, k) = (1.0 / 60.0, Vec3::new(0.0, 0.0, 0.5), 1.5);
        let (mut root, mut velocity) = (Vec3::ZERO, Vec3::ZERO);
        let mut history = vec![root];
        let mut path = StepPath::default();
        for frame in 0..300 {
            let n = 30.min(history.len() - 1);
            let actual = if n == 0 {
                Vec3::ZERO
            } else {
                (root - history[history.len() - 1 - n]) / (n as f32 * dt)
            };
            let lag = path.lag(frame, root, wanted, dt);
            let asked = speed_corrected(wanted, actual, if with_lag { lag } else { Vec3::ZERO }, k);
            velocity += (asked * gain - velocity) * (dt / 0.3);
            root += velocity * dt;
            history.push(root);
        }
        root.z / (0.5 * 300.0 * dt)
    }

    /// A network that steps at 63 % of what it is asked (seed 7575 backward) covers 79 %
    /// of the way with the velocity term alone and 96 % with the lag term; one that steps
    /// at 120 % covers 107 % and 101 %; one that steps as asked 100 % either way (within
    /// 1.5 points, the time it takes to get going).
    #[test]
    fn the_lag_term_brings_a_slow_network_to_the_asked_way() {
        for (gain, without, with) in [(0.63, 0.79, 0.96), (1.2, 1.07, 1.01), (1.0, 0.99, 1.0)] {
            let (a, b) = (share_of_the_way(gain, false), share_of_the_way(gain, true));
            assert!(
                (a - without).abs() < 0.015,
                "gain {gain}: {a} without the lag term"
            );
            assert!((b - with).abs() < 0.015, "gain {gain}: {b} with it");
        }
    }

    #[test]
    fn the_step_in_goes_level_towards_a_target_just_beyond_reach_only() {
        let shoulder = Vec3::new(0.0, 1.45, 0.0);
        // An arm of 0.6 m: within 0.54 m nothing is asked.
        assert_eq!(
            reach_step(shoulder, 0.6, shoulder + Vec3::Z * 0.5, 1.0),
            Vec3::ZERO
        );
        // 0.64 m away, 0.10 beyond: 0.4 m/s, level, towards it.
        let v = reach_step(shoulder, 0.6, Vec3::new(0.0, 1.45, 0.64), 1.0);
        assert!((v - Vec3::Z * 0.4).length() < 1e-5, "{v}");
        // Higher and to the side: the floor's part of the way, capped at the top speed.
        let v = reach_step(shoulder, 0.6, Vec3::new(0.8, 1.75, 0.0), 1.0);
        assert!((v - Vec3::X).length() < 1e-5, "{v}");
        // Straight above: no way along the floor brings it nearer.
        assert_eq!(
            reach_step(shoulder, 0.6, shoulder + Vec3::Y, 1.0),
            Vec3::ZERO
        );
        // More than half a metre beyond reach is not gone after.
        assert_eq!(
            reach_step(shoulder, 0.6, shoulder + Vec3::Z * 1.1, 1.0),
            Vec3::ZERO
        );
        assert_eq!(
            reach_step(shoulder, 0.6, shoulder + Vec3::Z * 0.8, 0.0),
            Vec3::ZERO
        );
    }

    /// The path starts where the root stands, runs ahead at the asked velocity, is pulled
    /// after a root held back to within 0.5 m, and starts again when a frame is skipped or
    /// a new request comes (a 5 % change of speed is the same request, 20 % a new one).
    #[test]
    fn the_step_path_runs_ahead_of_a_root_that_stands() {
        let mut path = StepPath::default();
        let root = Vec3::new(1.0, 0.9, 2.0);
        let wanted = Vec3::new(0.6, 0.0, 0.0);
        assert_eq!(path.lag(10, root, wanted, 0.5), Vec3::ZERO);
        let lag = path.lag(11, root, wanted, 0.5);
        assert!((lag - Vec3::new(0.3, 0.0, 0.0)).length() < 1e-6, "{lag}");
        let lag = path.lag(12, root, wanted * 1.05, 0.5);
        assert!((lag - Vec3::new(0.5, 0.0, 0.0)).length() < 1e-6, "{lag}");
        assert_eq!(path.lag(20, root, wanted, 0.5), Vec3::ZERO);
        assert!(path.lag(21, root, wanted, 0.5).length() > 0.29);
        assert_eq!(path.lag(22, root, wanted * 1.2, 0.5), Vec3::ZERO);
        assert_eq!(
            path.lag(23, root, Vec3::new(0.0, 0.0, 0.6), 0.5),
            Vec3::ZERO
        );
    }

    #[test]
    fn a_punch_pulls_its_wrist_samples_to_the_target() {
        let mut future = standing(5);
        let target = Vec3::new(0.1, 1.5, 0.6);
        pull_wrist(&mut future, 1, target, 1.0);
        assert_eq!(future[0].wrists[1], Vec3::new(0.2, 1.3, 0.2));
        assert!((future[4].wrists[1] - target).length() < 1e-6);
        let half = Vec3::new(0.2, 1.3, 0.2).lerp(target, 0.5);
        assert!((future[2].wrists[1] - half).length() < 1e-6);
        assert!(
            future
                .iter()
                .all(|s| s.wrists[0] == Vec3::new(-0.2, 1.3, 0.2))
        );
    }

    #[test]
    fn the_held_facing_turns_the_short_way_and_no_faster_than_asked() {
        let yaw = |v: glam::Vec3| v.x.atan2(v.z);
        // From +z a quarter turn to the left (+x) is reached in steps of 0.1 rad.
        let mut f = glam::Vec3::Z;
        for _ in 0..15 {
            f = turned_towards(f, glam::Vec3::X, 0.1);
        }
        assert!((yaw(f) - 1.5).abs() < 1e-5, "{}", yaw(f));
        f = turned_towards(f, glam::Vec3::X, 0.1);
        assert!((yaw(f) - std::f32::consts::FRAC_PI_2).abs() < 1e-5);
        // Across +-pi it goes the short way: from 170 to -170 degrees is 20 degrees on.
        let from = glam::Vec3::new(170f32.to_radians().sin(), 0.0, 170f32.to_radians().cos());
        let to = glam::Vec3::new(
            (-170f32).to_radians().sin(),
            0.0,
            (-170f32).to_radians().cos(),
        );
        let next = turned_towards(from, to, 0.1);
        assert!((next - from).length() < 0.11 && (next - to).length() < (from - to).length());
        assert!((turned_towards(from, to, 1.0) - to).length() < 1e-5);
    }

    #[test]
    fn holding_the_facing_and_the_guard_moves_the_far_future_most() {
        // Five samples facing +z; the facing held is +x; the left guard 30 cm ahead of the
        // sample's root at chest height.
        let mut future = standing(5);
        for (i, s) in future.iter_mut().enumerate() {
            s.root = glam::Vec3::new(0.0, 0.0, 0.1 * i as f32);
        }
        let mut held = future.clone();
        // Held at +x from +z, a quarter turn: sample 4 (4 s ahead at 1 s a sample) is
        // there, sample 2 halfway (tau 1) towards where 3 rad/s reaches in 2 s (all of it).
        hold_facing(&mut held, glam::Vec3::Z, glam::Vec3::X, (1.0, 1.0, 1.0));
        assert_eq!(held[0].facing, glam::Vec3::Z);
        assert!((held[4].facing - glam::Vec3::X).length() < 1e-6);
        assert!((held[2].facing.x - held[2].facing.z).abs() < 1e-6);
        // Samples 3 frames apart at 60 Hz: sample 4 (0.2 s ahead) reaches 0.6 rad, no more.
        let mut quick = standing(5);
        hold_facing(&mut quick, glam::Vec3::Z, glam::Vec3::X, (1.0, 1.0, 0.05));
        let yaw = quick[4].facing.x.atan2(quick[4].facing.z);
        assert!((yaw - 0.6).abs() < 1e-5, "{yaw}");
        let guard = glam::Vec3::new(0.2, 1.3, 0.3);
        hold_guard(&mut future, 0, guard, 1.0);
        // The far sample's wrist is at the guard in its own frame (root 0.4 m on, facing
        // +z), the present one untouched, the right hand too.
        assert!((future[4].wrists[0] - glam::Vec3::new(0.2, 1.3, 0.7)).length() < 1e-6);
        assert_eq!(future[0].wrists[0], glam::Vec3::new(-0.2, 1.3, 0.2));
        assert_eq!(future[4].wrists[1], glam::Vec3::new(0.2, 1.3, 0.2));
        // At a quarter of the way: sample 4 moves a quarter from (-0.2, 1.3, 0.2).
        let mut weak = standing(5);
        hold_guard(&mut weak, 0, guard, 0.25);
        assert!((weak[4].wrists[0] - glam::Vec3::new(-0.1, 1.3, 0.225)).length() < 1e-6);
    }
}

//! Recovery from refused predictions: poses of a recorded take a controller can restart
//! from. When the divergence guard refuses a prediction, the controller takes the recorded
//! state whose newest pose (in its own character-local frame) is nearest to the last pose it
//! accepted, moves it onto the controller's place and facing, and predicts on from there;
//! the pose shown blends from where it was over a few frames. Coasting on the last pose (what
//! the guard did alone) keeps the network's input where it already failed, and it kept
//! failing: one seed's 10-minute soak refused 35,614 of 36,000 frames that way.

use glam::{Quat, Vec3};
use ringside_core::features::FeatureLayout;
use ringside_core::features::dataset::RecordedTake;
use ringside_core::kinematics::local_frame::{LocalFrame, horizontal};

use crate::control_state::{ControllerState, FutureSample, PastFrame};

/// At most this many recorded states are kept (a 10-minute take is sampled every 24 frames,
/// a 3-minute one every 8), so memory stays a few tens of MB however long the take.
const MAX_STATES: usize = 1500;

/// Recorded states to restart from.
pub struct RecoveryPoses {
    states: Vec<ControllerState>,
    /// Each state's newest pose in its own character-local frame.
    keys: Vec<Vec<Vec3>>,
    /// Where the take's wrists rest in guard (see [`Self::guard_wrists`]).
    guard_wrists: Option<[Vec3; 2]>,
}

impl std::fmt::Debug for RecoveryPoses {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "RecoveryPoses({} states)", self.states.len())
    }
}

/// The newest remembered pose of `state` in its own character-local frame.
fn local_pose(frame: &PastFrame) -> Vec<Vec3> {
    frame
        .positions
        .iter()
        .map(|&p| frame.local.point_to_local(p))
        .collect()
}

/// The median character-local wrist positions (`hands`: the wrist joints) of the quiet
/// `states`, read from their `keys` (see [`RecoveryPoses::guard_wrists`]).
fn guard_wrists(
    states: &[ControllerState],
    keys: &[Vec<Vec3>],
    hands: [usize; 2],
) -> Option<[Vec3; 2]> {
    let quiet: Vec<&Vec<Vec3>> = states
        .iter()
        .zip(keys)
        .filter(|(s, _)| {
            s.past
                .iter()
                .all(|p| p.punch.iter().all(|(label, _)| *label <= 0.0))
                && s.past
                    .back()
                    .is_some_and(|p| horizontal(p.root_velocity).length() < 0.2)
        })
        .map(|(_, key)| key)
        .collect();
    if quiet.is_empty() {
        return None;
    }
    let median = |mut values: Vec<f32>| {
        values.sort_by(f32::total_cmp);
        values[values.len() / 2]
    };
    Some(hands.map(|h| {
        let local: Vec<Vec3> = quiet.iter().filter_map(|key| key.get(h).copied()).collect();
        let axis = |a: fn(Vec3) -> f32| median(local.iter().map(|&v| a(v)).collect());
        Vec3::new(axis(|v| v.x), axis(|v| v.y), axis(|v| v.z))
    }))
}

impl RecoveryPoses {
    /// States every few frames over the frames of `take` the features allow (at least every
    /// 4th, at most [`MAX_STATES`]); `None` when the take gives none.
    #[must_use]
    pub fn from_take(take: &RecordedTake, layout: &FeatureLayout) -> Option<Self> {
        let rows = take.row_frames(layout);
        if rows.is_empty() {
            return None;
        }
        let stride = rows.len().div_ceil(MAX_STATES).max(4);
        let states: Vec<ControllerState> = rows
            .step_by(stride)
            .map(|f| ControllerState::from_recording(take, layout, f))
            .collect();
        let keys: Vec<Vec<Vec3>> = states
            .iter()
            .filter_map(|s| s.past.back().map(local_pose))
            .collect();
        let guard_wrists = guard_wrists(&states, &keys, layout.effectors.hands);
        Some(Self {
            states,
            keys,
            guard_wrists,
        })
    }

    /// Where the take's wrists rest in guard: per hand, the median character-local position
    /// over its states with no punch in their history and the root nearly still (under
    /// 0.2 m/s); `None` when no state is that quiet.
    #[must_use]
    pub fn guard_wrists(&self) -> Option<[Vec3; 2]> {
        self.guard_wrists
    }

    /// The lowest and highest pelvis (root joint) height of its states, metres.
    #[must_use]
    pub fn pelvis_range(&self) -> Option<[f32; 2]> {
        let heights = self
            .states
            .iter()
            .filter_map(|s| s.past.back()?.positions.first().map(|p| p.y));
        heights.fold(None, |r, y| {
            Some(r.map_or([y, y], |[lo, hi]: [f32; 2]| [lo.min(y), hi.max(y)]))
        })
    }

    /// How many states it holds.
    #[must_use]
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// True when it holds none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// The recorded state nearest to `state`'s newest pose (mean squared joint distance in
    /// the character-local frame), moved so that its newest frame lies where `state`'s does
    /// and faces the same way. Its frame counter, punch labels (cleared: the user's punches
    /// raise them again) and foot heights follow `state`.
    #[must_use]
    pub fn restart_from(&self, state: &ControllerState) -> Option<ControllerState> {
        let now = state.past.back()?;
        let pose = local_pose(now);
        let best = self
            .keys
            .iter()
            .enumerate()
            .filter(|(_, k)| k.len() == pose.len())
            .map(|(i, k)| {
                let d: f32 = k
                    .iter()
                    .zip(&pose)
                    .map(|(a, b)| a.distance_squared(*b))
                    .sum();
                (i, d)
            })
            .filter(|(_, d)| d.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1))?
            .0;
        let recorded = &self.states[best];
        let from = recorded.past.back()?.local;
        let to = now.local;
        let turn = Quat::from_rotation_y(to.yaw - from.yaw);
        let point = |p: Vec3| to.point_to_world(from.point_to_local(p));
        let frame = |l: LocalFrame| LocalFrame {
            origin: point(l.origin),
            yaw: l.yaw - from.yaw + to.yaw,
        };
        let past = recorded
            .past
            .iter()
            .map(|p| PastFrame {
                local: frame(p.local),
                root_velocity: turn * p.root_velocity,
                positions: p.positions.iter().map(|&q| point(q)).collect(),
                velocities: p.velocities.iter().map(|&v| turn * v).collect(),
                punch: [(0.0, Vec3::ZERO); 2],
                contacts: p.contacts,
            })
            .collect();
        let future = recorded
            .future
            .iter()
            .map(|s| FutureSample {
                root: point(s.root),
                root_velocity: turn * s.root_velocity,
                facing: turn * s.facing,
                wrists: s.wrists.map(point),
                wrist_velocities: s.wrist_velocities.map(|v| turn * v),
            })
            .collect();
        Some(ControllerState {
            frame: state.frame,
            frame_time_s: state.frame_time_s,
            step_frames: state.step_frames,
            past,
            current: frame(recorded.current),
            future,
            foot_rest_m: state.foot_rest_m,
        })
    }
}

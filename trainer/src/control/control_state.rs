//! The controller's memory and its errors: the past frames it remembers and the future trajectory it keeps
//! (world space), started from a recorded take's frame, and read through the training-row
//! builder as a [`FrameSource`] so the network sees its own history as it saw the take's.

use std::collections::VecDeque;

use glam::Vec3;
use ringside_core::features::dataset::RecordedTake;
use ringside_core::features::{FeatureLayout, FrameSource, RowBuilder};
use ringside_core::kinematics::local_frame::{LocalFrame, yaw_of};

/// Why a controller could not be started.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// The network's widths disagree with the feature layout in the model's header.
    #[error(
        "the model's network (x {}, g {}, y {}) does not match its feature layout (x {}, g {}, y {})",
        network[0], network[1], network[2], layout[0], layout[1], layout[2]
    )]
    Dims {
        /// Network x, g, y widths.
        network: [usize; 3],
        /// Layout x, g, y widths.
        layout: [usize; 3],
    },
    /// The start state has the wrong history or trajectory length.
    #[error(
        "the start state ({past} past frames, {future} trajectory samples) does not fit the model's features ({history} past frames, {samples} samples)"
    )]
    StartState {
        /// Past frames given.
        past: usize,
        /// Past frames needed.
        history: usize,
        /// Trajectory samples given.
        future: usize,
        /// Trajectory samples needed.
        samples: usize,
    },
    /// The skeleton does not fit the model's joints.
    #[error(
        "the skeleton ({joints} joints, parents listed before children) does not fit the model's {feature_joints} feature joints"
    )]
    Skeleton {
        /// Joints of the skeleton.
        joints: usize,
        /// Joints of the model.
        feature_joints: usize,
    },
    /// The take is shorter than the features reach.
    #[error("{take}: {frames} frames are too short for the model's features (needs {needed})")]
    TooShort {
        /// Take name.
        take: String,
        /// Its frames.
        frames: usize,
        /// Frames needed.
        needed: usize,
    },
}

/// One past frame as the controller remembers it (world space).
#[derive(Clone, Debug, PartialEq)]
pub struct PastFrame {
    /// Character-local frame.
    pub local: LocalFrame,
    /// Velocity of the local frame's origin.
    pub root_velocity: Vec3,
    /// Feature joint positions.
    pub positions: Vec<Vec3>,
    /// Feature joint velocities.
    pub velocities: Vec<Vec3>,
    /// Punch label and world target per hand.
    pub punch: [(f32, Vec3); 2],
    /// Foot contacts (heel L, toe L, heel R, toe R).
    pub contacts: [bool; 4],
}

/// One trajectory sample at or after the current frame (world space).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FutureSample {
    /// Root position on the floor.
    pub root: Vec3,
    /// Root velocity.
    pub root_velocity: Vec3,
    /// Facing direction (horizontal, unit).
    pub facing: Vec3,
    /// Wrist positions (left, right).
    pub wrists: [Vec3; 2],
    /// Wrist velocities.
    pub wrist_velocities: [Vec3; 2],
}

/// The controller's memory at frame `frame` (the one about to be predicted): the past
/// frames up to `frame - 1`, the local frame of `frame`, and the trajectory samples at
/// offsets `0, fs, 2 fs, ...` from it. As a [`FrameSource`] it answers exactly what the
/// input builder reads.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerState {
    /// The frame about to be predicted.
    pub frame: usize,
    /// Seconds per frame.
    pub frame_time_s: f64,
    /// Sample step `fs`.
    pub step_frames: usize,
    /// Past frames, oldest first; the last is `frame - 1`.
    pub past: VecDeque<PastFrame>,
    /// Local frame of `frame`.
    pub current: LocalFrame,
    /// Trajectory samples at offsets `0, fs, 2 fs, ...` from `frame`.
    pub future: Vec<FutureSample>,
    /// World height of each foot effector standing on the floor (heel L, toe L, heel R,
    /// toe R), when the recording knows it: the foot lock plants feet there.
    pub foot_rest_m: Option<[f32; 4]>,
}

impl ControllerState {
    /// How many past frames the inputs read (`frame - 1` back to the oldest past sample).
    #[must_use]
    pub fn history_len(layout: &FeatureLayout) -> usize {
        let k = layout.window_frames / layout.step_frames * layout.step_frames;
        k.max(1)
    }

    /// The state at frame `f` of a recorded source (which needs `layout.reach()` frames
    /// either side of `f`): what a controller starting there remembers and expects.
    #[must_use]
    pub fn from_recording(src: &dyn FrameSource, layout: &FeatureLayout, f: usize) -> Self {
        let joints = layout.joint_names.len();
        let past = (f - Self::history_len(layout)..f)
            .map(|i| PastFrame {
                local: src.local(i),
                root_velocity: src.root_velocity(i),
                positions: (0..joints).map(|j| src.joint_position(i, j)).collect(),
                velocities: (0..joints).map(|j| src.joint_velocity(i, j)).collect(),
                punch: [src.punch(i, 0), src.punch(i, 1)],
                contacts: [0, 1, 2, 3].map(|e| src.contact(i, e)),
            })
            .collect();
        let hands = layout.effectors.hands;
        let future = layout
            .future_offsets()
            .iter()
            .map(|&o| {
                let i = f + o.unsigned_abs();
                FutureSample {
                    root: src.local(i).origin,
                    root_velocity: src.root_velocity(i),
                    facing: src.local(i).facing(),
                    wrists: hands.map(|h| src.joint_position(i, h)),
                    wrist_velocities: hands.map(|h| src.joint_velocity(i, h)),
                }
            })
            .collect();
        Self {
            frame: f,
            frame_time_s: src.frame_time_s(),
            step_frames: layout.step_frames,
            past,
            current: src.local(f),
            future,
            foot_rest_m: src.rest_heights(),
        }
    }

    /// The network inputs `x` and `g` of the frame about to be predicted, as the controller
    /// builds them (before normalization).
    pub fn inputs(&self, builder: &RowBuilder, x: &mut Vec<f32>, g: &mut Vec<f32>) {
        let source = StateSource {
            state: self,
            hands: builder.layout.effectors.hands,
        };
        builder.build_input(&source, self.frame, x, g);
    }

    /// The state at frame `f` of a recorded take, moved into the frames the features allow;
    /// returns it with the frame used, or an error when the take is too short.
    pub fn start_at(
        take: &RecordedTake,
        layout: &FeatureLayout,
        f: usize,
    ) -> Result<(Self, usize), ControllerError> {
        let rows = take.row_frames(layout);
        if rows.is_empty() {
            let (before, after) = layout.reach();
            return Err(ControllerError::TooShort {
                take: take.name.clone(),
                frames: take.frame_count(),
                needed: before + after + 1,
            });
        }
        let f = f.clamp(rows.start, rows.end - 1);
        Ok((Self::from_recording(take, layout, f), f))
    }

    fn past_frame(&self, f: usize) -> &PastFrame {
        let back = self.frame - f;
        assert!(
            (1..=self.past.len()).contains(&back),
            "frame {f} is not remembered at frame {}",
            self.frame
        );
        &self.past[self.past.len() - back]
    }

    fn sample(&self, f: usize) -> &FutureSample {
        let ahead = f - self.frame;
        assert!(
            ahead.is_multiple_of(self.step_frames) && ahead / self.step_frames < self.future.len(),
            "frame {f} is not a trajectory sample at frame {}",
            self.frame
        );
        &self.future[ahead / self.step_frames]
    }
}

/// Which hand feature joint `j` is (only wrists have a future).
fn hand_of(j: usize, hands: [usize; 2]) -> usize {
    hands
        .iter()
        .position(|&h| h == j)
        .unwrap_or_else(|| panic!("joint {j} is not a hand: only wrists have a future"))
}

/// A [`ControllerState`] read through the layout (which joints are the hands).
struct StateSource<'a> {
    state: &'a ControllerState,
    hands: [usize; 2],
}

impl FrameSource for StateSource<'_> {
    fn frame_time_s(&self) -> f64 {
        self.state.frame_time_s
    }
    fn local(&self, f: usize) -> LocalFrame {
        let s = self.state;
        match f.cmp(&s.frame) {
            std::cmp::Ordering::Less => s.past_frame(f).local,
            std::cmp::Ordering::Equal => s.current,
            std::cmp::Ordering::Greater => {
                let sample = s.sample(f);
                LocalFrame {
                    origin: sample.root,
                    yaw: yaw_of(sample.facing),
                }
            }
        }
    }
    fn joint_position(&self, f: usize, j: usize) -> Vec3 {
        let s = self.state;
        if f < s.frame {
            s.past_frame(f).positions[j]
        } else {
            s.sample(f).wrists[hand_of(j, self.hands)]
        }
    }
    fn punch(&self, f: usize, hand: usize) -> (f32, Vec3) {
        self.state.past_frame(f).punch[hand]
    }
    fn contact(&self, f: usize, e: usize) -> bool {
        self.state.past_frame(f).contacts[e]
    }
    fn joint_velocity(&self, f: usize, j: usize) -> Vec3 {
        let s = self.state;
        if f < s.frame {
            s.past_frame(f).velocities[j]
        } else {
            s.sample(f).wrist_velocities[hand_of(j, self.hands)]
        }
    }
    fn root_velocity(&self, f: usize) -> Vec3 {
        let s = self.state;
        if f < s.frame {
            s.past_frame(f).root_velocity
        } else {
            s.sample(f).root_velocity
        }
    }
}

//! The thesis' features: one row builder shared by dataset export and
//! the live controller. A [`FrameSource`] provides the motion state around a frame (a
//! recorded take, or the controller's history); [`FeatureLayout`] names every column, and
//! [`OutputLayout`] is the one description of the output row that the builder encodes
//! ([`OutputFrame`] in, `y` out) and the controller decodes. [`dataset`] cuts, splits,
//! normalizes and stores the rows of labelled takes.

pub mod dataset;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::kinematics::local_frame::LocalFrame;

/// Motion state the features read: world-space quantities per frame index.
pub trait FrameSource {
    /// Seconds per frame.
    fn frame_time_s(&self) -> f64;
    /// Character-local frame at `f`.
    fn local(&self, f: usize) -> LocalFrame;
    /// World position of feature joint `j` (index into the layout's joint set) at `f`.
    fn joint_position(&self, f: usize, j: usize) -> Vec3;
    /// Punch label in [0, 1] of `hand` (0 left, 1 right) at `f`, and its world target.
    fn punch(&self, f: usize, hand: usize) -> (f32, Vec3);
    /// Contact of foot effector `e` (heel L, toe L, heel R, toe R) at `f`.
    fn contact(&self, f: usize, e: usize) -> bool;
    /// World height of each foot effector standing on the floor, when the source knows it
    /// (a recorded take's contacts do): the live controller keeps planted feet there.
    fn rest_heights(&self) -> Option<[f32; 4]> {
        None
    }
    /// World velocity of feature joint `j` at `f`: a central difference of positions, unless
    /// the source knows it otherwise (the live controller keeps the network's own).
    fn joint_velocity(&self, f: usize, j: usize) -> Vec3 {
        let dt = self.frame_time_s() as f32;
        (self.joint_position(f + 1, j) - self.joint_position(f - 1, j)) / (2.0 * dt)
    }
    /// World velocity of the local frame's origin at `f` (a central difference unless the
    /// source knows it otherwise).
    fn root_velocity(&self, f: usize) -> Vec3 {
        let dt = self.frame_time_s() as f32;
        (self.local(f + 1).origin - self.local(f - 1).origin) / (2.0 * dt)
    }
}

/// The longest trajectory half-width a layout takes, frames (10 s at 60 Hz).
pub const MAX_WINDOW_FRAMES: usize = 600;

/// Why a feature layout is not valid.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FeatureError {
    /// `fs` is 0.
    #[error("fs (frame step) must be at least 1")]
    ZeroStep,
    /// The gating network would see no input.
    #[error("gating_groups is empty: the gating network needs at least one input group")]
    NoGatingGroups,
    /// `w < fs`: the window has no samples besides the present.
    #[error("w ({window_frames}) must be at least fs ({step_frames}) so the window has samples")]
    WindowBelowStep {
        /// `w`.
        window_frames: usize,
        /// `fs`.
        step_frames: usize,
    },
    /// `w` beyond [`MAX_WINDOW_FRAMES`].
    #[error("w ({window_frames}) must be at most {MAX_WINDOW_FRAMES} frames (10 s at 60 Hz)")]
    WindowTooLong {
        /// `w`.
        window_frames: usize,
    },
    /// An effector index is not a feature joint.
    #[error("effector joint {joint} is outside the {joints} feature joints")]
    EffectorOutside {
        /// The index.
        joint: usize,
        /// Feature joints.
        joints: usize,
    },
}

/// Which joints of the feature joint set play the hand and foot roles.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EffectorJoints {
    /// Left and right wrist.
    pub hands: [usize; 2],
    /// Heel L, toe L, heel R, toe R (the contact effectors).
    pub feet: [usize; 4],
}

/// Window and joint set of the features.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FeatureLayout {
    /// Trajectory half-width, frames (`w`).
    pub window_frames: usize,
    /// Step between samples, frames (`fs`).
    pub step_frames: usize,
    /// Names of the feature joints, in column order.
    pub joint_names: Vec<String>,
    /// Effectors within the joint set.
    pub effectors: EffectorJoints,
    /// Column groups used as gating input.
    pub gating_groups: Vec<String>,
}

/// One column's name and group.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Column {
    /// Full name, e.g. `traj.root.pos.x[-9]`.
    pub name: String,
    /// Group, e.g. `traj.root.pos`.
    pub group: String,
}

/// The default gating groups (the thesis' gating input).
pub const DEFAULT_GATING: [&str; 7] = [
    "traj.root.pos",
    "traj.root.dir",
    "traj.wrist.vel",
    "hand.vel",
    "action.label",
    "foot.vel",
    "foot.pos",
];

impl FeatureLayout {
    /// A layout; `w >= fs > 0` or an error naming the problem.
    pub fn new(
        window_frames: usize,
        step_frames: usize,
        joint_names: Vec<String>,
        effectors: EffectorJoints,
    ) -> Result<Self, FeatureError> {
        let layout = Self {
            window_frames,
            step_frames,
            joint_names,
            effectors,
            gating_groups: DEFAULT_GATING.map(str::to_owned).to_vec(),
        };
        layout.validate()?;
        Ok(layout)
    }

    /// Checks `w >= fs > 0` and that the effectors are feature joints (a layout read from a
    /// file is checked before use).
    pub fn validate(&self) -> Result<(), FeatureError> {
        let (window_frames, step_frames) = (self.window_frames, self.step_frames);
        let effectors = &self.effectors;
        if step_frames == 0 {
            return Err(FeatureError::ZeroStep);
        }
        if window_frames < step_frames {
            return Err(FeatureError::WindowBelowStep {
                window_frames,
                step_frames,
            });
        }
        if window_frames > MAX_WINDOW_FRAMES {
            return Err(FeatureError::WindowTooLong { window_frames });
        }
        let joints = self.joint_names.len();
        if let Some(&joint) = effectors
            .hands
            .iter()
            .chain(&effectors.feet)
            .find(|&&j| j >= joints)
        {
            return Err(FeatureError::EffectorOutside { joint, joints });
        }
        if self.gating_groups.is_empty() {
            return Err(FeatureError::NoGatingGroups);
        }
        Ok(())
    }

    /// Sample offsets in frames: `k * fs` for `k = -floor(w/fs) ..= floor(w/fs)`.
    #[must_use]
    pub fn offsets(&self) -> Vec<isize> {
        let k = (self.window_frames / self.step_frames) as isize;
        (-k..=k).map(|i| i * self.step_frames as isize).collect()
    }

    /// Future sample offsets (`k >= 0`).
    #[must_use]
    pub fn future_offsets(&self) -> Vec<isize> {
        self.offsets().into_iter().filter(|o| *o >= 0).collect()
    }

    /// How far rows reach before and after their frame (frames needed either side).
    #[must_use]
    pub fn reach(&self) -> (usize, usize) {
        let k = self.window_frames / self.step_frames * self.step_frames;
        // Before: the past samples and the previous frame's velocity; after: the next
        // frame's future samples and a central difference beyond them.
        (k + 2, k + 2)
    }

    fn traj_columns(out: &mut Vec<Column>, offsets: &[isize]) {
        let push = |out: &mut Vec<Column>, group: &str, comps: &[&str], o: isize| {
            for c in comps {
                out.push(Column {
                    name: format!("{group}.{c}[{o}]"),
                    group: group.to_owned(),
                });
            }
        };
        for &o in offsets {
            push(out, "traj.root.pos", &["x", "z"], o);
        }
        for &o in offsets {
            push(out, "traj.root.vel", &["x", "z"], o);
        }
        for &o in offsets {
            push(out, "traj.root.dir", &["x", "z"], o);
        }
        for hand in ["left", "right"] {
            for &o in offsets {
                for c in ["x", "y", "z"] {
                    out.push(Column {
                        name: format!("traj.wrist.{hand}.pos.{c}[{o}]"),
                        group: "traj.wrist.pos".to_owned(),
                    });
                }
            }
        }
        for hand in ["left", "right"] {
            for &o in offsets {
                for c in ["x", "y", "z"] {
                    out.push(Column {
                        name: format!("traj.wrist.{hand}.vel.{c}[{o}]"),
                        group: "traj.wrist.vel".to_owned(),
                    });
                }
            }
        }
    }

    fn action_columns(out: &mut Vec<Column>) {
        for hand in ["left", "right"] {
            out.push(Column {
                name: format!("action.{hand}.label"),
                group: "action.label".to_owned(),
            });
        }
        for hand in ["left", "right"] {
            for c in ["x", "y", "z"] {
                out.push(Column {
                    name: format!("action.{hand}.target.{c}"),
                    group: "action.target".to_owned(),
                });
            }
        }
    }

    fn joint_columns(&self, out: &mut Vec<Column>) {
        for kind in ["pos", "vel"] {
            for name in &self.joint_names {
                for c in ["x", "y", "z"] {
                    out.push(Column {
                        name: format!("joint.{name}.{kind}.{c}"),
                        group: format!("joint.{kind}"),
                    });
                }
            }
        }
    }

    /// Every candidate input column (MPN input plus the gating-only groups).
    #[must_use]
    pub fn input_columns(&self) -> Vec<Column> {
        let mut out = Vec::new();
        Self::traj_columns(&mut out, &self.offsets());
        Self::action_columns(&mut out);
        self.joint_columns(&mut out);
        out
    }

    /// Gating-only columns (effector velocities and positions of the previous frame).
    fn effector_columns() -> Vec<Column> {
        let mut out = Vec::new();
        for hand in ["left", "right"] {
            for c in ["x", "y", "z"] {
                out.push(Column {
                    name: format!("hand.{hand}.vel.{c}"),
                    group: "hand.vel".to_owned(),
                });
            }
        }
        for kind in ["vel", "pos"] {
            for foot in ["left.heel", "left.toe", "right.heel", "right.toe"] {
                for c in ["x", "y", "z"] {
                    out.push(Column {
                        name: format!("foot.{foot}.{kind}.{c}"),
                        group: format!("foot.{kind}"),
                    });
                }
            }
        }
        out
    }

    /// MPN input columns `x_f`.
    #[must_use]
    pub fn x_columns(&self) -> Vec<Column> {
        self.input_columns()
    }

    /// Gating input columns `g_f`: the gating groups, chosen from the input and effector
    /// columns.
    #[must_use]
    pub fn g_columns(&self) -> Vec<Column> {
        let all: Vec<Column> = self
            .input_columns()
            .into_iter()
            .chain(Self::effector_columns())
            .collect();
        self.gating_groups
            .iter()
            .flat_map(|g| all.iter().filter(move |c| &c.group == g).cloned())
            .collect()
    }

    /// Output columns `y_f`.
    #[must_use]
    pub fn y_columns(&self) -> Vec<Column> {
        let mut out = Vec::new();
        Self::traj_columns(&mut out, &self.future_offsets());
        for c in &mut out {
            c.name = format!("next.{}", c.name);
            c.group = format!("next.{}", c.group);
        }
        Self::action_columns(&mut out);
        for c in ["dx", "dz", "dyaw"] {
            out.push(Column {
                name: format!("root.update.{c}"),
                group: "root.update".to_owned(),
            });
        }
        for foot in ["left.heel", "left.toe", "right.heel", "right.toe"] {
            out.push(Column {
                name: format!("contact.{foot}"),
                group: "contacts".to_owned(),
            });
        }
        self.joint_columns(&mut out);
        out
    }
}

/// One trajectory sample of a row, in the local frame of the row's frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrajectorySample {
    /// Root position on the floor (x, z).
    pub root: [f32; 2],
    /// Root velocity (x, z).
    pub root_velocity: [f32; 2],
    /// Facing direction (x, z).
    pub facing: [f32; 2],
    /// Wrist positions (left, right).
    pub wrists: [Vec3; 2],
    /// Wrist velocities (left, right).
    pub wrist_velocities: [Vec3; 2],
}

/// The values of one output row `y_f`, by meaning (the thesis' output row): what the row
/// builder encodes and the controller decodes, through one [`OutputLayout`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OutputFrame {
    /// The next frame's future trajectory samples, in the next frame's local frame.
    pub future: Vec<TrajectorySample>,
    /// Punch label per hand (left, right).
    pub punch_labels: [f32; 2],
    /// Punch target per hand, local (zero while the hand does not punch).
    pub punch_targets: [Vec3; 2],
    /// Root update: dx, dz (local, metres) and dyaw (radians).
    pub root_update: [f32; 3],
    /// Foot contacts (heel L, toe L, heel R, toe R), 0 or 1.
    pub contacts: [f32; 4],
    /// Feature joint positions, local.
    pub positions: Vec<Vec3>,
    /// Feature joint velocities, local.
    pub velocities: Vec<Vec3>,
}

impl OutputFrame {
    /// True when every value is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        let vectors = self
            .future
            .iter()
            .flat_map(|s| s.wrists.iter().chain(&s.wrist_velocities))
            .chain(&self.punch_targets)
            .chain(&self.positions)
            .chain(&self.velocities);
        let scalars = self
            .future
            .iter()
            .flat_map(|s| s.root.iter().chain(&s.root_velocity).chain(&s.facing))
            .chain(&self.punch_labels)
            .chain(&self.root_update)
            .chain(&self.contacts);
        vectors.into_iter().all(|v| v.is_finite()) && scalars.into_iter().all(|v| v.is_finite())
    }
}

/// The output row's groups in order, with their widths: the one description of `y` that
/// [`FeatureLayout::y_columns`] names, [`OutputLayout::encode`] writes and
/// [`OutputLayout::decode`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutputLayout {
    /// Future trajectory samples.
    pub samples: usize,
    /// Feature joints.
    pub joints: usize,
}

impl OutputLayout {
    /// The output layout of a feature layout.
    #[must_use]
    pub fn new(layout: &FeatureLayout) -> Self {
        Self {
            samples: layout.future_offsets().len(),
            joints: layout.joint_names.len(),
        }
    }

    /// Group names (as in [`Column::group`]) and widths, in row order.
    #[must_use]
    pub fn groups(&self) -> [(&'static str, usize); 11] {
        let (s, j) = (self.samples, self.joints);
        [
            ("next.traj.root.pos", 2 * s),
            ("next.traj.root.vel", 2 * s),
            ("next.traj.root.dir", 2 * s),
            ("next.traj.wrist.pos", 6 * s),
            ("next.traj.wrist.vel", 6 * s),
            ("action.label", 2),
            ("action.target", 6),
            ("root.update", 3),
            ("contacts", 4),
            ("joint.pos", 3 * j),
            ("joint.vel", 3 * j),
        ]
    }

    /// The columns of group `name`, or `None` for a group the output does not have.
    #[must_use]
    pub fn range(&self, name: &str) -> Option<std::ops::Range<usize>> {
        let mut at = 0;
        for (group, width) in self.groups() {
            if group == name {
                return Some(at..at + width);
            }
            at += width;
        }
        None
    }

    /// Width of the row.
    #[must_use]
    pub fn width(&self) -> usize {
        self.groups().iter().map(|g| g.1).sum()
    }

    /// Writes `frame` as a row (cleared first).
    pub fn encode(&self, frame: &OutputFrame, y: &mut Vec<f32>) {
        debug_assert_eq!(frame.future.len(), self.samples);
        debug_assert_eq!(frame.positions.len(), self.joints);
        y.clear();
        write_trajectory(&frame.future, y);
        y.extend(frame.punch_labels);
        for t in frame.punch_targets {
            y.extend(t.to_array());
        }
        y.extend(frame.root_update);
        y.extend(frame.contacts);
        write_vectors(&frame.positions, y);
        write_vectors(&frame.velocities, y);
        debug_assert_eq!(y.len(), self.width());
    }

    /// Reads a row of [`Self::width`] values into `frame` (its buffers reused).
    pub fn decode(&self, y: &[f32], frame: &mut OutputFrame) {
        assert_eq!(y.len(), self.width(), "an output row of the wrong width");
        let group = |name: &str| {
            let r = self.range(name).unwrap_or_default();
            &y[r]
        };
        let (roots, velocities, facings) = (
            group("next.traj.root.pos"),
            group("next.traj.root.vel"),
            group("next.traj.root.dir"),
        );
        let (wrists, wrist_velocities) =
            (group("next.traj.wrist.pos"), group("next.traj.wrist.vel"));
        let pair = |v: &[f32], i: usize| [v[2 * i], v[2 * i + 1]];
        let s = self.samples;
        frame.future.clear();
        frame.future.extend((0..s).map(|i| TrajectorySample {
            root: pair(roots, i),
            root_velocity: pair(velocities, i),
            facing: pair(facings, i),
            wrists: [0, 1].map(|h| vec3_at(wrists, h * s + i)),
            wrist_velocities: [0, 1].map(|h| vec3_at(wrist_velocities, h * s + i)),
        }));
        let labels = group("action.label");
        frame.punch_labels = [labels[0], labels[1]];
        let targets = group("action.target");
        frame.punch_targets = [0, 1].map(|h| vec3_at(targets, h));
        let update = group("root.update");
        frame.root_update = [update[0], update[1], update[2]];
        let contacts = group("contacts");
        frame.contacts = [contacts[0], contacts[1], contacts[2], contacts[3]];
        let (positions, joint_velocities) = (group("joint.pos"), group("joint.vel"));
        frame.positions.clear();
        frame
            .positions
            .extend((0..self.joints).map(|j| vec3_at(positions, j)));
        frame.velocities.clear();
        frame
            .velocities
            .extend((0..self.joints).map(|j| vec3_at(joint_velocities, j)));
    }
}

/// The `i`th 3-vector of `v`.
fn vec3_at(v: &[f32], i: usize) -> Vec3 {
    Vec3::new(v[3 * i], v[3 * i + 1], v[3 * i + 2])
}

fn write_vectors(v: &[Vec3], out: &mut Vec<f32>) {
    for p in v {
        out.extend(p.to_array());
    }
}

/// Trajectory groups in row order: root positions, velocities and facings of every sample,
/// then each hand's wrist positions and velocities over the samples.
fn write_trajectory(samples: &[TrajectorySample], out: &mut Vec<f32>) {
    for s in samples {
        out.extend(s.root);
    }
    for s in samples {
        out.extend(s.root_velocity);
    }
    for s in samples {
        out.extend(s.facing);
    }
    for hand in 0..2 {
        for s in samples {
            out.extend(s.wrists[hand].to_array());
        }
    }
    for hand in 0..2 {
        for s in samples {
            out.extend(s.wrist_velocities[hand].to_array());
        }
    }
}

/// Trajectory samples of frame `f` at `offsets`, in `f`'s local frame.
fn trajectory(
    src: &dyn FrameSource,
    layout: &FeatureLayout,
    f: usize,
    offsets: &[isize],
    out: &mut Vec<TrajectorySample>,
) {
    let lf = src.local(f);
    let hands = layout.effectors.hands;
    out.clear();
    out.extend(offsets.iter().map(|&o| {
        let i = (f as isize + o) as usize;
        let local = src.local(i);
        let p = lf.point_to_local(local.origin);
        let v = lf.vector_to_local(src.root_velocity(i));
        let d = lf.vector_to_local(local.facing());
        TrajectorySample {
            root: [p.x, p.z],
            root_velocity: [v.x, v.z],
            facing: [d.x, d.z],
            wrists: hands.map(|h| lf.point_to_local(src.joint_position(i, h))),
            wrist_velocities: hands.map(|h| lf.vector_to_local(src.joint_velocity(i, h))),
        }
    }));
}

/// Punch labels and local targets per hand at `f` (zero targets where a hand rests).
fn actions(src: &dyn FrameSource, lf: &LocalFrame, f: usize) -> ([f32; 2], [Vec3; 2]) {
    let punches = [src.punch(f, 0), src.punch(f, 1)];
    (
        punches.map(|p| p.0),
        punches.map(|(label, target)| {
            if label > 0.0 {
                lf.point_to_local(target)
            } else {
                Vec3::ZERO
            }
        }),
    )
}

fn write_actions(src: &dyn FrameSource, lf: &LocalFrame, f: usize, out: &mut Vec<f32>) {
    let (labels, targets) = actions(src, lf, f);
    out.extend(labels);
    write_vectors(&targets, out);
}

/// Local positions and velocities of every feature joint at `f`.
fn joints(
    src: &dyn FrameSource,
    layout: &FeatureLayout,
    lf: &LocalFrame,
    f: usize,
    positions: &mut Vec<Vec3>,
    velocities: &mut Vec<Vec3>,
) {
    let n = layout.joint_names.len();
    positions.clear();
    positions.extend((0..n).map(|j| lf.point_to_local(src.joint_position(f, j))));
    velocities.clear();
    velocities.extend((0..n).map(|j| lf.vector_to_local(src.joint_velocity(f, j))));
}

fn write_joints(
    src: &dyn FrameSource,
    layout: &FeatureLayout,
    lf: &LocalFrame,
    f: usize,
    out: &mut Vec<f32>,
) {
    let n = layout.joint_names.len();
    for j in 0..n {
        out.extend(lf.point_to_local(src.joint_position(f, j)).to_array());
    }
    for j in 0..n {
        out.extend(lf.vector_to_local(src.joint_velocity(f, j)).to_array());
    }
}

/// Buffers [`RowBuilder::build_with`] reuses from row to row.
#[derive(Clone, Debug, Default)]
pub struct RowScratch {
    frame: OutputFrame,
    samples: Vec<TrajectorySample>,
}

/// Builds rows for one layout; the gating selection is worked out once.
#[derive(Clone, Debug)]
pub struct RowBuilder {
    /// The layout.
    pub layout: FeatureLayout,
    offsets: Vec<isize>,
    future: Vec<isize>,
    /// For each gating column: (from the input part?, index within that part).
    gating: Vec<(bool, usize)>,
    /// Where the output groups lie.
    pub output: OutputLayout,
}

impl RowBuilder {
    /// Prepares a builder.
    #[must_use]
    pub fn new(layout: FeatureLayout) -> Self {
        let input_cols = layout.input_columns();
        let effector_cols = FeatureLayout::effector_columns();
        let mut gating = Vec::new();
        for group in &layout.gating_groups {
            gating.extend(
                input_cols
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| &c.group == group)
                    .map(|(i, _)| (true, i)),
            );
            gating.extend(
                effector_cols
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| &c.group == group)
                    .map(|(i, _)| (false, i)),
            );
        }
        Self {
            offsets: layout.offsets(),
            future: layout.future_offsets(),
            output: OutputLayout::new(&layout),
            layout,
            gating,
        }
    }

    /// Widths of x, g and y.
    #[must_use]
    pub fn dims(&self) -> (usize, usize, usize) {
        (
            self.layout.x_columns().len(),
            self.gating.len(),
            self.output.width(),
        )
    }

    /// Writes the rows of frame `f` (which needs `layout.reach()` frames either side) into
    /// `x`, `g` and `y` (each cleared first). Training uses this; its inputs come from
    /// [`Self::build_input`], which the live controller calls.
    pub fn build(
        &self,
        src: &dyn FrameSource,
        f: usize,
        x: &mut Vec<f32>,
        g: &mut Vec<f32>,
        y: &mut Vec<f32>,
    ) {
        self.build_with(src, f, x, g, y, &mut RowScratch::default());
    }

    /// [`Self::build`] reusing `scratch`'s buffers (what a loop over many rows calls).
    pub fn build_with(
        &self,
        src: &dyn FrameSource,
        f: usize,
        x: &mut Vec<f32>,
        g: &mut Vec<f32>,
        y: &mut Vec<f32>,
        scratch: &mut RowScratch,
    ) {
        self.build_input_with(src, f, x, g, &mut scratch.samples);
        let lf = src.local(f);
        let next = src.local(f + 1);
        let frame = &mut scratch.frame;
        trajectory(src, &self.layout, f + 1, &self.future, &mut frame.future);
        (frame.punch_labels, frame.punch_targets) = actions(src, &lf, f);
        let step = lf.point_to_local(next.origin);
        let dyaw = (next.yaw - lf.yaw + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
            - std::f32::consts::PI;
        frame.root_update = [step.x, step.z, dyaw];
        frame.contacts = [0, 1, 2, 3].map(|e| if src.contact(f, e) { 1.0 } else { 0.0 });
        joints(
            src,
            &self.layout,
            &lf,
            f,
            &mut frame.positions,
            &mut frame.velocities,
        );
        self.output.encode(frame, y);
    }

    /// Writes the inputs `x` and `g` of frame `f` (each cleared first): the trajectory
    /// window around `f` (past samples and the present and future ones), and the actions,
    /// joints and effectors of `f - 1`. The one input builder of training and the controller.
    pub fn build_input(&self, src: &dyn FrameSource, f: usize, x: &mut Vec<f32>, g: &mut Vec<f32>) {
        self.build_input_with(src, f, x, g, &mut Vec::new());
    }

    /// [`Self::build_input`] reusing `samples` for the trajectory window.
    pub fn build_input_with(
        &self,
        src: &dyn FrameSource,
        f: usize,
        x: &mut Vec<f32>,
        g: &mut Vec<f32>,
        samples: &mut Vec<TrajectorySample>,
    ) {
        let layout = &self.layout;
        let lf = src.local(f);
        x.clear();
        trajectory(src, layout, f, &self.offsets, samples);
        write_trajectory(samples, x);
        write_actions(src, &lf, f - 1, x);
        write_joints(src, layout, &lf, f - 1, x);
        let mut effectors = [0.0_f32; 30];
        let mut k = 0;
        for &h in &layout.effectors.hands {
            effectors[k..k + 3]
                .copy_from_slice(&lf.vector_to_local(src.joint_velocity(f - 1, h)).to_array());
            k += 3;
        }
        for &e in &layout.effectors.feet {
            effectors[k..k + 3]
                .copy_from_slice(&lf.vector_to_local(src.joint_velocity(f - 1, e)).to_array());
            k += 3;
        }
        for &e in &layout.effectors.feet {
            effectors[k..k + 3]
                .copy_from_slice(&lf.point_to_local(src.joint_position(f - 1, e)).to_array());
            k += 3;
        }
        g.clear();
        g.extend(
            self.gating
                .iter()
                .map(|&(input, i)| if input { x[i] } else { effectors[i] }),
        );
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::{EffectorJoints, FeatureLayout, OutputFrame, OutputLayout, TrajectorySample};

    fn layout() -> FeatureLayout {
        FeatureLayout::new(
            14,
            3,
            (0..6).map(|j| format!("j{j}")).collect(),
            EffectorJoints {
                hands: [1, 2],
                feet: [3, 4, 5, 0],
            },
        )
        .expect("layout")
    }

    /// The named output columns fall into the output layout's groups, in its order and
    /// widths (w 14, fs 3: 5 future samples, 6 joints: 10+10+10+30+30+2+6+3+4+18+18 = 141).
    #[test]
    fn the_output_columns_are_the_output_layout() {
        let l = layout();
        let out = OutputLayout::new(&l);
        let columns = l.y_columns();
        assert_eq!(out.width(), 141);
        assert_eq!(columns.len(), out.width());
        for (group, width) in out.groups() {
            let range = out.range(group).expect("group");
            assert_eq!(range.len(), width);
            assert!(columns[range].iter().all(|c| c.group == group), "{group}");
        }
        assert_eq!(out.range("traj.root.pos"), None);
    }

    /// Encoding a frame and decoding the row gives the same values, bit for bit, and the
    /// values land in their named columns.
    #[test]
    fn an_output_frame_survives_encode_and_decode() {
        let l = layout();
        let out = OutputLayout::new(&l);
        let v = |i: usize| Vec3::new(i as f32, i as f32 + 0.25, -(i as f32));
        let frame = OutputFrame {
            future: (0..5)
                .map(|i| TrajectorySample {
                    root: [i as f32, 10.0 + i as f32],
                    root_velocity: [0.5 * i as f32, -1.0],
                    facing: [0.0, 1.0 - 0.1 * i as f32],
                    wrists: [v(20 + i), v(30 + i)],
                    wrist_velocities: [v(40 + i), v(50 + i)],
                })
                .collect(),
            punch_labels: [0.25, 1.0],
            punch_targets: [v(60), v(61)],
            root_update: [0.01, 0.02, -0.03],
            contacts: [1.0, 0.0, 0.0, 1.0],
            positions: (0..6).map(|j| v(70 + j)).collect(),
            velocities: (0..6).map(|j| v(80 + j)).collect(),
        };
        let mut y = Vec::new();
        out.encode(&frame, &mut y);
        assert_eq!(y.len(), 141);
        let columns = l.y_columns();
        let at = |name: &str| y[columns.iter().position(|c| c.name == name).expect(name)];
        // Sample 2 (offset 6) of the right wrist is v(32) = (32, 32.25, -32).
        assert_eq!(at("next.traj.wrist.right.pos.y[6]"), 32.25);
        assert_eq!(at("next.traj.root.pos.z[12]"), 14.0);
        assert_eq!(at("action.right.target.z"), -61.0);
        assert_eq!(at("root.update.dyaw"), -0.03);
        assert_eq!(at("joint.j5.vel.x"), 85.0);
        let mut decoded = OutputFrame::default();
        out.decode(&y, &mut decoded);
        assert_eq!(decoded, frame);
        assert!(decoded.is_finite());
        decoded.positions[3].y = f32::NAN;
        assert!(!decoded.is_finite());
    }
}

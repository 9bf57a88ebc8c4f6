//! The thesis' features (DESIGN.md section 4): one row builder shared by dataset export and
//! the live controller. A [`FrameSource`] provides the motion state around a frame (a
//! recorded take, or the controller's history); [`FeatureLayout`] names every column.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::local_frame::LocalFrame;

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

/// The default gating groups (DESIGN.md section 4).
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
    ) -> Result<Self, String> {
        if step_frames == 0 {
            return Err("fs (frame step) must be at least 1".to_owned());
        }
        if window_frames < step_frames {
            return Err(format!(
                "w ({window_frames}) must be at least fs ({step_frames}) so the window has samples"
            ));
        }
        let n = joint_names.len();
        if effectors
            .hands
            .iter()
            .chain(&effectors.feet)
            .any(|&j| j >= n)
        {
            return Err("an effector joint is outside the joint set".to_owned());
        }
        Ok(Self {
            window_frames,
            step_frames,
            joint_names,
            effectors,
            gating_groups: DEFAULT_GATING.map(str::to_owned).to_vec(),
        })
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

/// Trajectory values of frame `f` at `offsets`, in `f`'s local frame.
fn trajectory(
    src: &dyn FrameSource,
    layout: &FeatureLayout,
    f: usize,
    offsets: &[isize],
    out: &mut Vec<f32>,
) {
    let lf = src.local(f);
    let at = |o: isize| (f as isize + o) as usize;
    for &o in offsets {
        let p = lf.point_to_local(src.local(at(o)).origin);
        out.extend([p.x, p.z]);
    }
    for &o in offsets {
        let v = lf.vector_to_local(src.root_velocity(at(o)));
        out.extend([v.x, v.z]);
    }
    for &o in offsets {
        let d = lf.vector_to_local(src.local(at(o)).facing());
        out.extend([d.x, d.z]);
    }
    for &hand in &layout.effectors.hands {
        for &o in offsets {
            out.extend(
                lf.point_to_local(src.joint_position(at(o), hand))
                    .to_array(),
            );
        }
    }
    for &hand in &layout.effectors.hands {
        for &o in offsets {
            out.extend(
                lf.vector_to_local(src.joint_velocity(at(o), hand))
                    .to_array(),
            );
        }
    }
}

fn actions(src: &dyn FrameSource, lf: &LocalFrame, f: usize, out: &mut Vec<f32>) {
    let punches = [src.punch(f, 0), src.punch(f, 1)];
    out.extend(punches.iter().map(|p| p.0));
    for (label, target) in punches {
        if label > 0.0 {
            out.extend(lf.point_to_local(target).to_array());
        } else {
            out.extend([0.0; 3]);
        }
    }
}

fn joints(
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

/// Builds rows for one layout; the gating selection is worked out once.
#[derive(Clone, Debug)]
pub struct RowBuilder {
    /// The layout.
    pub layout: FeatureLayout,
    offsets: Vec<isize>,
    future: Vec<isize>,
    /// For each gating column: (from the input part?, index within that part).
    gating: Vec<(bool, usize)>,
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
            self.layout.y_columns().len(),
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
        self.build_input(src, f, x, g);
        let layout = &self.layout;
        let lf = src.local(f);
        y.clear();
        let next = src.local(f + 1);
        trajectory(src, layout, f + 1, &self.future, y);
        actions(src, &lf, f, y);
        let step = lf.point_to_local(next.origin);
        let dyaw = (next.yaw - lf.yaw + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
            - std::f32::consts::PI;
        y.extend([step.x, step.z, dyaw]);
        for e in 0..4 {
            y.push(if src.contact(f, e) { 1.0 } else { 0.0 });
        }
        joints(src, layout, &lf, f, y);
    }

    /// Writes the inputs `x` and `g` of frame `f` (each cleared first): the trajectory
    /// window around `f` (past samples and the present and future ones), and the actions,
    /// joints and effectors of `f - 1`. The one input builder of training and the controller.
    pub fn build_input(&self, src: &dyn FrameSource, f: usize, x: &mut Vec<f32>, g: &mut Vec<f32>) {
        let layout = &self.layout;
        let lf = src.local(f);
        x.clear();
        trajectory(src, layout, f, &self.offsets, x);
        actions(src, &lf, f - 1, x);
        joints(src, layout, &lf, f - 1, x);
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

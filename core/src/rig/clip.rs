//! A skeleton plus its motion: per-frame local rotations and root positions.

use glam::{Quat, Vec3};

use crate::rig::skeleton::Skeleton;

/// Motion on a skeleton at a fixed frame rate.
///
/// Rotations are stored frame-major: `rotations[frame * joints + joint]` is the rotation of
/// `joint` relative to its parent (`parent_from_joint` without the translation). The root's
/// position per frame is `root_positions[frame]`; every other joint sits at its rest offset.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    /// The joint hierarchy.
    pub skeleton: Skeleton,
    /// Seconds between frames.
    pub frame_time_s: f64,
    /// Local rotations, `frames * skeleton.len()` entries.
    pub rotations: Vec<Quat>,
    /// Root translation per frame (the root's offset is already included).
    pub root_positions: Vec<Vec3>,
}

impl Clip {
    /// Number of frames.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.root_positions.len()
    }

    /// Number of joints.
    #[must_use]
    pub fn joint_count(&self) -> usize {
        self.skeleton.len()
    }

    /// Frames per second.
    #[must_use]
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time_s
    }

    /// Duration from the first to the last frame, in seconds.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.frame_count().saturating_sub(1) as f64 * self.frame_time_s
    }

    /// The local rotations of one frame.
    #[must_use]
    pub fn frame_rotations(&self, frame: usize) -> &[Quat] {
        let n = self.joint_count();
        &self.rotations[frame * n..(frame + 1) * n]
    }

    /// Mutable local rotations of one frame.
    pub fn frame_rotations_mut(&mut self, frame: usize) -> &mut [Quat] {
        let n = self.joint_count();
        &mut self.rotations[frame * n..(frame + 1) * n]
    }

    /// Keeps frames `start..end` only (clamped to the clip).
    pub fn trim(&mut self, start: usize, end: usize) {
        let end = end.min(self.frame_count());
        let start = start.min(end);
        let n = self.joint_count();
        self.rotations.truncate(end * n);
        self.rotations.drain(..start * n);
        self.root_positions.truncate(end);
        self.root_positions.drain(..start);
    }

    /// Flips quaternion signs so consecutive frames of each joint lie in the same
    /// hemisphere (dot product >= 0); the rotations they represent are unchanged.
    pub fn make_quaternions_continuous(&mut self) {
        let n = self.joint_count();
        for f in 1..self.frame_count() {
            for j in 0..n {
                let prev = self.rotations[(f - 1) * n + j];
                let q = &mut self.rotations[f * n + j];
                if prev.dot(*q) < 0.0 {
                    *q = -*q;
                }
            }
        }
    }

    /// Checks the internal sizes agree (used by readers before handing a clip out).
    #[must_use]
    pub fn is_consistent(&self) -> bool {
        self.rotations.len() == self.frame_count() * self.joint_count()
            && self.skeleton.is_topologically_ordered()
            && self.frame_time_s.is_finite()
            && self.frame_time_s > 0.0
    }
}

//! Forward kinematics: local rotations and offsets to world positions and rotations.

use glam::{Quat, Vec3};

use crate::rig::clip::Clip;

/// World-space transforms of every joint in one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pose {
    /// `world_from_joint` rotation per joint.
    pub world_rotations: Vec<Quat>,
    /// World position per joint.
    pub world_positions: Vec<Vec3>,
}

impl Pose {
    /// World position of the end site of `joint` (the joint itself when it has none).
    #[must_use]
    pub fn end_site_position(&self, clip: &Clip, joint: usize) -> Vec3 {
        let end = clip.skeleton.joints[joint].end_site.unwrap_or(Vec3::ZERO);
        self.world_positions[joint] + self.world_rotations[joint] * end
    }
}

/// Computes the pose of `frame` into `out`, reusing its buffers.
pub fn pose_at(clip: &Clip, frame: usize, out: &mut Pose) {
    let locals = clip.frame_rotations(frame);
    pose_from_locals(clip, locals, clip.root_positions[frame], out);
}

/// Computes a pose from explicit local rotations and root position (used by IK and the
/// synthesizer, which edit a frame before it is stored).
pub fn pose_from_locals(clip: &Clip, locals: &[Quat], root_position: Vec3, out: &mut Pose) {
    let joints = &clip.skeleton.joints;
    out.world_rotations.clear();
    out.world_positions.clear();
    out.world_rotations.reserve(joints.len());
    out.world_positions.reserve(joints.len());
    for (i, joint) in joints.iter().enumerate() {
        match joint.parent {
            None => {
                out.world_rotations.push(locals[i]);
                out.world_positions.push(root_position);
            }
            Some(p) => {
                let parent_rotation = out.world_rotations[p];
                let position = out.world_positions[p] + parent_rotation * joint.offset;
                out.world_rotations.push(parent_rotation * locals[i]);
                out.world_positions.push(position);
            }
        }
    }
}

/// World positions of every joint on every frame, frame-major
/// (`positions[frame * joints + joint]`).
#[must_use]
pub fn world_positions(clip: &Clip) -> Vec<Vec3> {
    world_transforms(clip).1
}

/// World rotations and positions of every joint on every frame, frame-major.
#[must_use]
pub fn world_transforms(clip: &Clip) -> (Vec<Quat>, Vec<Vec3>) {
    let n = clip.joint_count();
    let mut rotations = Vec::with_capacity(clip.frame_count() * n);
    let mut positions = Vec::with_capacity(clip.frame_count() * n);
    let mut pose = Pose::default();
    for f in 0..clip.frame_count() {
        pose_at(clip, f, &mut pose);
        rotations.extend_from_slice(&pose.world_rotations);
        positions.extend_from_slice(&pose.world_positions);
    }
    (rotations, positions)
}

/// The rest pose (identity rotations, root at the origin).
#[must_use]
pub fn rest_pose(clip: &Clip) -> Pose {
    let locals = vec![Quat::IDENTITY; clip.joint_count()];
    let mut pose = Pose::default();
    pose_from_locals(clip, &locals, Vec3::ZERO, &mut pose);
    pose
}

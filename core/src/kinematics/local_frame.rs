//! The character-local frame ("root space") every feature lives in: origin at the hips
//! projected onto the floor, rotated so the character faces +Z.
//!
//! Facing is the horizontal part of `cross(up, right_shoulder - left_shoulder)`, or of the
//! hip vector where shoulders are absent. A point's local position at frame f is
//! `R_f^-1 (p - root_f)`; a direction's is `R_f^-1 v`.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::kinematics::fk::{Pose, pose_at};
use crate::rig::clip::Clip;
use crate::rig::roles::{JointRole, RoleTable};

/// One frame's character-local frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LocalFrame {
    /// Hips projected onto the floor (y = 0), world.
    pub origin: Vec3,
    /// Heading about +Y, radians; 0 faces +Z, positive turns towards +X.
    pub yaw: f32,
}

impl LocalFrame {
    /// `world_from_local` rotation.
    #[must_use]
    pub fn rotation(&self) -> Quat {
        Quat::from_rotation_y(self.yaw)
    }

    /// Facing direction in world space (unit, horizontal).
    #[must_use]
    pub fn facing(&self) -> Vec3 {
        Vec3::new(self.yaw.sin(), 0.0, self.yaw.cos())
    }

    /// A world point in local space.
    #[must_use]
    pub fn point_to_local(&self, p: Vec3) -> Vec3 {
        self.rotation().inverse() * (p - self.origin)
    }

    /// A world direction or velocity in local space.
    #[must_use]
    pub fn vector_to_local(&self, v: Vec3) -> Vec3 {
        self.rotation().inverse() * v
    }

    /// A local point in world space.
    #[must_use]
    pub fn point_to_world(&self, p: Vec3) -> Vec3 {
        self.origin + self.rotation() * p
    }
}

/// The horizontal part of `v` (on the floor: `y` zeroed).
#[must_use]
pub fn horizontal(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

/// Yaw of a horizontal facing vector (0 for +Z).
#[must_use]
pub fn yaw_of(facing: Vec3) -> f32 {
    facing.x.atan2(facing.z)
}

/// The local frame of one pose.
#[must_use]
pub fn local_frame_of(pose: &Pose, roles: &RoleTable) -> LocalFrame {
    let hips = pose.world_positions[roles.joint(JointRole::Hips)];
    let pair = |l: JointRole, r: JointRole| Some((roles.get(l)?, roles.get(r)?));
    let (left, right) = pair(JointRole::LeftUpperArm, JointRole::RightUpperArm)
        .or_else(|| pair(JointRole::LeftUpperLeg, JointRole::RightUpperLeg))
        .unwrap_or((0, 0));
    let across = pose.world_positions[right] - pose.world_positions[left];
    let facing = Vec3::Y.cross(across);
    let yaw = if facing.x.abs() + facing.z.abs() > 1e-9 {
        yaw_of(facing)
    } else {
        0.0
    };
    LocalFrame {
        origin: Vec3::new(hips.x, 0.0, hips.z),
        yaw,
    }
}

/// Local frames of every frame of a clip; `smoothing_frames > 0` averages the facing over a
/// centred window of that half-width (on unit vectors, so it never jumps at +-pi).
#[must_use]
pub fn local_frames(clip: &Clip, roles: &RoleTable, smoothing_frames: usize) -> Vec<LocalFrame> {
    let mut pose = Pose::default();
    let raw: Vec<LocalFrame> = (0..clip.frame_count())
        .map(|f| {
            pose_at(clip, f, &mut pose);
            local_frame_of(&pose, roles)
        })
        .collect();
    if smoothing_frames == 0 || raw.len() < 2 {
        return raw;
    }
    let facings: Vec<Vec3> = raw.iter().map(LocalFrame::facing).collect();
    (0..raw.len())
        .map(|f| {
            let lo = f.saturating_sub(smoothing_frames);
            let hi = (f + smoothing_frames).min(raw.len() - 1);
            let sum: Vec3 = facings[lo..=hi].iter().copied().sum();
            LocalFrame {
                origin: raw[f].origin,
                yaw: if sum.length() > 1e-9 {
                    yaw_of(sum)
                } else {
                    raw[f].yaw
                },
            }
        })
        .collect()
}

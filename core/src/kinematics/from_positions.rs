//! Joint rotations from joint positions, the inverse of FK: what turns the controller's
//! predicted joints into a BVH a character can wear. Each joint turns so its children sit
//! where the positions put them: with one child, the shortest turn from where the previous
//! frame's rotation would put it (the twist carries over, so there are no flips); with two
//! or more, the frame their two least parallel bones span, which fixes the twist too.
//! Quaternion signs stay continuous from frame to frame.

use glam::{Quat, Vec3};

use super::fk::{Pose, pose_from_locals};
use super::ik::aim;
use crate::rig::clip::Clip;
use crate::rig::skeleton::Skeleton;

/// Bones shorter than this carry no direction, metres (file units).
const MIN_BONE: f32 = 1e-6;

/// Local rotations (into `out`, one per joint) and the root position that put the joints of
/// `skeleton` at `positions` (world, one per joint). `previous` is the last frame's result,
/// if any: single-child joints keep its twist, and every quaternion keeps its sign.
pub fn locals_from_positions(
    skeleton: &Skeleton,
    positions: &[Vec3],
    previous: Option<&[Quat]>,
    out: &mut Vec<Quat>,
) -> Vec3 {
    let joints = &skeleton.joints;
    let n = joints.len().min(positions.len());
    out.clear();
    let mut world: Vec<Quat> = Vec::with_capacity(n);
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (j, joint) in joints.iter().enumerate().take(n) {
        if let Some(p) = joint.parent
            && p < n
            && joint.offset.length() > MIN_BONE
        {
            children[p].push(j);
        }
    }
    for j in 0..n {
        let parent_world = joints[j].parent.map_or(Quat::IDENTITY, |p| world[p]);
        let last_local = previous
            .and_then(|p| p.get(j))
            .copied()
            .unwrap_or(Quat::IDENTITY);
        let reference = parent_world * last_local;
        let bones: Vec<(Vec3, Vec3)> = children[j]
            .iter()
            .map(|&c| (joints[c].offset, positions[c] - positions[j]))
            .filter(|(_, d)| d.length() > MIN_BONE)
            .collect();
        let w = match bones.as_slice() {
            [] => reference,
            [(offset, d)] => {
                let from = (reference * *offset).normalize();
                (Quat::from_rotation_arc(from, d.normalize()) * reference).normalize()
            }
            [(first, d1), rest @ ..] => {
                // The second bone: the one least parallel to the first.
                let (second, d2) = rest
                    .iter()
                    .max_by(|a, b| {
                        let across = |o: &Vec3| first.normalize().cross(o.normalize()).length();
                        across(&a.0).total_cmp(&across(&b.0))
                    })
                    .copied()
                    .unwrap_or((*first, *d1));
                aim(*first, second, *d1, d2)
            }
        };
        world.push(w);
        let mut local = (parent_world.inverse() * w).normalize();
        if local.dot(last_local) < 0.0 {
            local = -local;
        }
        out.push(local);
    }
    positions.first().copied().unwrap_or(Vec3::ZERO)
}

/// A clip on `skeleton` whose FK follows `frames` (world positions per frame, one per
/// joint), and the largest distance, metres, between a joint of it and its given position
/// (0 for positions FK made; predicted poses whose bones do not keep their rest angles at a
/// joint with several children come out a little off there).
#[must_use]
pub fn clip_from_positions(
    skeleton: &Skeleton,
    frame_time_s: f64,
    frames: &[Vec<Vec3>],
) -> (Clip, f32) {
    let mut clip = Clip {
        skeleton: skeleton.clone(),
        frame_time_s,
        rotations: Vec::with_capacity(frames.len() * skeleton.len()),
        root_positions: Vec::with_capacity(frames.len()),
    };
    let mut locals = Vec::new();
    let mut previous: Option<Vec<Quat>> = None;
    let mut pose = Pose::default();
    let mut worst = 0.0_f32;
    for positions in frames {
        let root = locals_from_positions(skeleton, positions, previous.as_deref(), &mut locals);
        pose_from_locals(&clip, &locals, root, &mut pose);
        for (a, b) in pose.world_positions.iter().zip(positions) {
            worst = worst.max((*a - *b).length());
        }
        clip.rotations.extend_from_slice(&locals);
        clip.root_positions.push(root);
        previous = Some(locals.clone());
    }
    (clip, worst)
}

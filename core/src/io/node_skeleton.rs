//! Clips from scene-graph formats (glTF, FBX), where joints are nodes with full local
//! transforms: static nodes folded in, uniform scales applied to the offsets below them,
//! leaf joints named `..._end` read as end sites, keys sampled at their own rate, and every
//! joint re-based on its rest orientation so that the clip's unrotated pose is the file's
//! rest pose whatever bone rolls the exporter gave.

use glam::{Quat, Vec3};

use crate::rig::clip::Clip;
use crate::rig::skeleton::{Channel, Joint, Skeleton};

/// The most frames a scene-graph take may make (10 hours at 60 Hz): the key rate times the
/// length could otherwise ask for any amount of memory.
pub const MAX_FRAMES: usize = 2_160_000;

/// A node's local transform (uniform scale).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Local {
    /// Translation in the parent's frame.
    pub translation: Vec3,
    /// Rotation relative to the parent.
    pub rotation: Quat,
    /// Uniform scale.
    pub scale: f32,
}

impl Local {
    /// No transform.
    pub const IDENTITY: Self = Self {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
        scale: 1.0,
    };

    /// A transform from its parts, or what is wrong with them: not finite, a zero
    /// rotation, a non-uniform scale.
    pub fn checked(translation: Vec3, rotation: Quat, scale: Vec3) -> Result<Self, String> {
        let finite = translation.is_finite() && rotation.is_finite() && scale.is_finite();
        if !finite || rotation.length() < 1e-6 {
            return Err(format!(
                "its transform is not finite (translation {translation}, rotation {rotation}, scale {scale})"
            ));
        }
        if (scale.max_element() - scale.min_element()).abs() > 1e-4 * scale.abs().max_element() {
            return Err(format!(
                "non-uniform scale {scale}: a skeleton takes rotations and offsets only"
            ));
        }
        Ok(Self {
            translation,
            rotation: rotation.normalize(),
            scale: scale.x,
        })
    }

    /// `self` then `child` (the child's transform expressed in `self`'s parent).
    #[must_use]
    pub fn then(self, child: Self) -> Self {
        Self {
            translation: self.translation + self.rotation * (self.scale * child.translation),
            rotation: (self.rotation * child.rotation).normalize(),
            scale: self.scale * child.scale,
        }
    }
}

/// One joint node of a skeleton, listed parents first.
#[derive(Clone, Debug)]
pub struct NodeJoint {
    /// Name.
    pub name: String,
    /// Its parent joint (an index into the same list), `None` for the root.
    pub parent: Option<usize>,
    /// The static nodes between the parent joint (or the scene root) and this one.
    pub above: Local,
    /// Its own local transform when nothing animates it.
    pub rest: Local,
    /// Its rest orientation relative to its parent joint's (the root's: to the world),
    /// which the clip's unrotated pose takes: `above` then `rest`'s rotation, or a bind
    /// pose's where the file has one.
    pub rest_orientation: Quat,
}

/// Whether joint `j` of `joints` is an end site: a leaf below another joint named
/// `..._end` (the FBX exporters' leaf bones, Mixamo's `HeadTop_End`, Ringside's own
/// glTF); its rotation moves nothing.
fn is_end_site(joints: &[NodeJoint], j: usize) -> bool {
    joints[j].name.to_ascii_lowercase().ends_with("_end")
        && joints[j].parent.is_some()
        && !joints.iter().any(|c| c.parent == Some(j))
}

/// The rate and length of keyed tracks: from the track with the most keys, the rate
/// (snapped to a whole number of frames per second within 10 ppm, which f32 key times
/// miss by; a BVH's 0.016667 s frames stay 59.9988 Hz, as the BVH reader keeps them), the
/// first key time and the frames from the first key of any track to the last.
pub fn key_rate<'a>(
    times: impl Iterator<Item = &'a [f32]> + Clone,
) -> Result<(f32, f64, usize), String> {
    let (start, end) = times
        .clone()
        .filter(|t| !t.is_empty())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), t| {
            (a.min(t[0]), b.max(t[t.len() - 1]))
        });
    let densest = times.max_by_key(|t| t.len()).unwrap_or(&[]);
    let keys = densest.len();
    if keys < 2 || end <= start || densest[keys - 1] <= densest[0] {
        return Err("fewer than two keys: no motion to sample".to_owned());
    }
    let span = f64::from(densest[keys - 1] - densest[0]);
    let mut fps = (keys - 1) as f64 / span;
    if (fps - fps.round()).abs() < 1e-5 * fps {
        fps = fps.round();
    }
    let frames = (f64::from(end - start) * fps).round() as usize + 1;
    if frames > MAX_FRAMES {
        return Err(format!(
            "{frames} frames at {fps:.1} Hz; at most {MAX_FRAMES} are read"
        ));
    }
    Ok((start, fps, frames))
}

/// The clip of `joints` over `frames` frames at `fps` from time `start`: `animated(j, t)`
/// gives joint `j`'s keyed local translation and rotation at `t` (`None`: its rest value),
/// before its `above` nodes. Returns the clip and notes (joints below the root whose keyed
/// translation leaves their rest offset, which a skeleton keeps).
pub fn build_clip(
    joints: &[NodeJoint],
    start: f32,
    fps: f64,
    frames: usize,
    mut animated: impl FnMut(usize, f32) -> (Option<Vec3>, Option<Quat>),
) -> (Clip, Vec<String>) {
    let kept: Vec<usize> = (0..joints.len())
        .filter(|&j| !is_end_site(joints, j))
        .collect();
    let index_of = |j: usize| kept.iter().position(|&k| k == j);
    // Scale accumulated from the scene root down to each joint (offsets below it scale).
    let mut scale_to = vec![1.0_f32; joints.len()];
    let mut out = Vec::with_capacity(kept.len());
    let mut parent_scales = Vec::with_capacity(kept.len());
    for &j in &kept {
        let node = &joints[j];
        let rest = node.above.then(node.rest);
        let parent_scale = node.parent.map_or(1.0, |p| scale_to[p]);
        scale_to[j] = parent_scale * rest.scale;
        out.push(Joint {
            name: node.name.clone(),
            parent: node.parent.and_then(index_of),
            offset: parent_scale * rest.translation,
            channels: Channel::xsens_layout(node.parent.is_none()),
            end_site: None,
        });
        parent_scales.push(parent_scale);
    }
    for j in (0..joints.len()).filter(|&j| is_end_site(joints, j)) {
        if let Some(p) = joints[j].parent.and_then(index_of) {
            let rest = joints[j].above.then(joints[j].rest);
            out[p].end_site = Some(scale_to[kept[p]] * rest.translation);
        }
    }
    // Sample every joint on every frame.
    let n = kept.len();
    let mut rotations = Vec::with_capacity(frames * n);
    let mut root_positions = Vec::with_capacity(frames);
    let mut moved = vec![0.0_f32; n];
    for f in 0..frames {
        let t = start + (f as f64 / fps) as f32;
        for (i, &j) in kept.iter().enumerate() {
            let node = &joints[j];
            let (p, q) = animated(j, t);
            let p = p.unwrap_or(node.rest.translation);
            moved[i] = moved[i].max((p - node.rest.translation).length());
            let placed = node.above.then(Local {
                translation: p,
                rotation: q.map_or(node.rest.rotation, Quat::normalize),
                scale: node.rest.scale,
            });
            rotations.push(placed.rotation);
            if i == 0 {
                root_positions.push(parent_scales[0] * placed.translation);
            }
        }
    }
    let moving: Vec<String> = (1..n)
        .filter(|&i| moved[i] > 1e-3 * joints[kept[i]].rest.translation.length().max(1e-3))
        .map(|i| {
            format!(
                "`{}` (up to {:.3} from its rest offset)",
                out[i].name, moved[i]
            )
        })
        .collect();
    let mut notes = Vec::new();
    if !moving.is_empty() {
        notes.push(format!(
            "joints below the root translate in the file; their rest offsets are kept: {}",
            moving.join(", ")
        ));
    }
    // Re-base every joint on its rest orientation. With `rest_j` the rest world rotation,
    // offsets turn by the parent's and each local rotation q becomes
    // `rest_parent * q * rest_j^-1`: every joint's position is unchanged.
    let mut rest_world = vec![Quat::IDENTITY; n];
    for (i, &j) in kept.iter().enumerate() {
        let parent = out[i].parent.map_or(Quat::IDENTITY, |p| rest_world[p]);
        rest_world[i] = (parent * joints[j].rest_orientation).normalize();
    }
    for (i, joint) in out.iter_mut().enumerate() {
        let parent = joint.parent.map_or(Quat::IDENTITY, |p| rest_world[p]);
        joint.offset = parent * joint.offset;
        joint.end_site = joint.end_site.map(|e| rest_world[i] * e);
    }
    for frame in rotations.chunks_exact_mut(n) {
        for (i, q) in frame.iter_mut().enumerate() {
            let parent = out[i].parent.map_or(Quat::IDENTITY, |p| rest_world[p]);
            *q = (parent * *q * rest_world[i].inverse()).normalize();
        }
    }
    let clip = Clip {
        skeleton: Skeleton { joints: out },
        frame_time_s: 1.0 / fps,
        rotations,
        root_positions,
    };
    (clip, notes)
}

//! Writes a [`Clip`] as BVH, Xsens style: one space of indent per level, six decimals.

use std::fmt::Write as _;

use glam::{DQuat, EulerRot, Quat};

use crate::rig::clip::Clip;
use crate::rig::skeleton::{Channel, euler_order};

/// Rotation channels a joint without a full X/Y/Z permutation is written with.
const DEFAULT_ROTATION: [Channel; 3] = [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];

/// Why a clip cannot be written: what its reader would refuse.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WriteError {
    /// No frames (the reader refuses `Frames: 0`).
    #[error("the clip has no frames")]
    NoFrames,
    /// A frame time that is not a positive finite number.
    #[error("the frame time {0} s is not a positive finite number")]
    FrameTime(f64),
    /// A joint offset or end site with a non-finite coordinate.
    #[error("joint `{joint}` has a non-finite offset")]
    Offset {
        /// Joint name.
        joint: String,
    },
    /// A rotation that is not finite or has no length (it would write NaN angles).
    #[error(
        "frame {frame}: joint `{joint}` has a rotation that is not a finite non-zero quaternion"
    )]
    Rotation {
        /// Frame.
        frame: usize,
        /// Joint name.
        joint: String,
    },
    /// A root position with a non-finite coordinate.
    #[error("frame {frame}: the root position is not finite")]
    RootPosition {
        /// Frame.
        frame: usize,
    },
}

/// Checks that the clip can be written as BVH that the reader accepts.
pub fn check_writable(clip: &Clip) -> Result<(), WriteError> {
    if clip.frame_count() == 0 {
        return Err(WriteError::NoFrames);
    }
    if !(clip.frame_time_s.is_finite() && clip.frame_time_s > 0.0) {
        return Err(WriteError::FrameTime(clip.frame_time_s));
    }
    for joint in &clip.skeleton.joints {
        if !joint.offset.is_finite() || joint.end_site.is_some_and(|e| !e.is_finite()) {
            return Err(WriteError::Offset {
                joint: joint.name.clone(),
            });
        }
    }
    let n = clip.joint_count().max(1);
    if let Some(i) = clip
        .rotations
        .iter()
        .position(|q| !q.is_finite() || q.length_squared() < 1e-12)
    {
        return Err(WriteError::Rotation {
            frame: i / n,
            joint: clip.skeleton.joints[i % n].name.clone(),
        });
    }
    if let Some(frame) = clip.root_positions.iter().position(|p| !p.is_finite()) {
        return Err(WriteError::RootPosition { frame });
    }
    Ok(())
}

/// Renders the clip as BVH text. Joints keep their channel layout; a joint whose rotation
/// channels are not a permutation of X, Y, Z is written with `Zrotation Xrotation Yrotation`
/// (plus its position channels), so any rotation survives the round trip.
#[must_use]
pub fn bvh_string(clip: &Clip) -> String {
    let skeleton = &clip.skeleton;
    let n = skeleton.len();
    let layouts: Vec<Vec<Channel>> = skeleton
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            if euler_order(&j.channels).is_some() {
                j.channels.clone()
            } else {
                let mut c: Vec<Channel> = if i == 0 {
                    vec![Channel::Xposition, Channel::Yposition, Channel::Zposition]
                } else {
                    j.channels
                        .iter()
                        .copied()
                        .filter(|c| !c.is_rotation())
                        .collect()
                };
                c.extend(DEFAULT_ROTATION);
                c
            }
        })
        .collect();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, j) in skeleton.joints.iter().enumerate() {
        if let Some(p) = j.parent {
            children[p].push(i);
        }
    }

    let mut out = String::with_capacity(64 * n + clip.frame_count() * n * 30);
    out.push_str("HIERARCHY\n");
    // Iterative depth-first walk: (joint, depth, entering?). The MOTION lines list the
    // channels in the order the hierarchy is written, which is not the joints' order when
    // a joint was added after its siblings' subtrees (a wrist at a forearm's End Site).
    let mut written: Vec<usize> = Vec::with_capacity(n);
    let mut stack: Vec<(usize, usize, bool)> = Vec::new();
    if n > 0 {
        stack.push((0, 0, true));
    }
    while let Some((j, depth, entering)) = stack.pop() {
        let pad = " ".repeat(depth);
        if !entering {
            if let Some(end) = skeleton.joints[j].end_site {
                let _ = writeln!(out, "{pad} End Site\n{pad} {{");
                let _ = writeln!(out, "{pad}  OFFSET {:.6} {:.6} {:.6}", end.x, end.y, end.z);
                let _ = writeln!(out, "{pad} }}");
            }
            let _ = writeln!(out, "{pad}}}");
            continue;
        }
        written.push(j);
        let joint = &skeleton.joints[j];
        let kind = if joint.parent.is_none() {
            "ROOT"
        } else {
            "JOINT"
        };
        let _ = writeln!(out, "{pad}{kind} {}\n{pad}{{", joint.name);
        let o = joint.offset;
        let _ = writeln!(out, "{pad} OFFSET {:.6} {:.6} {:.6}", o.x, o.y, o.z);
        let names: Vec<&str> = layouts[j].iter().map(|c| c.name()).collect();
        let _ = writeln!(out, "{pad} CHANNELS {} {}", names.len(), names.join(" "));
        stack.push((j, depth, false));
        for &c in children[j].iter().rev() {
            stack.push((c, depth + 1, true));
        }
    }
    let _ = writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {:.6}",
        clip.frame_count(),
        clip.frame_time_s
    );
    let orders: Vec<EulerRot> = layouts
        .iter()
        .map(|l| euler_order(l).unwrap_or(EulerRot::ZXY))
        .collect();
    for f in 0..clip.frame_count() {
        let rotations = clip.frame_rotations(f);
        let mut first = true;
        for &j in &written {
            let joint = &skeleton.joints[j];
            let euler = euler_angles_deg(rotations[j], orders[j]);
            let mut rot_k = 0;
            for c in &layouts[j] {
                let v = if c.is_rotation() {
                    rot_k += 1;
                    euler[rot_k - 1]
                } else if j == 0 {
                    f64::from(clip.root_positions[f][c.axis_index()] - joint.offset[c.axis_index()])
                } else {
                    // Non-root position channels hold the fixed bone (absolute, Xsens style).
                    f64::from(joint.offset[c.axis_index()])
                };
                if !first {
                    out.push(' ');
                }
                first = false;
                push_fixed6(&mut out, v);
            }
        }
        out.push('\n');
    }
    out
}

/// Euler angles in degrees in the order of `order`'s axes, decomposed in f64 (f32 loses
/// about 1e-3 rad near gimbal lock).
fn euler_angles_deg(q: Quat, order: EulerRot) -> [f64; 3] {
    let q = DQuat::from_xyzw(
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
        f64::from(q.w),
    )
    .normalize();
    let (a, b, c) = q.to_euler(order);
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// Appends `v` with six decimals (like `%.6f`), avoiding `-0.000000`.
fn push_fixed6(out: &mut String, v: f64) {
    let rounded = (v * 1e6).round() / 1e6;
    let rounded = if rounded == 0.0 { 0.0 } else { rounded };
    let _ = write!(out, "{rounded:.6}");
}

/// The BVH text of a clip (metres) in centimetres, as Xsens exports it.
#[must_use]
pub fn xsens_bvh(clip: &crate::Clip) -> String {
    let mut cm = clip.clone();
    crate::io::normalize::scale_clip(&mut cm, 100.0);
    bvh_string(&cm)
}

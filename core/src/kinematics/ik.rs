//! Analytic two-bone inverse kinematics (shoulder-elbow-wrist, hip-knee-ankle) and the aim
//! rotation that turns a bone's rest direction onto a solved direction.

use glam::{Mat3, Quat, Vec3};

/// Where the middle and end joints of a two-bone chain go.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoBoneSolution {
    /// Position of the middle joint (elbow, knee).
    pub mid: Vec3,
    /// Position of the end joint (wrist, ankle); equals the target when `reached`.
    pub end: Vec3,
    /// False when the target was out of reach (the chain points straight at it) or too
    /// close (the chain folds as far as its lengths allow).
    pub reached: bool,
}

/// Any unit vector perpendicular to `v`.
fn any_perpendicular(v: Vec3) -> Vec3 {
    let other = if v.x.abs() < 0.9 { Vec3::X } else { Vec3::Y };
    v.cross(other).normalize()
}

/// Solves a two-bone chain from `root` towards `target` with bone lengths `l1`, `l2`; the
/// middle joint bends towards `pole` (a direction, not a point). Never returns NaN: a target
/// on the root, a pole parallel to the chain and zero lengths all give finite positions.
#[must_use]
pub fn two_bone_ik(root: Vec3, target: Vec3, l1: f32, l2: f32, pole: Vec3) -> TwoBoneSolution {
    let to_target = target - root;
    let distance = to_target.length();
    let dir = if distance > 1e-6 {
        to_target / distance
    } else {
        pole.try_normalize().unwrap_or(Vec3::Y)
    };
    let bend = {
        let p = pole - dir * pole.dot(dir);
        p.try_normalize().unwrap_or_else(|| any_perpendicular(dir))
    };
    let max = l1 + l2;
    let min = (l1 - l2).abs();
    let reached = distance <= max && distance >= min;
    let d = distance.clamp(min, max);
    if d <= 1e-6 || l1 <= 1e-6 {
        let mid = root + bend * l1;
        return TwoBoneSolution {
            mid,
            end: root + dir * d,
            reached,
        };
    }
    // Law of cosines at the root.
    let cos_a = ((l1 * l1 + d * d - l2 * l2) / (2.0 * l1 * d)).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let mid = root + (dir * cos_a + bend * sin_a) * l1;
    let end = root + dir * d;
    TwoBoneSolution { mid, end, reached }
}

/// The rotation taking the rest frame (`rest_dir`, `rest_side`) onto (`dir`, `side`):
/// `dir` is matched exactly; `side` fixes the roll about it. Inputs need not be unit or
/// orthogonal; degenerate sides fall back to any perpendicular.
#[must_use]
pub fn aim(rest_dir: Vec3, rest_side: Vec3, dir: Vec3, side: Vec3) -> Quat {
    let basis = |d: Vec3, s: Vec3| {
        let d = d.try_normalize().unwrap_or(Vec3::Y);
        let s = (s - d * s.dot(d))
            .try_normalize()
            .unwrap_or_else(|| any_perpendicular(d));
        Mat3::from_cols(d, s, d.cross(s))
    };
    let rest = basis(rest_dir, rest_side);
    let now = basis(dir, side);
    Quat::from_mat3(&(now * rest.transpose())).normalize()
}

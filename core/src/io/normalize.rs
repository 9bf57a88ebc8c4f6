//! Turns any capture into Ringside's canonical clip: metres, Y up, 60 Hz, continuous
//! quaternions, with the decisions taken recorded in an [`ImportReport`](crate::io::capture::ImportReport).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::kinematics::fk::rest_pose;
use crate::kinematics::local_frame::horizontal;
use crate::rig::clip::Clip;
use crate::rig::roles::{JointRole, RoleTable};

/// The canonical frame rate of every normalized clip.
pub const CANONICAL_FPS: f64 = 60.0;

/// A length unit a capture may use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    /// Metres (MVNX, many game exports).
    Metre,
    /// Centimetres (Xsens BVH, Motion Builder).
    Centimetre,
    /// Millimetres (optical systems).
    Millimetre,
    /// Inches.
    Inch,
    /// CMU BVH conversions: 1 unit = 1/0.45 inch = 0.056444 m.
    Cmu,
}

impl LengthUnit {
    /// Every unit, in the order they are reported.
    pub const ALL: [LengthUnit; 5] = [
        LengthUnit::Metre,
        LengthUnit::Centimetre,
        LengthUnit::Millimetre,
        LengthUnit::Inch,
        LengthUnit::Cmu,
    ];

    /// Metres per unit.
    #[must_use]
    pub fn metres(self) -> f64 {
        match self {
            LengthUnit::Metre => 1.0,
            LengthUnit::Centimetre => 0.01,
            LengthUnit::Millimetre => 0.001,
            LengthUnit::Inch => 0.0254,
            LengthUnit::Cmu => 0.0254 / 0.45,
        }
    }

    /// Short name (`m`, `cm`, `mm`, `in`, `cmu`).
    #[must_use]
    pub fn symbol(self) -> &'static str {
        match self {
            LengthUnit::Metre => "m",
            LengthUnit::Centimetre => "cm",
            LengthUnit::Millimetre => "mm",
            LengthUnit::Inch => "in",
            LengthUnit::Cmu => "cmu",
        }
    }

    /// Parses `m`, `cm`, `mm`, `in`/`inch`, `cmu`.
    #[must_use]
    pub fn parse(text: &str) -> Option<Self> {
        let t = text.trim().to_ascii_lowercase();
        Self::ALL
            .iter()
            .copied()
            .find(|u| u.symbol() == t)
            .or(match t.as_str() {
                "metre" | "meter" | "metres" | "meters" => Some(LengthUnit::Metre),
                "centimetre" | "centimeter" => Some(LengthUnit::Centimetre),
                "inch" | "inches" => Some(LengthUnit::Inch),
                _ => None,
            })
    }
}

/// The adult standing height unit detection aims for, metres.
pub const TYPICAL_HEIGHT_M: f64 = 1.75;

/// Options of normalization.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NormalizeOptions {
    /// Target frame rate, Hz (default 60).
    pub target_fps: f64,
    /// Force a unit instead of detecting it from the standing height.
    pub unit: Option<LengthUnit>,
}

impl Default for NormalizeOptions {
    fn default() -> Self {
        Self {
            target_fps: CANONICAL_FPS,
            unit: None,
        }
    }
}

/// What normalization decided and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitDecision {
    /// The unit chosen.
    pub unit: LengthUnit,
    /// Metres per file unit.
    pub metres_per_unit: f64,
    /// Rest-pose height in file units.
    pub height_units: f64,
    /// Standing height after scaling, metres.
    pub standing_height_m: f64,
    /// One sentence saying why.
    pub reason: String,
}

/// Rest-pose height (top of the highest joint or end site minus the lowest, along Y),
/// file units.
#[must_use]
pub fn rest_height(clip: &Clip) -> f64 {
    let pose = rest_pose(clip);
    let mut lo = f32::INFINITY;
    let mut hi = f32::NEG_INFINITY;
    for j in 0..clip.joint_count() {
        for p in [pose.world_positions[j], pose.end_site_position(clip, j)] {
            lo = lo.min(p.y);
            hi = hi.max(p.y);
        }
    }
    if hi >= lo { f64::from(hi - lo) } else { 0.0 }
}

/// Bone lengths from ankle to the top of the head per unit of standing height: thigh and
/// shin, then the spine chain from the hips to the head and the head's end site. Measured
/// on the upright rest poses of the real captures beside the repository (Xsens BVH and
/// MVNX, CMU, `MocapBank`, a 100 Hz boxing take): 0.949-0.964 of the rest pose's height (the
/// ankle's height and the hip joint's drop below the pelvis are the rest; `cargo test -p
/// ringside_tests --test import_real bone -- --nocapture`).
pub const BONE_CHAIN_PER_HEIGHT: f64 = 0.955;

/// Standing height in file units estimated from bone lengths alone (see
/// [`BONE_CHAIN_PER_HEIGHT`]), which do not depend on the rest pose: a rig whose rest pose
/// lays its bones along X measures a few units tall there but not here. `None` when the
/// roles do not reach from a foot to the head through the hips.
#[must_use]
pub fn bone_height(clip: &Clip, roles: &RoleTable) -> Option<f64> {
    let joints = &clip.skeleton.joints;
    let length = |j: usize| f64::from(joints[j].offset.length());
    let hips = roles.get(JointRole::Hips)?;
    let legs = [
        (JointRole::LeftLowerLeg, JointRole::LeftFoot),
        (JointRole::RightLowerLeg, JointRole::RightFoot),
    ];
    let leg = legs
        .iter()
        .filter_map(|(knee, ankle)| Some(length(roles.get(*knee)?) + length(roles.get(*ankle)?)))
        .reduce(f64::max)?;
    // From the head up its parents to the hips.
    let head = roles.get(JointRole::Head)?;
    let mut trunk = joints[head].end_site.map_or(0.0, |e| f64::from(e.length()));
    let mut j = head;
    while j != hips {
        trunk += length(j);
        j = joints[j].parent?;
    }
    let chain = leg + trunk;
    (chain.is_finite() && chain > 0.0).then_some(chain / BONE_CHAIN_PER_HEIGHT)
}

/// [`decide_unit`] on the rest pose's height, checked against the height the bone lengths
/// give (`bone_height_units`): where the two pick different units the rest pose is not
/// upright (bones along an axis, a lying or folded pose), and the bones decide, saying so.
#[must_use]
pub fn decide_unit_checked(
    rest_height_units: f64,
    bone_height_units: Option<f64>,
    forced: Option<LengthUnit>,
    known: Option<LengthUnit>,
) -> UnitDecision {
    let by_rest = decide_unit(rest_height_units, forced, known);
    if forced.is_some() || known.is_some() {
        return by_rest;
    }
    let Some(bones) = bone_height_units else {
        return by_rest;
    };
    let by_bones = decide_unit(bones, None, None);
    if by_bones.unit == by_rest.unit {
        return by_rest;
    }
    UnitDecision {
        reason: format!(
            "the rest pose stands only {rest_height_units:.2} units tall, but the bones from ankle to head make a person of {bones:.2} units, so the rest pose is not upright and the bones decide: {}",
            by_bones
                .reason
                .split_once("; ")
                .map_or(by_bones.reason.as_str(), |(_, why)| why)
        ),
        ..by_bones
    }
}

/// Chooses the unit whose scaled standing height is closest (in ratio) to an adult's.
#[must_use]
pub fn decide_unit(
    height_units: f64,
    forced: Option<LengthUnit>,
    known: Option<LengthUnit>,
) -> UnitDecision {
    let make = |unit: LengthUnit, reason: String| UnitDecision {
        unit,
        metres_per_unit: unit.metres(),
        height_units,
        standing_height_m: height_units * unit.metres(),
        reason,
    };
    if let Some(unit) = forced {
        return make(unit, format!("{} set by the user", unit.symbol()));
    }
    if let Some(unit) = known {
        return make(unit, format!("the format stores {}", unit.symbol()));
    }
    let score = |u: LengthUnit| (height_units * u.metres() / TYPICAL_HEIGHT_M).ln().abs();
    let best = LengthUnit::ALL
        .iter()
        .copied()
        .min_by(|a, b| score(*a).total_cmp(&score(*b)))
        .unwrap_or(LengthUnit::Metre);
    let alternatives: Vec<String> = LengthUnit::ALL
        .iter()
        .filter(|u| **u != best)
        .map(|u| format!("{} {:.2} m", u.symbol(), height_units * u.metres()))
        .collect();
    make(
        best,
        format!(
            "the skeleton stands {height_units:.2} units tall; as {} that is {:.2} m, the closest to an adult's {TYPICAL_HEIGHT_M} m (as {})",
            best.symbol(),
            height_units * best.metres(),
            alternatives.join(", ")
        ),
    )
}

/// Turns a whole clip by `r` about the origin: every offset and end site, every local
/// rotation (conjugated: `r q r^-1`) and the root path, so every joint's world position
/// becomes `r` times what it was, on every frame and in the rest pose.
pub fn rotate_clip(clip: &mut Clip, r: glam::Quat) {
    let inverse = r.inverse();
    for joint in &mut clip.skeleton.joints {
        joint.offset = r * joint.offset;
        if let Some(end) = &mut joint.end_site {
            *end = r * *end;
        }
    }
    for q in &mut clip.rotations {
        *q = (r * *q * inverse).normalize();
    }
    for p in &mut clip.root_positions {
        *p = r * *p;
    }
}

/// How a capture stands: the axis (of the six) along which its head is above its feet
/// over the take, from the motion rather than the file's convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpAxis {
    /// The up direction in file axes (a unit axis vector).
    pub up: Vec3,
    /// Name: `+Y`, `+Z`, `-X`, ...
    pub name: &'static str,
    /// Share of the head-over-feet vector along that axis (1: exactly along it).
    pub share: f64,
}

/// The six axis directions an up axis may take, with their names.
const AXES: [(Vec3, &str); 6] = [
    (Vec3::Y, "+Y"),
    (Vec3::Z, "+Z"),
    (Vec3::X, "+X"),
    (Vec3::NEG_Y, "-Y"),
    (Vec3::NEG_Z, "-Z"),
    (Vec3::NEG_X, "-X"),
];

/// The up axis from the head's mean position over the feet's on up to 200 frames spread
/// over the take; `None` without head and feet roles or frames, or when no axis holds at
/// least 0.7 of that vector (a capture lying down or tumbling).
#[must_use]
pub fn detect_up_axis(clip: &Clip, roles: &RoleTable) -> Option<UpAxis> {
    let head = roles.get(JointRole::Head)?;
    let feet = [
        roles.get(JointRole::LeftFoot)?,
        roles.get(JointRole::RightFoot)?,
    ];
    let frames = clip.frame_count();
    if frames == 0 {
        return None;
    }
    let step = frames.div_ceil(200).max(1);
    let mut pose = crate::kinematics::fk::Pose::default();
    let mut sum = Vec3::ZERO;
    for f in (0..frames).step_by(step) {
        crate::kinematics::fk::pose_at(clip, f, &mut pose);
        let p = &pose.world_positions;
        sum += p[head] - (p[feet[0]] + p[feet[1]]) * 0.5;
    }
    let length = sum.length();
    if !(length.is_finite() && length > 0.0) {
        return None;
    }
    let (up, name) = AXES
        .iter()
        .copied()
        .max_by(|a, b| a.0.dot(sum).total_cmp(&b.0.dot(sum)))?;
    let share = f64::from(up.dot(sum) / length);
    (share >= 0.7).then_some(UpAxis { up, name, share })
}

/// Scales every length of a clip (offsets, end sites, root path).
pub fn scale_clip(clip: &mut Clip, metres_per_unit: f64) {
    let s = metres_per_unit as f32;
    clip.skeleton.scale(s);
    for p in &mut clip.root_positions {
        *p *= s;
    }
}

/// Resamples a clip to `fps` by slerp on rotations and linear interpolation of the root,
/// after making quaternions continuous. Frame `i` of the result is at `i / fps` seconds;
/// the last frame is the last one inside the source's duration.
#[must_use]
pub fn resample(clip: &Clip, fps: f64) -> Clip {
    let mut source = clip.clone();
    source.make_quaternions_continuous();
    let src_frames = source.frame_count();
    // Exporters round the frame time to six decimals (0.016667 s for 60 Hz): treat rates
    // within 0.1 % of the target as the target rather than interpolating every frame.
    if (source.fps() - fps).abs() < 1e-3 * fps || src_frames < 2 {
        source.frame_time_s = 1.0 / fps;
        return source;
    }
    let n = source.joint_count();
    let duration = source.duration_s();
    let out_frames = (duration * fps + 1e-6).floor() as usize + 1;
    let mut rotations = Vec::with_capacity(out_frames * n);
    let mut root_positions: Vec<Vec3> = Vec::with_capacity(out_frames);
    for i in 0..out_frames {
        let s = (i as f64 / fps) / source.frame_time_s;
        let i0 = (s.floor() as usize).min(src_frames - 1);
        let i1 = (i0 + 1).min(src_frames - 1);
        let a = (s - i0 as f64).clamp(0.0, 1.0) as f32;
        let r0 = source.frame_rotations(i0);
        let r1 = source.frame_rotations(i1);
        if a == 0.0 || i0 == i1 {
            rotations.extend_from_slice(r0);
        } else {
            rotations.extend(r0.iter().zip(r1).map(|(q0, q1)| q0.slerp(*q1, a)));
        }
        root_positions.push(source.root_positions[i0].lerp(source.root_positions[i1], a));
    }
    let mut out = Clip {
        skeleton: source.skeleton,
        frame_time_s: 1.0 / fps,
        rotations,
        root_positions,
    };
    out.make_quaternions_continuous();
    out
}

/// Source frame nearest to output frame `i` after [`resample`] (for per-frame tracks such
/// as Xsens' contacts).
#[must_use]
pub fn nearest_source_frame(
    i: usize,
    fps: f64,
    source_frame_time_s: f64,
    source_frames: usize,
) -> usize {
    let s = (i as f64 / fps) / source_frame_time_s;
    (s.round() as usize).min(source_frames.saturating_sub(1))
}

/// How much the root's translation would have to be scaled for the supporting foot to hold
/// still: over up to 2,000 frame pairs, the lower foot of each frame (the one standing) is
/// taken as planted, and `s` minimizes its horizontal slide `|s dr + dq|` (dr the root's
/// move, dq the foot's move relative to the root; a least-squares fit). About 1 when the
/// root's translation is in the bones' unit; 100 when the file stores it in metres beside
/// centimetre bones. `None` when the feet move less than the legs are long relative to the
/// root, when the root's moves explain less than half of that (stepping in place: nothing
/// to tell from), or when the roles lack feet.
#[must_use]
pub fn root_translation_scale(clip: &Clip, roles: &RoleTable) -> Option<f64> {
    let feet = [
        roles.get(JointRole::LeftFoot)?,
        roles.get(JointRole::RightFoot)?,
    ];
    let leg = bone_height(clip, roles)? * 0.45;
    let frames = clip.frame_count();
    if frames < 3 {
        return None;
    }
    let step = (frames / 2000).max(1);
    let mut pose = crate::kinematics::fk::Pose::default();
    let mut next = crate::kinematics::fk::Pose::default();
    let (mut cross, mut travel, mut slide, mut path) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for f in (0..frames - 1).step_by(step) {
        if step == 1 && f > 0 {
            // Consecutive pairs: this frame was the last pair's second.
            std::mem::swap(&mut pose, &mut next);
        } else {
            crate::kinematics::fk::pose_at(clip, f, &mut pose);
        }
        crate::kinematics::fk::pose_at(clip, f + 1, &mut next);
        let p = &pose.world_positions;
        let standing = if p[feet[0]].y <= p[feet[1]].y {
            feet[0]
        } else {
            feet[1]
        };
        let dr = horizontal(clip.root_positions[f + 1] - clip.root_positions[f]);
        let dq = horizontal(
            (next.world_positions[standing] - clip.root_positions[f + 1])
                - (p[standing] - clip.root_positions[f]),
        );
        cross += f64::from(dr.dot(dq));
        travel += f64::from(dr.length_squared());
        slide += f64::from(dq.length_squared());
        path += f64::from(dq.length());
    }
    // The share of the foot's slide the fitted root motion explains.
    let explained = if travel > 0.0 && slide > 0.0 {
        cross * cross / (travel * slide)
    } else {
        0.0
    };
    (path * step as f64 > leg && explained > 0.5).then(|| -cross / travel)
}

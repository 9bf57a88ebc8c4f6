//! The sparring-session synthesizer: a procedural, deterministic 60 Hz boxing take on the
//! Xsens skeleton, with its ground truth, and optionally the suit artifacts a real capture has.
//!
//! Flow: [`script::plan`] decides every step and punch from the seed; a first pass poses
//! the torso (weight shifts, breathing, twist coupled to punches) so each punch target can be
//! placed within reach of its shoulder; a second pass solves arms and legs by two-bone IK
//! ([`crate::kinematics::ik`]) onto the wrist paths (minimum-jerk out and back) and the foot plants. The
//! artifact take re-runs the same script with sliding feet, jitter and root drift.

pub mod body;
pub mod params;
pub mod script;
pub mod truth;

use std::f32::consts::PI;
use std::io;
use std::path::{Path, PathBuf};

use glam::{Quat, Vec2, Vec3};

use crate::annotate::vocabulary::PunchKind;
use crate::io::bvh_write::xsens_bvh;
use crate::kinematics::fk::{Pose, pose_at};
use crate::kinematics::ik::{aim, two_bone_ik};
use crate::kinematics::local_frame::{LocalFrame, local_frame_of, yaw_of};
use crate::param_check::ParamError;
use crate::rig::clip::Clip;
use crate::rig::roles::{JointRole, RoleTable};
use crate::rig::side::Side;
use crate::rig::skeleton::Skeleton;
use crate::rng::Rng;
pub use params::{ArtifactParams, SynthParams};
use script::{PunchPlan, Script};
pub use truth::{ReachShortfall, Truth, TruthContacts, TruthPunch, TruthStep};

/// Forward lean of the hips in guard, radians.
const HIPS_LEAN: f32 = 0.08;

/// Frames per second of every synthesized take.
pub const FPS: f64 = 60.0;

/// A synthesized take: the take with artifacts, the same motion without them, and the truth.
#[derive(Clone, Debug)]
pub struct SynthTake {
    /// The take as a suit would record it (metres, Y up, 60 Hz).
    pub clip: Clip,
    /// The same motion without suit artifacts.
    pub clean: Clip,
    /// Roles of the skeleton.
    pub roles: RoleTable,
    /// Ground truth.
    pub truth: Truth,
}

fn min_jerk(t: f32) -> f32 {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// 0 -> 1 at the apex (minimum jerk) -> 0 at the end.
fn punch_bump(p: &PunchPlan, f: usize) -> f32 {
    if f <= p.start || f >= p.end {
        0.0
    } else if f <= p.apex {
        min_jerk((f - p.start) as f32 / (p.apex - p.start) as f32)
    } else {
        1.0 - min_jerk((f - p.apex) as f32 / (p.end - p.apex) as f32)
    }
}

/// The character-local frame the posed shoulders give (as
/// [`crate::kinematics::local_frame::local_frame_of`] finds it in the finished take).
fn shoulders_frame(poser: &Poser<'_>, joints: &Joints) -> LocalFrame {
    let across = poser.pos[joints.arm[1][0]] - poser.pos[joints.arm[0][0]];
    let facing = Vec3::Y.cross(across);
    let hips = poser.pos[joints.hips];
    LocalFrame {
        origin: Vec3::new(hips.x, 0.0, hips.z),
        yaw: yaw_of(facing),
    }
}

/// Indices of the joints the synthesizer drives.
struct Joints {
    hips: usize,
    spine: [usize; 4],
    neck: usize,
    head: usize,
    collar: [usize; 2],
    arm: [[usize; 3]; 2],
    leg: [[usize; 4]; 2],
}

impl Joints {
    fn new(roles: &RoleTable) -> Self {
        let r = |role| roles.joint(role);
        let arm = |s: Side| s.arm().map(r);
        let leg = |s: Side| s.leg().map(r);
        Self {
            hips: r(JointRole::Hips),
            spine: [
                JointRole::Spine,
                JointRole::Spine1,
                JointRole::Spine2,
                JointRole::Spine3,
            ]
            .map(r),
            neck: r(JointRole::Neck),
            head: r(JointRole::Head),
            collar: [r(JointRole::LeftShoulder), r(JointRole::RightShoulder)],
            arm: [arm(Side::Left), arm(Side::Right)],
            leg: [leg(Side::Left), leg(Side::Right)],
        }
    }
}

/// World rotations and positions built joint by joint (parents first).
struct Poser<'a> {
    skeleton: &'a Skeleton,
    rot: Vec<Quat>,
    pos: Vec<Vec3>,
}

impl Poser<'_> {
    fn place(&mut self, j: usize, world_rotation: Quat) {
        let joint = &self.skeleton.joints[j];
        if let Some(p) = joint.parent {
            self.pos[j] = self.pos[p] + self.rot[p] * joint.offset;
        }
        self.rot[j] = world_rotation;
    }

    fn locals(&self, out: &mut Vec<Quat>) {
        for (j, joint) in self.skeleton.joints.iter().enumerate() {
            out.push(match joint.parent {
                None => self.rot[j],
                Some(p) => (self.rot[p].inverse() * self.rot[j]).normalize(),
            });
        }
    }

    /// Two-bone IK for joints (a, b, c) onto `target` bending towards `pole`; sets the world
    /// rotations of a and b and places c.
    fn two_bone(&mut self, [a, b, c]: [usize; 3], target: Vec3, pole: Vec3, rest_side: Vec3) {
        let l1 = self.skeleton.joints[b].offset.length();
        let l2 = self.skeleton.joints[c].offset.length();
        let root = self.pos[a];
        let solution = two_bone_ik(root, target, l1, l2, pole);
        let r1 = aim(
            self.skeleton.joints[b].offset,
            rest_side,
            solution.mid - root,
            pole,
        );
        self.rot[a] = r1;
        self.pos[b] = root + r1 * self.skeleton.joints[b].offset;
        let r2 = aim(
            self.skeleton.joints[c].offset,
            rest_side,
            solution.end - self.pos[b],
            pole,
        );
        self.rot[b] = r2;
        self.pos[c] = self.pos[b] + r2 * self.skeleton.joints[c].offset;
    }
}

/// Per-frame state of one foot.
#[derive(Clone, Copy)]
struct FootState {
    xz: Vec2,
    yaw: f32,
    lift_m: f32,
    planted: bool,
    /// Progress of the current swing (0 when planted).
    swing_phase: f32,
}

fn foot_states(script: &Script, frames: usize) -> [Vec<FootState>; 2] {
    let mut out = [Vec::with_capacity(frames), Vec::with_capacity(frames)];
    for side in Side::BOTH {
        let i = side.index();
        let swings: Vec<_> = script.swings.iter().filter(|s| s.foot == side).collect();
        let mut xz = script::STANCE[i];
        let mut yaw = script::FOOT_YAW[i];
        let mut k = 0;
        for f in 0..frames {
            while k < swings.len() && f >= swings[k].land {
                xz = swings[k].to;
                yaw = swings[k].yaw.1;
                k += 1;
            }
            let state = match swings.get(k) {
                Some(s) if f > s.lift && f < s.land => {
                    let tau = (f - s.lift) as f32 / (s.land - s.lift) as f32;
                    let m = min_jerk(tau);
                    FootState {
                        xz: s.from.lerp(s.to, m),
                        yaw: s.yaw.0 + (s.yaw.1 - s.yaw.0) * m,
                        lift_m: s.height * (PI * tau).sin(),
                        planted: false,
                        swing_phase: tau,
                    }
                }
                _ => FootState {
                    xz,
                    yaw,
                    lift_m: 0.0,
                    planted: true,
                    swing_phase: 0.0,
                },
            };
            out[i].push(state);
        }
    }
    out
}

fn headings(script: &Script, frames: usize) -> Vec<f32> {
    // Each pivot's new heading holds from 20 frames before its landing; a centred 21-frame
    // mean turns the steps into ramps.
    let raw: Vec<f32> = (0..frames)
        .map(|f| {
            script
                .headings
                .iter()
                .take_while(|(frame, _)| f + 20 >= *frame)
                .last()
                .map_or(0.0, |(_, h)| *h)
        })
        .collect();
    (0..frames)
        .map(|f| {
            let lo = f.saturating_sub(10);
            let hi = (f + 10).min(frames - 1);
            raw[lo..=hi].iter().sum::<f32>() / (hi - lo + 1) as f32
        })
        .collect()
}

/// Inputs of one frame's pose that do not depend on the arms.
struct TorsoFrame {
    root: Vec3,
    hips_yaw: f32,
    twist: f32,
    /// The upper body's bend: horizontal direction times radians, spread over the spine.
    bend: Vec3,
    heading: f32,
}

/// The boxer's body as the synthesizer poses it: its skeleton, the joints it moves, the
/// planned feet and headings, and the proportions every pose is scaled by.
struct Body<'a> {
    skeleton: &'a Skeleton,
    joints: &'a Joints,
    feet: &'a [Vec<FootState>; 2],
    heading: &'a [f32],
    height_m: f32,
    /// Ankle above the floor when the foot is flat.
    ankle_height: f32,
    /// Hips above the floor in guard.
    hips_height: f32,
    /// Shoulder to wrist.
    arm_length: f32,
    breath_phase: f32,
}

impl<'a> Body<'a> {
    fn new(
        skeleton: &'a Skeleton,
        joints: &'a Joints,
        feet: &'a [Vec<FootState>; 2],
        heading: &'a [f32],
        height_m: f32,
        breath_phase: f32,
    ) -> Self {
        let leg_drop = {
            let l = &joints.leg[0];
            let toe = &skeleton.joints[l[3]];
            -(skeleton.joints[l[0]].offset.y
                + skeleton.joints[l[1]].offset.y
                + skeleton.joints[l[2]].offset.y
                + toe.offset.y
                + toe.end_site.map_or(0.0, |e| e.y))
        };
        let ankle_height = -(skeleton.joints[joints.leg[0][3]].offset.y
            + skeleton.joints[joints.leg[0][3]]
                .end_site
                .map_or(0.0, |e| e.y));
        Self {
            skeleton,
            joints,
            feet,
            heading,
            height_m,
            ankle_height,
            hips_height: 0.93 * leg_drop,
            arm_length: skeleton.joints[joints.arm[0][1]].offset.length()
                + skeleton.joints[joints.arm[0][2]].offset.length(),
            breath_phase,
        }
    }

    /// Every frame's torso for the planned `punches`: the hips between the feet (towards
    /// the planted one during a swing), breathing and sway, the punches' twist, bend and
    /// sink, and the hips lowered where a wide stance would over-stretch a leg.
    fn torso_frames(&self, punches: &[PunchPlan]) -> Vec<TorsoFrame> {
        let (joints, skeleton) = (self.joints, self.skeleton);
        (0..self.heading.len())
            .map(|f| {
                let t = f as f32 / FPS as f32;
                let [l, r] = [self.feet[0][f], self.feet[1][f]];
                let mut xz = (l.xz + r.xz) * 0.5;
                let mut dip = 0.0;
                for (me, other) in [(l, r), (r, l)] {
                    if !me.planted {
                        let bump = (PI * me.swing_phase).sin();
                        xz += (other.xz - xz) * 0.3 * bump;
                        dip += 0.012 * bump;
                    }
                }
                let twist: f32 = punches
                    .iter()
                    .filter(|p| f > p.start && f < p.end)
                    .map(|p| {
                        let amp = match p.kind {
                            PunchKind::Jab => 0.12,
                            PunchKind::Cross => 0.45,
                            PunchKind::Hook => 0.40,
                            PunchKind::Uppercut => 0.30,
                        } * if p.half { 0.5 } else { 1.0 };
                        -p.hand.sign() * amp * punch_bump(p, f)
                    })
                    .sum();
                let sway = 0.02 * (t * 0.7 + self.breath_phase).sin();
                let (bend, sink) = punches.iter().filter(|p| f > p.start && f < p.end).fold(
                    (Vec3::ZERO, 0.0),
                    |(b, s), p| {
                        let k = punch_bump(p, f);
                        (b + p.bend * k, s + p.sink_m * k)
                    },
                );
                let mut root = Vec3::new(
                    xz.x + sway,
                    self.hips_height + 0.004 * (2.0 * PI * 0.25 * t + self.breath_phase).sin()
                        - dip
                        - sink,
                    xz.y,
                );
                let hips_yaw = self.heading[f] - 0.45;
                // Lower the hips where a wide stance would over-stretch a leg (98 % of its length).
                let hips_rot = Quat::from_rotation_y(hips_yaw + 0.4 * twist)
                    * Quat::from_rotation_x(HIPS_LEAN);
                for (side, foot) in [(Side::Left, l), (Side::Right, r)] {
                    let [up, low, ankle, _] = joints.leg[side.index()];
                    let reach = 0.98
                        * (skeleton.joints[low].offset.length()
                            + skeleton.joints[ankle].offset.length());
                    let hip = root + hips_rot * skeleton.joints[up].offset;
                    let target = Vec3::new(foot.xz.x, self.ankle_height + foot.lift_m, foot.xz.y);
                    let horizontal = Vec2::new(hip.x - target.x, hip.z - target.z).length();
                    let max_drop = (reach * reach - horizontal * horizontal).max(0.0).sqrt();
                    let excess = (hip.y - target.y) - max_drop;
                    if excess > 0.0 {
                        root.y -= excess;
                    }
                }
                TorsoFrame {
                    root,
                    hips_yaw,
                    twist,
                    bend,
                    heading: self.heading[f],
                }
            })
            .collect()
    }

    /// Poses the hips, spine, neck, head and collars of `tf` and places the shoulders;
    /// `jitter` gives each joint's noise (identity for the clean take).
    fn pose_torso(&self, poser: &mut Poser<'_>, tf: &TorsoFrame, jitter: &mut dyn FnMut() -> Quat) {
        let (joints, skeleton) = (self.joints, self.skeleton);
        poser.pos[joints.hips] = tf.root;
        let lean = HIPS_LEAN;
        poser.place(
            joints.hips,
            Quat::from_rotation_y(tf.hips_yaw + 0.4 * tf.twist)
                * Quat::from_rotation_x(lean)
                * jitter(),
        );
        let bend_axis = Vec3::Y.cross(tf.bend).normalize_or_zero();
        let bend_rad = tf.bend.length();
        for (k, &s) in joints.spine.iter().enumerate() {
            let share = 0.4 + 0.15 * (k + 1) as f32;
            let bent = Quat::from_axis_angle(bend_axis, bend_rad * (k + 1) as f32 / 4.0);
            let q = bent
                * Quat::from_rotation_y(tf.hips_yaw + 0.2 + share * tf.twist)
                * Quat::from_rotation_x(lean + 0.03 * k as f32);
            poser.place(s, q * jitter());
        }
        let head = Quat::from_rotation_y(tf.heading - 0.1) * Quat::from_rotation_x(0.15);
        poser.place(
            joints.neck,
            poser.rot[joints.spine[3]].slerp(head, 0.5) * jitter(),
        );
        poser.place(joints.head, head * jitter());
        for c in joints.collar {
            poser.place(c, poser.rot[joints.spine[3]] * jitter());
        }
        for side in Side::BOTH {
            let a = joints.arm[side.index()][0];
            let p = skeleton.joints[a].parent.unwrap_or(0);
            poser.pos[a] = poser.pos[p] + poser.rot[p] * skeleton.joints[a].offset;
        }
    }

    /// Where `side`'s wrist rests in guard, in front of the posed chest.
    fn guard(&self, poser: &Poser<'_>, side: Side) -> Vec3 {
        let chest = poser.rot[self.joints.spine[3]];
        let lead = side == Side::Left;
        poser.pos[self.joints.neck]
            + chest
                * Vec3::new(
                    side.sign() * 0.10,
                    if lead { 0.07 } else { 0.05 },
                    if lead { 0.26 } else { 0.20 },
                )
                * (self.height_m / 1.78)
    }

    /// The shoulder of `side` with the torso of `tf` posed, without noise.
    fn shoulder_at(&self, poser: &mut Poser<'_>, tf: &TorsoFrame, side: Side) -> Vec3 {
        self.pose_torso(poser, tf, &mut || Quat::IDENTITY);
        poser.pos[self.joints.arm[side.index()][0]]
    }

    /// Aims every punch over `volume` (in the character-local frame of its apex, the
    /// shoulders'): a target beyond the arm's reach makes the upper body bend towards it
    /// (up to 0.8 rad over the spine) and a low one makes the hips sink, the torso posed
    /// again each round; then each target is brought within reach of its shoulder at the
    /// apex: up to 97 % of the arm, and at least 85 % for a straight punch (which ends near
    /// full extension; the lead hand's guard is already at about 60 %, so a shorter one is
    /// no punch to the detector or to a boxer) and 72 % for a hook or uppercut.
    fn aim_over_volume(
        &self,
        poser: &mut Poser<'_>,
        punches: &mut [PunchPlan],
        torso: &mut Vec<TorsoFrame>,
        volume: &crate::annotate::target_volume::TargetVolume,
    ) {
        let joints = self.joints;
        let aims: Vec<Vec3> = punches
            .iter()
            .map(|p| {
                self.pose_torso(poser, &torso[p.apex], &mut || Quat::IDENTITY);
                let lf = shoulders_frame(poser, joints);
                let local = volume.hand(p.hand.index()).grown(0.03).at(p.aim);
                lf.point_to_world(local)
            })
            .collect();
        let spine_m = (poser.pos[joints.neck] - poser.pos[joints.hips]).length();
        // Four rounds: each poses the bent torso and bends further by what is still missing.
        for _ in 0..4 {
            for (p, aim) in punches.iter_mut().zip(&aims) {
                let shoulder = self.shoulder_at(poser, &torso[p.apex], p.hand);
                let to = *aim - shoulder;
                let excess = to.length() - 0.9 * self.arm_length;
                let flat = Vec3::new(to.x, 0.0, to.z).normalize_or_zero();
                let bend = p.bend + flat * (excess / spine_m).max(0.0);
                p.bend = bend.clamp_length_max(0.8);
                p.sink_m = (p.sink_m + (shoulder.y - 0.25 - aim.y).max(0.0) * 0.5).min(0.1);
            }
            *torso = self.torso_frames(punches);
        }
        for (p, aim) in punches.iter_mut().zip(&aims) {
            let shoulder = self.shoulder_at(poser, &torso[p.apex], p.hand);
            let to = *aim - shoulder;
            let least = match p.kind {
                PunchKind::Jab | PunchKind::Cross if !p.half => 0.85,
                _ => 0.72,
            };
            let reach = to
                .length()
                .clamp(least * self.arm_length, 0.97 * self.arm_length);
            p.target = shoulder + to.normalize_or(Vec3::Z) * reach;
            p.beyond_reach_m = (to.length() - 0.97 * self.arm_length).max(0.0);
            self.pose_torso(poser, &torso[p.start], &mut || Quat::IDENTITY);
            p.from = self.guard(poser, p.hand);
        }
    }

    /// Narrow aiming (the first synthesizer's): every target within reach of its shoulder
    /// at the apex, at the planned height, offset and extension.
    fn aim_narrow(&self, poser: &mut Poser<'_>, punches: &mut [PunchPlan], torso: &[TorsoFrame]) {
        for p in punches {
            let shoulder = self.shoulder_at(poser, &torso[p.apex], p.hand);
            let h = torso[p.apex].heading;
            let origin = Vec3::new(torso[p.apex].root.x, 0.0, torso[p.apex].root.z);
            let desired_xz = script::heading_to_world(Vec2::new(p.lateral_m, 0.6), h);
            let desired = origin
                + Vec3::new(
                    desired_xz.x,
                    p.height_fraction * self.height_m,
                    desired_xz.y,
                );
            let dir = (desired - shoulder).normalize_or(Vec3::Z);
            p.target = shoulder + dir * p.extension * self.arm_length;
        }
    }

    /// Poses `side`'s arm at frame `f` of the posed torso `tf`: in guard, or on the way
    /// out to or back from a punch's target (`wide`: out from where the guard was when the
    /// punch started).
    #[allow(clippy::too_many_arguments)]
    fn pose_arm(
        &self,
        poser: &mut Poser<'_>,
        punches: &[PunchPlan],
        tf: &TorsoFrame,
        f: usize,
        side: Side,
        wide: bool,
        jitter: &mut dyn FnMut() -> Quat,
    ) {
        let joints = self.joints;
        let i = side.index();
        let mut wrist = self.guard(poser, side);
        let chest = poser.rot[joints.spine[3]];
        let mut pole = chest * Vec3::new(side.sign() * 0.5, -1.0, -0.3);
        for p in punches
            .iter()
            .filter(|p| p.hand == side && f > p.start && f < p.end)
        {
            let out = f <= p.apex;
            let s = if out {
                min_jerk((f - p.start) as f32 / (p.apex - p.start) as f32)
            } else {
                1.0 - min_jerk((f - p.apex) as f32 / (p.end - p.apex) as f32)
            };
            let arc = (PI * s).sin();
            let heading_rot = Quat::from_rotation_y(tf.heading);
            let offset = match p.kind {
                PunchKind::Hook => heading_rot * Vec3::new(side.sign() * 0.18, 0.04, -0.05),
                PunchKind::Uppercut => heading_rot * Vec3::new(0.0, -0.15, -0.02),
                _ => Vec3::ZERO,
            };
            // Over a wide volume, out from where the guard was when the punch started
            // (a torso that bends or sinks on the way does not curve the path), back
            // to where it is now; narrow punches follow the guard both ways.
            let from = if out && wide { p.from } else { wrist };
            wrist = from.lerp(p.target, s) + offset * arc * if out { 1.0 } else { 0.5 };
            if p.kind == PunchKind::Hook {
                pole = pole.lerp(chest * Vec3::new(side.sign(), -0.2, 0.0), punch_bump(p, f));
            }
        }
        poser.two_bone(
            joints.arm[i][..3].try_into().unwrap_or([0, 0, 0]),
            wrist,
            pole,
            Vec3::NEG_Y,
        );
        let hand = joints.arm[i][2];
        poser.rot[hand] = poser.rot[joints.arm[i][1]] * jitter();
    }

    /// Poses `side`'s leg at frame `f` onto its planned foot, moved by `slide` (the foot
    /// slide artifact; none for the clean take).
    fn pose_leg(
        &self,
        poser: &mut Poser<'_>,
        f: usize,
        side: Side,
        slide: Option<Vec2>,
        jitter: &mut dyn FnMut() -> Quat,
    ) {
        let (joints, skeleton) = (self.joints, self.skeleton);
        let i = side.index();
        let state = self.feet[i][f];
        let mut xz = state.xz;
        if let Some(s) = slide {
            xz += s;
        }
        let ankle = Vec3::new(xz.x, self.ankle_height + state.lift_m, xz.y);
        let foot_rot = Quat::from_rotation_y(state.yaw);
        let knee_dir = foot_rot * Vec3::new(side.sign() * 0.15, 0.0, 1.0);
        let [up, low, foot, toe] = joints.leg[i];
        let hip = up;
        let parent = skeleton.joints[hip].parent.unwrap_or(0);
        poser.pos[hip] = poser.pos[parent] + poser.rot[parent] * skeleton.joints[hip].offset;
        poser.two_bone([up, low, foot], ankle, knee_dir, Vec3::Z);
        poser.rot[foot] = foot_rot * jitter();
        poser.place(toe, poser.rot[foot]);
    }
}

/// Generates a take.
pub fn synthesize(params: &SynthParams) -> Result<SynthTake, ParamError> {
    params.validate()?;
    let frames = (params.minutes * 60.0 * FPS).round() as usize;
    if frames < 120 {
        return Err(ParamError::new(
            "minutes",
            params.minutes,
            format!("at least 2 s of take (gives {frames} frames)"),
        ));
    }
    let mut rng = Rng::new(params.seed);
    let skeleton = body::xsens_skeleton(params.height_m);
    let roles = body::xsens_roles();
    let joints = Joints::new(&roles);
    let mut script = script::plan(
        &mut rng,
        frames,
        params.artifacts.half_punch_fraction,
        params.target_volume.is_some(),
    );
    let feet = foot_states(&script, frames);
    let heading = headings(&script, frames);
    let body = Body::new(
        &skeleton,
        &joints,
        &feet,
        &heading,
        params.height_m,
        rng.range(0.0, 2.0 * PI),
    );
    let mut torso = body.torso_frames(&script.punches);
    let mut poser = Poser {
        skeleton: &skeleton,
        rot: vec![Quat::IDENTITY; skeleton.len()],
        pos: vec![Vec3::ZERO; skeleton.len()],
    };
    // Where every punch aims.
    match &params.target_volume {
        Some(volume) => body.aim_over_volume(&mut poser, &mut script.punches, &mut torso, volume),
        None => body.aim_narrow(&mut poser, &mut script.punches, &torso),
    }

    // Full poses, clean and with artifacts.
    let wide = params.target_volume.is_some();
    let art = params.artifacts;
    let slide: Vec<Vec2> = script
        .swings
        .iter()
        .map(|_| {
            let a = rng.range(0.0, 2.0 * PI);
            Vec2::new(a.cos(), a.sin()) * art.foot_slide_m * rng.range(0.5, 1.5)
        })
        .collect();
    let slides = slide_tracks(&script, &slide, frames);
    let drift_phase = rng.range(0.0, 2.0 * PI);
    let mut jitter_rng = Rng::new(params.seed.wrapping_mul(31).wrapping_add(7));
    let mut clips = Vec::new();
    for with_artifacts in [false, true] {
        let mut rotations = Vec::with_capacity(frames * skeleton.len());
        let mut root_positions = Vec::with_capacity(frames);
        let jitter_rad = art.jitter_deg.to_radians();
        let mut jitter = || {
            if with_artifacts && jitter_rad > 0.0 {
                let v = Vec3::new(
                    jitter_rng.normal(),
                    jitter_rng.normal(),
                    jitter_rng.normal(),
                ) * jitter_rad;
                Quat::from_scaled_axis(v)
            } else {
                Quat::IDENTITY
            }
        };
        for (f, tf) in torso.iter().enumerate() {
            body.pose_torso(&mut poser, tf, &mut jitter);
            for side in Side::BOTH {
                body.pose_arm(&mut poser, &script.punches, tf, f, side, wide, &mut jitter);
            }
            for side in Side::BOTH {
                let slide =
                    (with_artifacts && art.foot_slide_m > 0.0).then(|| slides[side.index()][f]);
                body.pose_leg(&mut poser, f, side, slide, &mut jitter);
            }
            poser.locals(&mut rotations);
            let mut root = tf.root;
            if with_artifacts {
                root.y += art.root_drift_m
                    * (2.0 * PI * f as f32 / (FPS as f32 * 37.0) + drift_phase).sin();
            }
            root_positions.push(root);
        }
        clips.push(Clip {
            skeleton: skeleton.clone(),
            frame_time_s: 1.0 / FPS,
            rotations,
            root_positions,
        });
    }
    let clip = clips.pop().unwrap_or_else(|| unreachable!());
    let clean = clips.pop().unwrap_or_else(|| unreachable!());
    let truth = make_truth(params, &script, &feet, &clean, &roles);
    Ok(SynthTake {
        clip,
        clean,
        roles,
        truth,
    })
}

/// Horizontal drift of each planted foot per frame (artifact), computed once: it grows
/// linearly over each contact up to that contact's slide, and is taken back during the next
/// swing so landings match the clean take; the final contact does not slide.
fn slide_tracks(script: &Script, slide: &[Vec2], frames: usize) -> [Vec<Vec2>; 2] {
    Side::BOTH.map(|side| {
        let mut out = vec![Vec2::ZERO; frames];
        let mut span_start = 0usize;
        for (idx, s) in script
            .swings
            .iter()
            .enumerate()
            .filter(|(_, s)| s.foot == side)
        {
            let contact_end = (s.lift + 1).min(frames);
            for (f, o) in out
                .iter_mut()
                .enumerate()
                .take(contact_end)
                .skip(span_start)
            {
                let tau = (f - span_start) as f32 / (s.lift - span_start).max(1) as f32;
                *o = slide[idx] * tau;
            }
            for (f, o) in out
                .iter_mut()
                .enumerate()
                .take(s.land.min(frames))
                .skip(s.lift + 1)
            {
                let tau = (f - s.lift) as f32 / (s.land - s.lift) as f32;
                *o = slide[idx] * (1.0 - min_jerk(tau));
            }
            span_start = s.land;
        }
        out
    })
}

fn make_truth(
    params: &SynthParams,
    script: &Script,
    feet: &[Vec<FootState>; 2],
    clean: &Clip,
    roles: &RoleTable,
) -> Truth {
    let frames = clean.frame_count();
    let mut pose = Pose::default();
    let mut wrists: [Vec<Vec3>; 2] = [Vec::with_capacity(frames), Vec::with_capacity(frames)];
    let mut frames_local = Vec::with_capacity(frames);
    for f in 0..frames {
        pose_at(clean, f, &mut pose);
        for side in Side::BOTH {
            wrists[side.index()].push(pose.world_positions[roles.joint(side.arm()[2])]);
        }
        frames_local.push(local_frame_of(&pose, roles));
    }
    let punches = script
        .punches
        .iter()
        .map(|p| {
            let w = &wrists[p.hand.index()];
            let peak = (p.start.max(1)..p.end.min(frames - 1))
                .map(|f| (w[f + 1] - w[f - 1]).length() * FPS as f32 / 2.0)
                .fold(0.0_f32, f32::max);
            TruthPunch {
                hand: p.hand,
                kind: p.kind,
                start: p.start,
                apex: p.apex,
                end: p.end,
                target_world: p.target.to_array(),
                target_local: frames_local[p.apex].point_to_local(p.target).to_array(),
                target_start_local: frames_local[p.start].point_to_local(p.target).to_array(),
                peak_wrist_speed_m_s: peak,
                half: p.half,
                beyond_reach_m: p.beyond_reach_m,
            }
        })
        .collect();
    let steps = script
        .swings
        .iter()
        .map(|s| TruthStep {
            foot: s.foot,
            lift: s.lift,
            land: s.land,
            displacement_m: (s.to - s.from).to_array(),
            direction: s.direction,
        })
        .collect();
    let contacts = TruthContacts {
        labels: [
            "LeftFoot_Heel",
            "LeftFoot_Toe",
            "RightFoot_Heel",
            "RightFoot_Toe",
        ]
        .map(str::to_owned),
        frames: [0, 0, 1, 1].map(|foot: usize| {
            feet[foot]
                .iter()
                .map(|s| if s.planted { '1' } else { '0' })
                .collect()
        }),
    };
    Truth {
        version: truth::TRUTH_VERSION,
        fps: FPS,
        frames,
        seed: params.seed,
        height_m: params.height_m,
        artifacts: params.artifacts,
        punches,
        steps,
        contacts,
    }
}

/// Path of the truth file beside a take: `take.bvh` -> `take.truth.json`.
#[must_use]
pub fn truth_path(take: &Path) -> PathBuf {
    take.with_extension("truth.json")
}

/// Writes the take (BVH, cm) and its truth file atomically; with `clean`, also
/// `NAME.clean.bvh`. Returns the paths written.
pub fn write_take(take: &SynthTake, path: &Path, clean: bool) -> io::Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    crate::io::atomic::write_atomic(path, xsens_bvh(&take.clip).as_bytes())?;
    written.push(path.to_owned());
    let truth = serde_json::to_vec_pretty(&take.truth).map_err(io::Error::other)?;
    let tp = truth_path(path);
    crate::io::atomic::write_atomic(&tp, &truth)?;
    written.push(tp);
    if clean {
        let cp = path.with_extension("clean.bvh");
        crate::io::atomic::write_atomic(&cp, xsens_bvh(&take.clean).as_bytes())?;
        written.push(cp);
    }
    Ok(written)
}

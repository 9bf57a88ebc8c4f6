//! What annotation reads from a clip before any threshold applies: the character-local
//! frame of every frame, each arm's extension and speed, the wrists, heels and toes.
//! Computed once per clip, so moving a threshold only re-runs the detectors.

use glam::Vec3;

use crate::annotate::params::AnnotationParams;
use crate::kinematics::fk::world_positions;
use crate::kinematics::local_frame::{LocalFrame, local_frames};
use crate::rig::clip::Clip;
use crate::rig::roles::RoleTable;
use crate::rig::side::Side;

/// Per-hand signals the punch detector works on (also drawn by the GUI).
#[derive(Clone, Debug, Default)]
pub struct ArmSignals {
    /// Shoulder-to-wrist distance over arm length, per frame.
    pub extension: Vec<f32>,
    /// Speed of the wrist relative to the shoulder in the character-local frame, m/s.
    pub speed_m_s: Vec<f32>,
    /// Wrist in world space, per frame.
    pub wrist_world: Vec<Vec3>,
}

/// Everything annotation derives from a clip before thresholds apply; computed once, so
/// re-annotating with new thresholds (a slider moving) only re-runs the cheap part.
#[derive(Clone, Debug, Default)]
pub struct AnnotationInput {
    /// Local frame per frame.
    pub frames: Vec<LocalFrame>,
    /// Left and right arm signals.
    pub arms: [ArmSignals; 2],
    /// Heel (ankle) position per foot per frame, world.
    pub heels: [Vec<Vec3>; 2],
    /// Toe position per foot per frame, world (empty where the rig has no toe joint).
    pub toes: [Vec<Vec3>; 2],
    /// Seconds per frame.
    pub frame_time_s: f64,
}

impl AnnotationInput {
    /// Computes the signals of a clip.
    #[must_use]
    pub fn new(clip: &Clip, roles: &RoleTable, params: &AnnotationParams) -> Self {
        let positions = world_positions(clip);
        let n = clip.joint_count();
        let frames = local_frames(clip, roles, params.facing_smoothing_frames);
        let count = clip.frame_count();
        let window = params.punch.speed_window_frames.max(1);
        let arms = Side::BOTH.map(|side| {
            let [upper, fore, hand] = side.arm().map(|r| roles.joint(r));
            let length = clip.skeleton.joints[fore].offset.length()
                + clip.skeleton.joints[hand].offset.length();
            let relative: Vec<Vec3> = (0..count)
                .map(|f| {
                    frames[f].vector_to_local(positions[f * n + hand] - positions[f * n + upper])
                })
                .collect();
            let extension = relative
                .iter()
                .map(|r| r.length() / length.max(1e-6))
                .collect();
            let speed_m_s = (0..count)
                .map(|f| {
                    let a = f.saturating_sub(window);
                    let b = (f + window).min(count.saturating_sub(1));
                    if b <= a {
                        0.0
                    } else {
                        (relative[b] - relative[a]).length()
                            / ((b - a) as f64 * clip.frame_time_s) as f32
                    }
                })
                .collect();
            let wrist_world = (0..count).map(|f| positions[f * n + hand]).collect();
            ArmSignals {
                extension,
                speed_m_s,
                wrist_world,
            }
        });
        let heels = Side::BOTH.map(|side| {
            let ankle = roles.joint(side.leg()[2]);
            (0..count).map(|f| positions[f * n + ankle]).collect()
        });
        let toes = Side::BOTH.map(|side| {
            roles.get(side.leg()[3]).map_or_else(Vec::new, |toe| {
                (0..count).map(|f| positions[f * n + toe]).collect()
            })
        });
        Self {
            frames,
            arms,
            heels,
            toes,
            frame_time_s: clip.frame_time_s,
        }
    }
}

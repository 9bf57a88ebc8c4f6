//! Non-destructive cleanup: trim, root height drift correction, and foot pinning by
//! two-bone IK during detected contacts. The source clip is never modified; the result is a
//! new clip made from the source plus [`CleanupParams`] (saved and re-applied by the take file).
//!
//! Bone lengths never change: only rotations and the root translation are edited.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::clip::Clip;
use crate::contacts::{ContactParams, ContactTrack, Span, detect_contacts};
use crate::fk::{Pose, pose_at};
use crate::ik::{aim, two_bone_ik};
use crate::metrics::{FootSkating, foot_skating};
use crate::roles::RoleTable;
use crate::side::Side;

/// A pinned effector within this height of its rest is put exactly at rest, metres.
const REST_BAND_M: f32 = 0.005;

/// Most re-detections of contacts on the pinned result before cleanup settles.
const MAX_REDETECTIONS: usize = 3;

/// Where a pinned foot is held during a contact span.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Anchor {
    /// Where the foot was when the span began.
    SpanStart,
    /// The foot's mean position over the span.
    SpanMean,
}

/// A frame range `start..end` (end exclusive).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameRange {
    /// First frame kept.
    pub start: usize,
    /// One past the last frame kept.
    pub end: usize,
}

/// Everything cleanup does, with documented defaults.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CleanupParams {
    /// Contact detection thresholds.
    pub contacts: ContactParams,
    /// Pin planted feet with IK (true).
    pub pin_feet: bool,
    /// Anchor of a pinned foot (span mean).
    pub anchor: Anchor,
    /// Frames over which pinning blends in before and out after a span (10); the blend carries
    /// the span edge's correction, fading it, so the foot never jumps back to where it slid.
    pub blend_frames: usize,
    /// Move the root so the lowest planted foot rests on its resting height (true).
    pub fix_root_height: bool,
    /// Half-width of the smoothing of that correction, frames (15).
    pub root_smoothing_frames: usize,
    /// Extra vertical offset of the whole take, metres (0).
    pub floor_offset_m: f32,
    /// Frames kept; `None` keeps all.
    pub trim: Option<FrameRange>,
}

impl Default for CleanupParams {
    fn default() -> Self {
        Self {
            contacts: ContactParams::default(),
            pin_feet: true,
            anchor: Anchor::SpanMean,
            blend_frames: 10,
            fix_root_height: true,
            root_smoothing_frames: 15,
            floor_offset_m: 0.0,
            trim: None,
        }
    }
}

impl CleanupParams {
    /// Checks every field against a clip of `frames` frames.
    pub fn validate(&self, frames: usize) -> Result<(), String> {
        self.contacts.validate()?;
        if !self.floor_offset_m.is_finite() || self.floor_offset_m.abs() > 1.0 {
            return Err(format!(
                "floor_offset_m must be within +-1 m, got {}",
                self.floor_offset_m
            ));
        }
        if let Some(t) = self.trim {
            if t.start >= t.end {
                return Err(format!("trim range {}..{} is empty", t.start, t.end));
            }
            if t.end > frames {
                return Err(format!(
                    "trim range {}..{} ends after the last frame ({frames})",
                    t.start, t.end
                ));
            }
        }
        Ok(())
    }
}

/// The cleaned clip and what changed.
#[derive(Clone, Debug)]
pub struct CleanupResult {
    /// The cleaned clip.
    pub clip: Clip,
    /// Contacts detected on the (trimmed) source, which drove the pinning.
    pub contacts: ContactTrack,
    /// Skating of the trimmed source.
    pub before: FootSkating,
    /// Skating of the cleaned clip (judged with the same contact track).
    pub after: FootSkating,
    /// Per-frame pinning weight of each foot (left, right): 1 inside spans, blending at edges.
    pub pin_weights: [Vec<f32>; 2],
}

/// Cleans a clip.
pub fn clean(
    source: &Clip,
    roles: &RoleTable,
    params: &CleanupParams,
) -> Result<CleanupResult, String> {
    params.validate(source.frame_count())?;
    let mut clip = source.clone();
    if let Some(t) = params.trim {
        clip.trim(t.start, t.end);
    }
    let contacts = detect_contacts(&clip, roles, &params.contacts)?;
    let trimmed = clip.clone();
    let frames = clip.frame_count();

    if params.fix_root_height || params.floor_offset_m != 0.0 {
        let correction = if params.fix_root_height {
            root_correction(&clip, &contacts, params.root_smoothing_frames)
        } else {
            vec![0.0; frames]
        };
        for (p, c) in clip.root_positions.iter_mut().zip(correction) {
            p.y += c + params.floor_offset_m;
        }
    }

    // Pin with the detected spans, then re-detect on the result until the spans stop
    // changing: the cleaned take is then a fixed point of detection, so cleaning it again
    // finds the same spans and changes nothing.
    let mut used = contacts.clone();
    let (mut pinned, mut pin_weights) = if params.pin_feet {
        pin_feet(&clip, roles, &used, params)
    } else {
        (clip.clone(), [vec![0.0; frames], vec![0.0; frames]])
    };
    if params.pin_feet {
        for _ in 0..MAX_REDETECTIONS {
            let again = detect_contacts(&pinned, roles, &params.contacts)?;
            if again.planted == used.planted {
                break;
            }
            log::trace!(
                "cleanup: re-detection changed {} effector-frames",
                used.planted
                    .iter()
                    .flatten()
                    .zip(again.planted.iter().flatten())
                    .filter(|(a, b)| a != b)
                    .count()
            );
            used.planted = again.planted;
            (pinned, pin_weights) = pin_feet(&clip, roles, &used, params);
        }
    }
    let clip = pinned;
    let before = foot_skating(&trimmed, roles, &contacts);
    let after = foot_skating(&clip, roles, &contacts);
    debug_assert!(clip.is_consistent());
    Ok(CleanupResult {
        clip,
        contacts: used,
        before,
        after,
        pin_weights,
    })
}

/// Pins each foot during its contact spans (see [`CleanupParams`]); returns the new clip and
/// the per-frame pinning weight of each foot.
fn pin_feet(
    source: &Clip,
    roles: &RoleTable,
    contacts: &ContactTrack,
    params: &CleanupParams,
) -> (Clip, [Vec<f32>; 2]) {
    let mut clip = source.clone();
    let frames = clip.frame_count();
    let mut pin_weights = [vec![0.0; frames], vec![0.0; frames]];
    let rest = contacts.rest_height_m.clone();
    // Source tracks (the legs do not move each other, so one FK serves both feet): anchors
    // and the corrections blend zones carry come from here.
    let (source_rotations, source_positions) = crate::fk::world_transforms(source);
    let n = clip.joint_count();
    for side in Side::BOTH {
        let heel = 2 * side.index();
        let toe = heel + 1;
        let [up, low, foot, toe_joint] = side.leg().map(|r| roles.get(r));
        let (Some(up), Some(low), Some(foot)) = (up, low, foot) else {
            continue;
        };
        let has_toe = toe_joint.is_some() && contacts.joints[toe] != contacts.joints[heel];
        let heel_spans = contacts.spans(heel);
        let toe_spans = if has_toe {
            contacts.spans(toe)
        } else {
            Vec::new()
        };
        let heel_anchor = anchors(&source_positions, n, foot, &heel_spans, params.anchor);
        let toe_anchor =
            toe_joint.map(|t| anchors(&source_positions, n, t, &toe_spans, params.anchor));
        let heel_w = weights(frames, &heel_spans, params.blend_frames);
        let toe_w = weights(frames, &toe_spans, params.blend_frames);
        let at = |f: usize, j: usize| source_positions[f * n + j];
        for f in 0..frames {
            let hp = heel_w[f];
            let tp = toe_w[f];
            let (wh, wt) = (hp.weight, tp.weight);
            pin_weights[side.index()][f] = wh.max(wt);
            if wh <= 0.0 && wt <= 0.0 {
                continue;
            }
            let l1 = clip.skeleton.joints[low].offset.length();
            let l2 = clip.skeleton.joints[foot].offset.length();
            let hip = source_positions[f * n + up];
            let knee = source_positions[f * n + low];
            let ankle = source_positions[f * n + foot];
            // Horizontal position pinned; height pinned to rest while near it.
            let horizontal = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
            let mut target = if wh > 0.0 {
                ankle + horizontal(heel_anchor[hp.span] - at(hp.edge, foot)) * wh
            } else {
                ankle
            };
            target.y = pinned_height(target.y, rest[heel], REST_BAND_M * wh);
            // Keep the knee in the plane the original knee gives; a nearly straight leg
            // bends towards the toes so the plane never flips.
            let axis = (ankle - hip).normalize_or_zero();
            let bend = (knee - hip) - axis * (knee - hip).dot(axis);
            let pole = if bend.length() > 0.01 * (l1 + l2) {
                bend
            } else {
                toe_joint.map_or(Vec3::Z, |t| source_positions[f * n + t] - ankle)
            };
            let solved = two_bone_ik(hip, target, l1, l2, pole);
            let rot_up =
                aim(knee - hip, pole, solved.mid - hip, pole) * source_rotations[f * n + up];
            let rot_low = aim(ankle - knee, pole, solved.end - solved.mid, pole)
                * source_rotations[f * n + low];
            let mut rot_foot = source_rotations[f * n + foot];
            if let (Some(t), Some(anchor)) = (toe_joint, toe_anchor.as_ref())
                && wt > 0.0
            {
                let toe_now = source_positions[f * n + t] - ankle + solved.end;
                let mut want =
                    source_positions[f * n + t] + horizontal(anchor[tp.span] - at(tp.edge, t)) * wt;
                want.y = pinned_height(want.y, rest[toe], REST_BAND_M * wt);
                let turn = Quat::from_rotation_arc(
                    (toe_now - solved.end).normalize_or(Vec3::Z),
                    (want - solved.end).normalize_or(Vec3::Z),
                );
                rot_foot = turn * rot_foot;
            }
            let parent_of_up = clip.skeleton.joints[up]
                .parent
                .map_or(Quat::IDENTITY, |p| source_rotations[f * n + p]);
            let locals = clip.frame_rotations_mut(f);
            locals[up] = (parent_of_up.inverse() * rot_up).normalize();
            locals[low] = (rot_up.inverse() * rot_low).normalize();
            locals[foot] = (rot_low.inverse() * rot_foot).normalize();
        }
    }
    (clip, pin_weights)
}

/// Height of a pinned effector: its resting height while the source is within `band` of it,
/// above that the source height lowered by `band` (continuous, and never below rest).
fn pinned_height(source_y: f32, rest: f32, band: f32) -> f32 {
    rest + (source_y - rest - band).max(0.0)
}

/// Root height correction per frame: the lowest planted effector is brought to its resting
/// height; frames with no planted effector interpolate; the result is smoothed.
fn root_correction(clip: &Clip, contacts: &ContactTrack, smoothing: usize) -> Vec<f32> {
    let frames = clip.frame_count();
    let mut pose = Pose::default();
    let mut raw: Vec<Option<f32>> = Vec::with_capacity(frames);
    for f in 0..frames {
        pose_at(clip, f, &mut pose);
        let lowest = (0..contacts.joints.len())
            .filter(|&e| contacts.planted[e][f])
            .map(|e| pose.world_positions[contacts.joints[e]].y - contacts.rest_height_m[e])
            .min_by(f32::total_cmp);
        raw.push(lowest.map(|d| -d));
    }
    // Fill gaps by linear interpolation (constant at the ends).
    let known: Vec<usize> = (0..frames).filter(|&f| raw[f].is_some()).collect();
    let filled: Vec<f32> = if known.is_empty() {
        vec![0.0; frames]
    } else {
        let mut k = 0;
        (0..frames)
            .map(|f| {
                while k + 1 < known.len() && known[k + 1] <= f {
                    k += 1;
                }
                let a = known[k];
                let va = raw[a].unwrap_or(0.0);
                if f <= a || k + 1 == known.len() {
                    return va;
                }
                let b = known[k + 1];
                let vb = raw[b].unwrap_or(0.0);
                va + (vb - va) * (f - a) as f32 / (b - a) as f32
            })
            .collect()
    };
    if smoothing == 0 {
        return filled;
    }
    let mut prefix = vec![0.0_f64; frames + 1];
    for (i, v) in filled.iter().enumerate() {
        prefix[i + 1] = prefix[i] + f64::from(*v);
    }
    (0..frames)
        .map(|f| {
            let a = f.saturating_sub(smoothing);
            let b = (f + smoothing + 1).min(frames);
            ((prefix[b] - prefix[a]) / (b - a) as f64) as f32
        })
        .collect()
}

/// Anchor of each span from the source track: start or mean position (only its
/// horizontal part is used).
fn anchors(positions: &[Vec3], n: usize, joint: usize, spans: &[Span], mode: Anchor) -> Vec<Vec3> {
    spans
        .iter()
        .map(|s| match mode {
            Anchor::SpanStart => positions[s.start * n + joint],
            Anchor::SpanMean => {
                let sum: Vec3 = (s.start..s.end).map(|f| positions[f * n + joint]).sum();
                sum / (s.end - s.start) as f32
            }
        })
        .collect()
}

/// Pinning of one frame: weight (1 inside a span, the carried fraction in a blend zone), the
/// span, and the span frame whose correction a blend-zone frame carries.
#[derive(Clone, Copy)]
struct Pin {
    weight: f32,
    span: usize,
    edge: usize,
}

/// Per frame, the pinning. A blend zone of up to `blend` frames (never more than half the
/// gap to the neighbouring span) carries its span edge's correction whole for its first
/// third, then fades it out by smoothstep: the foot leaves and meets the floor exactly as in
/// the source (so re-detecting contacts on the result finds the same spans), and the
/// correction is dissolved while the foot is up.
fn weights(frames: usize, spans: &[Span], blend: usize) -> Vec<Pin> {
    let mut out = vec![
        Pin {
            weight: 0.0,
            span: 0,
            edge: 0
        };
        frames
    ];
    for (k, s) in spans.iter().enumerate() {
        for (f, pin) in out.iter_mut().enumerate().take(s.end).skip(s.start) {
            *pin = Pin {
                weight: 1.0,
                span: k,
                edge: f,
            };
        }
        let gap_before = if k == 0 {
            s.start
        } else {
            s.start - spans[k - 1].end
        };
        let gap_after = spans.get(k + 1).map_or(frames - s.end, |n| n.start - s.end);
        for (d_max, edge, forward) in [
            (blend.min(gap_before / 2), s.start, false),
            (blend.min(gap_after / 2), s.end - 1, true),
        ] {
            for d in 1..=d_max {
                let x = d as f32 / (d_max + 1) as f32;
                let fade = ((x - 1.0 / 3.0) * 1.5).clamp(0.0, 1.0);
                let w = 1.0 - fade * fade * (3.0 - 2.0 * fade);
                let f = if forward { edge + d } else { edge - d };
                if f < frames && out[f].weight < w {
                    out[f] = Pin {
                        weight: w,
                        span: k,
                        edge,
                    };
                }
            }
        }
    }
    out
}

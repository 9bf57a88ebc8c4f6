//! Non-destructive cleanup: trim, root height drift correction, and foot pinning by
//! two-bone IK during detected contacts. The source clip is never modified; the result is a
//! new clip made from the source plus [`CleanupParams`] (saved and re-applied by the take file).
//!
//! Bone lengths never change: only rotations and the root translation are edited.
//! [`contacts`] finds the planted feet it pins, and [`metrics`] measures foot skating before
//! and after.

pub mod contacts;
pub mod metrics;

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::cleanup::contacts::{
    ContactParams, ContactTrack, Span, detect_contacts_on_tracks, effector_tracks_of, percentile,
};
use crate::cleanup::metrics::{FSE_HEIGHT_CM, FootSkating, foot_skating_on_tracks};
use crate::kinematics::ik::{aim, two_bone_ik};
use crate::kinematics::local_frame::horizontal;
use crate::param_check::{MAX_WINDOW_FRAMES, ParamError, count_within, within};
use crate::rig::clip::Clip;
use crate::rig::roles::RoleTable;
use crate::rig::side::Side;

/// Most rounds of pinning, root fit and re-detection before cleanup stops (it settles in
/// 6 to 12 on the test takes; the root's last tenths of a millimetre take the longest).
const MAX_REDETECTIONS: usize = 24;

/// Fraction of the leg's length a pin may stretch it to: a leg never locks straight, so its
/// knee keeps the plane it bends in.
const REACH: f32 = 0.999;

/// Root corrections smaller than this (metres) count as settled.
const ROOT_SETTLED_M: f32 = 1e-4;

/// Where a pinned foot is held during a contact span.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Anchor {
    /// Where the foot was when the span began.
    SpanStart,
    /// The foot's mean position over the span.
    SpanMean,
    /// The foot's median position over the span (per horizontal axis): frames where the
    /// source foot strays, or where a pin was out of the leg's reach, do not move it, so a
    /// cleaned take keeps its anchors when cleaned again.
    SpanMedian,
}

impl Anchor {
    /// Every choice, for menus.
    pub const ALL: [Self; 3] = [Self::SpanMedian, Self::SpanMean, Self::SpanStart];

    /// Short name for menus.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            Self::SpanStart => "span start",
            Self::SpanMean => "span mean",
            Self::SpanMedian => "span median",
        }
    }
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
#[serde(default, deny_unknown_fields)]
pub struct CleanupParams {
    /// Contact detection thresholds.
    pub contacts: ContactParams,
    /// Pin planted feet with IK (true).
    pub pin_feet: bool,
    /// Anchor of a pinned foot (span median).
    pub anchor: Anchor,
    /// Frames over which pinning blends in before and out after a span (10); the blend carries
    /// the span edge's correction, fading it, so the foot never jumps back to where it slid.
    pub blend_frames: usize,
    /// Move the root so the lowest planted foot rests on its resting height (true).
    pub fix_root_height: bool,
    /// Knot spacing of the piecewise-linear fit that smooths that correction, frames (120,
    /// 2 s at 60 Hz: suit drift is slow, and a finer fit would bob the body with each step).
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
            anchor: Anchor::SpanMedian,
            blend_frames: 10,
            fix_root_height: true,
            root_smoothing_frames: 120,
            floor_offset_m: 0.0,
            trim: None,
        }
    }
}

impl CleanupParams {
    /// Checks every field against a clip of `frames` frames.
    pub fn validate(&self, frames: usize) -> Result<(), ParamError> {
        self.contacts.validate()?;
        within("floor_offset_m", self.floor_offset_m, -1.0, 1.0)?;
        count_within("blend_frames", self.blend_frames, 0, MAX_WINDOW_FRAMES)?;
        count_within(
            "root_smoothing_frames",
            self.root_smoothing_frames,
            1,
            MAX_WINDOW_FRAMES,
        )?;
        if let Some(t) = self.trim {
            let range = format!("{}..{}", t.start, t.end);
            if t.start >= t.end {
                return Err(ParamError::new("trim", range, "a non-empty range"));
            }
            if t.end > frames {
                return Err(ParamError::new(
                    "trim",
                    range,
                    format!("within the clip's {frames} frames"),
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
    /// Contacts that drove the pinning: detected on the (trimmed) source, then re-detected
    /// on the result until they settled.
    pub contacts: ContactTrack,
    /// Skating of the trimmed source.
    pub before: FootSkating,
    /// Skating of the cleaned clip (judged with the same contact track).
    pub after: FootSkating,
    /// Per-frame pinning weight of each foot (left, right): 1 inside spans, blending at edges.
    pub pin_weights: [Vec<f32>; 2],
    /// Rounds of pinning, root fit and re-detection it took to settle.
    pub rounds: usize,
}

/// Cleans a clip.
pub fn clean(
    source: &Clip,
    roles: &RoleTable,
    params: &CleanupParams,
) -> Result<CleanupResult, ParamError> {
    params.validate(source.frame_count())?;
    let mut clip = source.clone();
    if let Some(t) = params.trim {
        clip.trim(t.start, t.end);
    }
    let frames = clip.frame_count();
    let n = clip.joint_count();
    // World transforms of the unpinned clip (one FK serves detection, pinning and the
    // skating measured before); root corrections below only shift them up or down.
    let (source_rotations, mut source_positions) = crate::kinematics::fk::world_transforms(&clip);
    let (joints, source_tracks) = effector_tracks_of(&source_positions, n, roles);
    let contacts =
        detect_contacts_on_tracks(joints, &source_tracks, clip.frame_time_s, &params.contacts)?;
    let before = foot_skating_on_tracks(&source_tracks, clip.frame_time_s, &contacts);

    // Pin with the detected contacts and fix the root height on the pinned result, then
    // re-detect until the contacts stop growing and the root stops moving. The cleaned take
    // is then a fixed point: cleaning it again finds contacts that are a subset of those
    // used (a foot not re-pinned stays where it is), the root fit of its own contacts is
    // zero (the fit is a projection), the span medians are the anchors its feet already
    // sit on, and blend zones carry what their span edges achieved, which is nothing.
    let mut used = contacts.clone();
    let mut pinned;
    let mut pin_weights;
    let mut tracks;
    let mut rounds = 0;
    loop {
        (pinned, pin_weights, tracks) = if params.pin_feet {
            pin_feet(
                &clip,
                (&source_rotations, &source_positions),
                roles,
                &used,
                params,
            )
        } else {
            let (_, tracks) = effector_tracks_of(&source_positions, n, roles);
            (clip.clone(), [vec![0.0; frames], vec![0.0; frames]], tracks)
        };
        let joints = used.joints.clone();
        // Contacts on the pinned result as it stands: the root fit reads these (not the
        // grown set pinning uses), as a second cleanup would.
        let mut again =
            detect_contacts_on_tracks(joints, &tracks, clip.frame_time_s, &params.contacts)?;
        let mut largest_correction = 0.0_f32;
        if params.fix_root_height {
            let correction = root_correction(&tracks, &again, params.root_smoothing_frames);
            for (f, c) in correction.iter().enumerate() {
                largest_correction = largest_correction.max(c.abs());
                clip.root_positions[f].y += c;
                pinned.root_positions[f].y += c;
                for p in &mut source_positions[f * n..(f + 1) * n] {
                    p.y += c;
                }
                for track in &mut tracks {
                    track[f].y += c;
                }
            }
        }
        // A few span-edge frames can flip back and forth between rounds (a limit cycle of
        // the hysteresis); after the first round contacts only grow, which settles.
        let grow_only = rounds >= 1;
        let (mut added, mut removed) = (0, 0);
        for (now, before) in again.planted.iter_mut().zip(&used.planted) {
            for (n, b) in now.iter_mut().zip(before) {
                match (*n, *b) {
                    (true, false) => added += 1,
                    (false, true) => {
                        removed += 1;
                        *n = grow_only;
                    }
                    _ => {}
                }
            }
        }
        log::trace!(
            "cleanup: re-detection added {added}, removed {removed} effector-frames, root moved up to {largest_correction} m"
        );
        let settled =
            added == 0 && (removed == 0 || grow_only) && largest_correction < ROOT_SETTLED_M;
        rounds += 1;
        if settled {
            break;
        }
        if rounds >= MAX_REDETECTIONS {
            log::debug!(
                "cleanup: stopped after {rounds} rounds (root still moving up to {largest_correction} m, {added} effector-frames added)"
            );
            break;
        }
        used = again;
    }
    if params.floor_offset_m != 0.0 {
        for p in &mut pinned.root_positions {
            p.y += params.floor_offset_m;
        }
        for p in tracks.iter_mut().flatten() {
            p.y += params.floor_offset_m;
        }
    }
    let clip = pinned;
    // `tracks` follow the result's root corrections and offset: they are its effector tracks.
    let after = foot_skating_on_tracks(&tracks, clip.frame_time_s, &contacts);
    debug_assert!(clip.is_consistent());
    Ok(CleanupResult {
        clip,
        contacts: used,
        before,
        after,
        pin_weights,
        rounds,
    })
}

/// One leg of the source clip, as pinning sees it: its joints, its bone lengths and the
/// source's transforms (the legs do not move each other, so one FK serves both feet).
struct Leg<'a> {
    positions: &'a [Vec3],
    rotations: &'a [Quat],
    /// Joints per frame.
    n: usize,
    up: usize,
    low: usize,
    foot: usize,
    toe: Option<usize>,
    /// Thigh and shin lengths.
    l1: f32,
    l2: f32,
    parent_of_up: Option<usize>,
}

impl Leg<'_> {
    /// Joint `j`'s source position at frame `f`.
    fn at(&self, f: usize, j: usize) -> Vec3 {
        self.positions[f * self.n + j]
    }

    /// The world rotation of the joint above the hip at frame `f`.
    fn above_hip(&self, f: usize) -> Quat {
        self.parent_of_up
            .map_or(Quat::IDENTITY, |p| self.rotations[f * self.n + p])
    }

    /// The leg's new local rotations (hip, knee, ankle) at frame `f` with the ankle moved
    /// by `heel_shift` and the toe by `toe_shift` (weights `wh` and `wt`), and how far the
    /// ankle and the toe moved horizontally.
    fn solve(
        &self,
        f: usize,
        heel_shift: Vec3,
        toe_shift: Vec3,
        wh: f32,
        wt: f32,
    ) -> ([Quat; 3], Vec3, Vec3) {
        let (l1, l2, n) = (self.l1, self.l2, self.n);
        let hip = self.at(f, self.up);
        let knee = self.at(f, self.low);
        let ankle = self.at(f, self.foot);
        // Horizontal positions pinned; heights are the source's. Where the heel is free
        // the toe's correction moves the whole foot (a foot resting on its toe keeps
        // its orientation); where both are pinned the foot turns towards the toe.
        let target = within_reach(
            hip,
            ankle,
            ankle + heel_shift + toe_shift * (1.0 - wh),
            REACH * (l1 + l2),
        );
        // Keep the knee in the plane the original knee gives; a nearly straight leg
        // bends towards the toes so the plane never flips.
        let axis = (ankle - hip).normalize_or_zero();
        let bend = (knee - hip) - axis * (knee - hip).dot(axis);
        let pole = if bend.length() > 0.01 * (l1 + l2) {
            bend
        } else {
            self.toe.map_or(Vec3::Z, |t| self.at(f, t) - ankle)
        };
        let solved = two_bone_ik(hip, target, l1, l2, pole);
        let rot_up =
            aim(knee - hip, pole, solved.mid - hip, pole) * self.rotations[f * n + self.up];
        let rot_low = aim(ankle - knee, pole, solved.end - solved.mid, pole)
            * self.rotations[f * n + self.low];
        let mut rot_foot = self.rotations[f * n + self.foot];
        let mut toe_moved = horizontal(solved.end - ankle);
        if let Some(t) = self.toe
            && wt > 0.0
            && wh > 0.0
        {
            let toe_now = self.at(f, t) - ankle + solved.end;
            // The toe goes to its pinned horizontal position at the height the foot's
            // length allows (toward it, level, if it is out of reach).
            let mut want = self.at(f, t) + toe_shift;
            let length = (toe_now - solved.end).length();
            let reach = horizontal(want - solved.end).length();
            let below = if toe_now.y <= solved.end.y { -1.0 } else { 1.0 };
            want.y = solved.end.y + below * (length * length - reach * reach).max(0.0).sqrt();
            let turn = Quat::from_rotation_arc(
                (toe_now - solved.end).normalize_or(Vec3::Z),
                (want - solved.end).normalize_or(Vec3::Z),
            );
            rot_foot = turn * rot_foot;
            toe_moved = horizontal(solved.end + turn * (toe_now - solved.end) - self.at(f, t));
        }
        let parent = self.above_hip(f);
        let locals = [
            (parent.inverse() * rot_up).normalize(),
            (rot_up.inverse() * rot_low).normalize(),
            (rot_low.inverse() * rot_foot).normalize(),
        ];
        (locals, horizontal(solved.end - ankle), toe_moved)
    }
}

/// Pins each foot during its contact spans (see [`CleanupParams`]); returns the new clip and
/// the per-frame pinning weight of each foot.
fn pin_feet(
    source: &Clip,
    (source_rotations, source_positions): (&[Quat], &[Vec3]),
    roles: &RoleTable,
    contacts: &ContactTrack,
    params: &CleanupParams,
) -> (Clip, [Vec<f32>; 2], Vec<Vec<Vec3>>) {
    let mut clip = source.clone();
    let frames = clip.frame_count();
    let mut pin_weights = [vec![0.0; frames], vec![0.0; frames]];
    let (_, mut tracks) = effector_tracks_of(source_positions, clip.joint_count(), roles);
    let rest = contacts.rest_height_m.clone();
    // Source transforms: anchors and the corrections blend zones carry come from here.
    let n = clip.joint_count();
    for side in Side::BOTH {
        let heel = 2 * side.index();
        let toe = heel + 1;
        let [up, low, foot, toe_joint] = side.leg().map(|r| roles.get(r));
        let (Some(up), Some(low), Some(foot)) = (up, low, foot) else {
            continue;
        };
        let leg = Leg {
            positions: source_positions,
            rotations: source_rotations,
            n,
            up,
            low,
            foot,
            toe: toe_joint,
            l1: clip.skeleton.joints[low].offset.length(),
            l2: clip.skeleton.joints[foot].offset.length(),
            parent_of_up: clip.skeleton.joints[up].parent,
        };
        let has_toe = toe_joint.is_some() && contacts.joints[toe] != contacts.joints[heel];
        let heel_spans = contacts.spans(heel);
        let toe_spans = if has_toe {
            contacts.spans(toe)
        } else {
            Vec::new()
        };
        let heel_anchor = anchors(source_positions, n, foot, &heel_spans, params.anchor);
        let toe_anchor =
            toe_joint.map(|t| anchors(source_positions, n, t, &toe_spans, params.anchor));
        // How high the foot's lowest effector is above its rest, per frame: blend zones
        // dissolve their correction while the foot is up.
        let clearance: Vec<f32> = (0..frames)
            .map(|f| {
                let heel_up = leg.at(f, foot).y - rest[heel];
                toe_joint.map_or(heel_up, |t| heel_up.min(leg.at(f, t).y - rest[toe]))
            })
            .collect();
        let heel_w = weights(&clearance, &heel_spans, params.blend_frames);
        let toe_w = weights(&clearance, &toe_spans, params.blend_frames);
        // What a span frame asks for: the horizontal move onto its anchor.
        let heel_wanted = |f: usize| horizontal(heel_anchor[heel_w[f].span] - leg.at(f, foot));
        let toe_wanted = |f: usize| match (toe_joint, toe_anchor.as_ref()) {
            (Some(t), Some(anchor)) => horizontal(anchor[toe_w[f].span] - leg.at(f, t)),
            _ => Vec3::ZERO,
        };
        // Span frames first: what each achieved (less than asked where the leg cannot reach)
        // is the correction its blend zone carries, so the foot never jumps at a span edge
        // and a cleaned take carries nothing when cleaned again.
        let in_heel_span = |f: usize| heel_w[f].weight > 0.0 && heel_w[f].edge == f;
        let in_toe_span = |f: usize| toe_w[f].weight > 0.0 && toe_w[f].edge == f;
        let mut achieved = vec![(Vec3::ZERO, Vec3::ZERO); frames];
        // A span frame's solution, kept for the second pass when it asks for the same.
        let mut first = vec![None; frames];
        for f in (0..frames).filter(|&f| in_heel_span(f) || in_toe_span(f)) {
            let (hp, tp) = (heel_w[f], toe_w[f]);
            let heel_shift = if hp.weight > 0.0 {
                heel_wanted(hp.edge) * hp.weight
            } else {
                Vec3::ZERO
            };
            let toe_shift = if tp.weight > 0.0 {
                toe_wanted(tp.edge) * tp.weight
            } else {
                Vec3::ZERO
            };
            let (locals, ankle_moved, toe_moved) =
                leg.solve(f, heel_shift, toe_shift, hp.weight, tp.weight);
            achieved[f] = (ankle_moved, toe_moved);
            first[f] = Some((heel_shift, toe_shift, locals));
        }
        for f in 0..frames {
            let (hp, tp) = (heel_w[f], toe_w[f]);
            let (wh, wt) = (hp.weight, tp.weight);
            pin_weights[side.index()][f] = wh.max(wt);
            if wh <= 0.0 && wt <= 0.0 {
                continue;
            }
            let heel_shift = if wh <= 0.0 {
                Vec3::ZERO
            } else if in_heel_span(f) {
                heel_wanted(f)
            } else {
                achieved[hp.edge].0 * wh
            };
            let toe_shift = if wt <= 0.0 {
                Vec3::ZERO
            } else if in_toe_span(f) {
                toe_wanted(f)
            } else {
                achieved[tp.edge].1 * wt
            };
            let [rot_up, rot_low, rot_foot] = match first[f] {
                Some((h, t, locals)) if h == heel_shift && t == toe_shift => locals,
                _ => leg.solve(f, heel_shift, toe_shift, wh, wt).0,
            };
            // The effectors where forward kinematics of the new rotations puts them (the
            // toe rides on the foot: the joints between keep their rotations).
            let world_up = leg.above_hip(f) * rot_up;
            let world_low = world_up * rot_low;
            let ankle = leg.at(f, up)
                + world_up * clip.skeleton.joints[low].offset
                + world_low * clip.skeleton.joints[foot].offset;
            let world_foot = world_low * rot_foot;
            for (e, &j) in contacts.joints.iter().enumerate().skip(heel).take(2) {
                if j == foot {
                    tracks[e][f] = ankle;
                } else if Some(j) == toe_joint {
                    let in_foot =
                        source_rotations[f * n + foot].inverse() * (leg.at(f, j) - leg.at(f, foot));
                    tracks[e][f] = ankle + world_foot * in_foot;
                }
            }
            let locals = clip.frame_rotations_mut(f);
            locals[up] = rot_up;
            locals[low] = rot_low;
            locals[foot] = rot_foot;
        }
    }
    (clip, pin_weights, tracks)
}

/// The pin target, or where the pin stops when the leg cannot reach it: as far from `from`
/// (the source ankle) towards `target` as a leg of length `reach` from `hip` allows. The
/// ankle keeps its height and is still reached, so pinning a cleaned take again leaves it
/// there (a leg pointed straight at an unreachable target would move on every cleanup).
fn within_reach(hip: Vec3, from: Vec3, target: Vec3, reach: f32) -> Vec3 {
    let a = from - hip;
    let d = target - from;
    let dd = d.length_squared();
    if (target - hip).length_squared() <= reach * reach || dd < 1e-12 {
        return target;
    }
    // |a + t d| = reach, the root with t >= 0; `from` within reach keeps it real.
    let ad = a.dot(d);
    let disc = (ad * ad - dd * (a.length_squared() - reach * reach)).max(0.0);
    let t = ((disc.sqrt() - ad) / dd).clamp(0.0, 1.0);
    from + d * t
}

/// Root height correction per frame: the lowest planted effector is brought to its resting
/// height (drift only: the correction has zero mean), through a least-squares fit of piecewise-linear segments with knots every
/// `spacing` frames (0: exact per frame). The fit is a projection, so the correction measured
/// on a corrected clip is zero: cleaning a cleaned take leaves its root where it is.
fn root_correction(tracks: &[Vec<Vec3>], contacts: &ContactTrack, spacing: usize) -> Vec<f32> {
    let frames = tracks.first().map_or(0, Vec::len);
    let raw: Vec<Option<f64>> = (0..frames)
        .map(|f| {
            (0..tracks.len())
                .filter(|&e| contacts.planted[e][f])
                .map(|e| tracks[e][f].y - contacts.rest_height_m[e])
                .min_by(f32::total_cmp)
                .map(|d| -f64::from(d))
        })
        .collect();
    if raw.iter().all(Option::is_none) {
        return vec![0.0; frames];
    }
    let spacing = spacing.max(1);
    let knots = frames.div_ceil(spacing) + 1;
    let fit = piecewise_linear_fit(&raw, spacing, knots);
    let fitted: Vec<f64> = (0..frames)
        .map(|f| {
            let k = f / spacing;
            let t = (f % spacing) as f64 / spacing as f64;
            fit[k] * (1.0 - t) + fit[(k + 1).min(knots - 1)] * t
        })
        .collect();
    // Resting heights are measured on the take itself, so only the drift around them is
    // corrected: the correction's mean over frames with a planted foot is zero. (The lowest
    // of several effectors sits below its own rest on average; correcting that bias would
    // raise the take a little more on every re-detection.)
    let (sum, count) = raw
        .iter()
        .zip(&fitted)
        .filter(|(r, _)| r.is_some())
        .fold((0.0, 0usize), |(s, n), (_, c)| (s + c, n + 1));
    let mean = sum / count as f64;
    fitted.iter().map(|c| (c - mean) as f32).collect()
}

/// Knot values of the least-squares piecewise-linear fit (knots every `spacing` frames) to
/// the known values of `raw`. Knots with no data in reach follow their neighbours linearly
/// (a first-difference penalty far too small to move knots that have data).
fn piecewise_linear_fit(raw: &[Option<f64>], spacing: usize, knots: usize) -> Vec<f64> {
    // Tridiagonal normal equations: sub[k] couples knots k-1 and k.
    let mut diag = vec![0.0_f64; knots];
    let mut sub = vec![0.0_f64; knots];
    let mut rhs = vec![0.0_f64; knots];
    for (f, value) in raw.iter().enumerate() {
        let Some(v) = value else { continue };
        let k = f / spacing;
        let t = (f % spacing) as f64 / spacing as f64;
        let (a, b) = (1.0 - t, t);
        diag[k] += a * a;
        rhs[k] += a * v;
        if k + 1 < knots {
            diag[k + 1] += b * b;
            sub[k + 1] += a * b;
            rhs[k + 1] += b * v;
        }
    }
    let penalty = 1e-9;
    for k in 1..knots {
        diag[k - 1] += penalty;
        diag[k] += penalty;
        sub[k] -= penalty;
    }
    // Thomas algorithm (the matrix is symmetric positive definite).
    let mut c = vec![0.0_f64; knots];
    let mut d = vec![0.0_f64; knots];
    for k in 0..knots {
        let lower = if k > 0 { sub[k] } else { 0.0 };
        let denom = diag[k] - if k > 0 { lower * c[k - 1] } else { 0.0 };
        c[k] = sub.get(k + 1).copied().unwrap_or(0.0) / denom;
        d[k] = (rhs[k] - if k > 0 { lower * d[k - 1] } else { 0.0 }) / denom;
    }
    let mut x = vec![0.0_f64; knots];
    for k in (0..knots).rev() {
        x[k] = d[k] - if k + 1 < knots { c[k] * x[k + 1] } else { 0.0 };
    }
    x
}

/// Anchor of each span from the source track: start, mean or median position (only its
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
            Anchor::SpanMedian => {
                let axis = |a: fn(Vec3) -> f32| {
                    let v: Vec<f32> = (s.start..s.end)
                        .map(|f| a(positions[f * n + joint]))
                        .collect();
                    percentile(&v, 50.0)
                };
                Vec3::new(axis(|p| p.x), 0.0, axis(|p| p.z))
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
/// gap to the neighbouring span) carries its span edge's correction and dissolves it as the
/// foot rises: the fade advances with `2^(h/H) - 1` of the foot's clearance `h` (H the
/// FSE's 2.5 cm; time alone where the foot never leaves the floor), so the correction is
/// carried whole while the foot is near the floor and dissolved while it is up, where moving
/// it costs no skating.
fn weights(clearance: &[f32], spans: &[Span], blend: usize) -> Vec<Pin> {
    let frames = clearance.len();
    let mut out = vec![
        Pin {
            weight: 0.0,
            span: 0,
            edge: 0
        };
        frames
    ];
    let lift = |f: usize| {
        let h = (clearance[f] * 100.0 / FSE_HEIGHT_CM).clamp(0.0, 1.0);
        2.0_f32.powf(h) - 1.0
    };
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
            let zone: Vec<usize> = (1..=d_max)
                .map(|d| if forward { edge + d } else { edge - d })
                .filter(|&f| f < frames)
                .collect();
            let total: f32 = zone.iter().map(|&f| lift(f)).sum();
            let mut done = 0.0;
            for (i, &f) in zone.iter().enumerate() {
                // Progress through the zone, 0 at the edge, 1 one frame past its end.
                let x = if total > 1e-3 {
                    done += lift(f);
                    done / total
                } else {
                    (i + 1) as f32 / (zone.len() + 1) as f32
                };
                let w = 1.0 - x * x * (3.0 - 2.0 * x);
                if out[f].weight < w {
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

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::{piecewise_linear_fit, within_reach};

    /// A reachable pin is kept; an unreachable one stops on the way at the source height,
    /// exactly at the leg's reach, and asking again from there moves nothing.
    #[test]
    fn pins_stop_at_the_legs_reach() {
        let hip = Vec3::new(0.0, 0.9, 0.0);
        let ankle = Vec3::new(0.1, 0.1, 0.0);
        let near = Vec3::new(0.2, 0.1, 0.0);
        assert_eq!(within_reach(hip, ankle, near, 0.85), near);
        let far = Vec3::new(0.6, 0.1, 0.2);
        let stop = within_reach(hip, ankle, far, 0.85);
        assert!(((stop - hip).length() - 0.85).abs() < 1e-5, "{stop}");
        assert!((stop.y - 0.1).abs() < 1e-6);
        // On the segment from the ankle towards the target.
        let t = (stop - ankle).length() / (far - ankle).length();
        assert!(t > 0.0 && t < 1.0);
        assert!((ankle + (far - ankle) * t - stop).length() < 1e-5);
        let again = within_reach(hip, stop, far, 0.85);
        assert!((again - stop).length() < 1e-5, "{again} {stop}");
        // A target on the ankle, or an ankle already out of reach, gives finite positions.
        assert_eq!(within_reach(hip, ankle, ankle, 0.85), ankle);
        assert!(within_reach(hip, far, far * 2.0, 0.5).is_finite());
    }

    /// The root fit reproduces a piecewise-linear signal with the same knots exactly and
    /// fits its own residual to zero (it is a projection), also across frames without data.
    #[test]
    fn the_root_fit_is_a_projection() {
        let frames = 100;
        let spacing = 10;
        let knots = frames / spacing + 1;
        let signal: Vec<Option<f64>> = (0..frames)
            .map(|f| (f % 37 > 5).then(|| 0.01 * f as f64 + (f as f64 * 0.3).sin() * 0.002))
            .collect();
        let fit = piecewise_linear_fit(&signal, spacing, knots);
        let at = |f: usize| {
            let t = (f % spacing) as f64 / spacing as f64;
            fit[f / spacing] * (1.0 - t) + fit[(f / spacing + 1).min(knots - 1)] * t
        };
        let residual: Vec<Option<f64>> =
            (0..frames).map(|f| signal[f].map(|v| v - at(f))).collect();
        let again = piecewise_linear_fit(&residual, spacing, knots);
        assert!(again.iter().all(|k| k.abs() < 1e-9), "{again:?}");
        let line: Vec<Option<f64>> = (0..frames).map(|f| Some(2.0 - 0.5 * f as f64)).collect();
        let fit = piecewise_linear_fit(&line, spacing, knots);
        for (k, v) in fit.iter().enumerate() {
            assert!(
                (v - (2.0 - 0.5 * (k * spacing) as f64)).abs() < 1e-6,
                "knot {k}: {v}"
            );
        }
    }
}

//! The detectors: punches from the wrist's motion relative to the shoulder in the
//! character-local frame, steps from the heel contact track.

use glam::Vec3;

use super::input::AnnotationInput;
use super::label::{Label, Origin, Track};
use super::params::{AnnotationParams, PunchParams, StepParams};
use super::punch_kind::classify_punch;
use crate::annotate::vocabulary::StepDirection;
use crate::cleanup::contacts::ContactTrack;
use crate::rig::side::Side;

/// Frames either side of the extension peak searched for the slowest frame (the apex).
const APEX_SEARCH_FRAMES: usize = 4;

/// A punch whose peak speed is low settles at this fraction of its peak instead.
const SLOW_SETTLE_FRACTION: f32 = 0.3;

/// Start and end of the punch around `apex`: back (and forward) down into the apex's speed
/// dip and through its slow frames, then through the outward (return) motion to where the
/// wrist's speed falls under `settle`.
fn punch_bounds(v: &[f32], ext: &[f32], apex: usize, settle: f32, limit: usize) -> (usize, usize) {
    let n = v.len();
    // Walk one way until the wrist settles; repeat while the arm is still more than half
    // way out from its guard extension (a slow punch can pause on its way).
    let guard = ext[apex.saturating_sub(limit)..(apex + limit).min(n)]
        .iter()
        .copied()
        .fold(f32::INFINITY, f32::min);
    let half_way = 0.5 * (ext[apex] + guard);
    let walk = |forward: bool| {
        let mut f = apex;
        let step = |f: usize| if forward { f + 1 } else { f - 1 };
        let can = |f: usize| {
            if forward {
                f + 1 < n && f - apex < limit
            } else {
                f > 0 && apex - f < limit
            }
        };
        loop {
            while can(f) && (v[step(f)] <= v[f] || v[f] < settle) {
                f = step(f);
            }
            while can(f) && v[f] >= settle {
                f = step(f);
            }
            let still_out = ext[f] > half_way;
            if !(still_out && can(f)) {
                return f;
            }
            f = step(f);
        }
    };
    (walk(false), walk(true))
}

/// Punches of one hand.
#[must_use]
pub fn detect_punches(input: &AnnotationInput, hand: Side, params: &PunchParams) -> Vec<Label> {
    let arm = &input.arms[hand.index()];
    let ext = &arm.extension;
    let v = &arm.speed_m_s;
    let n = ext.len();
    let mut out: Vec<Label> = Vec::new();
    if n < 3 {
        return out;
    }
    let mut f = 1;
    while f + 1 < n {
        // Apex candidates: local maxima of extension above the threshold.
        let is_peak =
            ext[f] >= params.extension_threshold && ext[f] >= ext[f - 1] && ext[f] > ext[f + 1];
        if !is_peak {
            f += 1;
            continue;
        }
        let peak = f;
        let apex = peak;
        let (mut s, mut e) = punch_bounds(
            v,
            ext,
            apex,
            params.settle_speed_m_s,
            params.max_duration_frames,
        );
        // A slow punch settles relative to its own speed.
        let peak_speed = v[s..=e].iter().copied().fold(0.0_f32, f32::max);
        if peak_speed * SLOW_SETTLE_FRACTION < params.settle_speed_m_s {
            (s, e) = punch_bounds(
                v,
                ext,
                apex,
                peak_speed * SLOW_SETTLE_FRACTION,
                params.max_duration_frames,
            );
        }
        // The wrist stops at its target: the apex is the frame near the extension peak where
        // the wrist is slowest in world space (extension plateaus there, and keeps growing
        // when the body moves on after the hit).
        let w = &arm.wrist_world;
        let world_speed = |f: usize| (w[(f + 1).min(n - 1)] - w[f.saturating_sub(1)]).length();
        let near =
            apex.saturating_sub(APEX_SEARCH_FRAMES).max(s)..=(apex + APEX_SEARCH_FRAMES).min(e);
        let apex = near
            .min_by(|a, b| world_speed(*a).total_cmp(&world_speed(*b)))
            .unwrap_or(apex);
        let peak_out = v[s..=apex].iter().copied().fold(0.0_f32, f32::max);
        let duration = e - s + 1;
        let gain = ext[apex] - ext[s].min(ext[e]);
        let fast_enough = peak_out >= params.lowest_speed();
        let shaped = duration >= params.min_duration_frames
            && duration <= params.max_duration_frames
            && gain >= params.extension_gain;
        let clear_of_previous = out
            .last()
            .is_none_or(|p| s >= p.end + params.min_gap_frames);
        if fast_enough && shaped && clear_of_previous {
            let speed_score = (peak_out / params.speed_threshold_m_s).min(1.0);
            let ext_score = ((ext[apex] - params.extension_threshold) / 0.2 + 0.5).clamp(0.0, 1.0);
            let mut label = Label {
                apex,
                confidence: speed_score * ext_score,
                ..Label::span(Track::punch(hand), s, e, Origin::Auto)
            };
            describe_punch(input, &mut label);
            out.push(label);
            f = e.max(peak + 1);
        } else {
            f = peak + 1;
        }
    }
    out
}

/// Steps of one foot from its heel contact spans.
#[must_use]
pub fn detect_steps(
    input: &AnnotationInput,
    contacts: &ContactTrack,
    foot: Side,
    params: &StepParams,
) -> Vec<Label> {
    let heel = 2 * foot.index();
    let spans = contacts.spans(heel);
    let mut out = Vec::new();
    for pair in spans.windows(2) {
        let lift = pair[0].end - 1;
        let land = pair[1].start;
        let swing = land - lift - 1;
        if swing < params.min_duration_frames || swing > params.max_duration_frames {
            continue;
        }
        let (direction, displacement) = step_motion(input, foot, lift, land, params);
        // A foot that turns in place (a pivot on the lead foot) barely moves its ankle.
        let pivot = params.pivot_angle_deg.to_radians();
        let foot_turn = foot_yaw_change(input, foot, lift, land);
        let turned_in_place = foot_turn.is_some_and(|t| t.abs() > pivot);
        let moved = glam::Vec2::from_array(displacement).length();
        if moved < params.min_displacement_m && !turned_in_place {
            continue;
        }
        out.push(Label {
            step_direction: Some(direction),
            displacement_m: Some(displacement),
            ..Label::span(Track::step(foot), lift, land, Origin::Auto)
        });
    }
    out
}

/// A step's direction (pivot, forward, back, left, right in the character's frame at lift)
/// and its horizontal displacement (x, z), world metres, from the heel at `lift` and `land`.
fn step_motion(
    input: &AnnotationInput,
    foot: Side,
    lift: usize,
    land: usize,
    params: &StepParams,
) -> (StepDirection, [f32; 2]) {
    let track = &input.heels[foot.index()];
    let d = track[land] - track[lift];
    let horizontal = Vec3::new(d.x, 0.0, d.z);
    let pivot = params.pivot_angle_deg.to_radians();
    let turn = wrapped(input.frames[land].yaw - input.frames[lift].yaw);
    let local = input.frames[lift].vector_to_local(horizontal);
    let direction = if turn.abs() > pivot || horizontal.length() < params.min_displacement_m {
        StepDirection::Pivot
    } else if local.z.abs() >= local.x.abs() {
        if local.z > 0.0 {
            StepDirection::Forward
        } else {
            StepDirection::Back
        }
    } else if local.x > 0.0 {
        StepDirection::Left
    } else {
        StepDirection::Right
    };
    (direction, [horizontal.x, horizontal.z])
}

/// Fills a punch label's target (the wrist at its apex, world and character-local), kind
/// and peak speed (start to apex) from the motion, as the detector does; its frames, origin
/// and confidence stay. Frames past the clip are clamped to its last frame.
pub fn describe_punch(input: &AnnotationInput, label: &mut Label) {
    let arm = &input.arms[label.track.side().index()];
    let Some(last) = arm.wrist_world.len().checked_sub(1) else {
        return;
    };
    let (start, apex) = (label.start.min(last), label.apex.min(last));
    let target = arm.wrist_world[apex];
    label.target_world = Some(target.to_array());
    label.target_local = Some(input.frames[apex].point_to_local(target).to_array());
    label.punch_kind = Some(classify_punch(input, label.track.side(), start, apex));
    label.peak_speed_m_s = arm.speed_m_s[start..=apex.max(start)]
        .iter()
        .copied()
        .fold(0.0_f32, f32::max);
}

/// Fills what the motion says about a label the user made or moved: a punch's target, kind
/// and peak speed ([`describe_punch`]); a step's direction and displacement. Its frames,
/// origin and confidence stay.
pub fn describe_label(input: &AnnotationInput, params: &StepParams, label: &mut Label) {
    if label.track.is_punch() {
        describe_punch(input, label);
        return;
    }
    let Some(last) = input.heels[0].len().checked_sub(1) else {
        return;
    };
    let (lift, land) = (label.start.min(last), label.end.min(last));
    let (direction, displacement) = step_motion(input, label.track.side(), lift, land, params);
    label.step_direction = Some(direction);
    label.displacement_m = Some(displacement);
}

/// How far `foot` turned about the vertical from `lift` to `land` (heel-to-toe direction),
/// radians; `None` without a toe joint.
fn foot_yaw_change(input: &AnnotationInput, foot: Side, lift: usize, land: usize) -> Option<f32> {
    let (heels, toes) = (&input.heels[foot.index()], &input.toes[foot.index()]);
    let yaw = |f: usize| {
        let d = *toes.get(f)? - heels[f];
        (d.x.abs() + d.z.abs() > 1e-4).then(|| d.x.atan2(d.z))
    };
    let change = yaw(land)? - yaw(lift)?;
    Some(wrapped(change))
}

/// An angle brought into [-pi, pi), radians.
fn wrapped(angle: f32) -> f32 {
    (angle + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU) - std::f32::consts::PI
}

/// All auto labels of a clip (ids 0; the label set numbers them).
pub fn detect_all(
    input: &AnnotationInput,
    contacts: &ContactTrack,
    params: &AnnotationParams,
) -> Result<Vec<Label>, crate::ParamError> {
    params.validate()?;
    let mut labels = Vec::new();
    for side in Side::BOTH {
        labels.extend(detect_punches(input, side, &params.punch));
    }
    for side in Side::BOTH {
        labels.extend(detect_steps(input, contacts, side, &params.step));
    }
    Ok(labels)
}

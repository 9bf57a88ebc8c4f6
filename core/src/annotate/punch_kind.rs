//! Punch kinds from the wrist's path (the thesis' punch-type table): in the character-local
//! frame of the punch's first frame, a straight punch runs close to the chord from start to
//! apex, a hook bows outward (away from the body's midline), an uppercut scoops up from
//! below the chord. A straight punch of the lead hand (the side whose foot is in front) is a jab,
//! of the rear hand a cross.

use glam::Vec3;

use super::input::AnnotationInput;
use super::vocabulary::PunchKind;
use crate::rig::side::Side;

/// A path counts as bowed when it strays from its chord by more than this share of the
/// chord's length (straight punches on the synthesizer's takes stray under 8 %, hooks and
/// uppercuts 15-100 %).
const BOW_FRACTION: f32 = 0.1;

/// The kind of the punch by `hand` from `start` to `apex`.
#[must_use]
pub fn classify_punch(input: &AnnotationInput, hand: Side, start: usize, apex: usize) -> PunchKind {
    let frame = &input.frames[start];
    let wrist = &input.arms[hand.index()].wrist_world;
    let path: Vec<Vec3> = (start..=apex.max(start))
        .map(|f| frame.point_to_local(wrist[f]))
        .collect();
    let chord = path[path.len() - 1] - path[0];
    let length = chord.length();
    let straight = || {
        let lead = Side::BOTH
            .into_iter()
            .max_by(|a, b| {
                let z = |s: Side| frame.point_to_local(input.heels[s.index()][start]).z;
                z(*a).total_cmp(&z(*b))
            })
            .unwrap_or(Side::Left);
        if hand == lead {
            PunchKind::Jab
        } else {
            PunchKind::Cross
        }
    };
    if length < 0.02 {
        return straight();
    }
    let along = chord / length;
    // The point of the path farthest from the chord, as an offset from it.
    let bow = path
        .iter()
        .map(|p| {
            let r = *p - path[0];
            r - along * r.dot(along)
        })
        .max_by(|a, b| a.length_squared().total_cmp(&b.length_squared()))
        .unwrap_or(Vec3::ZERO);
    let size = bow.length();
    if size <= BOW_FRACTION * length {
        return straight();
    }
    // Character-local +x is the left side: outward is +x for the left hand, -x for the right.
    let outward = match hand {
        Side::Left => bow.x,
        Side::Right => -bow.x,
    };
    if -bow.y > 0.5 * size {
        PunchKind::Uppercut
    } else if outward > 0.4 * size {
        PunchKind::Hook
    } else {
        straight()
    }
}

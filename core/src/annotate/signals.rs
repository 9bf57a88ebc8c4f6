//! Per-frame label signals for training, and label statistics for plots.

use serde::{Deserialize, Serialize};

use super::label::{Label, Track};
use crate::rig::side::Side;

/// Per-frame punch signals of one hand.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PunchSignal {
    /// 0 outside punches, rising linearly to 1 at the apex and back to 0 at the end.
    pub label: Vec<f32>,
    /// The active punch's character-local target, where a punch is active.
    pub target: Vec<Option<[f32; 3]>>,
}

/// Punch signals of both hands over `frames` frames.
#[must_use]
pub fn punch_signals(labels: &[Label], frames: usize) -> [PunchSignal; 2] {
    Side::BOTH.map(|hand| {
        let mut label = vec![0.0_f32; frames];
        let mut target = vec![None; frames];
        for l in labels.iter().filter(|l| l.track == Track::punch(hand)) {
            for f in l.start..=l.end.min(frames.saturating_sub(1)) {
                let v = if f <= l.apex {
                    if l.apex == l.start {
                        1.0
                    } else {
                        (f - l.start) as f32 / (l.apex - l.start) as f32
                    }
                } else if l.end == l.apex {
                    1.0
                } else {
                    (l.end - f) as f32 / (l.end - l.apex) as f32
                };
                if v >= label[f] {
                    label[f] = v;
                    target[f] = l.target_local;
                }
            }
        }
        PunchSignal { label, target }
    })
}

/// Counts and durations of a label set.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LabelStats {
    /// Punches per hand (left, right).
    pub punches: [usize; 2],
    /// Mean punch duration per hand, frames.
    pub mean_punch_frames: [f64; 2],
    /// Steps per foot.
    pub steps: [usize; 2],
    /// Mean step duration (lift to land), frames.
    pub mean_step_frames: f64,
    /// Punch targets per hand in character-local space (the dataset target scatter).
    pub targets_local: [Vec<[f32; 3]>; 2],
    /// Punch durations of all hands, frames (for histograms).
    pub punch_durations: Vec<usize>,
    /// Step durations, frames.
    pub step_durations: Vec<usize>,
    /// Punches per hand and kind (the thesis' punch-type table), in [`PunchKind::ALL`](crate::annotate::PunchKind::ALL)
    /// order; punches without a kind are in neither.
    pub by_kind: [[KindCount; 4]; 2],
}

/// How many punches of one kind and hand, and how long they take.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KindCount {
    /// Punches.
    pub count: usize,
    /// Mean duration, frames (0 without punches).
    pub mean_frames: f64,
}

/// Statistics of a label set.
#[must_use]
pub fn label_stats(labels: &[Label]) -> LabelStats {
    let mut s = LabelStats::default();
    let mut step_sum = 0usize;
    let mut punch_sum = [0usize; 2];
    for l in labels {
        let i = l.track.side().index();
        if l.track.is_punch() {
            s.punches[i] += 1;
            punch_sum[i] += l.duration_frames();
            s.punch_durations.push(l.duration_frames());
            if let Some(t) = l.target_local {
                s.targets_local[i].push(t);
            }
            if let Some(k) = l.punch_kind {
                let c = &mut s.by_kind[i][k.index()];
                c.count += 1;
                c.mean_frames += l.duration_frames() as f64;
            }
        } else {
            s.steps[i] += 1;
            step_sum += l.duration_frames();
            s.step_durations.push(l.duration_frames());
        }
    }
    for ((mean, count), sum) in s.mean_punch_frames.iter_mut().zip(s.punches).zip(punch_sum) {
        *mean = if count > 0 {
            sum as f64 / count as f64
        } else {
            0.0
        };
    }
    for c in s.by_kind.iter_mut().flatten() {
        if c.count > 0 {
            c.mean_frames /= c.count as f64;
        }
    }
    let steps = s.steps[0] + s.steps[1];
    s.mean_step_frames = if steps > 0 {
        step_sum as f64 / steps as f64
    } else {
        0.0
    };
    s
}

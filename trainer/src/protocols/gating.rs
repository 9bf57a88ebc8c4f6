//! Expert activations over a recorded take: the model run on the take's own rows (the row
//! builder of training, no feedback), one gating vector per frame, and what each expert is
//! most active for by label class (left punch, right punch, left step, right step, idle).

use ringside_core::annotate::{Label, Track};
use ringside_core::features::RowBuilder;
use ringside_core::features::dataset::{DatasetError, EdgeMode, LabelledClip, RecordedTake};

use crate::model::Model;

/// The label classes activations are grouped by: the four tracks, then frames no label
/// covers.
pub const CLASSES: [&str; 5] = [
    "left punch",
    "right punch",
    "left step",
    "right step",
    "idle",
];

/// Gating activations frame by frame.
#[derive(Clone, Debug, PartialEq)]
pub struct GatingTrace {
    /// The take's frames with a row (the features' window cuts the ends).
    pub frames: Vec<usize>,
    /// One activation per expert for each of those frames (each sums to 1).
    pub alpha: Vec<Vec<f32>>,
}

/// Runs `model` over every frame of `take` that has a row.
pub fn gating_over_take(
    model: &Model,
    take: &LabelledClip<'_>,
) -> Result<GatingTrace, DatasetError> {
    let layout = &model.header.dataset.layout;
    let recorded = RecordedTake::new(
        take.name,
        take.clip,
        take.roles,
        take.contacts,
        take.labels,
        EdgeMode::Skip,
    )?;
    let builder = RowBuilder::new(layout.clone());
    // The experts' weights come from the gating network alone.
    let mut predictor = model.predictor_on(1);
    let (mut x, mut g, mut y_row) = (Vec::new(), Vec::new(), Vec::new());
    let mut alpha = vec![0.0; model.network.dims.experts];
    let mut trace = GatingTrace {
        frames: Vec::new(),
        alpha: Vec::new(),
    };
    for f in recorded.row_frames(layout) {
        builder.build(&recorded, f, &mut x, &mut g, &mut y_row);
        predictor.gate(&g, &mut alpha);
        trace.frames.push(f);
        trace.alpha.push(alpha.clone());
    }
    Ok(trace)
}

/// Mean activation of each expert per class, and how many frames each class has.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassMeans {
    /// Frames of each class in [`CLASSES`] order (a frame under a punch and a step counts
    /// for both).
    pub frames: [usize; 5],
    /// `mean[e][c]`: expert `e`'s mean activation over class `c`'s frames (0 for a class
    /// without frames).
    pub mean: Vec<[f64; 5]>,
}

impl ClassMeans {
    /// The class expert `e` is most active for, against its own mean over all classes:
    /// the class whose mean is highest (`None` when no class has frames).
    #[must_use]
    pub fn favourite(&self, e: usize) -> Option<usize> {
        (0..CLASSES.len())
            .filter(|&c| self.frames[c] > 0)
            .max_by(|&a, &b| self.mean[e][a].total_cmp(&self.mean[e][b]))
    }
}

/// The classes frame `f` belongs to.
fn classes_of(labels: &[Label], f: usize) -> [bool; 5] {
    let mut member = [false; 5];
    for l in labels.iter().filter(|l| l.contains(f)) {
        let c = match l.track {
            Track::LeftPunch => 0,
            Track::RightPunch => 1,
            Track::LeftStep => 2,
            Track::RightStep => 3,
        };
        member[c] = true;
    }
    member[4] = !member.iter().any(|&m| m);
    member
}

/// Groups a trace's activations by the label classes of `labels`.
#[must_use]
pub fn class_means(trace: &GatingTrace, labels: &[Label]) -> ClassMeans {
    let experts = trace.alpha.first().map_or(0, Vec::len);
    let mut sums = vec![[0.0_f64; 5]; experts];
    let mut frames = [0usize; 5];
    for (f, alpha) in trace.frames.iter().zip(&trace.alpha) {
        let member = classes_of(labels, *f);
        for c in (0..5).filter(|&c| member[c]) {
            frames[c] += 1;
            for (e, a) in alpha.iter().enumerate() {
                sums[e][c] += f64::from(*a);
            }
        }
    }
    let mean = sums
        .iter()
        .map(|s| {
            std::array::from_fn(|c| {
                if frames[c] > 0 {
                    s[c] / frames[c] as f64
                } else {
                    0.0
                }
            })
        })
        .collect();
    ClassMeans { frames, mean }
}

/// The trace as CSV: `frame,expert_0,...`, one line per frame.
#[must_use]
pub fn trace_csv(trace: &GatingTrace) -> String {
    use std::fmt::Write as _;
    let experts = trace.alpha.first().map_or(0, Vec::len);
    let mut out = String::from("frame");
    for e in 0..experts {
        let _ = write!(out, ",expert_{e}");
    }
    out.push('\n');
    for (f, alpha) in trace.frames.iter().zip(&trace.alpha) {
        let _ = write!(out, "{f}");
        for a in alpha {
            let _ = write!(out, ",{a:.6}");
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ringside_core::annotate::Origin;

    fn label(track: Track, start: usize, end: usize) -> Label {
        Label::span(track, start, end, Origin::Auto)
    }

    #[test]
    fn means_group_frames_by_class_as_counted_by_hand() {
        // Frames 0-3; a left punch over 1-2, a right step over 2-3.
        let trace = GatingTrace {
            frames: vec![0, 1, 2, 3],
            alpha: vec![
                vec![1.0, 0.0],
                vec![0.8, 0.2],
                vec![0.4, 0.6],
                vec![0.0, 1.0],
            ],
        };
        let labels = [label(Track::LeftPunch, 1, 2), label(Track::RightStep, 2, 3)];
        let m = class_means(&trace, &labels);
        assert_eq!(m.frames, [2, 0, 0, 2, 1]);
        // Expert 0: left punch (0.8 + 0.4) / 2 = 0.6; right step (0.4 + 0) / 2 = 0.2; idle 1
        // (to 1e-6: the activations are f32).
        assert!((m.mean[0][0] - 0.6).abs() < 1e-6);
        assert!((m.mean[0][3] - 0.2).abs() < 1e-6);
        assert!((m.mean[0][4] - 1.0).abs() < 1e-6);
        assert_eq!(m.favourite(0), Some(4));
        // Expert 1: right step (0.6 + 1) / 2 = 0.8, its highest.
        assert!((m.mean[1][3] - 0.8).abs() < 1e-6);
        assert_eq!(m.favourite(1), Some(3));
        assert_eq!(
            trace_csv(&trace).lines().nth(2),
            Some("1,0.800000,0.200000")
        );
    }
}

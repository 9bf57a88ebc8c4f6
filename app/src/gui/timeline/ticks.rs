//! The scrubber row's frame ticks: a spacing that keeps labels apart at any zoom, and
//! their painting.

use egui::{Align2, Color32, FontId, Painter, Pos2, Stroke};

use super::Geometry;
use super::mapping::TimelineMapping;

/// Tick spacings offered, frames (1 s to 1 min at 60 Hz).
const SPACINGS: [usize; 5] = [60, 300, 600, 1800, 3600];

/// Smallest gap between ticks, points, so their numbers do not overlap.
const MIN_GAP_PX: f64 = 40.0;

/// The smallest spacing whose ticks lie at least [`MIN_GAP_PX`] apart (the largest when
/// none does).
#[must_use]
pub fn tick_spacing(px_per_frame: f64) -> usize {
    SPACINGS
        .into_iter()
        .find(|s| px_per_frame * *s as f64 > MIN_GAP_PX)
        .unwrap_or(SPACINGS[SPACINGS.len() - 1])
}

/// The frames that get a tick in the visible span, multiples of the spacing.
#[must_use]
pub fn tick_frames(mapping: &TimelineMapping, frames: usize) -> Vec<usize> {
    let step = tick_spacing(mapping.px_per_frame());
    let first = mapping.first_frame.max(0.0) as usize;
    let last = ((mapping.first_frame + mapping.visible_frames) as usize).min(frames);
    (first - first % step..=last).step_by(step).collect()
}

/// Paints the ticks and their frame numbers in row 0.
pub fn paint(painter: &Painter, geometry: &Geometry, mapping: &TimelineMapping, frames: usize) {
    let r0 = geometry.row_rect(0);
    for f in tick_frames(mapping, frames) {
        let x = mapping.frame_to_x(f as f64);
        painter.line_segment(
            [Pos2::new(x, r0.top()), Pos2::new(x, r0.bottom())],
            Stroke::new(1.0, Color32::from_gray(80)),
        );
        painter.text(
            Pos2::new(x + 2.0, r0.center().y),
            Align2::LEFT_CENTER,
            format!("{f}"),
            FontId::monospace(10.0),
            Color32::from_gray(160),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spacing_grows_as_the_view_zooms_out() {
        // 1 point per frame: 60 frames are 60 points apart, over the 40-point gap.
        assert_eq!(tick_spacing(1.0), 60);
        // 0.1 point per frame: 300 frames give 30 points, 600 give 60.
        assert_eq!(tick_spacing(0.1), 600);
        // Too far out for any spacing: the largest.
        assert_eq!(tick_spacing(0.001), 3600);
    }

    #[test]
    fn ticks_are_multiples_of_the_spacing_within_the_view() {
        let mapping = TimelineMapping {
            left_px: 0.0,
            width_px: 600.0,
            first_frame: 130.0,
            visible_frames: 600.0,
        };
        // 1 point per frame: spacing 60; the first tick at or before frame 130 is 120.
        assert_eq!(
            tick_frames(&mapping, 10_000),
            vec![120, 180, 240, 300, 360, 420, 480, 540, 600, 660, 720]
        );
        // The take ends at frame 400: no tick past it.
        assert_eq!(tick_frames(&mapping, 400).last(), Some(&360));
    }
}

//! The scrubber row's frame ticks: a spacing that keeps their numbers apart at any zoom
//! (from the widest number's measured width), and their painting.

use egui::{Align2, FontId, Painter, Pos2, Stroke};

use super::Geometry;
use super::mapping::TimelineMapping;

/// Tick spacings offered, frames (1 s to 10 min at 60 Hz); past the last, multiples of it.
const SPACINGS: [usize; 9] = [60, 300, 600, 1800, 3600, 7200, 18_000, 36_000, 72_000];

/// Space kept between one tick's number and the next tick, points.
const NUMBER_PAD_PX: f64 = 12.0;

/// The smallest spacing whose ticks lie more than `number_px` (the widest tick number's
/// width) plus a pad apart: numbers never run into one another, however far out the view
/// is zoomed (past the largest listed spacing, a multiple of it).
#[must_use]
pub fn tick_spacing(px_per_frame: f64, number_px: f64) -> usize {
    let gap = number_px + NUMBER_PAD_PX;
    SPACINGS
        .into_iter()
        .find(|s| px_per_frame * *s as f64 > gap)
        .unwrap_or_else(|| {
            let largest = SPACINGS[SPACINGS.len() - 1];
            let needed = gap / px_per_frame.max(1e-12);
            largest * ((needed / largest as f64).floor() as usize + 1)
        })
}

/// The frames that get a tick in the visible span, multiples of the spacing.
#[must_use]
pub fn tick_frames(mapping: &TimelineMapping, frames: usize, number_px: f64) -> Vec<usize> {
    let step = tick_spacing(mapping.px_per_frame(), number_px);
    let first = mapping.first_frame.max(0.0) as usize;
    let last = ((mapping.first_frame + mapping.visible_frames) as usize).min(frames);
    (first - first % step..=last).step_by(step).collect()
}

/// The tick numbers' font.
fn font() -> FontId {
    FontId::monospace(10.0)
}

/// Paints the ticks and their frame numbers in row 0 (`painter` clipped to the strip).
pub fn paint(painter: &Painter, geometry: &Geometry, mapping: &TimelineMapping, frames: usize) {
    let r0 = geometry.row_rect(0);
    // The widest number the take can show: its last frame.
    let number_px = f64::from(
        painter
            .layout_no_wrap(format!("{frames}"), font(), crate::gui::theme::TICK_TEXT)
            .size()
            .x,
    );
    for f in tick_frames(mapping, frames, number_px) {
        let x = mapping.frame_to_x(f as f64);
        painter.line_segment(
            [Pos2::new(x, r0.top()), Pos2::new(x, r0.bottom())],
            Stroke::new(1.0, crate::gui::theme::TICK),
        );
        painter.text(
            Pos2::new(x + 2.0, r0.center().y),
            Align2::LEFT_CENTER,
            format!("{f}"),
            font(),
            crate::gui::theme::TICK_TEXT,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spacing_grows_as_the_view_zooms_out_and_the_numbers_widen() {
        // Numbers 28 points wide need ticks over 40 points apart. 1 point per frame: 60
        // frames are 60 points apart.
        assert_eq!(tick_spacing(1.0, 28.0), 60);
        // 0.1 point per frame: 300 frames give 30 points, 600 give 60.
        assert_eq!(tick_spacing(0.1, 28.0), 600);
        // A 60-minute take (216,000 frames) on 1,000 points: 0.00463 points per frame;
        // 6-digit numbers 36 points wide need 48 points: 18,000 frames give 83.
        assert_eq!(tick_spacing(1000.0 / 216_000.0, 36.0), 18_000);
        // Wider numbers need wider spacing at the same zoom.
        assert_eq!(tick_spacing(0.1, 60.0), 1800);
        // Past the largest listed spacing, a multiple of it, still far enough apart.
        let s = tick_spacing(0.0001, 36.0);
        assert_eq!(s % 72_000, 0);
        assert!(0.0001 * s as f64 > 48.0, "{s}");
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
            tick_frames(&mapping, 10_000, 28.0),
            vec![120, 180, 240, 300, 360, 420, 480, 540, 600, 660, 720]
        );
        // The take ends at frame 400: no tick past it.
        assert_eq!(tick_frames(&mapping, 400, 28.0).last(), Some(&360));
    }
}

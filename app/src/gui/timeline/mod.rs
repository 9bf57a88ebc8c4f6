//! The timeline: a scrubber, one track per label kind, contact strips per foot effector
//! (ours, and Xsens' for MVNX), and, after a model ran over the take, a strip of each
//! expert's activation ([`super::experts`]). Wheel zooms, dragging the background pans, clicking seeks
//! and selects, dragging a label's edges or apex moves them (snapping, never over a
//! neighbour), double-click adds a label in the free frames.
//!
//! Split by concern: [`mapping`] (frame <-> pixel, zoom, pan), [`ticks`] (the scrubber's
//! numbers), [`tracks`] (painting labels and contacts) and [`dragging`] (pointer input);
//! this file lays out the rows and holds the state kept between frames.

pub mod dragging;
pub mod mapping;
pub mod ticks;
pub mod tracks;

use egui::{Align2, FontId, Painter, Pos2, Rect, Sense, Stroke, Ui, vec2};
use ringside_core::annotate::{Label, Origin, Track};

use self::dragging::{DragTarget, Preview};
use self::mapping::TimelineMapping;
use super::document::{Command, Document};
use ringside_trainer::gating::GatingTrace;

/// Height of one row, points.
pub const ROW: f32 = 18.0;
/// Width of the row names on the left, points.
const NAME_W: f32 = 110.0;
/// Space above the first row, points.
pub const TOP_PAD: f32 = 3.0;
/// Rows the expert activation strip takes, when there is one.
const EXPERT_ROWS: usize = 3;

/// Timeline state kept between frames.
#[derive(Debug, Default)]
pub struct TimelinePanel {
    /// The current view.
    pub mapping: Option<TimelineMapping>,
    drag: Option<DragTarget>,
    /// Preview of a label being dragged.
    preview: Option<Preview>,
    /// The frames the dragged label may take (see [`dragging::room_around`]).
    room: (usize, usize),
    /// Frame boundaries a dragged edge snaps to.
    snaps: Vec<usize>,
    /// The playhead last frame (the view follows it only when it moves).
    pub(super) last_playhead: Option<usize>,
    /// Where the timeline was drawn last frame (whole area, rows start 3 points down).
    pub rect: Option<Rect>,
}

/// Output of one frame of the timeline.
#[derive(Default)]
pub struct TimelineOutput {
    /// New playhead frame.
    pub playhead: Option<usize>,
    /// New selection (`Some(None)` clears it).
    pub select: Option<Option<u64>>,
    /// Commands to apply.
    pub commands: Vec<Command>,
}

/// Where the rows lie: row 0 is the scrubber, rows 1..=4 the label tracks, then one contact
/// strip per effector.
pub struct Geometry {
    /// The whole timeline.
    pub rect: Rect,
    /// The part right of the row names, where frames are drawn.
    pub strip: Rect,
}

impl Geometry {
    /// The strip's rectangle of row `i`.
    #[must_use]
    pub fn row_rect(&self, i: usize) -> Rect {
        Rect::from_min_size(
            Pos2::new(
                self.strip.left(),
                self.rect.top() + TOP_PAD + ROW * i as f32,
            ),
            vec2(self.strip.width(), ROW - 2.0),
        )
    }

    /// The label track (index into [`Track::ALL`]) at height `y`, if any.
    #[must_use]
    pub fn track_row(&self, y: f32) -> Option<usize> {
        let row = ((y - self.rect.top() - TOP_PAD) / ROW).floor();
        (row >= 1.0 && row as usize <= Track::ALL.len()).then(|| row as usize - 1)
    }

    /// Whether height `y` is on the scrubber row.
    #[must_use]
    pub fn is_scrubber(&self, y: f32) -> bool {
        y < self.rect.top() + TOP_PAD + ROW
    }

    /// Writes a row's name left of the strip, clipped to the names' column (whatever
    /// `painter` is clipped to).
    pub fn name(&self, painter: &Painter, i: usize, text: &str) {
        let mut painter = painter.clone();
        painter.set_clip_rect(Rect::from_min_max(
            self.rect.min,
            Pos2::new(self.strip.left() - 2.0, self.rect.bottom()),
        ));
        painter.text(
            Pos2::new(self.rect.left() + 4.0, self.row_rect(i).center().y),
            Align2::LEFT_CENTER,
            text,
            FontId::proportional(11.0),
            super::theme::ROW_NAME,
        );
    }
}

impl TimelinePanel {
    /// Scrolls the view to a playhead that moved off screen (playback, jumps, a typed
    /// frame), when `follow` is on; a view the user panned away from a still playhead stays.
    pub fn keep_playhead_in_view(&mut self, playhead: usize, frames: usize, follow: bool) {
        if follow
            && self.last_playhead != Some(playhead)
            && let Some(mapping) = self.mapping.as_mut()
        {
            mapping.follow(playhead, frames);
        }
        self.last_playhead = Some(playhead);
    }

    /// Draws the timeline; the caller applies the output. With `follow`, the view keeps a
    /// moving playhead on screen.
    pub fn ui(
        &mut self,
        ui: &mut Ui,
        doc: &Document,
        playhead: usize,
        selected: Option<u64>,
        follow: bool,
        experts: Option<&GatingTrace>,
    ) -> TimelineOutput {
        let mut out = TimelineOutput::default();
        let frames = doc.frame_count();
        let strip_rows = 1 + Track::ALL.len() + doc.contact_strips.len();
        let rows = strip_rows + if experts.is_some() { EXPERT_ROWS } else { 0 };
        let (rect, response) = ui.allocate_exact_size(
            vec2(ui.available_width(), ROW * rows as f32 + 2.0 * TOP_PAD),
            Sense::click_and_drag(),
        );
        self.rect = Some(rect);
        let geometry = Geometry {
            rect,
            strip: Rect::from_min_max(Pos2::new(rect.left() + NAME_W, rect.top()), rect.max),
        };
        let strip = geometry.strip;
        let mapping = self
            .mapping
            .get_or_insert_with(|| TimelineMapping::whole(strip.left(), strip.width(), frames));
        mapping.left_px = strip.left();
        mapping.width_px = strip.width().max(1.0);
        self.keep_playhead_in_view(playhead, frames, follow);
        let Some(view) = self.mapping else {
            return out;
        };
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, super::theme::TIMELINE_BACKGROUND);
        // Frames are drawn clipped to the strip: a label scrolled half out of view, or a
        // tick number near its left edge, never draws over the row names.
        let frames_painter = ui.painter_at(strip);

        geometry.name(&painter, 0, "frame");
        ticks::paint(&frames_painter, &geometry, &view, frames);
        let labels = tracks::displayed_labels(doc.labels.labels(), self.preview);
        tracks::paint_labels(&frames_painter, &geometry, &view, &labels, selected);
        tracks::paint_contacts(&frames_painter, &geometry, &view, &doc.contact_strips);
        if let Some(trace) = experts {
            geometry.name(&painter, strip_rows + 1, "experts");
            let top = geometry.row_rect(strip_rows).top();
            let bottom = geometry.row_rect(strip_rows + EXPERT_ROWS - 1).bottom();
            let area = Rect::from_x_y_ranges(geometry.strip.x_range(), top..=bottom);
            super::experts::paint_strip(&frames_painter, area, &view, trace);
        }
        let px = view.frame_to_x(playhead as f64 + 0.5);
        frames_painter.line_segment(
            [Pos2::new(px, rect.top()), Pos2::new(px, rect.bottom())],
            Stroke::new(1.5, super::theme::PLAYHEAD),
        );

        self.input(ui, &response, &geometry, doc, &labels, &mut out);
        out
    }
}

/// A manual label of a typical length (27 frames for a punch, 21 for a step) starting at
/// `frame`, fitted into the free frames `gap` around it (moved back, or shortened when the
/// gap is shorter, so it never overlaps a neighbour).
#[must_use]
pub fn new_label(track: Track, frame: usize, gap: (usize, usize)) -> Label {
    let len = if track.is_punch() { 26 } else { 20 };
    let (first, last) = gap;
    let len = len.min(last.saturating_sub(first));
    let start = frame.clamp(first, last.saturating_sub(len).max(first));
    Label {
        apex: start + len * 2 / 5,
        ..Label::span(track, start, start + len, Origin::Manual)
    }
}

/// The manual label a click at `frame` on `track` adds, or why none fits.
pub fn label_to_add(
    doc: &Document,
    track: Track,
    frame: usize,
) -> Result<Label, super::error::GuiError> {
    doc.labels
        .gap_at(track, frame, doc.frame_count())
        .map(|gap| new_label(track, frame, gap))
        .ok_or(super::error::GuiError::LabelCovered { track, frame })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_label_fits_the_gap_it_is_added_in() {
        // Room enough: 27 punch frames from the click.
        let l = new_label(Track::LeftPunch, 100, (0, 999));
        assert_eq!((l.start, l.end, l.apex), (100, 126, 110));
        // The next label starts at 115: the new one moves back to end at 114.
        let l = new_label(Track::LeftPunch, 100, (50, 114));
        assert_eq!((l.start, l.end), (88, 114));
        // A 10-frame gap holds a 10-frame label.
        let l = new_label(Track::RightStep, 103, (100, 109));
        assert_eq!((l.start, l.end), (100, 109));
        assert!(l.start <= l.apex && l.apex <= l.end);
    }

    #[test]
    fn the_view_follows_a_moving_playhead_but_not_a_pan() {
        let mut panel = TimelinePanel {
            mapping: Some(TimelineMapping::whole(0.0, 500.0, 100)),
            ..TimelinePanel::default()
        };
        // A 1000-frame take seen 100 frames at a time; the playhead jumps to frame 500.
        panel.mapping.as_mut().unwrap().visible_frames = 100.0;
        panel.keep_playhead_in_view(0, 1000, true);
        panel.keep_playhead_in_view(500, 1000, true);
        let m = panel.mapping.unwrap();
        assert!((m.first_frame - 400.0).abs() < 1e-9, "{m:?}");
        // The user pans back to the start; the playhead stays at 500: the view stays.
        panel.mapping.as_mut().unwrap().first_frame = 0.0;
        panel.keep_playhead_in_view(500, 1000, true);
        assert_eq!(panel.mapping.unwrap().first_frame, 0.0);
        // Following off: a jump leaves the view where it is.
        panel.keep_playhead_in_view(900, 1000, false);
        assert_eq!(panel.mapping.unwrap().first_frame, 0.0);
    }
}

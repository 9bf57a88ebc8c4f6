//! The timeline's pointer input: wheel zoom and pan, what a press grabs (a label's start,
//! end or apex, the scrubber, else the background), moving the grabbed edge, the edit a
//! finished drag makes, clicks that select and seek, and double-clicks that add a label.
//! A dragged edge stops at the neighbouring labels of its track (labels never overlap)
//! and snaps to them and to the playhead (Alt held: no snapping). The grab, the edge
//! moves and the snapping are pure functions, tested apart from egui.

use egui::{Pos2, Response, Ui};
use ringside_core::annotate::{Edit, Label, Track};

use super::mapping::TimelineMapping;
use super::{Geometry, TimelineOutput, TimelinePanel, label_to_add};
use crate::gui::document::{Command, Document};

/// How close to an edge or apex, in points, a press grabs it.
pub const GRAB_PX: f32 = 5.0;

/// How close, in points, a dragged edge snaps to the playhead or a neighbour's edge.
pub const SNAP_PX: f32 = 8.0;

/// What a drag is moving.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DragTarget {
    /// A label's first frame.
    Start(u64),
    /// A label's last frame.
    End(u64),
    /// A punch label's apex.
    Apex(u64),
    /// The view.
    Pan,
    /// The playhead (a press on the scrubber row).
    Scrub,
}

/// A label's range while it is dragged: (id, start, end, apex).
pub type Preview = (u64, usize, usize, usize);

/// What pressing at `x` on label `l` grabs: its start or end edge, a punch's apex, else
/// nothing (the background pans).
#[must_use]
pub fn grab(l: &Label, x: f32, mapping: &TimelineMapping) -> Option<DragTarget> {
    grab_distance(l, x, mapping).map(|(target, _)| target)
}

/// The part of `l` nearest `x` within [`GRAB_PX`] (start edge, end edge, a punch's apex)
/// and how far it is, points.
fn grab_distance(l: &Label, x: f32, mapping: &TimelineMapping) -> Option<(DragTarget, f32)> {
    let xs = mapping.frame_to_x(l.start as f64);
    let xe = mapping.frame_to_x(l.end as f64 + 1.0);
    let xa = mapping.frame_to_x(l.apex as f64 + 0.5);
    let mut parts = vec![
        (DragTarget::Start(l.id), (x - xs).abs()),
        (DragTarget::End(l.id), (x - xe).abs()),
    ];
    if l.track.is_punch() {
        parts.push((DragTarget::Apex(l.id), (x - xa).abs()));
    }
    parts
        .into_iter()
        .filter(|(_, d)| *d <= GRAB_PX)
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// What a press at `x` on `track` grabs among all its labels: the nearest edge or apex
/// within [`GRAB_PX`] of any of them (a neighbour just outside the pointer's label does not
/// hide that label's edge); at equal distance, the label the pointer is inside.
#[must_use]
pub fn grab_among<'a>(
    labels: &'a [Label],
    track: Track,
    x: f32,
    mapping: &TimelineMapping,
) -> Option<(&'a Label, DragTarget)> {
    let frame = mapping.x_to_frame(x);
    labels
        .iter()
        .filter(|l| l.track == track)
        .filter_map(|l| {
            let (target, d) = grab_distance(l, x, mapping)?;
            let inside = frame >= l.start as f64 && frame < l.end as f64 + 1.0;
            Some((l, target, d, !inside))
        })
        .min_by(|a, b| a.2.total_cmp(&b.2).then(a.3.cmp(&b.3)))
        .map(|(l, target, _, _)| (l, target))
}

/// The frames a label may grow into on its track: from just after the label before it to
/// just before the label after it (`0..frames` when it has no neighbours).
#[must_use]
pub fn room_around(labels: &[Label], label: &Label, frames: usize) -> (usize, usize) {
    let mut first = 0;
    let mut last = frames.saturating_sub(1).max(label.end);
    for o in labels
        .iter()
        .filter(|o| o.track == label.track && o.id != label.id)
    {
        if o.end < label.start {
            first = first.max(o.end + 1);
        } else if o.start > label.end {
            last = last.min(o.start - 1);
        }
    }
    (first, last)
}

/// Frame boundary `b` (an edge sits between frames `b - 1` and `b`) moved to the nearest of
/// `candidates` within [`SNAP_PX`], if any.
#[must_use]
pub fn snap(b: usize, candidates: &[usize], mapping: &TimelineMapping) -> usize {
    let x = mapping.frame_to_x(b as f64);
    candidates
        .iter()
        .map(|&c| (c, (mapping.frame_to_x(c as f64) - x).abs()))
        .filter(|&(_, d)| d <= SNAP_PX)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(b, |(c, _)| c)
}

/// Moves the grabbed part of a previewed label to frame boundary `b`, keeping start <= apex
/// <= end and the label inside `room` (see [`room_around`]).
pub fn drag_to(target: DragTarget, preview: &mut Preview, b: usize, room: (usize, usize)) {
    match target {
        DragTarget::Start(_) => {
            preview.1 = b.clamp(room.0, preview.2.max(room.0));
            preview.3 = preview.3.max(preview.1);
        }
        DragTarget::End(_) => {
            preview.2 = b.saturating_sub(1).clamp(preview.1, room.1.max(preview.1));
            preview.3 = preview.3.min(preview.2);
        }
        DragTarget::Apex(_) => preview.3 = b.clamp(preview.1, preview.2),
        DragTarget::Pan | DragTarget::Scrub => {}
    }
}

/// The edit a finished drag makes, if it changed the label.
#[must_use]
pub fn finished_edit(target: DragTarget, preview: Preview, original: &Label) -> Option<Edit> {
    let (id, start, end, apex) = preview;
    match target {
        DragTarget::Apex(_) if apex != original.apex => Some(Edit::SetApex { id, apex }),
        DragTarget::Start(_) | DragTarget::End(_)
            if (start, end) != (original.start, original.end) =>
        {
            Some(Edit::SetRange { id, start, end })
        }
        _ => None,
    }
}

impl TimelinePanel {
    /// Handles this frame's pointer input on the timeline.
    pub(super) fn input(
        &mut self,
        ui: &Ui,
        response: &Response,
        geometry: &Geometry,
        doc: &Document,
        labels: &[Label],
        out: &mut TimelineOutput,
    ) {
        // This frame's playhead (kept by `keep_playhead_in_view` before input is read).
        let playhead = self.last_playhead.unwrap_or(0);
        let frames = doc.frame_count();
        let Some(mapping) = self.mapping.as_mut() else {
            return;
        };
        let pointer = response.interact_pointer_pos().or(response.hover_pos());
        if response.hovered() {
            let (scroll, zoom) = ui.input(|i| (i.smooth_scroll_delta, i.zoom_delta()));
            if let Some(p) = pointer {
                if scroll.y != 0.0 || zoom != 1.0 {
                    let factor = if zoom == 1.0 {
                        f64::from((scroll.y * 0.003).exp())
                    } else {
                        f64::from(zoom)
                    };
                    mapping.zoom_about(p.x, factor, frames);
                }
                if scroll.x != 0.0 {
                    mapping.pan_px(scroll.x, frames);
                }
            }
        }
        let view = *mapping;
        let hit = |p: Pos2| -> Option<(Track, Option<&Label>)> {
            let track = Track::ALL[geometry.track_row(p.y)?];
            let frame = view.x_to_frame(p.x);
            let l = labels.iter().find(|l| {
                l.track == track && frame >= l.start as f64 - 0.5 && frame <= l.end as f64 + 1.5
            });
            Some((track, l))
        };
        // What a drag moves is decided where the button went down: egui reports the drag
        // only after the pointer has moved its threshold (6 points), by when the pointer may
        // be off a 5-point grab zone or over the neighbouring label.
        if response.drag_started()
            && let Some(p) = ui
                .input(|i| i.pointer.press_origin())
                .or(response.interact_pointer_pos())
        {
            let grabbed = geometry
                .track_row(p.y)
                .and_then(|row| grab_among(labels, Track::ALL[row], p.x, &view));
            let pressed = grabbed.map(|(l, _)| l).or_else(|| hit(p).and_then(|h| h.1));
            self.drag = Some(match pressed {
                Some(l) => {
                    out.select = Some(Some(l.id));
                    let target = grabbed.map(|(_, t)| t);
                    self.preview = target.map(|_| (l.id, l.start, l.end, l.apex));
                    let room = room_around(labels, l, frames);
                    self.room = room;
                    // Snap to the playhead and to the neighbours' edges.
                    self.snaps = vec![playhead, playhead + 1, room.0, room.1 + 1];
                    target.unwrap_or(DragTarget::Pan)
                }
                _ if geometry.is_scrubber(p.y) => DragTarget::Scrub,
                _ => DragTarget::Pan,
            });
        }
        if response.dragged()
            && let (Some(drag), Some(p)) = (self.drag, response.interact_pointer_pos())
        {
            let f = mapping.x_to_frame_index(p.x, frames);
            match drag {
                DragTarget::Pan => mapping.pan_px(response.drag_delta().x, frames),
                DragTarget::Scrub => out.playhead = Some(f),
                _ => {
                    // An edge goes to a frame boundary, up to the end of the last frame.
                    let b = mapping.x_to_frame(p.x).round().clamp(0.0, frames as f64) as usize;
                    let b = if ui.input(|i| i.modifiers.alt) {
                        b
                    } else {
                        snap(b, &self.snaps, mapping)
                    };
                    if let Some(pv) = self.preview.as_mut() {
                        drag_to(drag, pv, b, self.room);
                    }
                }
            }
        }
        if response.drag_stopped() {
            if let (Some(drag), Some(pv)) = (self.drag, self.preview.take())
                && let Some(orig) = doc.labels.get(pv.0)
                && let Some(edit) = finished_edit(drag, pv, orig)
            {
                out.commands.push(Command::Edit(edit));
            }
            self.drag = None;
        }
        // A click anywhere seeks (as on the scrubber); on a label it also selects it, on a
        // track's empty stretch it clears the selection.
        if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            match hit(p) {
                Some((_, Some(l))) => out.select = Some(Some(l.id)),
                Some((_, None)) => out.select = Some(None),
                None => {}
            }
            out.playhead = Some(mapping.x_to_frame_index(p.x, frames));
        }
        if response.double_clicked()
            && let Some(p) = response.interact_pointer_pos()
            && let Some((track, None)) = hit(p)
        {
            let f = mapping.x_to_frame_index(p.x, frames);
            if let Ok(label) = label_to_add(doc, track, f) {
                out.commands.push(Command::Edit(Edit::Add(label)));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mapping() -> TimelineMapping {
        // 2 points per frame, frame 0 at x = 100.
        TimelineMapping {
            left_px: 100.0,
            width_px: 400.0,
            first_frame: 0.0,
            visible_frames: 200.0,
        }
    }

    fn punch() -> Label {
        let mut l = super::super::new_label(Track::LeftPunch, 50, (0, 999));
        l.id = 7;
        l
    }

    #[test]
    fn a_press_grabs_the_edge_or_apex_within_five_points() {
        let m = mapping();
        let l = punch(); // frames 50..=76, apex 60
        // Start edge at x = 100 + 2 * 50 = 200; end edge at 100 + 2 * 77 = 254; apex at 221.
        assert_eq!(grab(&l, 204.0, &m), Some(DragTarget::Start(7)));
        assert_eq!(grab(&l, 250.0, &m), Some(DragTarget::End(7)));
        assert_eq!(grab(&l, 222.0, &m), Some(DragTarget::Apex(7)));
        assert_eq!(grab(&l, 210.0, &m), None);
        let mut step = l.clone();
        step.track = Track::LeftStep;
        assert_eq!(grab(&step, 222.0, &m), None, "steps have no apex to grab");
    }

    #[test]
    fn a_press_just_inside_an_edge_grabs_it_beside_a_close_neighbour() {
        // 1.6 points per frame, as on a long take; two punches 2 frames apart.
        let m = TimelineMapping {
            left_px: 0.0,
            width_px: 1600.0,
            first_frame: 0.0,
            visible_frames: 1000.0,
        };
        let mut a = super::super::new_label(Track::LeftPunch, 10, (0, 999));
        a.id = 1; // 10..=36: its end edge at 37 * 1.6 = 59.2
        let mut b = super::super::new_label(Track::LeftPunch, 39, (0, 999));
        b.id = 2; // 39..=65: its start edge at 62.4
        let labels = [a, b];
        // 1 point inside b's start edge: b's start, though a's end is 4.2 points away.
        let (l, t) = grab_among(&labels, Track::LeftPunch, 63.4, &m).expect("grabbed");
        assert_eq!((l.id, t), (2, DragTarget::Start(2)));
        // 1 point inside a's end edge: a's end.
        let (l, t) = grab_among(&labels, Track::LeftPunch, 58.2, &m).expect("grabbed");
        assert_eq!((l.id, t), (1, DragTarget::End(1)));
        // Another track's labels are not grabbed; far from any edge nothing is.
        assert!(grab_among(&labels, Track::RightPunch, 63.4, &m).is_none());
        assert!(grab_among(&labels, Track::LeftPunch, 40.0, &m).is_none());
    }

    #[test]
    fn dragged_edges_stop_at_the_neighbours_and_snap() {
        let m = mapping(); // 2 points per frame
        let l = punch(); // 50..=76
        let mut before = super::super::new_label(Track::LeftPunch, 10, (0, 999));
        before.id = 3; // 10..=36
        let mut after = super::super::new_label(Track::LeftPunch, 90, (0, 999));
        after.id = 4; // 90..=116
        let mut other_track = after.clone();
        other_track.id = 5;
        other_track.track = Track::RightPunch;
        other_track.start = 77;
        let labels = [before, l.clone(), after, other_track];
        let room = room_around(&labels, &l, 1000);
        assert_eq!(room, (37, 89), "the other track's label does not count");
        let mut pv: Preview = (7, 50, 76, 60);
        drag_to(DragTarget::Start(7), &mut pv, 20, room);
        assert_eq!(pv.1, 37, "the start stops just after the label before");
        let mut pv: Preview = (7, 50, 76, 60);
        drag_to(DragTarget::End(7), &mut pv, 200, room);
        assert_eq!(pv.2, 89, "the end stops just before the label after");
        // Boundary 94 is 8 points from the playhead's 90 and snaps there; 95 (10 points)
        // does not; the nearer of two candidates wins.
        assert_eq!(snap(94, &[90], &m), 90);
        assert_eq!(snap(95, &[90], &m), 95);
        assert_eq!(snap(93, &[90, 94], &m), 94);
    }

    #[test]
    fn dragged_edges_keep_start_apex_end_in_order() {
        let free = (0, 999);
        let mut pv: Preview = (7, 50, 76, 60);
        drag_to(DragTarget::Start(7), &mut pv, 65, free);
        assert_eq!(
            pv,
            (7, 65, 76, 65),
            "the apex follows a start moved past it"
        );
        drag_to(DragTarget::Start(7), &mut pv, 90, free);
        assert_eq!(pv, (7, 76, 76, 76), "the start stops at the end");
        let mut pv: Preview = (7, 50, 76, 60);
        drag_to(DragTarget::End(7), &mut pv, 56, free);
        assert_eq!(
            pv,
            (7, 50, 55, 55),
            "the end is the frame before the pointer"
        );
        drag_to(DragTarget::Apex(7), &mut pv, 10, free);
        assert_eq!(pv.3, 50, "the apex stays inside the label");
    }

    #[test]
    fn a_drag_edits_only_what_it_changed() {
        let l = punch();
        let same = (7, l.start, l.end, l.apex);
        assert_eq!(finished_edit(DragTarget::End(7), same, &l), None);
        assert_eq!(
            finished_edit(DragTarget::End(7), (7, l.start, 80, l.apex), &l),
            Some(Edit::SetRange {
                id: 7,
                start: l.start,
                end: 80
            })
        );
        assert_eq!(
            finished_edit(DragTarget::Apex(7), (7, l.start, l.end, 62), &l),
            Some(Edit::SetApex { id: 7, apex: 62 })
        );
    }
}

//! The timeline: a scrubber, one track per label kind, and contact strips per foot effector
//! (ours, and Xsens' for MVNX). Wheel zooms, dragging the background pans, clicking selects,
//! dragging a label's edges or apex moves them, double-click adds a label.

use egui::{Align2, Color32, CornerRadius, FontId, Pos2, Rect, Sense, Stroke, Ui, vec2};
use ringside_core::annotate::{Edit, Label, Origin, Track};

use super::document::{Command, Document};
use super::timeline_mapping::TimelineMapping;

/// What a drag is moving.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DragTarget {
    Start(u64),
    End(u64),
    Apex(u64),
    Pan,
    Scrub,
}

/// Timeline state kept between frames.
#[derive(Debug, Default)]
pub struct TimelinePanel {
    /// The current view.
    pub mapping: Option<TimelineMapping>,
    drag: Option<DragTarget>,
    /// Preview of a label being dragged: (id, start, end, apex).
    preview: Option<(u64, usize, usize, usize)>,
}

const ROW: f32 = 18.0;
const GRAB_PX: f32 = 5.0;

fn track_color(track: Track) -> Color32 {
    match track {
        Track::LeftPunch => Color32::from_rgb(70, 160, 230),
        Track::RightPunch => Color32::from_rgb(230, 80, 100),
        Track::LeftStep => Color32::from_rgb(90, 200, 140),
        Track::RightStep => Color32::from_rgb(220, 170, 70),
    }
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

impl TimelinePanel {
    /// Draws the timeline; the caller applies the output.
    pub fn ui(
        &mut self,
        ui: &mut Ui,
        doc: &Document,
        playhead: usize,
        selected: Option<u64>,
    ) -> TimelineOutput {
        let mut out = TimelineOutput::default();
        let frames = doc.frame_count();
        let rows = 1 + Track::ALL.len() + doc.contact_strips.len();
        let label_w = 110.0;
        let (rect, response) = ui.allocate_exact_size(
            vec2(ui.available_width(), ROW * rows as f32 + 6.0),
            Sense::click_and_drag(),
        );
        let strip = Rect::from_min_max(Pos2::new(rect.left() + label_w, rect.top()), rect.max);
        let mapping = self
            .mapping
            .get_or_insert_with(|| TimelineMapping::whole(strip.left(), strip.width(), frames));
        mapping.left_px = strip.left();
        mapping.width_px = strip.width().max(1.0);
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 0.0, Color32::from_gray(30));
        let row_rect = |i: usize| {
            Rect::from_min_size(
                Pos2::new(strip.left(), rect.top() + 3.0 + ROW * i as f32),
                vec2(strip.width(), ROW - 2.0),
            )
        };
        let name = |i: usize, text: &str| {
            painter.text(
                Pos2::new(rect.left() + 4.0, row_rect(i).center().y),
                Align2::LEFT_CENTER,
                text,
                FontId::proportional(11.0),
                Color32::from_gray(190),
            );
        };

        // Scrubber with ticks every second.
        name(0, "frame");
        let r0 = row_rect(0);
        let first = mapping.first_frame.max(0.0) as usize;
        let last = ((mapping.first_frame + mapping.visible_frames) as usize).min(frames);
        let step = [60usize, 300, 600, 1800, 3600]
            .into_iter()
            .find(|s| mapping.px_per_frame() * *s as f64 > 40.0)
            .unwrap_or(3600);
        let mut f = first - first % step;
        while f <= last {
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
            f += step;
        }

        // Label tracks.
        let labels: Vec<Label> = doc
            .labels
            .labels()
            .iter()
            .map(|l| match self.preview {
                Some((id, s, e, a)) if id == l.id => Label {
                    start: s,
                    end: e,
                    apex: a,
                    ..l.clone()
                },
                _ => l.clone(),
            })
            .collect();
        for (t, track) in Track::ALL.iter().enumerate() {
            let i = 1 + t;
            name(i, &format!("{track:?}"));
            let r = row_rect(i);
            for l in labels.iter().filter(|l| {
                l.track == *track
                    && l.end as f64 >= mapping.first_frame
                    && (l.start as f64) <= mapping.first_frame + mapping.visible_frames
            }) {
                let x0 = mapping.frame_to_x(l.start as f64).max(strip.left());
                let x1 = mapping.frame_to_x(l.end as f64 + 1.0).min(strip.right());
                let body = Rect::from_min_max(
                    Pos2::new(x0, r.top()),
                    Pos2::new(x1.max(x0 + 1.0), r.bottom()),
                );
                let c = track_color(*track);
                match l.origin {
                    // Auto labels are outlined; manual ones are solid.
                    Origin::Auto => {
                        painter.rect_filled(body, CornerRadius::same(2), c.gamma_multiply(0.35));
                        painter.rect_stroke(
                            body,
                            CornerRadius::same(2),
                            Stroke::new(1.0, c),
                            egui::StrokeKind::Inside,
                        );
                    }
                    Origin::Manual => {
                        painter.rect_filled(body, CornerRadius::same(2), c);
                    }
                }
                if track.is_punch() {
                    let ax = mapping.frame_to_x(l.apex as f64 + 0.5);
                    painter.line_segment(
                        [Pos2::new(ax, r.top()), Pos2::new(ax, r.bottom())],
                        Stroke::new(2.0, Color32::WHITE),
                    );
                }
                if selected == Some(l.id) {
                    painter.rect_stroke(
                        body.expand(1.5),
                        CornerRadius::same(2),
                        Stroke::new(2.0, Color32::YELLOW),
                        egui::StrokeKind::Outside,
                    );
                }
            }
        }
        // Contact strips.
        for (i, (label, spans)) in (1 + Track::ALL.len()..).zip(&doc.contact_strips) {
            name(i, label);
            let r = row_rect(i);
            for span in spans {
                let x0 = mapping.frame_to_x(span.start as f64).max(strip.left());
                let x1 = mapping.frame_to_x(span.end as f64).min(strip.right());
                if x1 > x0 {
                    painter.rect_filled(
                        Rect::from_min_max(
                            Pos2::new(x0, r.top() + 4.0),
                            Pos2::new(x1, r.bottom() - 4.0),
                        ),
                        0.0,
                        Color32::from_rgb(80, 170, 110),
                    );
                }
            }
        }
        // Playhead.
        let px = mapping.frame_to_x(playhead as f64 + 0.5);
        painter.line_segment(
            [Pos2::new(px, rect.top()), Pos2::new(px, rect.bottom())],
            Stroke::new(1.5, Color32::from_rgb(255, 220, 80)),
        );

        // Input.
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
            let row = ((p.y - rect.top() - 3.0) / ROW).floor();
            if row < 1.0 || row as usize > Track::ALL.len() {
                return None;
            }
            let track = Track::ALL[row as usize - 1];
            let frame = view.x_to_frame(p.x);
            let l = labels.iter().find(|l| {
                l.track == track && frame >= l.start as f64 - 0.5 && frame <= l.end as f64 + 1.5
            });
            Some((track, l))
        };
        if response.drag_started()
            && let Some(p) = response.interact_pointer_pos()
        {
            self.drag = Some(match hit(p) {
                Some((_, Some(l))) => {
                    let xs = mapping.frame_to_x(l.start as f64);
                    let xe = mapping.frame_to_x(l.end as f64 + 1.0);
                    let xa = mapping.frame_to_x(l.apex as f64 + 0.5);
                    out.select = Some(Some(l.id));
                    self.preview = Some((l.id, l.start, l.end, l.apex));
                    if (p.x - xs).abs() <= GRAB_PX {
                        DragTarget::Start(l.id)
                    } else if (p.x - xe).abs() <= GRAB_PX {
                        DragTarget::End(l.id)
                    } else if l.track.is_punch() && (p.x - xa).abs() <= GRAB_PX {
                        DragTarget::Apex(l.id)
                    } else {
                        self.preview = None;
                        DragTarget::Pan
                    }
                }
                _ if p.y < rect.top() + 3.0 + ROW => DragTarget::Scrub,
                _ => DragTarget::Pan,
            });
        }
        if response.dragged()
            && let (Some(drag), Some(p)) = (self.drag, response.interact_pointer_pos())
        {
            let f = mapping.x_to_frame_index(p.x, frames);
            match (drag, self.preview.as_mut()) {
                (DragTarget::Pan, _) => mapping.pan_px(response.drag_delta().x, frames),
                (DragTarget::Scrub, _) => out.playhead = Some(f),
                (DragTarget::Start(_), Some(pv)) => {
                    pv.1 = f.min(pv.2);
                    pv.3 = pv.3.max(pv.1);
                }
                (DragTarget::End(_), Some(pv)) => {
                    pv.2 = f.saturating_sub(1).max(pv.1);
                    pv.3 = pv.3.min(pv.2);
                }
                (DragTarget::Apex(_), Some(pv)) => pv.3 = f.clamp(pv.1, pv.2),
                _ => {}
            }
        }
        if response.drag_stopped() {
            if let Some((id, s, e, a)) = self.preview.take()
                && let Some(orig) = doc.labels.get(id)
            {
                match self.drag {
                    Some(DragTarget::Apex(_)) if a != orig.apex => out
                        .commands
                        .push(Command::Edit(Edit::SetApex { id, apex: a })),
                    Some(DragTarget::Start(_) | DragTarget::End(_))
                        if (s, e) != (orig.start, orig.end) =>
                    {
                        out.commands.push(Command::Edit(Edit::SetRange {
                            id,
                            start: s,
                            end: e,
                        }));
                    }
                    _ => {}
                }
            }
            self.drag = None;
        }
        if response.clicked()
            && let Some(p) = response.interact_pointer_pos()
        {
            match hit(p) {
                Some((_, Some(l))) => out.select = Some(Some(l.id)),
                Some((_, None)) => out.select = Some(None),
                None => out.playhead = Some(mapping.x_to_frame_index(p.x, frames)),
            }
        }
        if response.double_clicked()
            && let Some(p) = response.interact_pointer_pos()
            && let Some((track, None)) = hit(p)
        {
            let f = mapping.x_to_frame_index(p.x, frames);
            out.commands
                .push(Command::Edit(Edit::Add(new_label(track, f, frames))));
        }
        out
    }
}

/// A manual label of a typical length starting at `frame`.
#[must_use]
pub fn new_label(track: Track, frame: usize, frames: usize) -> Label {
    let len = if track.is_punch() { 26 } else { 20 };
    let start = frame.min(frames.saturating_sub(len + 1));
    Label {
        id: 0,
        track,
        start,
        end: start + len,
        apex: start + len * 2 / 5,
        target_local: None,
        target_world: None,
        punch_kind: None,
        step_direction: None,
        displacement_m: None,
        peak_speed_m_s: 0.0,
        confidence: 1.0,
        origin: Origin::Manual,
    }
}

//! The timeline's rows below the scrubber: one track per label kind (auto labels outlined,
//! manual ones solid, punch apexes marked, the selection framed) and a contact strip per
//! foot effector.

use crate::gui::theme;
use egui::{Color32, CornerRadius, Painter, Pos2, Rect, Stroke};
use ringside_core::annotate::{Label, Origin, Track};
use ringside_core::cleanup::contacts::Span;

use super::Geometry;
use super::mapping::TimelineMapping;

/// A label's colour by track.
#[must_use]
pub fn track_color(track: Track) -> Color32 {
    match track {
        Track::LeftPunch => theme::LEFT,
        Track::RightPunch => theme::RIGHT,
        Track::LeftStep => theme::LEFT_STEP,
        Track::RightStep => theme::RIGHT_STEP,
    }
}

/// The labels as drawn: the one being dragged at its previewed range.
#[must_use]
pub fn displayed_labels(
    labels: &[Label],
    preview: Option<(u64, usize, usize, usize)>,
) -> Vec<Label> {
    labels
        .iter()
        .map(|l| match preview {
            Some((id, start, end, apex)) if id == l.id => Label {
                start,
                end,
                apex,
                ..l.clone()
            },
            _ => l.clone(),
        })
        .collect()
}

/// Paints every visible label in its track's row.
pub fn paint_labels(
    painter: &Painter,
    geometry: &Geometry,
    mapping: &TimelineMapping,
    labels: &[Label],
    selected: Option<u64>,
) {
    let strip = geometry.strip;
    for (t, track) in Track::ALL.iter().enumerate() {
        let row = 1 + t;
        geometry.name(painter, row, &format!("{track:?}"));
        let r = geometry.row_rect(row);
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
                // Requested of the controller (a recorded drive): solid, lighter.
                Origin::Requested => {
                    painter.rect_filled(body, CornerRadius::same(2), c.gamma_multiply(0.7));
                    painter.rect_stroke(
                        body,
                        CornerRadius::same(2),
                        Stroke::new(1.0, theme::LABEL_EDGE),
                        egui::StrokeKind::Inside,
                    );
                }
            }
            if track.is_punch() {
                let ax = mapping.frame_to_x(l.apex as f64 + 0.5);
                painter.line_segment(
                    [Pos2::new(ax, r.top()), Pos2::new(ax, r.bottom())],
                    Stroke::new(2.0, theme::LABEL_EDGE),
                );
            }
            if selected == Some(l.id) {
                painter.rect_stroke(
                    body.expand(1.5),
                    CornerRadius::same(2),
                    Stroke::new(2.0, theme::SELECTION),
                    egui::StrokeKind::Outside,
                );
            }
        }
    }
}

/// Paints the contact strips (one row per effector, after the label tracks).
pub fn paint_contacts(
    painter: &Painter,
    geometry: &Geometry,
    mapping: &TimelineMapping,
    strips: &[(String, Vec<Span>)],
) {
    let strip = geometry.strip;
    for (row, (label, spans)) in (1 + Track::ALL.len()..).zip(strips) {
        geometry.name(painter, row, label);
        let r = geometry.row_rect(row);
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
                    theme::CONTACT_SPAN,
                );
            }
        }
    }
}

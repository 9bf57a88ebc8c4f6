//! Side panels: annotation thresholds, cleanup, statistics, and the selected label's
//! inspector. Each hands back a [`TabOutput`] of commands; none edits the document directly.

use egui::{Slider, Ui};
use egui_plot::{Bar, BarChart, Legend, Points};
use ringside_core::annotate::PunchKind;
use ringside_core::annotate::{AnnotationParams, Edit, Track, label_stats};
use ringside_core::cleanup::{Anchor, CleanupParams, FrameRange};

use super::document::{Command, Document};
use super::tab_output::TabOutput;

/// Sliders for every annotation and contact threshold; moving one re-runs annotation live.
/// `asked_cleanup` holds the contact settings last asked for (they may still be computing).
pub fn annotation_ui(ui: &mut Ui, doc: &Document, asked_cleanup: CleanupParams) -> TabOutput {
    let mut out = Vec::new();
    let mut p = doc.take.annotation;
    let before = p;
    ui.heading("Punches");
    ui.add(
        Slider::new(&mut p.punch.speed_threshold_m_s, 0.3..=6.0)
            .text("Speed threshold")
            .suffix(" m/s"),
    );
    ui.checkbox(&mut p.punch.keep_slow_punches, "Keep slow punches");
    ui.add_enabled(
        p.punch.keep_slow_punches,
        Slider::new(&mut p.punch.slow_speed_threshold_m_s, 0.1..=3.0)
            .text("Slow punch speed")
            .suffix(" m/s"),
    );
    ui.add(Slider::new(&mut p.punch.extension_threshold, 0.3..=1.2).text("Extension threshold"));
    ui.add(Slider::new(&mut p.punch.extension_gain, 0.0..=0.5).text("Extension gain"));
    ui.add(
        Slider::new(&mut p.punch.settle_speed_m_s, 0.05..=1.5)
            .text("Settle speed")
            .suffix(" m/s"),
    );
    ui.add(
        Slider::new(&mut p.punch.min_duration_frames, 1..=60)
            .text("Min duration")
            .suffix(" frames"),
    );
    ui.add(
        Slider::new(&mut p.punch.max_duration_frames, 10..=180)
            .text("Max duration")
            .suffix(" frames"),
    );
    ui.add(
        Slider::new(&mut p.punch.min_gap_frames, 0..=30)
            .text("Min gap")
            .suffix(" frames"),
    );
    ui.heading("Steps");
    ui.add(
        Slider::new(&mut p.step.min_displacement_m, 0.0..=0.5)
            .text("Min displacement")
            .suffix(" m"),
    );
    ui.add(
        Slider::new(&mut p.step.min_duration_frames, 1..=60)
            .text("Min swing")
            .suffix(" frames"),
    );
    ui.add(
        Slider::new(&mut p.step.max_duration_frames, 10..=240)
            .text("Max swing")
            .suffix(" frames"),
    );
    ui.add(
        Slider::new(&mut p.step.pivot_angle_deg, 1.0..=90.0)
            .text("Pivot angle")
            .suffix(" deg"),
    );
    ui.add(
        Slider::new(&mut p.facing_smoothing_frames, 0..=30)
            .text("Facing smoothing")
            .suffix(" frames"),
    );
    if p.punch.slow_speed_threshold_m_s > p.punch.speed_threshold_m_s {
        p.punch.slow_speed_threshold_m_s = p.punch.speed_threshold_m_s;
    }
    if p.punch.min_duration_frames > p.punch.max_duration_frames {
        p.punch.min_duration_frames = p.punch.max_duration_frames;
    }
    if p.step.min_duration_frames > p.step.max_duration_frames {
        p.step.min_duration_frames = p.step.max_duration_frames;
    }
    if ui.button("Reset to defaults").clicked() {
        p = AnnotationParams::default();
    }
    if p != before {
        out.push(Command::SetAnnotation(p));
    }
    let stats = label_stats(doc.labels.labels());
    ui.separator();
    ui.label(format!(
        "Punches: left {}, right {}",
        stats.punches[0], stats.punches[1]
    ));
    ui.label(format!(
        "Steps: left {}, right {}",
        stats.steps[0], stats.steps[1]
    ));

    ui.heading("Contacts");
    let mut c = asked_cleanup;
    let before = c;
    let k = &mut c.contacts;
    ui.add(
        Slider::new(&mut k.height_on_m, 0.005..=0.15)
            .text("Height on")
            .suffix(" m"),
    );
    ui.add(
        Slider::new(&mut k.height_off_m, 0.005..=0.2)
            .text("Height off")
            .suffix(" m"),
    );
    ui.add(
        Slider::new(&mut k.speed_on_m_s, 0.02..=1.5)
            .text("Speed on")
            .suffix(" m/s"),
    );
    ui.add(
        Slider::new(&mut k.speed_off_m_s, 0.02..=2.0)
            .text("Speed off")
            .suffix(" m/s"),
    );
    ui.add(
        Slider::new(&mut k.filter_frames, 1..=15)
            .text("Majority filter")
            .suffix(" frames"),
    );
    ui.add(
        Slider::new(&mut k.min_span_frames, 1..=30)
            .text("Min span")
            .suffix(" frames"),
    );
    k.height_off_m = k.height_off_m.max(k.height_on_m);
    k.speed_off_m_s = k.speed_off_m_s.max(k.speed_on_m_s);
    if k.filter_frames.is_multiple_of(2) {
        k.filter_frames += 1;
    }
    if c != before {
        out.push(Command::SetCleanup(c));
    }
    xsens_agreement_ui(ui, doc);
    TabOutput::commands(out)
}

/// Per effector, how our contacts on the untouched capture agree with Xsens' own (MVNX).
fn xsens_agreement_ui(ui: &mut Ui, doc: &Document) {
    if doc.xsens_agreement.is_empty() {
        return;
    }
    ui.label("Against Xsens' own contacts:");
    egui::Grid::new("xsens_agreement").show(ui, |ui| {
        for (effector, a) in &doc.xsens_agreement {
            ui.label(effector.as_str());
            ui.label(format!("accuracy {:.3}", a.accuracy));
            ui.label(format!("F1 {:.3}", a.f1));
            ui.end_row();
        }
    });
}

/// Cleanup parameters, trim from the playhead, and foot skating before/after.
/// `asked` is the cleanup last asked for (it may still be computing: `cleaning`).
pub fn cleanup_ui(
    ui: &mut Ui,
    doc: &Document,
    playhead: usize,
    asked: CleanupParams,
    cleaning: bool,
) -> TabOutput {
    let mut out = Vec::new();
    let mut enabled = doc.take.cleanup_enabled;
    if ui.checkbox(&mut enabled, "Apply cleanup").changed() {
        out.push(Command::SetCleanupEnabled(enabled));
    }
    let mut c: CleanupParams = asked;
    let before = c;
    ui.checkbox(&mut c.pin_feet, "Pin planted feet (IK)");
    egui::ComboBox::from_label("Anchor")
        .selected_text(c.anchor.label())
        .show_ui(ui, |ui| {
            for anchor in Anchor::ALL {
                ui.selectable_value(&mut c.anchor, anchor, anchor.label());
            }
        });
    ui.add(
        Slider::new(&mut c.blend_frames, 0..=30)
            .text("Blend")
            .suffix(" frames"),
    );
    ui.checkbox(&mut c.fix_root_height, "Fix root height drift");
    ui.add(
        Slider::new(&mut c.floor_offset_m, -0.2..=0.2)
            .text("Floor offset")
            .suffix(" m"),
    );
    let frames = doc.capture.clip.frame_count();
    let trim = c.trim.unwrap_or(FrameRange {
        start: 0,
        end: frames,
    });
    // The playhead counts frames of the shown clip, which starts at the trim when cleaned.
    let source_frame = playhead
        + if doc.take.cleanup_enabled {
            trim.start
        } else {
            0
        };
    ui.horizontal(|ui| {
        ui.label(format!("Trim {}..{}", trim.start, trim.end));
        if ui.button("Start here").clicked() && source_frame < trim.end {
            c.trim = Some(FrameRange {
                start: source_frame,
                end: trim.end,
            });
        }
        if ui.button("End here").clicked() && source_frame + 1 > trim.start {
            c.trim = Some(FrameRange {
                start: trim.start,
                end: (source_frame + 1).min(frames),
            });
        }
        if ui.button("Clear").clicked() {
            c.trim = None;
        }
    });
    if c != before {
        out.push(Command::SetCleanup(c));
    }
    ui.separator();
    if cleaning {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label("Cleaning... (the figures below are the last cleanup's)");
        });
    }
    let r = &doc.cleaned.result;
    ui.label(format!(
        "FSE {:.4} cm -> {:.4} cm",
        r.before.fse_cm, r.after.fse_cm
    ));
    ui.label(format!(
        "Sliding {:.4} -> {:.4} m/s",
        r.before.sliding_m_s, r.after.sliding_m_s
    ));
    TabOutput::commands(out)
}

/// Target scatter (top and side views) and duration histograms.
pub fn stats_ui(ui: &mut Ui, doc: &Document) {
    let s = label_stats(doc.labels.labels());
    ui.label(format!(
        "Punches {} + {} (mean {:.1} / {:.1} frames), steps {} + {} (mean {:.1} frames)",
        s.punches[0],
        s.punches[1],
        s.mean_punch_frames[0],
        s.mean_punch_frames[1],
        s.steps[0],
        s.steps[1],
        s.mean_step_frames
    ));
    egui::Grid::new("punch_kinds").striped(true).show(ui, |ui| {
        ui.label("kind");
        ui.label("left (mean frames)");
        ui.label("right (mean frames)");
        ui.end_row();
        for kind in ringside_core::annotate::PunchKind::ALL {
            ui.label(kind.name());
            for hand in 0..2 {
                let c = s.by_kind[hand][kind.index()];
                ui.label(format!("{} ({:.1})", c.count, c.mean_frames));
            }
            ui.end_row();
        }
    });
    let scatter = |ui: &mut Ui, id: &str, axes: (usize, usize)| {
        super::plots::panel_plot(id)
            .height(170.0)
            .data_aspect(1.0)
            .legend(Legend::default())
            .show(ui, |plot| {
                for (hand, name, color) in [
                    (0, "left", super::theme::LEFT),
                    (1, "right", super::theme::RIGHT),
                ] {
                    let pts: Vec<[f64; 2]> = s.targets_local[hand]
                        .iter()
                        .map(|t| [f64::from(t[axes.0]), f64::from(t[axes.1])])
                        .collect();
                    plot.points(Points::new(name, pts).radius(2.0).color(color));
                }
            });
    };
    ui.label("Targets, top view (x right-left, z forward)");
    scatter(ui, "targets_top", (0, 2));
    ui.label("Targets, side view (z forward, y up)");
    scatter(ui, "targets_side", (2, 1));
    let histogram = |ui: &mut Ui, id: &str, name: &str, durations: &[usize]| {
        let mut counts = std::collections::BTreeMap::new();
        for d in durations {
            *counts.entry(*d).or_insert(0usize) += 1;
        }
        let bars: Vec<Bar> = counts
            .iter()
            .map(|(d, n)| Bar::new(*d as f64, *n as f64).width(0.9))
            .collect();
        super::plots::panel_plot(id)
            .height(120.0)
            .show(ui, |plot| plot.bar_chart(BarChart::new(name, bars)));
    };
    ui.label("Punch durations (frames)");
    histogram(ui, "punch_hist", "punches", &s.punch_durations);
    ui.label("Step durations (frames)");
    histogram(ui, "step_hist", "steps", &s.step_durations);
}

/// The selected label's fields.
pub fn inspector_ui(ui: &mut Ui, doc: &Document, selected: Option<u64>) -> TabOutput {
    let mut out = Vec::new();
    let Some(label) = selected.and_then(|id| doc.labels.get(id)) else {
        ui.label("No label selected. Click one on the timeline; double-click a track to add one.");
        return TabOutput::commands(out);
    };
    let id = label.id;
    ui.label(format!("{:?} #{id} ({:?})", label.track, label.origin));
    let mut track = label.track;
    egui::ComboBox::from_label("Track")
        .selected_text(format!("{track:?}"))
        .show_ui(ui, |ui| {
            for t in Track::ALL
                .into_iter()
                .filter(|t| t.is_punch() == label.track.is_punch())
            {
                ui.selectable_value(&mut track, t, format!("{t:?}"));
            }
        });
    if track != label.track {
        out.push(Command::Edit(Edit::SetTrack { id, track }));
    }
    let (mut start, mut end, mut apex) = (label.start, label.end, label.apex);
    ui.horizontal(|ui| {
        ui.add(egui::DragValue::new(&mut start).prefix("start "));
        ui.add(egui::DragValue::new(&mut end).prefix("end "));
        if label.track.is_punch() {
            ui.add(egui::DragValue::new(&mut apex).prefix("apex "));
        }
    });
    if (start, end) != (label.start, label.end) && start <= end {
        out.push(Command::Edit(Edit::SetRange { id, start, end }));
    } else if apex != label.apex && (start..=end).contains(&apex) {
        out.push(Command::Edit(Edit::SetApex { id, apex }));
    }
    if label.track.is_punch() {
        let mut kind = label.punch_kind;
        egui::ComboBox::from_label("Kind")
            .selected_text(kind.map_or("unknown".to_owned(), |k| format!("{k:?}")))
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut kind, None, "unknown");
                for k in [
                    PunchKind::Jab,
                    PunchKind::Cross,
                    PunchKind::Hook,
                    PunchKind::Uppercut,
                ] {
                    ui.selectable_value(&mut kind, Some(k), format!("{k:?}"));
                }
            });
        if kind != label.punch_kind {
            out.push(Command::Edit(Edit::SetPunchKind { id, kind }));
        }
        if let Some(mut local) = label.target_local {
            let before = local;
            ui.horizontal(|ui| {
                ui.label("target (local m)");
                for v in &mut local {
                    ui.add(egui::DragValue::new(v).speed(0.005).max_decimals(3));
                }
            });
            if local != before {
                // Move the world target by the same offset (rotated into world by the apex frame).
                let lf = doc
                    .input
                    .frames
                    .get(label.apex)
                    .copied()
                    .unwrap_or_default();
                let world_new = lf.point_to_world(glam::Vec3::from(local)).to_array();
                out.push(Command::Edit(Edit::SetTarget {
                    id,
                    local,
                    world: world_new,
                }));
            }
        }
        ui.label(format!(
            "peak speed {:.2} m/s, confidence {:.2}",
            label.peak_speed_m_s, label.confidence
        ));
    } else if let Some(d) = label.step_direction {
        ui.label(format!("direction {d:?}"));
    }
    if ui.button("Delete label").clicked() {
        out.push(Command::Edit(Edit::Delete(id)));
    }
    TabOutput::commands(out)
}

//! The workstation driven by `egui_kittest` without a GPU: open the sample take, move a
//! threshold slider and see the punch count change, select and delete a label, undo
//! restores it, save, reopen, and the edit is there; the document's one history (undo and
//! redo restore the thresholds with the labels, hand edits survive slider moves and undos).

mod common;

use common::{harness, run_until, sample_copy};
use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use ringside_app::gui::app::{Persisted, RingsideApp};
use ringside_app::gui::document::{Command, Document};
use ringside_core::annotate::{AnnotationParams, Edit, Origin, Track};

fn punches(app: &RingsideApp) -> usize {
    app.doc.as_ref().map_or(0, |d| {
        d.labels
            .labels()
            .iter()
            .filter(|l| l.track.is_punch())
            .count()
    })
}

#[test]
fn edit_undo_save_and_reopen() {
    let path = sample_copy("edit");
    let app = RingsideApp::new(Persisted::default(), Some(path.clone()), None);
    assert!(app.doc.is_some(), "{:?}", app.messages);
    let mut h = harness(app, [1400.0, 900.0]);
    h.run_steps(3);
    let before = punches(h.state());
    assert!(before > 50, "{before} punches on the sample take");

    // A much higher speed threshold keeps only the fastest punches.
    h.get_by_role_and_label(Role::Slider, "Speed threshold")
        .set_value_accesskit(3.5);
    h.run_steps(3);
    let after = punches(h.state());
    println!("punches: {before} at the default threshold, {after} at 3.5 m/s");
    assert!(after < before);
    assert!(
        (h.state()
            .doc
            .as_ref()
            .unwrap()
            .take
            .annotation
            .punch
            .speed_threshold_m_s
            - 3.5)
            .abs()
            < 1e-6
    );

    // Shift+Right selects the next label (once the slider gives up keyboard focus, as a
    // click elsewhere would do); the inspector deletes it.
    h.ctx.memory_mut(|m| {
        if let Some(id) = m.focused() {
            m.surrender_focus(id);
        }
    });
    h.run_steps(1);
    h.key_press_modifiers(egui::Modifiers::SHIFT, egui::Key::ArrowRight);
    h.run_steps(2);
    let selected = h.state().selected.expect("a label is selected");
    h.get_by_label("Delete label").click();
    h.run_steps(2);
    let labels = |h: &Harness<'_, RingsideApp>| {
        h.state()
            .doc
            .as_ref()
            .unwrap()
            .labels
            .get(selected)
            .cloned()
    };
    assert!(labels(&h).is_none(), "deleted");
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run_steps(2);
    let restored = labels(&h).expect("undo restores the label");
    h.key_press_modifiers(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::Z,
    );
    h.run_steps(2);
    assert!(labels(&h).is_none(), "redo deletes it again");
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
    h.run_steps(2);
    assert!(!h.state().doc.as_ref().unwrap().dirty);
    let saved_count = punches(h.state());

    // Reopen: the threshold and the deletion are there.
    let again = RingsideApp::new(Persisted::default(), Some(path.clone()), None);
    let doc = again.doc.as_ref().unwrap();
    assert!((doc.take.annotation.punch.speed_threshold_m_s - 3.5).abs() < 1e-6);
    assert!(
        doc.labels
            .labels()
            .iter()
            .all(|l| !(l.track == restored.track
                && l.start == restored.start
                && l.end == restored.end))
    );
    assert_eq!(punches(&again), saved_count);
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

#[test]
fn a_bad_file_shows_its_error_and_the_app_keeps_working() {
    let dir = ringside_tests::temp_folder("gui-bad");
    let bad = dir.join("broken.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0\n}\n").unwrap();
    let app = RingsideApp::new(Persisted::default(), Some(bad), None);
    assert!(app.doc.is_none());
    let message = app.messages.last().cloned().unwrap_or_default();
    assert!(
        message.contains("broken.bvh: line 4: expected OFFSET with 3 numbers"),
        "{message}"
    );
    let mut h = harness(app, [1400.0, 900.0]);
    h.run_steps(2);
    assert!(
        h.query_by_label_contains("line 4").is_some(),
        "the error is shown"
    );
    // Opening a good take afterwards works.
    let good = sample_copy("after-bad");
    h.state_mut().open(good.clone(), None);
    h.run_steps(2);
    assert!(h.state().doc.is_some());
    std::fs::remove_dir_all(dir).ok();
    std::fs::remove_dir_all(good.parent().unwrap()).ok();
}

#[test]
fn a_label_edge_is_grabbed_where_the_button_went_down() {
    // Press 3 points inside a punch label's start edge (the grab zone is 5 points) and drag
    // 20 points right. egui reports the drag only after 6 points, when the pointer is
    // already off the zone: the edge must still move, not the view.
    let path = sample_copy("grab");
    let app = RingsideApp::new(Persisted::default(), Some(path.clone()), None);
    let mut h = harness(app, [1400.0, 900.0]);
    h.run_steps(3);
    // Zoomed in to 600 frames (about 1.6 points per frame, a 27-frame punch 43 points
    // wide): zoomed out to the whole take, a punch is 4 points wide and its end edge is
    // nearer the press than its start.
    if let Some(m) = h.state_mut().timeline.mapping.as_mut() {
        m.visible_frames = 600.0;
    }
    h.run_steps(2);
    let (mapping, rect) = {
        let t = &h.state().timeline;
        (
            t.mapping.expect("timeline drawn"),
            t.rect.expect("timeline drawn"),
        )
    };
    let doc = h.state().doc.as_ref().unwrap();
    // A left punch well inside the view, with room on either side.
    let label = doc
        .labels
        .labels()
        .iter()
        .find(|l| {
            l.track == Track::LeftPunch
                && l.start as f64 > mapping.first_frame + 50.0
                && (l.end as f64) < mapping.first_frame + mapping.visible_frames - 50.0
        })
        .cloned()
        .expect("a left punch");
    let first_before = mapping.first_frame;
    let row_y =
        rect.top() + ringside_app::gui::timeline::TOP_PAD + ringside_app::gui::timeline::ROW * 1.5;
    let x0 = mapping.frame_to_x(label.start as f64) + 3.0;
    let at = |x: f32| egui::pos2(x, row_y);
    h.event(egui::Event::PointerMoved(at(x0)));
    h.run_steps(1);
    h.event(egui::Event::PointerButton {
        pos: at(x0),
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: egui::Modifiers::NONE,
    });
    h.run_steps(1);
    for dx in [4.0, 8.0, 12.0, 16.0, 20.0] {
        h.event(egui::Event::PointerMoved(at(x0 + dx)));
        h.run_steps(1);
    }
    h.event(egui::Event::PointerButton {
        pos: at(x0 + 20.0),
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: egui::Modifiers::NONE,
    });
    h.run_steps(2);
    let state = h.state();
    let moved = state.doc.as_ref().unwrap().labels.get(label.id).cloned();
    let view_after = state.timeline.mapping.unwrap().first_frame;
    println!(
        "start {} -> {:?}; view from frame {first_before} to {view_after}",
        label.start,
        moved.as_ref().map(|l| l.start)
    );
    let moved = moved.expect("the label is still there");
    let expected = mapping.x_to_frame_index(x0 + 20.0, state.doc.as_ref().unwrap().frame_count());
    assert_eq!(
        moved.start,
        expected.min(moved.end),
        "the start edge followed the pointer"
    );
    assert_eq!(moved.origin, Origin::Manual);
    assert!(
        (view_after - first_before).abs() < 1e-9,
        "the view did not pan"
    );
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

fn speed(doc: &Document) -> f32 {
    doc.take.annotation.punch.speed_threshold_m_s
}

fn with_speed(doc: &Document, v: f32) -> Command {
    let mut p: AnnotationParams = doc.take.annotation;
    p.punch.speed_threshold_m_s = v;
    Command::SetAnnotation(p)
}

#[test]
fn undo_restores_the_thresholds_with_the_labels_and_keeps_hand_edits() {
    let path = sample_copy("history");
    let mut doc = Document::load(&path).expect("the sample loads");
    let default_speed = speed(&doc);
    // Drag a punch's end two frames later: it turns manual.
    let punch = doc
        .labels
        .labels()
        .iter()
        .find(|l| l.track == Track::LeftPunch)
        .cloned()
        .expect("a left punch");
    doc.apply(Command::Edit(Edit::SetRange {
        id: punch.id,
        start: punch.start,
        end: punch.end + 2,
    }))
    .unwrap();
    let edited = doc.labels.get(punch.id).cloned().unwrap();
    assert_eq!(edited.origin, Origin::Manual);
    let labels_after_edit = doc.labels.labels().to_vec();

    // A slider drag (three values) is one step; undo brings back threshold and labels.
    for v in [2.0, 2.2, 2.4] {
        doc.apply(with_speed(&doc, v)).unwrap();
    }
    assert!((speed(&doc) - 2.4).abs() < 1e-6);
    doc.apply(Command::Undo).unwrap();
    assert!(
        (speed(&doc) - default_speed).abs() < 1e-6,
        "the threshold went back with the labels: {} (default {default_speed})",
        speed(&doc)
    );
    assert_eq!(doc.labels.labels(), labels_after_edit.as_slice());

    // The slider again: the hand edit stays, and two undos take back the slider, then it.
    doc.apply(with_speed(&doc, 2.0)).unwrap();
    assert_eq!(
        doc.labels.get(punch.id),
        Some(&edited),
        "the manual edit survives"
    );
    doc.apply(Command::Undo).unwrap();
    assert!((speed(&doc) - default_speed).abs() < 1e-6);
    assert_eq!(doc.labels.get(punch.id), Some(&edited));
    doc.apply(Command::Undo).unwrap();
    let undone = doc.labels.get(punch.id).cloned().unwrap();
    assert_eq!((undone.end, undone.origin), (punch.end, Origin::Auto));

    // Redo replays both, thresholds included.
    doc.apply(Command::Redo).unwrap();
    assert_eq!(doc.labels.get(punch.id), Some(&edited));
    doc.apply(Command::Redo).unwrap();
    assert!(
        (speed(&doc) - 2.0).abs() < 1e-6,
        "redo restores the threshold too"
    );
    assert_eq!(doc.labels.get(punch.id), Some(&edited));
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// Labels are stored in source frames: a trim moves the shown window, never a label
/// against the motion; a label the trim leaves out is kept (hidden, saved) and comes back
/// when the trim takes it in again; undo and redo bring back trim and labels together.
#[test]
fn trims_keep_manual_labels_on_their_motion() {
    let path = sample_copy("trim");
    let mut doc = Document::load(&path).expect("the sample loads");
    assert!(doc.take.cleanup_enabled);
    let added = doc
        .apply(Command::Edit(Edit::Add(
            ringside_core::annotate::Label::span(Track::LeftPunch, 468, 506, Origin::Manual),
        )))
        .unwrap()
        .expect("the new label's id");
    let manual_at = |doc: &Document| -> Option<(usize, usize)> {
        doc.labels
            .labels()
            .iter()
            .find(|l| l.id == added)
            .map(|l| (l.start, l.end))
    };
    let saved_at = |doc: &Document| -> Option<(usize, usize)> {
        doc.take_file()
            .labels
            .iter()
            .find(|l| l.origin == Origin::Manual && l.track == Track::LeftPunch)
            .map(|l| (l.start, l.end))
    };
    let trim = |doc: &Document, start: usize| {
        let mut c = doc.take.cleanup;
        c.trim = Some(ringside_core::cleanup::FrameRange {
            start,
            end: doc.capture.clip.frame_count(),
        });
        Command::SetCleanup(c)
    };
    // Start at 300: the label is 300 frames earlier in the shown clip, the same motion.
    doc.apply(trim(&doc, 300)).unwrap();
    assert_eq!(manual_at(&doc), Some((168, 206)));
    assert_eq!(saved_at(&doc), Some((468, 506)));
    // Start at 500: it falls outside; it is hidden, not deleted, and saved where it was.
    doc.apply(trim(&doc, 500)).unwrap();
    assert_eq!(manual_at(&doc), None);
    assert_eq!(doc.hidden.len(), 1);
    assert_eq!(saved_at(&doc), Some((468, 506)));
    // Cleanup off shows the source: the label is back at its own frames.
    doc.apply(Command::SetCleanupEnabled(false)).unwrap();
    assert_eq!(
        doc.labels
            .labels()
            .iter()
            .find(|l| l.origin == Origin::Manual)
            .map(|l| (l.start, l.end)),
        Some((468, 506))
    );
    assert!(doc.hidden.is_empty());
    // Undo: hidden again under the 500 trim; undo: at 168 under the 300 trim.
    doc.apply(Command::Undo).unwrap();
    assert!(doc.take.cleanup_enabled);
    assert_eq!((manual_at(&doc), doc.hidden.len()), (None, 1));
    doc.apply(Command::Undo).unwrap();
    assert_eq!(doc.take.cleanup.trim.map(|t| t.start), Some(300));
    assert_eq!(manual_at(&doc), Some((168, 206)));
    assert!(doc.hidden.is_empty());
    doc.apply(Command::Redo).unwrap();
    assert_eq!((manual_at(&doc), doc.hidden.len()), (None, 1));
    // Saved with the 500 trim and reopened: the hidden label is still there.
    doc.save().unwrap();
    let mut reopened = Document::load(&path).unwrap();
    assert_eq!(reopened.hidden.len(), 1);
    assert_eq!(saved_at(&reopened), Some((468, 506)));
    reopened.apply(trim(&reopened, 0)).unwrap();
    assert_eq!(reopened.hidden.len(), 0);
    assert_eq!(
        reopened
            .labels
            .labels()
            .iter()
            .find(|l| l.origin == Origin::Manual)
            .map(|l| (l.start, l.end)),
        Some((468, 506))
    );
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// A threshold change keeps the ids of the auto labels it finds again, so a selection
/// survives a slider move.
#[test]
fn re_annotation_keeps_the_ids_of_labels_it_finds_again() {
    let path = sample_copy("ids");
    let mut doc = Document::load(&path).expect("the sample loads");
    let before: Vec<_> = doc.labels.labels().to_vec();
    let mut params = doc.take.annotation;
    params.punch.speed_threshold_m_s *= 1.02;
    doc.apply(Command::SetAnnotation(params)).unwrap();
    let kept = doc
        .labels
        .labels()
        .iter()
        .filter(|l| {
            before
                .iter()
                .any(|b| b.id == l.id && b.track == l.track && b.start.abs_diff(l.start) <= 5)
        })
        .count();
    let total = doc.labels.labels().len();
    println!("{kept} of {total} labels kept their ids after a 2 % threshold change");
    assert!(kept * 10 >= total * 9, "{kept} of {total}");
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// Cleanup runs on a worker: a change of a cleanup setting returns at once with the old
/// cleanup still shown and the new setting asked; a second change while the first computes
/// replaces it; once the worker answers, the take holds the last setting, and undo and redo
/// of it (cached) never wait for the worker.
#[test]
fn cleanup_changes_are_computed_off_the_ui_thread() {
    let path = sample_copy("cleanup_worker");
    let ctx = egui::Context::default();
    let mut app = RingsideApp::new(Persisted::default(), Some(path.clone()), Some(&ctx));
    let deadline = std::time::Instant::now() + std::time::Duration::from_mins(2);
    while app.doc.is_none() {
        assert!(std::time::Instant::now() < deadline, "{:?}", app.messages);
        app.logic(&ctx);
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let doc = app.doc.as_ref().unwrap();
    let hips = doc.capture.roles.joint(ringside_core::JointRole::Hips);
    let hips_y = doc.cleaned.positions[hips].y;
    let original = doc.take.cleanup;
    let mut first = original;
    first.floor_offset_m = 0.03;
    let mut second = original;
    second.floor_offset_m = 0.05;
    app.command(Command::SetCleanup(first));
    app.command(Command::SetCleanup(second));
    // Nothing waited: the take still holds the old setting; the panel shows the new one.
    assert_eq!(app.doc.as_ref().unwrap().take.cleanup, original);
    assert_eq!(app.asked_cleanup(), Some(second));
    assert!(app.cleaning());
    while app.cleaning() {
        assert!(std::time::Instant::now() < deadline, "{:?}", app.messages);
        app.logic(&ctx);
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(app.messages.is_empty(), "{:?}", app.messages);
    let doc = app.doc.as_ref().unwrap();
    assert_eq!(doc.take.cleanup, second, "the latest request won");
    // The first request never became an undo step: one undo goes back to the original.
    app.command(Command::Undo);
    assert!(!app.cleaning(), "the original cleanup is cached");
    assert_eq!(app.doc.as_ref().unwrap().take.cleanup, original);
    app.command(Command::Redo);
    assert!(!app.cleaning(), "the redone cleanup is cached");
    assert_eq!(app.doc.as_ref().unwrap().take.cleanup, second);
    // The shown cleanup is the new one: a 5 cm floor offset lifts the first frame's hips
    // by 5 cm (within 1 mm).
    let dy = app.doc.as_ref().unwrap().cleaned.positions[hips].y - hips_y;
    println!("hips moved {dy:.4} m with a 5 cm floor offset");
    assert!((dy - 0.05).abs() < 1e-3, "hips moved {dy} m");
}

/// A click on a label track seeks there, as on the scrubber: on an empty stretch it also
/// clears the selection, on a label it selects it.
#[test]
fn a_click_on_a_track_scrubs() {
    let path = sample_copy("scrub");
    let app = RingsideApp::new(Persisted::default(), Some(path.clone()), None);
    let mut h = harness(app, [1400.0, 900.0]);
    h.run_steps(3);
    // Zoomed in to 600 frames (about 1.6 points per frame, a 27-frame punch 43 points
    // wide): zoomed out to the whole take, a punch is 4 points wide and its end edge is
    // nearer the press than its start.
    if let Some(m) = h.state_mut().timeline.mapping.as_mut() {
        m.visible_frames = 600.0;
    }
    h.run_steps(2);
    let (mapping, rect) = {
        let t = &h.state().timeline;
        (t.mapping.expect("drawn"), t.rect.expect("drawn"))
    };
    let doc = h.state().doc.as_ref().unwrap();
    let frames = doc.frame_count();
    let lefts: Vec<_> = doc.labels.track(Track::LeftPunch).cloned().collect();
    // A gap of at least 20 frames between two left punches, inside the view.
    let (gap_frame, punch) = lefts
        .windows(2)
        .find(|w| {
            w[1].start > w[0].end + 20
                && (w[1].end as f64) < mapping.first_frame + mapping.visible_frames
        })
        .map(|w| (usize::midpoint(w[0].end, w[1].start), w[1].clone()))
        .expect("two left punches apart in view");
    let row_y =
        rect.top() + ringside_app::gui::timeline::TOP_PAD + ringside_app::gui::timeline::ROW * 1.5;
    let click = |h: &mut Harness<'_, RingsideApp>, frame: usize| {
        let p = egui::pos2(mapping.frame_to_x(frame as f64 + 0.5), row_y);
        h.event(egui::Event::PointerMoved(p));
        h.run_steps(1);
        for pressed in [true, false] {
            h.event(egui::Event::PointerButton {
                pos: p,
                button: egui::PointerButton::Primary,
                pressed,
                modifiers: egui::Modifiers::NONE,
            });
        }
        h.run_steps(2);
    };
    click(&mut h, punch.apex);
    assert_eq!(h.state().selected, Some(punch.id));
    let at = h.state().playhead();
    assert!(
        at.abs_diff(punch.apex) <= 1,
        "playhead {at}, clicked {}",
        punch.apex
    );
    click(&mut h, gap_frame);
    assert_eq!(h.state().selected, None);
    let at = h.state().playhead();
    assert!(
        at.abs_diff(gap_frame) <= 1,
        "playhead {at}, clicked {gap_frame} of {frames}"
    );
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// File > Open draws its dialog in the window (no system portal needed): it lists the
/// folder's captures, a click selects one and Open loads it.
#[test]
fn the_in_window_file_dialog_opens_a_take() {
    let path = sample_copy("browse");
    let dir = path.parent().unwrap().join("more");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let other = dir.join("other.bvh");
    std::fs::copy(&path, &other).unwrap();
    std::fs::write(dir.join("readme.txt"), b"not a capture").unwrap();
    let app = RingsideApp::new(Persisted::default(), Some(path.clone()), None);
    let mut h = harness(app, [1400.0, 900.0]);
    h.run_steps(2);
    h.state_mut()
        .run(ringside_app::gui::commands::UiCommand::Open);
    h.state_mut()
        .browser
        .as_mut()
        .expect("a dialog")
        .enter(dir.clone());
    h.run_steps(2);
    assert!(
        h.query_by_label("readme.txt").is_none(),
        "only captures are listed"
    );
    h.get_by_label("sub/");
    h.get_by_label("other.bvh").click();
    h.run_steps(2);
    h.get_by_label("Open").click();
    run_until(&mut h, std::time::Duration::from_mins(1), |h| {
        h.state().doc.as_ref().is_some_and(|d| d.path == other)
    });
    assert!(h.state().browser.is_none(), "the dialog closed");
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

//! The workstation's rough edges from a new user's tour, driven by
//! `egui_kittest`: the wheel over a side-panel plot scrolls the panel, two slider gestures
//! are two undo steps, a moved or hand-made punch gets its target and kind from the motion,
//! an undone delete selects its label again, undo back to the saved state clears the
//! unsaved mark, the side panel never takes more than half the window, and the Takes tab
//! lists a folder and opens what is clicked.

mod common;

use common::{harness, run_until, sample_copy};
use egui::accesskit::Role;
use egui_kittest::kittest::Queryable;
use ringside_app::gui::app::{Persisted, RingsideApp, Tab};
use ringside_app::gui::document::Command;
use ringside_app::gui::plots::plot_id;
use ringside_core::annotate::{Edit, Label, Origin, Track};

fn opened(test: &str, tab: Tab) -> (std::path::PathBuf, RingsideApp) {
    let path = sample_copy(test);
    let persisted = Persisted {
        tab,
        ..Persisted::default()
    };
    let app = RingsideApp::new(persisted, Some(path.clone()), None);
    assert!(app.doc.is_some(), "{:?}", app.messages);
    (path, app)
}

/// Ten notches of the wheel with the pointer over the punch-duration histogram: the panel
/// scrolls (the histogram's heading moves up by more than 50 points) and the plot's view
/// stays where it was (bounds equal to 1e-9).
#[test]
fn the_wheel_over_a_panel_plot_scrolls_the_panel_not_the_plot() {
    let (path, app) = opened("wheel", Tab::Stats);
    let mut h = harness(app, [1100.0, 900.0]);
    h.run_steps(4);
    let heading = "Punch durations (frames)";
    let before = h.get_by_label(heading).rect();
    let bounds = |h: &egui_kittest::Harness<'_, RingsideApp>| {
        egui_plot::PlotMemory::load(&h.ctx, plot_id("punch_hist"))
            .map(|m| *m.bounds())
            .expect("the step histogram was drawn")
    };
    let plot_before = bounds(&h);
    // The histogram sits under its heading; the pointer goes 40 points into it.
    let over_plot = egui::pos2(before.left() + 60.0, before.bottom() + 40.0);
    assert!(
        over_plot.y < 900.0,
        "the histogram is on screen: {before:?}"
    );
    h.hover_at(over_plot);
    h.run_steps(1);
    for _ in 0..10 {
        h.event(egui::Event::MouseWheel {
            unit: egui::MouseWheelUnit::Line,
            delta: egui::vec2(0.0, -1.0),
            phase: egui::TouchPhase::Move,
            source: egui::MouseWheelSource::Wheel,
            modifiers: egui::Modifiers::NONE,
        });
        h.run_steps(2);
    }
    h.run_steps(20);
    let after = h.get_by_label(heading).rect();
    println!(
        "heading top {:.0} -> {:.0} points",
        before.top(),
        after.top()
    );
    assert!(
        after.top() < before.top() - 50.0,
        "the panel scrolled: {before:?} -> {after:?}"
    );
    let plot_after = bounds(&h);
    for (a, b) in [
        (plot_before.min(), plot_after.min()),
        (plot_before.max(), plot_after.max()),
    ] {
        assert!(
            (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
            "the plot kept its view: {plot_before:?} -> {plot_after:?}"
        );
    }
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// The open take's cleanup blend (frames) and floor offset (metres).
fn cleanup(h: &egui_kittest::Harness<'_, RingsideApp>) -> (usize, f32) {
    let c = h.state().doc.as_ref().expect("a take is open").take.cleanup;
    (c.blend_frames, c.floor_offset_m)
}

/// Blend moved, let go, then the floor offset moved: two undo steps. Undo once puts back
/// the floor offset only; undo again the blend; redo twice brings each back in turn.
#[test]
fn two_slider_gestures_are_two_undo_steps() {
    let (path, app) = opened("gestures", Tab::Clean);
    let mut h = harness(app, [1100.0, 900.0]);
    h.run_steps(3);
    let (blend0, floor0) = cleanup(&h);
    h.get_by_role_and_label(Role::Slider, "Blend")
        .set_value_accesskit(29.0);
    h.run_steps(3);
    h.get_by_role_and_label(Role::Slider, "Floor offset")
        .set_value_accesskit(0.17);
    h.run_steps(3);
    assert_eq!(cleanup(&h), (29, 0.17));
    let undo = |h: &mut egui_kittest::Harness<'_, RingsideApp>, c: Command| {
        h.state_mut().command(c);
        h.run_steps(2);
    };
    undo(&mut h, Command::Undo);
    assert_eq!(
        cleanup(&h),
        (29, floor0),
        "the first undo takes back the floor only"
    );
    undo(&mut h, Command::Undo);
    assert_eq!(cleanup(&h), (blend0, floor0));
    undo(&mut h, Command::Redo);
    assert_eq!(cleanup(&h), (29, floor0));
    undo(&mut h, Command::Redo);
    assert_eq!(cleanup(&h), (29, 0.17));
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// The same with the pointer: press on the Blend slider, drag it, let go; then drag the
/// floor offset. Undo takes back the floor offset only.
#[test]
fn two_slider_drags_with_the_pointer_are_two_undo_steps() {
    let (path, app) = opened("drags", Tab::Clean);
    let mut h = harness(app, [1100.0, 900.0]);
    h.run_steps(3);
    let (blend0, floor0) = cleanup(&h);
    let drag = |h: &mut egui_kittest::Harness<'_, RingsideApp>, slider: &str, dx: f32| {
        let r = h.get_by_role_and_label(Role::Slider, slider).rect();
        let from = egui::pos2(r.left() + 0.5 * r.width(), r.center().y);
        h.hover_at(from);
        h.run_steps(1);
        h.drag_at(from);
        h.run_steps(1);
        for i in 1..=5 {
            h.hover_at(from + egui::vec2(dx * i as f32 / 5.0, 0.0));
            h.run_steps(1);
        }
        h.drop_at(from + egui::vec2(dx, 0.0));
        // Waits out the cleanup worker (none here: commands run at once without a window).
        h.run_steps(4);
    };
    drag(&mut h, "Blend", 40.0);
    let (blend1, _) = cleanup(&h);
    assert_ne!(blend1, blend0, "the drag moved the blend");
    drag(&mut h, "Floor offset", 40.0);
    let (_, floor1) = cleanup(&h);
    assert!(
        (floor1 - floor0).abs() > 1e-4,
        "the drag moved the floor offset"
    );
    println!("blend {blend0} -> {blend1}, floor {floor0} -> {floor1}");
    h.state_mut().command(Command::Undo);
    h.run_steps(2);
    assert_eq!(
        cleanup(&h),
        (blend1, floor0),
        "one undo takes back the second drag only"
    );
    h.state_mut().command(Command::Undo);
    h.run_steps(2);
    assert_eq!(cleanup(&h), (blend0, floor0));
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// Moving an automatic punch's apex gives it the wrist's position at its new frame as its
/// target (the take file saves that); a punch drawn by hand over the same frames gets the
/// automatic one's target (1e-5 m), kind and peak speed, and counts in the Stats kind table.
#[test]
fn moved_and_hand_made_punches_get_their_target_and_kind() {
    let (path, mut app) = opened("describe", Tab::Stats);
    let doc = app.doc.as_ref().unwrap();
    let auto = doc
        .labels
        .labels()
        .iter()
        .find(|l| l.track == Track::RightPunch && l.origin == Origin::Auto && l.apex > l.start + 4)
        .cloned()
        .expect("an automatic right punch");
    let wrist = |doc: &ringside_app::gui::document::Document, f: usize| {
        doc.input.arms[1].wrist_world[f].to_array()
    };
    let new_apex = auto.apex - 3;
    app.command(Command::Edit(Edit::SetApex {
        id: auto.id,
        apex: new_apex,
    }));
    let doc = app.doc.as_ref().unwrap();
    let moved = doc.labels.get(auto.id).expect("still there").clone();
    let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|i| (a[i] - b[i]).abs() < 1e-5);
    assert!(close(moved.target_world.unwrap(), wrist(doc, new_apex)));
    assert!(!close(
        moved.target_world.unwrap(),
        auto.target_world.unwrap()
    ));
    let saved = doc
        .take_file()
        .labels
        .into_iter()
        .find(|l| l.id == auto.id)
        .expect("saved");
    assert_eq!(saved.target_world, moved.target_world);

    // Delete it and draw it again by hand, as the timeline's double-click would.
    app.command(Command::Edit(Edit::Delete(auto.id)));
    let right_before = right_kinds(&app);
    app.command(Command::Edit(Edit::Add(Label {
        apex: auto.apex,
        ..Label::span(Track::RightPunch, auto.start, auto.end, Origin::Manual)
    })));
    let id = app.selected.expect("the new label is selected");
    let made = app.doc.as_ref().unwrap().labels.get(id).unwrap().clone();
    assert!(close(
        made.target_world.unwrap(),
        auto.target_world.unwrap()
    ));
    assert_eq!(made.punch_kind, auto.punch_kind);
    assert!((made.peak_speed_m_s - auto.peak_speed_m_s).abs() < 1e-5);
    assert_eq!(
        right_kinds(&app),
        right_before + 1,
        "the kind table counts it"
    );

    // Undoing a delete selects the label it brings back.
    app.command(Command::Edit(Edit::Delete(id)));
    assert!(app.selected.is_none());
    app.command(Command::Undo);
    assert_eq!(app.selected, Some(id));
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// Right punches the Stats tab's kind table counts.
fn right_kinds(app: &RingsideApp) -> usize {
    let s = ringside_core::annotate::label_stats(
        app.doc.as_ref().expect("a take is open").labels.labels(),
    );
    s.by_kind[1].iter().map(|k| k.count).sum()
}

/// An edit marks the take unsaved; undoing it clears the mark (the window title's
/// "(unsaved)" goes); after a save, an edit and its undo leave it saved; redo marks it
/// unsaved again.
#[test]
fn undo_back_to_the_saved_state_clears_the_unsaved_mark() {
    let (path, app) = opened("saved", Tab::Annotate);
    let mut h = harness(app, [1100.0, 800.0]);
    h.run_steps(2);
    let dirty = |h: &egui_kittest::Harness<'_, RingsideApp>| h.state().doc.as_ref().unwrap().dirty;
    assert!(!dirty(&h));
    let first = h.state().doc.as_ref().unwrap().labels.labels()[0].id;
    let act = |h: &mut egui_kittest::Harness<'_, RingsideApp>, c: Command| {
        h.state_mut().command(c);
        h.run_steps(2);
    };
    act(&mut h, Command::Edit(Edit::Delete(first)));
    assert!(dirty(&h));
    assert!(h.query_by_label_contains("(unsaved)").is_some());
    act(&mut h, Command::Undo);
    assert!(!dirty(&h), "undo back to the opened state");
    assert!(h.query_by_label_contains("(unsaved)").is_none());
    act(&mut h, Command::Redo);
    assert!(dirty(&h));
    h.state_mut().save();
    h.run_steps(2);
    assert!(!dirty(&h));
    h.get_by_role_and_label(Role::Slider, "Speed threshold")
        .set_value_accesskit(3.0);
    h.run_steps(2);
    println!(
        "speed threshold {} m/s, {:?}",
        h.state()
            .doc
            .as_ref()
            .unwrap()
            .take
            .annotation
            .punch
            .speed_threshold_m_s,
        h.state().messages
    );
    assert!(dirty(&h));
    act(&mut h, Command::Undo);
    assert!(!dirty(&h), "undo back to the saved state");
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// At 800 x 500 the side panel takes at most half the window whatever its tab holds (the
/// Stats plots and tables, the Train tab), and the playback bar's last control is inside
/// the window.
#[test]
fn the_side_panel_leaves_the_viewport_and_the_playback_bar_whole() {
    for tab in [Tab::Annotate, Tab::Stats, Tab::Train, Tab::Evaluate] {
        let (path, app) = opened("narrow", tab);
        let mut h = harness(app, [800.0, 500.0]);
        h.run_steps(4);
        // The playback bar starts where the side panel ends.
        // The playback bar's Play (a Drive tab button of that name may be there too: the
        // lowest one is the bar's).
        let play = h
            .query_all_by_role_and_label(Role::Button, "Play")
            .map(|n| n.rect())
            .max_by(|a, b| a.top().total_cmp(&b.top()))
            .expect("the playback bar's Play button");
        println!("{tab:?}: the side panel ends at {:.0} points", play.left());
        assert!(
            play.left() <= 400.0 + 16.0,
            "{tab:?}: the side panel is too wide: {play:?}"
        );
        let last = h.get_by_label("Loop selection").rect();
        assert!(
            last.right() <= 800.0,
            "{tab:?}: the playback bar is cut off: {last:?}"
        );
        std::fs::remove_dir_all(path.parent().unwrap()).ok();
    }
}

/// A capture cut off part-way opens with what it holds, and the loader's warnings (the
/// frames the header declares against the frames read, the dropped last row) reach the
/// message bar and the log, each naming the file.
#[test]
fn a_cut_off_capture_warns_in_the_message_bar() {
    let path = sample_copy("cut");
    let text = std::fs::read_to_string(&path).expect("the sample");
    std::fs::write(&path, &text[..text.len() / 2]).expect("cut in half");
    let app = RingsideApp::new(Persisted::default(), Some(path.clone()), None);
    let mut h = harness(app, [1100.0, 700.0]);
    h.run_steps(3);
    let frames = h.state().doc.as_ref().expect("it opens").frame_count();
    let messages = h.state().messages.clone();
    println!("{frames} frames; {messages:?}");
    let name = path.display().to_string();
    assert!(
        messages
            .iter()
            .any(|m| m.contains(&name)
                && m.contains("the header says 7200 frames but the file holds")),
        "{messages:?}"
    );
    assert!(frames > 3000 && frames < 3700, "{frames}");
    // The bar shows the newest message (the log window holds every one).
    assert!(
        h.query_by_label_contains("the last frame has 26 of 72 values")
            .is_some()
    );
    std::fs::remove_dir_all(path.parent().unwrap()).ok();
}

/// The Takes tab lists the open folder's captures, sorted, the one with a take file marked
/// "(labelled)", and a click opens one: two captures in a folder, the second opened.
#[test]
fn the_takes_tab_lists_the_folder_and_a_click_opens_a_capture() {
    let first = sample_copy("takes");
    let dir = first.parent().expect("a folder").to_owned();
    let second = dir.join("second_take.bvh");
    std::fs::copy(&first, &second).expect("copy");
    std::fs::write(ringside_core::io::take::take_path(&first), "{}").expect("a take file");
    let persisted = Persisted {
        tab: Tab::Takes,
        folder: Some(dir),
        ..Persisted::default()
    };
    let mut h = harness(RingsideApp::new(persisted, None, None), [1100.0, 800.0]);
    let first_name = format!(
        "{}  (labelled)",
        first.file_name().unwrap().to_string_lossy()
    );
    let minute = std::time::Duration::from_mins(1);
    // The folder is read on a worker: frames run until its listing shows.
    run_until(&mut h, minute, |h| {
        h.query_by_label("second_take.bvh").is_some()
    });
    assert!(h.query_by_label(&first_name).is_some(), "the labelled mark");
    h.get_by_label("second_take.bvh").click();
    run_until(&mut h, minute, |h| {
        h.state().doc.as_ref().is_some_and(|d| d.path == second)
    });
}

/// The Evaluate tab's target file goes through the app's one action path: Load reads it
/// (a file that does not parse says which file and which entry, and keeps the targets
/// loaded before), Clear forgets them.
#[test]
fn the_evaluate_tab_loads_a_target_file_and_says_what_is_wrong_with_a_bad_one() {
    let take = sample_copy("targets");
    let dir = take.parent().expect("a folder").to_owned();
    let good = dir.join("targets.json");
    std::fs::write(
        &good,
        r#"{"left": [[0.1, 1.4, 0.5]], "right": [[-0.1, 1.3, 0.6], [0, 1.5, 0.6]]}"#,
    )
    .expect("write");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"left": [[0.1, 1.4]]}"#).expect("write");
    let persisted = Persisted {
        tab: Tab::Evaluate,
        ..Persisted::default()
    };
    let mut h = harness(
        RingsideApp::new(persisted, Some(take), None),
        [1400.0, 1000.0],
    );
    h.run_steps(2);
    let load = |h: &mut egui_kittest::Harness<'_, RingsideApp>, path: &std::path::Path| {
        h.state_mut().evaluation.targets_path = path.display().to_string();
        h.run_steps(1);
        h.get_by_label("Load").click_accesskit();
        h.run_steps(2);
        h.state().messages.last().cloned().unwrap_or_default()
    };
    let said = load(&mut h, &good);
    assert!(
        said.ends_with("1 left and 2 right targets loaded"),
        "{said}"
    );
    assert_eq!(h.state().evaluation.target_set.len(), 3);
    let said = load(&mut h, &bad);
    assert!(
        said.starts_with(&bad.display().to_string()) && said.contains("left[0]"),
        "{said}"
    );
    assert_eq!(
        h.state().evaluation.target_set.len(),
        3,
        "the targets before are kept"
    );
    h.get_by_label("Clear").click_accesskit();
    h.run_steps(2);
    assert!(h.state().evaluation.target_set.is_empty());
    std::fs::remove_dir_all(dir).ok();
}

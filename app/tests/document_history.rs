//! The document's one history under random use: sequences of label edits, threshold and
//! cleanup changes (trims among them), cleanup on and off, undo, redo, save and reopen, on a
//! short synthesized take. After every step: undoing everything returns the labels and
//! settings exactly to the start and redoing everything returns them to that step; a
//! settings change never moves a manual label against the motion (its source frames stay);
//! what is saved reads back equal to what is shown, and every 6 steps a fresh reopen of the
//! take shows the same.

#[path = "common/synthesized.rs"]
mod synthesized;

use ringside_app::gui::document::{Command, Document};
use ringside_app::gui::timeline::label_to_add;
use ringside_core::annotate::{AnnotationParams, Edit, Label, Origin, Track};
use ringside_core::cleanup::{CleanupParams, FrameRange};
use ringside_core::io::take::{TakeFile, load_take, take_path};
use ringside_core::rng::Rng;
use synthesized::synthesized_take;

/// A uniform index below `n` (0 when `n` is 0).
fn below(rng: &mut Rng, n: usize) -> usize {
    if n == 0 { 0 } else { rng.int(0, n - 1) }
}

/// What the document shows and would save: labels in source frames and the settings.
#[derive(Clone, Debug, PartialEq)]
struct State {
    labels: Vec<Label>,
    annotation: AnnotationParams,
    cleanup: CleanupParams,
    cleanup_enabled: bool,
}

fn sorted(mut labels: Vec<Label>) -> Vec<Label> {
    labels.sort_by_key(|l| (l.track, l.start, l.id));
    labels
}

fn state_of(take: &TakeFile) -> State {
    State {
        labels: sorted(take.labels.clone()),
        annotation: take.annotation,
        cleanup: take.cleanup,
        cleanup_enabled: take.cleanup_enabled,
    }
}

fn state(doc: &Document) -> State {
    state_of(&doc.take_file())
}

/// Manual labels by where they sit on the motion: (track, first, last source frame).
fn manual_spans(s: &State) -> Vec<(Track, usize, usize)> {
    let mut v: Vec<_> = s
        .labels
        .iter()
        .filter(|l| l.origin == Origin::Manual)
        .map(|l| (l.track, l.start, l.end))
        .collect();
    v.sort();
    v
}

/// A random command for the document as it stands.
fn random_command(rng: &mut Rng, doc: &Document) -> Command {
    let frames = doc.frame_count();
    let source_frames = doc.capture.clip.frame_count();
    let labels = doc.labels.labels();
    let pick = |rng: &mut Rng| labels.get(below(rng, labels.len()));
    match below(rng, 12) {
        11 => {
            // A label stretched onto the start of the next on its track: an auto neighbour
            // gives way, a manual one refuses.
            let pairs: Vec<(&Label, &Label)> = labels
                .windows(2)
                .filter(|w| w[0].track == w[1].track)
                .map(|w| (&w[0], &w[1]))
                .collect();
            match pairs.get(below(rng, pairs.len())) {
                Some((a, b)) => Command::Edit(Edit::SetRange {
                    id: a.id,
                    start: a.start,
                    end: b.start,
                }),
                None => Command::Undo,
            }
        }
        0 | 1 => {
            let track = Track::ALL[below(rng, 4)];
            let frame = below(rng, frames);
            match label_to_add(doc, track, frame) {
                Ok(l) => Command::Edit(Edit::Add(l)),
                Err(_) => Command::Undo,
            }
        }
        2 => pick(rng).map_or(Command::Redo, |l| Command::Edit(Edit::Delete(l.id))),
        3 => pick(rng).map_or(Command::Undo, |l| {
            let start = l.start.saturating_sub(below(rng, 6));
            Command::Edit(Edit::SetRange {
                id: l.id,
                start,
                // Up to 40 frames longer: into the next label at times (an auto one gives
                // way, a manual one refuses).
                end: (l.end + below(rng, 40)).min(frames - 1),
            })
        }),
        4 => {
            let mut p = doc.take.annotation;
            p.punch.speed_threshold_m_s = 1.5 + 0.25 * below(rng, 10) as f32;
            Command::SetAnnotation(p)
        }
        5 => {
            let mut c = doc.take.cleanup;
            c.trim = match below(rng, 3) {
                0 => None,
                _ => Some(FrameRange {
                    start: below(rng, 200),
                    end: source_frames - below(rng, 200),
                }),
            };
            Command::SetCleanup(c)
        }
        6 => {
            let mut c = doc.take.cleanup;
            c.floor_offset_m = 0.01 * below(rng, 5) as f32;
            Command::SetCleanup(c)
        }
        7 => Command::SetCleanupEnabled(!doc.take.cleanup_enabled),
        8 => Command::Undo,
        9 => Command::Redo,
        _ => pick(rng).map_or(Command::Undo, |l| {
            Command::Edit(Edit::SetApex {
                id: l.id,
                apex: usize::midpoint(l.start, l.end),
            })
        }),
    }
}

/// Undoes everything (must reach `start`), then redoes as many steps (must come back to
/// where it was; steps undone before stay on the redo stack beyond them).
fn round_trip(doc: &mut Document, start: &State, seed: u64, step: usize) {
    let now = state(doc);
    let mut undone = 0;
    while doc.labels.can_undo() {
        doc.apply(Command::Undo).expect("undo");
        undone += 1;
    }
    assert_eq!(
        state(doc),
        *start,
        "seed {seed} step {step}: undoing {undone} steps did not return to the start"
    );
    for _ in 0..undone {
        doc.apply(Command::Redo).expect("redo");
    }
    assert_eq!(
        state(doc),
        now,
        "seed {seed} step {step}: redoing {undone} steps did not return"
    );
}

#[test]
fn random_document_commands_keep_one_exact_history() {
    let dir = ringside_tests::temp_folder("history");
    let path = synthesized_take(&dir, 4242);
    let mut commands_run = 0;
    let mut refused = 0;
    for seed in 0..4_u64 {
        let _ = std::fs::remove_file(take_path(&path));
        let mut doc = Document::load(&path).expect("the synthesized take opens");
        assert!(
            !doc.labels.can_undo(),
            "the first annotation is not an undo step"
        );
        let start = state(&doc);
        let mut rng = Rng::new(seed * 7919 + 1);
        for step in 0..24 {
            let before = state(&doc);
            let command = random_command(&mut rng, &doc);
            let settings_change = matches!(
                command,
                Command::SetAnnotation(_) | Command::SetCleanup(_) | Command::SetCleanupEnabled(_)
            );
            commands_run += 1;
            if std::env::var_os("HISTORY_TRACE").is_some() {
                eprintln!("seed {seed} step {step}: {}", short(&command));
            }
            if doc.apply(command.clone()).is_err() {
                // A refused command (an overlap, say) changes nothing.
                refused += 1;
                assert_eq!(state(&doc), before, "seed {seed} step {step}: {command:?}");
            }
            let after = state(&doc);
            if settings_change {
                assert_eq!(
                    manual_spans(&after),
                    manual_spans(&before),
                    "seed {seed} step {step}: {command:?} moved a manual label"
                );
            }
            // Saved equals shown.
            doc.save().expect("saves");
            let saved = load_take(&take_path(&path)).expect("reads back");
            assert_eq!(state_of(&saved), after, "seed {seed} step {step}: saved");
            if step % 6 == 5 {
                let reopened = Document::load(&path).expect("reopens");
                assert_eq!(state(&reopened), after, "seed {seed} step {step}: reopened");
            }
            round_trip(&mut doc, &start, seed, step);
        }
    }
    println!("{commands_run} commands, {refused} refused");
    assert!(refused < commands_run / 2, "most commands did something");
    std::fs::remove_dir_all(&dir).ok();
}
/// A command in one line (`HISTORY_TRACE=1` prints each one, to follow a failure).
fn short(c: &Command) -> String {
    match c {
        Command::SetCleanup(p) => {
            format!("SetCleanup(trim {:?}, floor {})", p.trim, p.floor_offset_m)
        }
        Command::SetAnnotation(p) => format!("SetAnnotation({})", p.punch.speed_threshold_m_s),
        other => format!("{other:?}").chars().take(80).collect(),
    }
}

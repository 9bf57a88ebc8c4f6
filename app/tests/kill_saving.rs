//! `kill -9` while the workstation writes: a child process (this test binary, running the
//! ignored `child_edits_and_saves_until_killed`) edits a take, writes its recovery file
//! after every edit and saves the take file after every third, reporting each finished
//! write on stdout; the parent kills it at a random moment, 24 times. Every time the take
//! file is whole and holds a state at least as new as the last save reported, the
//! capture is untouched, and the next open offers a recovery holding at least the last
//! autosave reported (or the take file already does).

#[path = "common/synthesized.rs"]
mod synthesized;

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command as Process, Stdio};

use ringside_app::gui::document::{Command, Document, recovery_path};
use ringside_core::annotate::{Edit, Label, Origin, Track};
use ringside_core::io::take::{load_take, take_path};
use synthesized::synthesized_take;

const CHILD_ENV: &str = "RINGSIDE_KILL_TEST_TAKE";

/// The start frame of the take's manual left punch (the child moves it one frame per edit).
fn manual_start(labels: &[Label]) -> Option<usize> {
    labels
        .iter()
        .find(|l| l.origin == Origin::Manual && l.track == Track::LeftPunch)
        .map(|l| l.start)
}

/// The child: edit, autosave, and every third edit save, until killed (or 600 edits).
#[test]
#[ignore = "run by killing_the_workstation_mid_write_never_loses_a_file"]
fn child_edits_and_saves_until_killed() {
    let Some(path) = std::env::var_os(CHILD_ENV).map(PathBuf::from) else {
        return;
    };
    let mut doc = Document::load(&path).expect("the child opens the take");
    // Clear the left punch track so one manual label can move freely along it.
    let lefts: Vec<u64> = doc.labels.track(Track::LeftPunch).map(|l| l.id).collect();
    for id in lefts {
        doc.apply(Command::Edit(Edit::Delete(id))).unwrap();
    }
    let id = doc
        .apply(Command::Edit(Edit::Add(Label::span(
            Track::LeftPunch,
            0,
            20,
            Origin::Manual,
        ))))
        .unwrap()
        .expect("an id");
    for i in 1..600 {
        doc.apply(Command::Edit(Edit::SetRange {
            id,
            start: i,
            end: i + 20,
        }))
        .unwrap();
        doc.autosave().expect("autosave");
        println!("autosaved {i}");
        if i % 3 == 0 {
            doc.save().expect("save");
            println!("saved {i}");
        }
    }
}

#[test]
fn killing_the_workstation_mid_write_never_loses_a_file() {
    if std::env::var_os(CHILD_ENV).is_some() {
        return;
    }
    let dir = ringside_tests::temp_folder("kill");
    let path = synthesized_take(&dir, 99);
    let capture = std::fs::read(&path).unwrap();
    let exe = std::env::current_exe().unwrap();
    let mut seed = 12345_u64;
    let mut offered = 0;
    for trial in 0..24 {
        let _ = std::fs::remove_file(take_path(&path));
        let _ = std::fs::remove_file(recovery_path(&path));
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        // Kill after 1 to 40 reported writes, so the kill falls at varied moments.
        let lines_before_kill = 1 + (seed >> 33) % 40;
        let mut child = Process::new(&exe)
            .args([
                "child_edits_and_saves_until_killed",
                "--exact",
                "--ignored",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ENV, &path)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("the child starts");
        let out = BufReader::new(child.stdout.take().unwrap());
        let (mut autosaved, mut saved, mut seen) = (None, None, 0);
        for line in out.lines() {
            let Ok(line) = line else { break };
            let number = |prefix: &str| line.strip_prefix(prefix)?.trim().parse::<usize>().ok();
            if let Some(i) = number("autosaved ") {
                autosaved = Some(i);
                seen += 1;
            } else if let Some(i) = number("saved ") {
                saved = Some(i);
                seen += 1;
            }
            if seen >= lines_before_kill {
                break;
            }
        }
        child.kill().expect("SIGKILL");
        child.wait().unwrap();
        let autosaved = autosaved.expect("the child reported an autosave");
        // The take file, when there is one, is whole and at least the last reported save.
        let on_disk = if take_path(&path).exists() {
            let t = load_take(&take_path(&path)).unwrap_or_else(|e| {
                panic!("trial {trial}: the take file is broken after the kill: {e}")
            });
            manual_start(&t.labels)
        } else {
            assert!(
                saved.is_none(),
                "trial {trial}: a reported save left no file"
            );
            None
        };
        if let Some(k) = saved {
            let s = on_disk.expect("a saved take file");
            assert!(
                s >= k,
                "trial {trial}: take file at {s}, saved {k} was reported"
            );
        }
        // The next open offers the recovery when it is newer; restored, it holds at least
        // the last reported autosave. Without an offer the take file already does.
        let mut doc = Document::load(&path).expect("the take opens after the kill");
        let restored = if doc.recovery.is_some() {
            offered += 1;
            doc.restore_recovery().expect("the recovery file is whole");
            manual_start(&doc.take_file().labels)
        } else {
            on_disk
        };
        let r = restored.expect("the moved label survives");
        assert!(
            r >= autosaved,
            "trial {trial}: the next start shows frame {r}, autosave {autosaved} was reported"
        );
        assert!(
            r <= autosaved + 3,
            "trial {trial}: {r} is newer than any edit made"
        );
        assert_eq!(
            std::fs::read(&path).unwrap(),
            capture,
            "the capture is untouched"
        );
    }
    let litter: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| {
            std::path::Path::new(n)
                .extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("tmp"))
        })
        .collect();
    println!("24 kills, recovery offered after {offered}; temp files left: {litter:?}");
    std::fs::remove_dir_all(&dir).ok();
}

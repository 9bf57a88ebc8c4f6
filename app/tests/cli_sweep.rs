//! `ringside sweep` end to end on a tiny configuration (half a minute of synthesized sparring,
//! the quick preset, one epoch, two windows): the tables' rows, a rerun that keeps the
//! finished cells, a rerun with other settings refused, and Ctrl-C keeping nothing half done.

#[path = "common/interrupt.rs"]
mod signal;

use std::io::{BufRead as _, BufReader, Read as _};
use std::path::Path;
use std::process::{Command, Stdio};

const TINY: [&str; 8] = [
    "--minutes",
    "0.5",
    "--held-minutes",
    "0.5",
    "--preset",
    "quick",
    "--seed",
    "4242",
];

fn sweep(dir: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ringside"))
        .arg("sweep")
        .arg("--out")
        .arg(dir)
        .args(TINY)
        .args(extra)
        .output()
        .expect("runs")
}

fn rows(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .expect("the sweep writes its tables")
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

#[test]
fn cells_run_as_independent_jobs_in_one_folder_and_merge() {
    let dir = ringside_tests::temp_folder("sweep-cells");
    let windows = ["--epochs", "1", "--windows", "14:3,10:2"];
    // The cells the flags choose, numbered for a scheduler; 14:3 samples as 12:3.
    let list = sweep(&dir, &[&windows[..], &["--list-cells"]].concat());
    assert!(list.status.success());
    assert_eq!(String::from_utf8_lossy(&list.stdout), "0 12:3\n1 10:2\n");
    let all = sweep(&dir, &["--list-cells"]);
    let lines = String::from_utf8_lossy(&all.stdout).lines().count();
    // The punch table's 18 rows and the stepping table's 8 sample 16 distinct windows.
    assert_eq!(lines, 16);
    let outside = sweep(&dir, &[&windows[..], &["--cell", "2"]].concat());
    assert!(!outside.status.success());
    assert!(String::from_utf8_lossy(&outside.stderr).contains("cells 0 to 1"));
    // Both cells at once, as two jobs of an array sharing the folder.
    let jobs: Vec<_> = ["0", "1"]
        .iter()
        .map(|n| {
            Command::new(env!("CARGO_BIN_EXE_ringside"))
                .arg("sweep")
                .arg("--out")
                .arg(&dir)
                .args(TINY)
                .args(windows)
                .args(["--cell", n])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("starts")
        })
        .collect();
    for job in jobs {
        let out = job.wait_with_output().expect("runs");
        assert!(
            out.status.success(),
            "{}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(dir.join("cells/w12_fs3.json").is_file() && dir.join("cells/w10_fs2.json").is_file());
    // The whole sweep then trains nothing and writes both tables whole.
    let merged = sweep(&dir, &windows);
    let text = String::from_utf8_lossy(&merged.stdout);
    assert!(text.contains("2 finished before, 0 to run"), "{text}");
    assert_eq!(rows(&dir.join("punch_table.csv")).len(), 3);
    assert_eq!(rows(&dir.join("stepping_table.csv")).len(), 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_sweep_fills_both_tables_and_resumes() {
    let dir = ringside_tests::temp_folder("sweep");
    let _ = std::fs::remove_dir_all(&dir);
    let args = ["--epochs", "1", "--windows", "14:3,10:2"];
    let out = sweep(&dir, &args);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // 14:3 is a punch row only, and samples what 12:3 does (one model, both rows); 10:2 is
    // in both tables.
    let punch = rows(&dir.join("punch_table.csv"));
    let stepping = rows(&dir.join("stepping_table.csv"));
    assert_eq!(
        punch
            .iter()
            .map(|r| (r[0].as_str(), r[1].as_str()))
            .collect::<Vec<_>>(),
        [("10", "2"), ("12", "3"), ("14", "3")]
    );
    assert_eq!(stepping.len(), 1);
    assert_eq!(
        (stepping[0][0].as_str(), stepping[0][1].as_str()),
        ("10", "2")
    );
    for r in &punch {
        // 64 uniform targets per hand: PA is a multiple of 100/128 %, and each hand's of
        // 100/64 %.
        for (column, per) in [(4, 128.0), (7, 64.0), (8, 64.0)] {
            let pa: f64 = r[column].parse().unwrap();
            let count = pa * per / 100.0;
            assert!(
                (0.0..=per).contains(&count) && (count - count.round()).abs() < 1e-3,
                "PA {pa} in column {column} is not a share of {per} punches"
            );
        }
        let pe: f64 = r[3].parse().unwrap();
        assert!(pe.is_finite() && pe > 0.0, "PE {pe}");
    }
    let spe: f64 = stepping[0][3].parse().unwrap();
    assert!(spe.is_finite() && spe >= 0.0);
    assert_eq!(punch[1][3..], punch[2][3..], "12:3 and 14:3 are one cell");
    assert!(dir.join("models/w12_fs3.safetensors").is_file());
    let results: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("sweep_results.json")).unwrap()).unwrap();
    assert_eq!(results["cells"].as_array().unwrap().len(), 2);
    assert_eq!(results["plan"]["training"]["epochs"], 1);

    // A rerun keeps both cells and trains nothing.
    let cell = dir.join("cells/w12_fs3.json");
    let before = std::fs::read(&cell).unwrap();
    let again = sweep(&dir, &args);
    assert!(again.status.success());
    let text = String::from_utf8_lossy(&again.stdout);
    assert!(text.contains("2 finished before, 0 to run"), "{text}");
    assert_eq!(std::fs::read(&cell).unwrap(), before);

    // Other settings in the same folder are refused, naming what differs.
    let other = sweep(&dir, &["--epochs", "2", "--windows", "14:3"]);
    assert!(!other.status.success());
    let err = String::from_utf8_lossy(&other.stderr);
    assert!(err.contains("different training settings"), "{err}");

    // A window outside the tables is refused.
    let outside = sweep(&dir, &["--epochs", "1", "--windows", "14:5"]);
    assert!(!outside.status.success());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn ctrl_c_keeps_no_half_trained_cell() {
    let dir = ringside_tests::temp_folder("sweep-stop");
    let _ = std::fs::remove_dir_all(&dir);
    let mut child = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .arg("sweep")
        .arg("--out")
        .arg(&dir)
        .args(TINY)
        .args(["--epochs", "500", "--windows", "8:2"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    // The progress line of the first batch says training is under way.
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut seen = Vec::new();
    loop {
        let mut byte = [0u8];
        if stdout.read(&mut byte).unwrap() == 0 {
            break;
        }
        seen.push(byte[0]);
        if String::from_utf8_lossy(&seen).contains("batch 0/") {
            break;
        }
    }
    assert!(signal::interrupt(child.id()), "SIGINT sent");
    let mut rest = String::new();
    for line in stdout.lines() {
        rest.push_str(&line.unwrap());
        rest.push('\n');
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{rest}");
    assert!(rest.contains("0 of 1 cells finished"), "{rest}");
    assert!(!dir.join("cells/w8_fs2.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}

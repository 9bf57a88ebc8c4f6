//! Mutated take files through the commands that read them (`ringside dataset`, `ringside
//! evaluate` needs a model and is covered by the library's model mutations): truncations,
//! flipped bytes and every field set to a value of the wrong size, sign or type. No run
//! panics (exit 101), every refusal names the take file or the capture, and neither the
//! capture nor the take file changes.

use std::path::Path;
use std::process::Command;

use ringside_tests::mutate::{byte_mutants, json_mutants_with};

fn ringside(args: &[&str], paths: &[&Path]) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ringside"));
    cmd.args(args);
    for p in paths {
        cmd.arg(p);
    }
    cmd.output().expect("runs")
}

/// FNV-1a of a file's bytes (a change detector).
fn hash(path: &Path) -> u64 {
    std::fs::read(path)
        .expect("readable")
        .iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, &b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
}

#[test]
fn mutated_take_files_are_refused_by_name_and_nothing_read_changes() {
    let dir = ringside_tests::temp_folder("cli-mutations");
    let take = dir.join("take.bvh");
    let take_file = dir.join("take.bvh.ringside.json");
    let out = dir.join("ds");
    assert!(
        ringside(
            &["synth", "--minutes", "0.2", "--seed", "5", "--out"],
            &[&take]
        )
        .status
        .success()
    );
    assert!(ringside(&["annotate"], &[&take]).status.success());
    let good = std::fs::read(&take_file).unwrap();
    let good_json: serde_json::Value = serde_json::from_slice(&good).unwrap();
    assert!(
        ringside(&["dataset", "--out"], &[&out, &take])
            .status
            .success(),
        "the good take builds a dataset"
    );

    let mut mutants = byte_mutants(&good);
    let values = [
        serde_json::json!(u64::MAX),
        serde_json::json!(-1),
        serde_json::json!(1e39),
        serde_json::json!("x"),
    ];
    mutants.extend(
        json_mutants_with(&good_json, &values)
            .into_iter()
            .map(|(what, v)| (what, serde_json::to_vec(&v).unwrap())),
    );
    let capture_hash = hash(&take);
    let mut failures = Vec::new();
    let (mut refused, mut built) = (0, 0);
    for (what, bytes) in &mutants {
        std::fs::write(&take_file, bytes).unwrap();
        let before = hash(&take_file);
        let run = ringside(&["dataset", "--out"], &[&out, &take]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        match run.status.code() {
            Some(0) => built += 1,
            Some(101) | None => failures.push(format!("{what}: crashed: {stderr}")),
            Some(_) => {
                refused += 1;
                if !stderr.contains("take.bvh") {
                    failures.push(format!("{what}: the refusal names no file: {stderr}"));
                }
            }
        }
        if hash(&take_file) != before {
            failures.push(format!("{what}: the take file changed"));
        }
    }
    assert_eq!(hash(&take), capture_hash, "the capture changed");
    println!(
        "{} take-file mutants: {refused} refused naming the file, {built} built a dataset",
        mutants.len()
    );
    assert!(
        failures.is_empty(),
        "{} of {} mutants failed:\n{}",
        failures.len(),
        mutants.len(),
        failures.join("\n")
    );
    assert!(refused > mutants.len() / 2, "{refused} refused");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn annotate_refuses_labels_past_the_capture_and_train_refuses_zero_epochs() {
    // Once `annotate` kept labels that `dataset` and `evaluate` refuse; `train
    // --epochs 0` wrote an untrained model and reported success.
    let take = ringside_tests::sample_copy("cli-past");
    let dir = take.parent().expect("the copy's folder").to_path_buf();
    assert!(ringside(&["annotate"], &[&take]).status.success());
    let take_file = dir.join("take.bvh.ringside.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&take_file).unwrap()).unwrap();
    let label = &mut json["labels"][0];
    label["origin"] = "manual".into();
    label["start"] = 999_999.into();
    label["apex"] = 999_999.into();
    label["end"] = u64::MAX.into();
    std::fs::write(&take_file, serde_json::to_vec(&json).unwrap()).unwrap();
    let before = hash(&take_file);
    let out = ringside(&["annotate"], &[&take]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("annotate: {stderr}");
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("take file") && stderr.contains("past the capture's 7200 frames"),
        "{stderr}"
    );
    assert_eq!(hash(&take_file), before, "the take file is left as it was");

    // A dataset of the sample (its own take file again) and zero epochs.
    std::fs::remove_file(&take_file).unwrap();
    assert!(ringside(&["annotate"], &[&take]).status.success());
    let data = dir.join("ds");
    assert!(
        ringside(&["dataset", "--out"], &[&data, &take])
            .status
            .success()
    );
    let model = dir.join("m.safetensors");
    let out = ringside(
        &["train", "--preset", "quick", "--epochs", "0", "--out"],
        &[&model, &data],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("train --epochs 0: {stderr}");
    assert_ne!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains("epochs") && stderr.contains("at least 1"),
        "{stderr}"
    );
    assert!(!model.exists());
    std::fs::remove_dir_all(dir).ok();
}

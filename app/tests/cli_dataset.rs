//! `ringside dataset` over many takes: a folder stands for its labelled captures and a list
//! file for the captures it names, giving the rows the same takes named one by one give; a
//! take named twice, an empty folder and a list line that names no file are refused.

#[path = "common/synthesized.rs"]
mod synthesized;

use std::path::Path;
use std::process::Command;

fn ringside(args: &[&str], paths: &[&Path]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ringside"))
        .args(args)
        .args(paths)
        .output()
        .expect("runs")
}

fn rows(dataset: &Path) -> (u64, u64) {
    let header: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dataset.join("header.json")).expect("header"))
            .expect("JSON");
    (
        header["train_rows"].as_u64().expect("rows"),
        header["validation_rows"].as_u64().expect("rows"),
    )
}

#[test]
fn a_folder_or_a_list_file_names_many_takes() {
    let dir = ringside_tests::temp_folder("dataset-many");
    let takes = dir.join("takes");
    let mut paths = Vec::new();
    for (seed, name) in [(31, "a"), (32, "b")] {
        let made = synthesized::synthesized_take(&dir.join(name), seed);
        let path = takes.join(format!("{name}.bvh"));
        std::fs::create_dir_all(&takes).expect("folder");
        std::fs::rename(&made, &path).expect("moved");
        assert!(ringside(&["annotate"], &[&path]).status.success());
        paths.push(path);
    }
    // A capture without a take file in the folder is left out with a note.
    let unlabelled = synthesized::synthesized_take(&dir.join("c"), 33);
    std::fs::rename(&unlabelled, takes.join("c.bvh")).expect("moved");

    let one_by_one = dir.join("ds1");
    let out = ringside(&["dataset", "--out"], &[&one_by_one, &paths[0], &paths[1]]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let expected = rows(&one_by_one);
    assert!(expected.0 > 1000, "{expected:?}");

    let from_folder = dir.join("ds2");
    let out = ringside(&["dataset", "--out"], &[&from_folder, &takes]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 captures without a take file"));
    assert_eq!(rows(&from_folder), expected);
    for m in ["X_train.npy", "Y_val.npy"] {
        assert_eq!(
            std::fs::read(from_folder.join(m)).expect("matrix"),
            std::fs::read(one_by_one.join(m)).expect("matrix"),
            "{m}"
        );
    }

    let list = dir.join("takes.list");
    std::fs::write(
        &list,
        "# training takes\ntakes/a.bvh\n\ntakes/b.bvh  # the second\n",
    )
    .expect("written");
    let from_list = dir.join("ds3");
    let out = ringside(&["dataset", "--out"], &[&from_list, &list]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(rows(&from_list), expected);

    // Refused, naming what is wrong.
    let refused = |paths: &[&Path], says: &str| {
        let out = ringside(
            &["dataset", "--out"],
            &[&[&dir.join("never") as &Path], paths].concat(),
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(says), "{err}");
    };
    refused(&[&takes, &paths[0]], "is named twice");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("folder");
    refused(&[&empty], "no labelled capture in the folder");
    let bad_list = dir.join("bad.txt");
    std::fs::write(&bad_list, "takes/a.bvh\ntakes/missing.bvh\n").expect("written");
    refused(
        &[&bad_list],
        "bad.txt line 2: `takes/missing.bvh` is not a file",
    );
    assert!(!dir.join("never").exists());
    std::fs::remove_dir_all(&dir).ok();
}

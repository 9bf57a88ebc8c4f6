//! A capture whose joint names nothing recognizes: its roles come from the hierarchy's
//! shape, and a role map given once (`ringside annotate --roles`) is stored in the take file
//! and used by later commands on the take instead.

use std::process::Command;

fn ringside() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ringside"))
}

/// The shipped sample with every joint renamed `J0`, `J1`, ... (names no table or synonym
/// knows), a map from those names to the sample's roles (as `inspect --json` reports them),
/// and the folder they are in.
fn renamed_sample(test: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = ringside_tests::temp_folder(test);
    let sample =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh");
    let out = ringside()
        .args(["inspect", "--json"])
        .arg(&sample)
        .output()
        .expect("run inspect");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("inspect json");
    let roles: Vec<(String, String)> = report[0]["roles_found"]
        .as_array()
        .expect("roles_found")
        .iter()
        .map(|pair| {
            (
                pair[0].as_str().expect("role").to_owned(),
                pair[1].as_str().expect("joint").to_owned(),
            )
        })
        .collect();
    let text = std::fs::read_to_string(&sample).expect("read sample");
    let mut renamed = Vec::new();
    let mut map = serde_json::Map::new();
    let mut next = 0;
    for line in text.lines() {
        let trimmed = line.trim_start();
        let keyword = ["ROOT ", "JOINT "]
            .into_iter()
            .find(|k| trimmed.starts_with(k));
        match keyword {
            Some(k) => {
                let name = trimmed[k.len()..].trim();
                let new = format!("J{next}");
                next += 1;
                if let Some((role, _)) = roles.iter().find(|(_, joint)| joint == name) {
                    map.insert(new.clone(), serde_json::Value::String(role.clone()));
                }
                renamed.push(format!("{}{k}{new}", &line[..line.len() - trimmed.len()]));
            }
            None => renamed.push(line.to_owned()),
        }
    }
    let capture = dir.join("renamed.bvh");
    std::fs::write(&capture, renamed.join("\n") + "\n").expect("write capture");
    let map_path = dir.join("roles.json");
    std::fs::write(&map_path, serde_json::Value::Object(map).to_string()).expect("write map");
    (capture, map_path)
}

#[test]
fn a_role_map_given_to_annotate_is_kept_for_the_later_commands() {
    let (capture, map) = renamed_sample("roles-once");
    let dir = capture.parent().expect("folder").to_owned();
    // Without a map no name is recognized, and the hierarchy's shape gives the roles: the
    // same joints as the sample's names (spine joints compared as a set, since maps number
    // them differently).
    let out = ringside()
        .args(["inspect", "--json"])
        .arg(&capture)
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("inspect json");
    let warnings = report[0]["import"]["warnings"].to_string();
    assert!(warnings.contains("hierarchy's shape"), "{warnings}");
    let by_map: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&map).expect("map")).expect("map json");
    let spine = ["Spine", "Spine1", "Spine2", "Spine3"];
    let split = |pairs: Vec<(String, String)>| {
        let (mut s, mut rest): (Vec<_>, Vec<_>) = pairs
            .into_iter()
            .partition(|(r, _)| spine.contains(&r.as_str()));
        rest.sort();
        let mut s: Vec<String> = s.drain(..).map(|(_, j)| j).collect();
        s.sort();
        (rest, s)
    };
    let found: Vec<(String, String)> = report[0]["roles_found"]
        .as_array()
        .expect("roles_found")
        .iter()
        .map(|p| {
            (
                p[0].as_str().expect("role").to_owned(),
                p[1].as_str().expect("joint").to_owned(),
            )
        })
        .collect();
    let named: Vec<(String, String)> = by_map
        .as_object()
        .expect("map object")
        .iter()
        .map(|(j, r)| (r.as_str().expect("role").to_owned(), j.clone()))
        .collect();
    assert_eq!(split(found), split(named));
    // With it, annotate labels the take and stores the map.
    let out = ringside()
        .arg("annotate")
        .arg(&capture)
        .arg("--roles")
        .arg(&map)
        .output()
        .expect("run");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let take: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("renamed.bvh.ringside.json")).expect("take file"),
    )
    .expect("take json");
    // Names are kept lower-cased (the map compares them case-insensitively).
    assert_eq!(
        take["role_map"]["joints"]["j0"], "Hips",
        "{}",
        take["role_map"]
    );
    let labels = take["labels"].as_array().map_or(0, Vec::len);
    assert!(labels > 50, "{labels} labels");
    // A later command on the take needs no flag: it reads the stored map, not the shape.
    let out = ringside()
        .arg("dataset")
        .arg(&capture)
        .arg("--out")
        .arg(dir.join("ds"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("hierarchy's shape"), "{err}");
    assert!(dir.join("ds").join("header.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

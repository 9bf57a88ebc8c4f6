//! `ringside inspect` end to end: exit codes, one error line per bad file, JSON output.

use std::process::Command;

fn ringside() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ringside"))
}

#[test]
fn a_bad_file_is_reported_in_one_line_and_the_others_are_still_inspected() {
    let dir = ringside_tests::temp_folder("inspect");
    let bad = dir.join("bad.bvh");
    std::fs::write(&bad, "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n}\n").unwrap();
    let mvnx = ringside_tests::mocap_file(
        "a_bad_file_is_reported_in_one_line_and_the_others_are_still_inspected",
        "xsens_upper_body_60hz.mvnx",
    );
    let mut cmd = ringside();
    cmd.arg("inspect").arg(&bad);
    let have_real = mvnx.is_some();
    if let Some(mvnx) = &mvnx {
        cmd.arg(mvnx);
    }
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    // The refusal goes to stderr, once; the report stays on stdout.
    let error_lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(error_lines.len(), 1, "{stderr}");
    assert!(!stdout.contains("error:"), "{stdout}");
    assert!(
        error_lines[0].contains("bad.bvh: line 4: expected OFFSET with 3 numbers"),
        "{stderr}"
    );
    if have_real {
        assert!(
            stdout.contains("names matched by the Xsens MVNX map"),
            "{stdout}"
        );
    }

    let out = ringside()
        .args(["inspect", "--json"])
        .arg(&bad)
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json[0]["ok"], false);
    assert!(json[0]["error"].as_str().unwrap().contains("line 4"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_good_file_exits_zero_with_json() {
    let Some(path) = ringside_tests::mocap_file(
        "a_good_file_exits_zero_with_json",
        "boxing_warmup_100hz.bvh",
    ) else {
        return;
    };
    let out = ringside()
        .args(["inspect", "--json"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success());
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let import = &json[0]["import"];
    assert_eq!(import["source_frames"], 3070);
    assert_eq!(import["declared_frames"], 3069);
    assert_eq!(import["frames"], 1842);
    assert_eq!(import["unit"]["unit"], "centimetre");
}

/// Where roles come from joint names rather than a known table, `inspect` says per role
/// which joint took it and why: the sample with its limbs renamed in the `UpperArm_L`
/// style, text and JSON.
#[test]
fn inspect_says_why_each_role_was_taken() {
    let dir = ringside_tests::temp_folder("inspect-why");
    let mut text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh"),
    )
    .unwrap();
    for (side, suffix) in [("Left", "L"), ("Right", "R")] {
        for (from, to) in [
            ("Collar", "Clavicle"),
            ("Shoulder", "UpperArm"),
            ("Elbow", "LowerArm"),
            ("Wrist", "Hand"),
            ("Hip", "UpperLeg"),
            ("Knee", "LowerLeg"),
            ("Ankle", "Foot"),
            ("Toe", "Toes"),
        ] {
            text = text.replace(
                &format!("JOINT {side}{from}\n"),
                &format!("JOINT {to}_{suffix}\n"),
            );
        }
    }
    let path = dir.join("suffix.bvh");
    std::fs::write(&path, text).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ringside"))
        .args(["inspect", "--json"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let why = json[0]["roles_why"].as_array().expect("roles_why");
    assert_eq!(why.len(), 23, "every role explained");
    let arm = why
        .iter()
        .find(|w| w[0] == "LeftUpperArm")
        .expect("LeftUpperArm");
    assert_eq!(arm[1], "UpperArm_L");
    assert_eq!(arm[2], "its name: side left, part `upperarm`");
    let text_out = std::process::Command::new(env!("CARGO_BIN_EXE_ringside"))
        .arg("inspect")
        .arg(&path)
        .output()
        .unwrap();
    let text_out = String::from_utf8_lossy(&text_out.stdout);
    assert!(
        text_out
            .contains("RightFoot      Foot_R                   its name: side right, part `foot`"),
        "{text_out}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

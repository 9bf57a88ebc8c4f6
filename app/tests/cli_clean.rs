//! `ringside clean` end to end: the JSON report, Xsens' own contacts against ours, the
//! written take, and the refusal to overwrite the source.

use std::path::Path;
use std::process::Command;

fn ringside() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ringside"))
}

#[test]
fn cleaning_an_mvnx_reports_skating_and_agreement_with_xsens() {
    let Some(mvnx) = ringside_tests::mocap_file(
        "cleaning_an_mvnx_reports_skating_and_agreement_with_xsens",
        "xsens_upper_body_60hz.mvnx",
    ) else {
        return;
    };
    let dir = ringside_tests::temp_folder("clean");
    let out_path = dir.join("cleaned.bvh");
    let out = ringside()
        .args(["clean", "--json", "--out"])
        .arg(&out_path)
        .arg(&mvnx)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["frames"], 112);
    let (before, after) = (&json["before"]["fse_cm"], &json["after"]["fse_cm"]);
    assert!(after.as_f64().unwrap() < before.as_f64().unwrap(), "{json}");
    assert!(json["rounds"].as_u64().unwrap() >= 1);
    // The take's legs stand still; Xsens marks every frame planted, ours all but frames 0
    // and 1 (the hips jump there): accuracy 110/112, F1 220/222.
    let agreement = json["xsens_agreement"].as_array().unwrap();
    assert_eq!(agreement.len(), 4, "{json}");
    for a in agreement {
        assert!(
            (a["accuracy"].as_f64().unwrap() - 110.0 / 112.0).abs() < 1e-9,
            "{a}"
        );
        assert!(
            (a["f1"].as_f64().unwrap() - 220.0 / 222.0).abs() < 1e-9,
            "{a}"
        );
    }
    assert!(out_path.exists());
    // The cleaned take loads back with the same frame count.
    let inspect = ringside()
        .args(["inspect", "--json"])
        .arg(&out_path)
        .output()
        .unwrap();
    let report: serde_json::Value = serde_json::from_slice(&inspect.stdout).unwrap();
    assert_eq!(report[0]["ok"], true, "{report}");

    // Writing over the source is refused and leaves it untouched, however the path is
    // spelled: as given, through `sub/..`, through a symlink; and so is writing over the
    // params file.
    // (On a copy: a failing check must not touch the shared capture.)
    let mvnx = {
        let copy = dir.join("take.mvnx");
        std::fs::copy(&mvnx, &copy).unwrap();
        copy
    };
    let before_bytes = std::fs::read(&mvnx).unwrap();
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let mut spellings = vec![
        mvnx.clone(),
        dir.join("sub").join("..").join(mvnx.file_name().unwrap()),
    ];
    #[cfg(unix)]
    {
        let link = dir.join("link.mvnx");
        std::os::unix::fs::symlink(&mvnx, &link).unwrap();
        spellings.push(link);
    }
    for out in &spellings {
        let refused = ringside()
            .args(["clean", "--out"])
            .arg(out)
            .arg(&mvnx)
            .output()
            .unwrap();
        assert_ne!(refused.status.code(), Some(0));
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert!(stderr.contains("is the source capture"), "{stderr}");
        assert_eq!(std::fs::read(&mvnx).unwrap(), before_bytes);
    }
    let params = dir.join("params.json");
    std::fs::write(&params, br#"{"blend_frames": 6}"#).unwrap();
    let refused = ringside()
        .args(["clean", "--params"])
        .arg(&params)
        .arg("--out")
        .arg(&params)
        .arg(&mvnx)
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("is the --params file"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
    assert_eq!(std::fs::read(&params).unwrap(), br#"{"blend_frames": 6}"#);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn errors_name_the_file_at_fault_once() {
    let dir = ringside_tests::temp_folder("cli-errors");
    let empty = dir.join("empty.bvh");
    std::fs::write(&empty, "").unwrap();
    let out = ringside()
        .args(["clean", empty.to_str().unwrap(), "--out"])
        .arg(dir.join("out.bvh"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert_eq!(
        err.matches("the file ends here").count(),
        1,
        "the reason once: {err}"
    );
    assert!(
        err.contains("empty.bvh: line 0: the file ends here, expected HIERARCHY"),
        "{err}"
    );

    // A value out of range in --params names the params file, not the capture.
    let params = dir.join("p.json");
    std::fs::write(&params, r#"{"contacts": {"height_on_m": -1}}"#).unwrap();
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh");
    let out = ringside()
        .args(["clean", sample.to_str().unwrap(), "--params"])
        .arg(&params)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("p.json: not valid cleanup parameters: contacts.height_on_m must be a positive number, got -1"),
        "{err}"
    );
    // A model that is not there is refused before any window opens.
    let out = ringside()
        .arg(&sample)
        .args(["--model", "/nonexistent/boxer.safetensors"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("--model /nonexistent/boxer.safetensors: no such file"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn cleaning_a_cut_off_bvh_says_so_on_stderr() {
    // Once `inspect` warned about a BVH whose header promises more frames than it
    // holds, `clean` of the same file said nothing and wrote a shorter take.
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh");
    let dir = ringside_tests::temp_folder("clean-cut");
    let text = std::fs::read_to_string(&sample).unwrap();
    let motion = text.find("MOTION").unwrap();
    // Keep the header and the first 421 frames of the 7200 it declares.
    let kept: String = text[motion..]
        .lines()
        .take(3 + 421)
        .collect::<Vec<_>>()
        .join("\n");
    let cut = dir.join("cut.bvh");
    std::fs::write(&cut, format!("{}{kept}\n", &text[..motion])).unwrap();
    for command in ["clean", "inspect"] {
        let mut c = ringside();
        c.arg(command);
        if command == "clean" {
            c.arg("--out").arg(dir.join("cleaned.bvh"));
        }
        let out = c.arg(&cut).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        println!("{command}: {stderr}");
        assert!(
            stderr.contains("warning:")
                && stderr.contains("cut.bvh")
                && stderr.contains("7200 frames but the file holds 421"),
            "{command}: {stderr}"
        );
    }
    std::fs::remove_dir_all(dir).ok();
}

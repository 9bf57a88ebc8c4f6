//! `ringside annotate`, `dataset`, `train` and `evaluate` end to end on a copy of the sample
//! take: the protocols' JSON report and the refusal of a take without labels.

use std::path::Path;
use std::process::Command;

fn ringside(args: &[&str], paths: &[&Path]) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ringside"));
    cmd.args(args);
    for p in paths {
        cmd.arg(p);
    }
    let out = cmd.output().expect("runs");
    assert!(
        out.status.success(),
        "ringside {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `export onnx` writes the graph and its feature sheet, and refuses to replace the model or
/// to read a file that is not one, naming the file.
fn exports_onnx(model: &Path, take: &Path, dir: &Path) {
    let onnx = dir.join("model.onnx");
    let out = ringside(&["export", "onnx", "--out"], &[&onnx, model]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("opset 15"), "{text}");
    let sheet: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("model.onnx.json")).expect("the sheet"))
            .expect("the sheet is JSON");
    let header = ringside_trainer::model::Model::load(model)
        .expect("the model")
        .header;
    assert_eq!(
        sheet["x_columns"].as_array().expect("columns").len(),
        header.dims.x,
        "{sheet}"
    );
    assert!(std::fs::metadata(&onnx).expect("the ONNX file").len() > 4 * header.dims.x as u64);
    for (args, named) in [(vec![model, model], model), (vec![&onnx, take], take)] {
        let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
            .args(["export", "onnx", "--out"])
            .args(&args)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{err}");
        assert!(err.contains(&named.display().to_string()), "{err}");
    }
}

/// `export gltf` writes a GLB of the take with its take file's cleanup (or, with `--raw`,
/// the capture as loaded) and refuses to replace the take.
fn exports_gltf(take: &Path, dir: &Path) {
    let glb = dir.join("take.glb");
    let out = ringside(&["export", "gltf", "--out"], &[&glb, take]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("7200 frames at 60 Hz (with the take file's cleanup)"),
        "{text}"
    );
    let bytes = std::fs::read(&glb).expect("the GLB");
    assert_eq!(&bytes[..4], b"glTF");
    assert_eq!(
        u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
        bytes.len()
    );
    let out = ringside(&["export", "gltf", "--raw", "--out"], &[&glb, take]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("(the capture as loaded)"));
    let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .args(["export", "gltf", "--out"])
        .args([take, take])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is the take"));
}

#[test]
fn a_trained_model_is_evaluated_by_the_thesis_protocols() {
    let take = ringside_tests::sample_copy("evaluate");
    let dir = take.parent().expect("the copy's folder").to_path_buf();
    let model = dir.join("model.safetensors");
    let data = dir.join("ds");

    // Without labels the take is refused with the way out.
    let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .arg("evaluate")
        .arg(&model)
        .arg(&take)
        .output()
        .unwrap();
    assert!(!out.status.success());

    ringside(&["annotate"], &[&take]);
    // A take file that cannot belong to this capture, or a label outside it, is refused by
    // every command that reads labels, naming the take file.
    let take_file = dir.join("take.bvh.ringside.json");
    let good = std::fs::read(&take_file).unwrap();
    let mut json: serde_json::Value = serde_json::from_slice(&good).unwrap();
    json["capture"]["frames"] = serde_json::json!(112);
    let dataset_refused = |json: &serde_json::Value| {
        std::fs::write(&take_file, serde_json::to_vec(json).unwrap()).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
            .args(["dataset", "--out"])
            .arg(dir.join("never"))
            .arg(&take)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let stderr = dataset_refused(&json);
    assert!(
        stderr.contains("made for a capture of 112 frames"),
        "{stderr}"
    );
    let mut json: serde_json::Value = serde_json::from_slice(&good).unwrap();
    json["labels"][0]["end"] = serde_json::json!(3_500_000);
    let stderr = dataset_refused(&json);
    assert!(
        stderr.contains("take.bvh.ringside.json: label")
            && stderr.contains("past the capture's 7200 frames"),
        "{stderr}"
    );
    assert!(!dir.join("never").exists());
    std::fs::write(&take_file, &good).unwrap();
    ringside(&["dataset", "--out"], &[&data, &take]);
    // A model written over the dataset it reads is refused before any training.
    let header = std::fs::read(data.join("header.json")).unwrap();
    for out in [data.join("header.json"), data.join("X_train.npy")] {
        let refused = Command::new(env!("CARGO_BIN_EXE_ringside"))
            .args(["train", "--preset", "quick", "--epochs", "1", "--out"])
            .arg(&out)
            .arg(&data)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert!(
            !refused.status.success() && stderr.contains("is a file of the dataset"),
            "{stderr}"
        );
    }
    assert_eq!(std::fs::read(data.join("header.json")).unwrap(), header);
    ringside(
        &["train", "--preset", "quick", "--epochs", "1", "--out"],
        &[&model, &data],
    );
    exports_onnx(&model, &take, &dir);
    exports_gltf(&take, &dir);
    let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .arg("evaluate")
        .arg(dir.join("missing.safetensors"))
        .arg(&take)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("missing.safetensors"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let out = ringside(&["evaluate", "--json"], &[&model, &take]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // 4 x 4 x 4 uniform targets per hand over the box of that hand's labelled targets.
    let grid = json["grid_punches"].as_array().unwrap();
    assert_eq!(grid.len(), 128);
    let dataset = json["dataset_punches"].as_array().unwrap();
    assert!(
        dataset.len() > 50,
        "{} punch labels with targets",
        dataset.len()
    );
    let pa = json["dataset_score"]["all"]["accuracy_percent"]
        .as_f64()
        .unwrap();
    let hits = dataset
        .iter()
        .filter(|p| p["closest_m"].as_f64().unwrap() < 0.10)
        .count();
    assert!((pa - 100.0 * hits as f64 / dataset.len() as f64).abs() < 1e-9);
    assert_eq!(json["steps"].as_array().unwrap().len(), 2);
    let text = ringside(&["evaluate"], &[&model, &take]);
    let text = String::from_utf8_lossy(&text.stdout);
    println!("{text}");
    assert!(
        text.contains("uniform targets")
            && text.contains("SPE")
            && text.contains("a take the model was trained on"),
        "{text}"
    );

    // A model carrying its own controller settings drives with them, as the flags would,
    // and the flags still go over them.
    let mut own = ringside_trainer::model::Model::load(&model).unwrap();
    own.header.control = Some(serde_json::json!({"velocity_blend": 0.7, "speed_feedback": 1.5}));
    let own_path = dir.join("own.safetensors");
    own.save(&own_path).unwrap();
    let quick = ["evaluate", "--json", "--grid", "1", "--max-punches", "4"];
    let run = |extra: &[&str], m: &Path| {
        let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
            .args(quick)
            .args(extra)
            .arg(m)
            .arg(&take)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        out
    };
    let with_own = run(&[], &own_path);
    assert!(
        String::from_utf8_lossy(&with_own.stderr).contains("carries its own controller settings"),
        "{}",
        String::from_utf8_lossy(&with_own.stderr)
    );
    let flagged = run(
        &["--velocity-blend", "0.7", "--speed-feedback", "1.5"],
        &model,
    );
    assert_eq!(with_own.stdout, flagged.stdout);
    let plain = run(&[], &model).stdout;
    assert_ne!(with_own.stdout, plain, "the settings change the drive");
    let back = run(
        &["--velocity-blend", "0.5", "--speed-feedback", "1"],
        &own_path,
    );
    assert_eq!(back.stdout, plain);

    // A model whose weights make it diverge: every trial hits the guard, no figure is NaN,
    // the exit code is 3 and the trials are named.
    let mut wild = ringside_trainer::model::Model::load(&model).unwrap();
    for p in &mut wild.network.params {
        p.mapv_inplace(|w| w * 1e30);
    }
    let wild_path = dir.join("wild.safetensors");
    wild.save(&wild_path).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .args(["evaluate", "--json", "--grid", "1"])
        .arg(&wild_path)
        .arg(&take)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("stepping forward: the controller refused 300 diverged prediction(s)"),
        "{stderr}"
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        json["steps"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["spe_cm"].as_f64().is_some_and(f64::is_finite) && s["guard_events"] == 300)
    );
    // Gating over the take: one CSV row per frame with a row, every row summing to 1, and
    // a table line per expert.
    let csv = dir.join("gating.csv");
    let out = ringside(&["gating", "--csv"], &[&csv, &model, &take]);
    let table = String::from_utf8_lossy(&out.stdout);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let experts = header.split(',').count() - 1;
    assert!(experts >= 2, "{header}");
    // A title, the header, a line per expert, and the file written.
    assert_eq!(table.lines().count(), 3 + experts, "{table}");
    let rows: Vec<&str> = lines.collect();
    assert!(rows.len() > 5000, "{} rows on a 2-minute take", rows.len());
    for row in &rows {
        let sum: f64 = row
            .split(',')
            .skip(1)
            .map(|v| v.parse::<f64>().unwrap())
            .sum();
        assert!((sum - 1.0).abs() < 1e-4, "{row}");
    }
    // The stepping trials written out as BVH load back on the take's skeleton.
    let rec = dir.join("rec");
    ringside(&["evaluate", "--record"], &[&rec, &model, &take]);
    let original = ringside_core::load_capture(&take, &ringside_core::LoadOptions::default())
        .unwrap()
        .clip;
    for name in ["stepping_forward.bvh", "stepping_backward.bvh"] {
        let back =
            ringside_core::load_capture(&rec.join(name), &ringside_core::LoadOptions::default())
                .unwrap_or_else(|e| panic!("{name}: {e}"))
                .clip;
        assert_eq!(back.frame_count(), 300, "{name}");
        assert!(
            back.skeleton.names().eq(original.skeleton.names()),
            "{name}"
        );
        // It opens as a take (fingerprint matching) whose labels are the steps taken,
        // origin "requested", inside the clip (this 1-epoch model may shuffle without a
        // step: a 30-epoch one labels 20 and 16, docs/benchmarks.md).
        let opened = ringside_core::io::take::open_take(
            &rec.join(name),
            &ringside_core::LoadOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            opened.existed && opened.notices.is_empty(),
            "{name}: {:?}",
            opened.notices
        );
        let take = opened.take;
        println!("{name}: {} steps labelled", take.labels.len());
        assert!(take.labels.iter().all(|l| !l.track.is_punch()
            && l.origin == ringside_core::annotate::Origin::Requested
            && l.end < 300));
    }
    // A recording exports as glTF like any take, and reads back as the same motion.
    let glb = rec.join("stepping_forward.glb");
    let out = ringside(
        &["export", "gltf", "--out"],
        &[&glb, &rec.join("stepping_forward.bvh")],
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("300 frames"));
    let load = |p: &Path| {
        ringside_core::load_capture(p, &ringside_core::LoadOptions::default())
            .unwrap()
            .clip
    };
    let (recorded, exported) = (load(&rec.join("stepping_forward.bvh")), load(&glb));
    assert_eq!(exported.frame_count(), 300);
    let worst = ringside_tests::scene_files::largest_distance(&recorded, &exported);
    assert!(worst < 1e-4, "the exported recording is {worst} m off");
    // Every punch trial too, each a take holding its one requested punch.
    let grid_files = std::fs::read_dir(&rec)
        .unwrap()
        .flatten()
        .filter(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.starts_with("punch_grid_")
                && e.path()
                    .extension()
                    .is_some_and(|x| x.eq_ignore_ascii_case("bvh"))
        })
        .count();
    assert_eq!(grid_files, 128);
    let opened = ringside_core::io::take::open_take(
        &rec.join("punch_dataset_001.bvh"),
        &ringside_core::LoadOptions::default(),
    )
    .unwrap();
    assert!(opened.notices.is_empty(), "{:?}", opened.notices);
    let labels = &opened.take.labels;
    assert_eq!(labels.len(), 1, "{labels:?}");
    let l = &labels[0];
    assert!(l.track.is_punch() && l.origin == ringside_core::annotate::Origin::Requested);
    assert!(l.target_world.is_some() && l.target_local.is_some());
    assert_eq!(l.end + 1, opened.capture.clip.frame_count());
    // A second run into the same folder is refused before it evaluates.
    let again = Command::new(env!("CARGO_BIN_EXE_ringside"))
        .args(["evaluate", "--record"])
        .arg(&rec)
        .arg(&model)
        .arg(&take)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(
        !again.status.success() && stderr.contains("earlier run"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

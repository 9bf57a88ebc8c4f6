//! glTF out and in: a take written as binary glTF reads back, and imports in Blender, with
//! every joint where Ringside's forward kinematics puts it on every frame; a GLB Blender
//! writes from the sample opens as the sample (roles, height, joints); broken files are
//! refused naming the file and the part of it. The Blender checks run where Blender is
//! installed (`.ci/run` installs it).

use std::path::Path;

use ringside_core::io::capture::{LoadOptions, load_capture};
use ringside_core::io::gltf_write::{END_SITE_SUFFIX, clip_to_glb};
use ringside_core::kinematics::fk::world_positions;
use ringside_core::rig::clip::Clip;
use ringside_tests::scene_files;

fn sample() -> ringside_core::Capture {
    load_capture(
        &ringside_tests::repo_root().join("sample_data/sparring_2min.bvh"),
        &LoadOptions::default(),
    )
    .expect("the sample loads")
}

/// Every bone head Blender imports from `glb`, per frame, in glTF's frame: (names, frames).
fn blender_joints(blender: &Path, glb: &Path, fps: f64) -> (Vec<String>, Vec<Vec<[f64; 3]>>) {
    let script = ringside_tests::repo_root().join("tests/python/blender_glb_joints.py");
    let out = std::process::Command::new(blender)
        .args(["--background", "--factory-startup", "--python"])
        .arg(&script)
        .arg("--")
        .arg(glb)
        .arg(format!("{}", fps.round()))
        .output()
        .expect("blender runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("JOINTS "))
        .unwrap_or_else(|| {
            panic!(
                "Blender printed no joints:\n{stdout}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    let json: serde_json::Value = serde_json::from_str(line).expect("JSON");
    assert_eq!(json["first"], 0, "the animation starts at frame 0");
    let names = json["names"]
        .as_array()
        .expect("names")
        .iter()
        .map(|n| n.as_str().expect("a name").to_owned())
        .collect();
    let frames = json["frames"]
        .as_array()
        .expect("frames")
        .iter()
        .map(|f| {
            f.as_array()
                .expect("a frame")
                .iter()
                .map(|p| std::array::from_fn(|i| p[i].as_f64().expect("a coordinate")))
                .collect()
        })
        .collect();
    (names, frames)
}

/// Exports `clip`, imports it in Blender and returns the largest joint distance, metres.
fn largest_error(blender: &Path, clip: &Clip, what: &str) -> f64 {
    let folder = ringside_tests::temp_folder("gltf-blender");
    let glb = folder.join(format!("{what}.glb"));
    std::fs::write(&glb, clip_to_glb(clip, what)).expect("written");
    let (names, frames) = blender_joints(blender, &glb, clip.fps());
    assert_eq!(frames.len(), clip.frame_count(), "{what}: frames");
    let joints = clip.joint_count();
    // Every joint is a bone of the same name; end sites add bones of their own.
    let ends = clip
        .skeleton
        .joints
        .iter()
        .filter(|j| j.end_site.is_some())
        .count();
    assert_eq!(names.len(), joints + ends, "{what}: {names:?}");
    let index: Vec<usize> = clip
        .skeleton
        .joints
        .iter()
        .map(|j| {
            names
                .iter()
                .position(|n| *n == j.name)
                .unwrap_or_else(|| panic!("{what}: no bone {}", j.name))
        })
        .collect();
    assert!(
        names
            .iter()
            .filter(|n| n.ends_with(END_SITE_SUFFIX))
            .count()
            >= ends
    );
    let ours = world_positions(clip);
    let mut worst = 0.0_f64;
    for (f, row) in frames.iter().enumerate() {
        for (j, &b) in index.iter().enumerate() {
            let p = ours[f * joints + j];
            let d = ((row[b][0] - f64::from(p.x)).powi(2)
                + (row[b][1] - f64::from(p.y)).powi(2)
                + (row[b][2] - f64::from(p.z)).powi(2))
            .sqrt();
            worst = worst.max(d);
        }
    }
    std::fs::remove_dir_all(&folder).ok();
    worst
}

#[test]
fn a_glb_take_imports_in_blender_with_every_joint_within_a_millimetre_on_every_frame() {
    let Some(blender) = scene_files::blender("a_glb_take_imports_in_blender") else {
        return;
    };
    // The shipped sample (two minutes), and a synthesized take with heavy suit artifacts
    // (a recording is a take like any other).
    let sample = sample();
    let worst = largest_error(&blender, &sample.clip, "sample");
    eprintln!(
        "sample: {} frames, largest joint error {:.3} mm",
        sample.clip.frame_count(),
        worst * 1e3
    );
    assert!(worst < 1e-3, "{worst} m");
    let synth = ringside_core::synth::synthesize(&ringside_core::synth::SynthParams {
        minutes: 0.5,
        seed: 17,
        artifacts: ringside_core::synth::params::ArtifactParams::HEAVY,
        ..ringside_core::synth::SynthParams::default()
    })
    .expect("synthesized");
    let worst = largest_error(&blender, &synth.clip, "synth");
    eprintln!(
        "synthesized, heavy artifacts: largest joint error {:.3} mm",
        worst * 1e3
    );
    assert!(worst < 1e-3, "{worst} m");
}

#[test]
fn a_written_glb_reads_back_with_every_joint_in_place() {
    let sample = sample();
    let folder = ringside_tests::temp_folder("gltf-roundtrip");
    let path = folder.join("sample.glb");
    std::fs::write(&path, clip_to_glb(&sample.clip, "sample")).expect("written");
    let back = load_capture(&path, &LoadOptions::default()).expect("the GLB loads");
    assert_eq!(back.report.format, ringside_core::CaptureFormat::Gltf);
    assert_eq!(back.report.source_fps, 60.0);
    assert_eq!(back.clip.frame_count(), sample.clip.frame_count());
    assert_eq!(back.roles, sample.roles);
    let (a, b) = (&sample.clip.skeleton.joints, &back.clip.skeleton.joints);
    assert_eq!(a.len(), b.len());
    for (a, b) in a.iter().zip(b) {
        assert_eq!((&a.name, a.parent), (&b.name, b.parent));
        assert!(a.offset.distance(b.offset) < 1e-6, "{}", a.name);
        assert_eq!(a.end_site.is_some(), b.end_site.is_some(), "{}", a.name);
    }
    assert!(
        (back.report.unit.standing_height_m - sample.report.unit.standing_height_m).abs() < 1e-5
    );
    let worst = scene_files::largest_distance(&sample.clip, &back.clip);
    eprintln!("round trip: largest joint distance {:.4} mm", worst * 1e3);
    assert!(worst < 1e-5, "{worst} m");
    std::fs::remove_dir_all(&folder).ok();
}

#[test]
fn a_glb_blender_writes_from_the_sample_opens_as_the_sample() {
    let Some((folder, stem)) =
        scene_files::sample_through_blender("a_glb_blender_writes_from_the_sample", None)
    else {
        return;
    };
    let sample = sample();
    let glb = load_capture(&stem.with_extension("glb"), &LoadOptions::default())
        .expect("Blender's GLB loads");
    assert_eq!(
        scene_files::role_names(&glb),
        scene_files::role_names(&sample)
    );
    assert_eq!(glb.clip.frame_count(), sample.clip.frame_count());
    let height = (glb.report.unit, sample.report.unit);
    eprintln!(
        "Blender's GLB: {} (the sample: {}), height {:.4} m against {:.4} m",
        height.0.unit.symbol(),
        height.1.unit.symbol(),
        height.0.standing_height_m,
        height.1.standing_height_m
    );
    // Blender imported the BVH's centimetres as metres: the GLB is in metres.
    assert_eq!(
        height.0.unit,
        ringside_core::io::normalize::LengthUnit::Metre
    );
    assert!((height.0.standing_height_m - height.1.standing_height_m).abs() < 0.01);
    let worst = scene_files::largest_distance(&sample.clip, &glb.clip);
    eprintln!(
        "Blender's GLB: largest joint distance {:.4} mm over {} frames",
        worst * 1e3,
        glb.clip.frame_count()
    );
    assert!(worst < 1e-3, "{worst} m");
    std::fs::remove_dir_all(&folder).ok();
}

#[test]
fn a_broken_gltf_is_refused_naming_the_file_and_the_part() {
    let sample = sample();
    let mut short = sample.clip.clone();
    short.trim(0, 30);
    let good = clip_to_glb(&short, "short");
    let folder = ringside_tests::temp_folder("gltf-broken");
    let refused = |name: &str, bytes: &[u8], says: &str| {
        scene_files::assert_refused(&folder, name, bytes, says);
    };
    refused("cut.glb", &good[..good.len() / 2], "not a valid glTF file");
    refused("empty.glb", b"", "not a valid glTF file");
    // The JSON without its binary chunk, as a .gltf: its buffer has no data.
    let json_len = u32::from_le_bytes([good[12], good[13], good[14], good[15]]) as usize;
    let json = &good[20..20 + json_len];
    refused("no_bin.gltf", json, "buffers[0]");
    // A .gltf pointing at a .bin that is not there.
    let mut root: serde_json::Value = serde_json::from_slice(json).expect("JSON");
    root["buffers"][0]["uri"] = "missing.bin".into();
    refused(
        "missing_bin.gltf",
        &serde_json::to_vec(&root).expect("JSON"),
        "missing.bin",
    );
    // No skin, and no animation.
    std::fs::write(folder.join("sample.bin"), &good[20 + json_len + 8..]).expect("written");
    let mut with_bin = root.clone();
    with_bin["buffers"][0]["uri"] = "sample.bin".into();
    let mut no_skin = with_bin.clone();
    no_skin.as_object_mut().expect("an object").remove("skins");
    refused(
        "no_skin.gltf",
        &serde_json::to_vec(&no_skin).expect("JSON"),
        "no skin",
    );
    let mut no_animation = with_bin.clone();
    no_animation
        .as_object_mut()
        .expect("an object")
        .remove("animations");
    refused(
        "no_animation.gltf",
        &serde_json::to_vec(&no_animation).expect("JSON"),
        "no animation",
    );
    // With its .bin the .gltf opens as the GLB does.
    let path = folder.join("with_bin.gltf");
    std::fs::write(&path, serde_json::to_vec(&with_bin).expect("JSON")).expect("written");
    let opened = load_capture(&path, &LoadOptions::default()).expect("the .gltf opens");
    assert_eq!(opened.clip.frame_count(), short.frame_count());
    // A non-uniform scale on a joint names the node.
    let mut stretched = with_bin.clone();
    stretched["nodes"][3]["scale"] = serde_json::json!([1.0, 2.0, 1.0]);
    refused(
        "stretched.gltf",
        &serde_json::to_vec(&stretched).expect("JSON"),
        "nodes[3]",
    );
    // Every byte of a small GLB flipped: refused with the file named, or opened, never a panic.
    let mut opened_or_refused = 0;
    for (what, bytes) in ringside_tests::mutate::byte_mutants(&good) {
        let path = folder.join("mutant.glb");
        std::fs::write(&path, &bytes).expect("written");
        if let Err(e) = load_capture(&path, &LoadOptions::default()) {
            assert!(e.to_string().contains("mutant.glb"), "{what}: {e}");
        }
        opened_or_refused += 1;
    }
    assert!(opened_or_refused > 100, "{opened_or_refused}");
    // Every field of the JSON set to hostile values (huge, negative, wrong types).
    let mutants = ringside_tests::mutate::json_mutants(&with_bin);
    assert!(mutants.len() > 200, "{}", mutants.len());
    for (what, json) in mutants {
        let path = folder.join("mutant.gltf");
        std::fs::write(&path, serde_json::to_vec(&json).expect("JSON")).expect("written");
        if let Err(e) = load_capture(&path, &LoadOptions::default()) {
            assert!(e.to_string().contains("mutant.gltf"), "{what}: {e}");
        }
    }
    std::fs::remove_dir_all(&folder).ok();
}

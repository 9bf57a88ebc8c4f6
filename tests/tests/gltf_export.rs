//! `export gltf`: a take as binary glTF imports in Blender with every joint where
//! Ringside's forward kinematics puts it, on every frame (where Blender is installed).

use std::path::Path;

use ringside_core::io::capture::{LoadOptions, load_capture};
use ringside_core::io::gltf_write::{END_SITE_SUFFIX, clip_to_glb};
use ringside_core::kinematics::fk::world_positions;
use ringside_core::rig::clip::Clip;

/// The Blender to run (default `blender`).
const BLENDER_VAR: &str = "RINGSIDE_BLENDER";
/// Set where the Blender check must run.
const REQUIRE_BLENDER_VAR: &str = "RINGSIDE_REQUIRE_BLENDER";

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
    let test = "a_glb_take_imports_in_blender";
    let Some(blender) = ringside_tests::external_tool(
        test,
        BLENDER_VAR,
        "blender",
        &["--version"],
        REQUIRE_BLENDER_VAR,
    ) else {
        return;
    };
    // The shipped sample (two minutes), and a synthesized take with heavy suit artifacts
    // (a recording is a take like any other).
    let sample = load_capture(
        &ringside_tests::repo_root().join("sample_data/sparring_2min.bvh"),
        &LoadOptions::default(),
    )
    .expect("the sample loads");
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

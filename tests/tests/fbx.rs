//! FBX in: the binary FBX Blender writes from the sample opens as the sample (roles,
//! height, every joint on every frame), where Blender is installed (`.ci/run` installs it);
//! broken files are refused naming the file, never with a panic.

use std::path::Path;

use ringside_core::io::capture::{LoadOptions, load_capture};
use ringside_tests::scene_files;

/// A capture loaded at its own frame rate (no resampling), so that its frames are the
/// file's.
fn at_own_rate(path: &Path) -> ringside_core::Capture {
    let fps = load_capture(path, &LoadOptions::default())
        .expect("loads")
        .report
        .source_fps;
    let mut options = LoadOptions::default();
    options.normalize.target_fps = fps;
    load_capture(path, &options).expect("loads")
}

#[test]
fn an_fbx_blender_writes_from_the_sample_opens_as_the_sample() {
    let Some((folder, stem)) =
        scene_files::sample_through_blender("an_fbx_blender_writes_from_the_sample", None)
    else {
        return;
    };
    let fbx_path = stem.with_extension("fbx");
    let bvh = ringside_tests::repo_root().join("sample_data/sparring_2min.bvh");
    // At 60 Hz, as every command opens them: the sample's roles, unit and height.
    let (sample, fbx) = (
        load_capture(&bvh, &LoadOptions::default()).expect("the sample loads"),
        load_capture(&fbx_path, &LoadOptions::default()).expect("the FBX loads"),
    );
    assert_eq!(fbx.report.format, ringside_core::CaptureFormat::Fbx);
    assert_eq!(
        scene_files::role_names(&fbx),
        scene_files::role_names(&sample)
    );
    assert_eq!(fbx.clip.frame_count(), sample.clip.frame_count());
    let (h, h0) = (
        fbx.report.unit.standing_height_m,
        sample.report.unit.standing_height_m,
    );
    eprintln!(
        "FBX: {} (the sample {}), height {h:.4} m against {h0:.4} m; warnings {:?}",
        fbx.report.unit.unit.symbol(),
        sample.report.unit.unit.symbol(),
        fbx.report.warnings
    );
    assert!((h - h0).abs() < 0.01, "{h} {h0}");
    // At the files' own rate (Blender keys the BVH's 0.016667 s frames): every joint of
    // every frame where the BVH puts it.
    let (a, b) = (at_own_rate(&bvh).clip, at_own_rate(&fbx_path).clip);
    assert_eq!(a.frame_count(), b.frame_count());
    let worst = scene_files::largest_distance(&a, &b);
    for joint in a.skeleton.joints.iter().filter(|j| j.parent.is_some()) {
        let k = b.skeleton.index_of(&joint.name).expect("the same joint");
        let (o, ob) = (joint.offset, b.skeleton.joints[k].offset);
        assert!(
            o.distance(ob) < 1e-4,
            "{}: offset {o} against {ob}",
            joint.name
        );
    }
    eprintln!(
        "FBX: largest joint distance {:.4} mm over {} frames",
        worst * 1e3,
        a.frame_count()
    );
    assert!(worst < 1e-3, "{worst} m");
    std::fs::remove_dir_all(&folder).ok();
}

#[test]
fn a_broken_fbx_is_refused_naming_the_file() {
    let folder = ringside_tests::temp_folder("fbx-broken");
    let refused = |name: &str, bytes: &[u8], says: &str| {
        scene_files::assert_refused(&folder, name, bytes, says);
    };
    refused("empty.fbx", b"", "not a binary FBX 7.x file");
    refused(
        "ascii.fbx",
        b"; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n}\n",
        "not a binary FBX 7.x file",
    );
    // Blender's own file, cut and with bytes changed: refused with the file named or
    // opened, never a panic.
    let Some((blender_folder, stem)) =
        scene_files::sample_through_blender("a_broken_fbx_is_refused", Some(90))
    else {
        return;
    };
    let good = std::fs::read(stem.with_extension("fbx")).expect("read");
    let mut opened = 0;
    let mutants = ringside_tests::mutate::byte_mutants(&good);
    for (what, bytes) in &mutants {
        let path = folder.join("mutant.fbx");
        std::fs::write(&path, bytes).expect("written");
        match load_capture(&path, &LoadOptions::default()) {
            Ok(_) => opened += 1,
            Err(e) => assert!(e.to_string().contains("mutant.fbx"), "{what}: {e}"),
        }
    }
    eprintln!(
        "{} mutants: {opened} opened, the rest refused",
        mutants.len()
    );
    std::fs::remove_dir_all(&folder).ok();
    std::fs::remove_dir_all(&blender_folder).ok();
}

//! The take file: round trip, a save interrupted after the temp write, a newer schema, a
//! changed capture; and real-data annotation of the boxing take.

use ringside_core::annotate::{
    AnnotationParams, Edit, LabelSet, Track, auto_annotate, label_stats,
};
use ringside_core::cleanup::contacts::ContactParams;
use ringside_core::io::atomic::write_atomic_with;
use ringside_core::io::take::{Fingerprint, TakeError, TakeFile, load_take, save_take, take_path};
use ringside_core::{LoadOptions, load_capture};
use ringside_tests::mocap_file;

fn sample_take() -> TakeFile {
    let bytes = b"pretend capture bytes";
    let mut take = TakeFile::new(Fingerprint::of(std::path::Path::new("a.bvh"), bytes, 100));
    let mut set = LabelSet::default();
    let mut l = ringside_core::annotate::Label {
        id: 0,
        track: Track::LeftPunch,
        start: 10,
        end: 30,
        apex: 18,
        target_local: Some([0.1, 1.5, 0.6]),
        target_world: Some([0.2, 1.5, 0.7]),
        punch_kind: Some(ringside_core::annotate::PunchKind::Jab),
        step_direction: None,
        displacement_m: None,
        peak_speed_m_s: 3.0,
        confidence: 0.9,
        origin: ringside_core::annotate::Origin::Auto,
    };
    set.apply(Edit::ReplaceAuto(vec![l.clone()]))
        .expect("replace");
    l.origin = ringside_core::annotate::Origin::Manual;
    l.track = Track::RightPunch;
    set.apply(Edit::Add(l)).expect("add");
    take.labels = set.labels().to_vec();
    take.annotation.punch.speed_threshold_m_s = 2.2;
    take.cleanup.blend_frames = 7;
    take
}

#[test]
fn a_take_file_round_trips() {
    let dir = ringside_tests::temp_folder("roundtrip");
    let path = dir.join("a.bvh.ringside.json");
    let take = sample_take();
    save_take(&path, &take).unwrap();
    assert_eq!(load_take(&path).unwrap(), take);
    assert_eq!(take_path(&dir.join("a.bvh")), path);
    std::fs::remove_dir_all(dir).ok();
}

/// Version 1 counted label frames from the trimmed clip's first frame; version 2 counts
/// source frames, so a version-1 file with a trim at 300 and cleanup on reads its labels 300
/// frames later (the same motion), and one with cleanup off reads them unchanged.
#[test]
fn a_version_1_take_file_reads_its_labels_in_source_frames() {
    let dir = ringside_tests::temp_folder("schema1");
    let path = dir.join("a.bvh.ringside.json");
    let mut take = sample_take();
    take.cleanup.trim = Some(ringside_core::cleanup::FrameRange {
        start: 300,
        end: 900,
    });
    let mut json = serde_json::to_value(&take).unwrap();
    json["schema_version"] = serde_json::json!(1);
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    let read = load_take(&path).unwrap();
    assert_eq!(read.schema_version, 2);
    let frames: Vec<_> = read
        .labels
        .iter()
        .map(|l| (l.start, l.apex, l.end))
        .collect();
    assert_eq!(frames, [(310, 318, 330), (310, 318, 330)]);
    // The working clip (600 frames from 300) sees them where version 1 had them.
    let working = read.working_labels(600);
    assert_eq!((working.shown[0].start, working.hidden.len()), (10, 0));
    json["cleanup_enabled"] = serde_json::json!(false);
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    assert_eq!(load_take(&path).unwrap().labels[0].start, 10);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_save_interrupted_after_the_temp_write_leaves_the_old_file() {
    let dir = ringside_tests::temp_folder("interrupted");
    let path = dir.join("t.ringside.json");
    let old = sample_take();
    save_take(&path, &old).unwrap();
    let mut new = old.clone();
    new.labels.clear();
    let bytes = serde_json::to_vec(&new).unwrap();
    let crash = write_atomic_with(&path, &bytes, || {
        Err(std::io::Error::other("simulated crash"))
    });
    assert!(crash.is_err());
    assert_eq!(
        load_take(&path).unwrap(),
        old,
        "the previous take file must survive"
    );
    // No temp file is left behind either.
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path() != path)
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_newer_schema_is_refused_and_left_untouched() {
    let dir = ringside_tests::temp_folder("newer");
    let path = dir.join("t.ringside.json");
    let mut value = serde_json::to_value(sample_take()).unwrap();
    value["schema_version"] = serde_json::json!(7);
    value["something_new"] = serde_json::json!({"from": "the future"});
    let text = serde_json::to_string_pretty(&value).unwrap();
    std::fs::write(&path, &text).unwrap();
    let err = load_take(&path).unwrap_err();
    assert!(matches!(err, TakeError::NewerSchema { found: 7, .. }));
    assert!(
        err.to_string()
            .contains("written by a newer Ringside (schema version 7"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    // Broken JSON names line and column.
    std::fs::write(&path, "{\n  \"schema_version\": 1,\n  oops\n}").unwrap();
    let err = load_take(&path).unwrap_err().to_string();
    assert!(err.contains("line 3, column"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_changed_capture_is_reported_and_its_labels_kept() {
    let take = sample_take();
    let now = Fingerprint::of(
        std::path::Path::new("a.bvh"),
        b"pretend capture bytes, edited",
        100,
    );
    let message = take.capture.mismatch(&now).unwrap();
    assert!(
        message.contains("size 29 bytes, take file expects 21")
            && message.contains("labels were kept"),
        "{message}"
    );
    assert!(take.capture.mismatch(&take.capture).is_none());
}

#[test]
fn the_real_boxing_take_annotates_both_hands() {
    let Some(path) = mocap_file("boxing_annotation", "boxing_warmup_100hz.bvh") else {
        return;
    };
    let capture = load_capture(&path, &LoadOptions::default()).unwrap();
    let (_, labels) = auto_annotate(
        &capture.clip,
        &capture.roles,
        &ContactParams::default(),
        &AnnotationParams::default(),
    )
    .unwrap();
    println!(
        "{:<11} {:>6} {:>6} {:>6} {:>9}",
        "track", "start", "apex", "end", "speed m/s"
    );
    for l in &labels {
        println!(
            "{:<11} {:>6} {:>6} {:>6} {:>9.2}",
            format!("{:?}", l.track),
            l.start,
            l.apex,
            l.end,
            l.peak_speed_m_s
        );
    }
    let stats = label_stats(&labels);
    println!(
        "punches left {} right {}, steps {:?}",
        stats.punches[0], stats.punches[1], stats.steps
    );
    assert!(stats.punches[0] >= 1 && stats.punches[1] >= 1);
}

#[test]
fn the_working_clip_and_its_contacts_always_have_the_same_frames() {
    let take = ringside_core::synth::synthesize(&ringside_core::synth::SynthParams {
        minutes: 0.2,
        seed: 4,
        ..ringside_core::synth::SynthParams::default()
    })
    .unwrap();
    let text = ringside_core::io::bvh_write::xsens_bvh(&take.clip);
    let capture = ringside_core::io::capture::load_bvh_bytes(
        std::path::Path::new("synth.bvh"),
        text.as_bytes(),
        &LoadOptions::default(),
    )
    .unwrap();
    let mut file = TakeFile::new(Fingerprint::of(
        std::path::Path::new("synth.bvh"),
        b"x",
        take.clip.frame_count(),
    ));
    file.cleanup.trim = Some(ringside_core::cleanup::FrameRange {
        start: 100,
        end: 500,
    });
    for enabled in [true, false] {
        file.cleanup_enabled = enabled;
        let (clip, contacts) = ringside_core::io::take::working_clip(&capture, &file).unwrap();
        let expected = if enabled {
            400
        } else {
            capture.clip.frame_count()
        };
        assert_eq!(clip.frame_count(), expected, "cleanup {enabled}");
        assert_eq!(contacts.frame_count(), expected, "cleanup {enabled}");
    }
}

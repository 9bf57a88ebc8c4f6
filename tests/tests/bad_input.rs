//! A generated corpus of broken captures: every case returns an error (or a warning plus a
//! usable clip), none panics, and none allocates more than a small multiple of its size.

use std::fmt::Write as _;
use std::io::Cursor;
use std::path::Path;

use ringside_core::io::bvh_read::parse_bvh;
use ringside_core::io::capture::{load_bvh_bytes, load_mvnx_reader};
use ringside_core::{BvhError, LoadError, LoadOptions};

#[global_allocator]
static ALLOCATOR: ringside_tests::peak::PeakCounter = ringside_tests::peak::PeakCounter;

use ringside_tests::peak::peak_during;

const GOOD: &str = "HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.033333
0 90 0 0 0 0 1 2 3
0.5 90 0 1e1 -2.5E-1 0 4 5 6
1 90 0 20 0 0 7 8 9
";

fn parse(text: &[u8]) -> Result<ringside_core::io::bvh_read::BvhFile, BvhError> {
    parse_bvh(text)
}

fn assert_bounded(name: &str, size: usize, peak: usize) {
    // A small multiple of the input plus a fixed allowance for tables and messages.
    let bound = 8 * size + 64 * 1024;
    assert!(
        peak <= bound,
        "{name}: peak {peak} bytes for {size} bytes of input"
    );
}

#[test]
fn the_good_file_parses() {
    let bvh = parse(GOOD.as_bytes()).unwrap();
    assert_eq!(bvh.frame_count(), 3);
    assert_eq!(bvh.motion[12], 10.0);
    assert_eq!(bvh.motion[13], -0.25);
    assert!(bvh.warnings.is_empty());
}

#[test]
fn truncation_at_every_byte_gives_an_error_or_a_usable_clip() {
    let bytes = GOOD.as_bytes();
    let motion_start = GOOD.find("0 90 0 0").unwrap();
    for cut in 0..bytes.len() {
        let (result, peak) = peak_during(|| parse(&bytes[..cut]));
        assert_bounded("truncated", cut, peak);
        match result {
            Ok(bvh) => {
                // Only a cut inside the motion section can be salvaged, with a warning
                // whenever frames are missing.
                assert!(cut > motion_start, "cut {cut} parsed");
                assert!(bvh.frame_count() >= 1);
                if bvh.frame_count() < 3 {
                    assert!(!bvh.warnings.is_empty(), "cut {cut}: no warning");
                }
            }
            Err(e) => {
                let message = e.to_string();
                assert!(message.starts_with("line "), "cut {cut}: {message}");
            }
        }
    }
}

fn expect_err(name: &str, text: &[u8], needle: &str) -> String {
    let (result, peak) = peak_during(|| parse(text));
    assert_bounded(name, text.len(), peak);
    let e = result.err().unwrap_or_else(|| panic!("{name}: parsed"));
    let message = e.to_string();
    println!("{name}: {message}");
    assert!(
        message.contains(needle),
        "{name}: `{message}` lacks `{needle}`"
    );
    message
}

#[test]
fn each_broken_header_names_its_line_and_problem() {
    let m = expect_err("empty", b"", "ends here");
    assert!(m.contains("HIERARCHY"));
    expect_err(
        "wrong channel count",
        GOOD.replace(
            "CHANNELS 3 Zrotation Xrotation Yrotation",
            "CHANNELS 3 Zrotation Xrotation",
        )
        .as_bytes(),
        "line 9: joint `Chest` declares CHANNELS 3 but lists 2",
    );
    expect_err(
        "unknown channel",
        GOOD.replace(
            "Zrotation Xrotation Yrotation\n\t\tEnd",
            "Zrotation Xrotation Wrotation\n\t\tEnd",
        )
        .as_bytes(),
        "unknown channel `Wrotation`",
    );
    let no_motion = &GOOD[..GOOD.find("MOTION").unwrap()];
    expect_err("missing MOTION", no_motion.as_bytes(), "expected MOTION");
    expect_err(
        "no frames line",
        GOOD.replace("Frames: 3", "Frame: 3").as_bytes(),
        "line 17: expected `Frames: N`",
    );
    expect_err(
        "Frames: -1",
        GOOD.replace("Frames: 3", "Frames: -1").as_bytes(),
        "line 17: `-1` is not a valid frame count",
    );
    expect_err(
        "zero frame time",
        GOOD.replace("0.033333", "0").as_bytes(),
        "frame time must be positive",
    );
    expect_err(
        "NaN",
        GOOD.replace("0 90 0 0 0 0 1 2 3", "0 90 0 0 NaN 0 1 2 3")
            .as_bytes(),
        "line 19: value 4 of frame 0 is not finite",
    );
    expect_err(
        "inf",
        GOOD.replace("7 8 9", "7 8 inf").as_bytes(),
        "not finite",
    );
    expect_err(
        "huge",
        GOOD.replace("7 8 9", "7 8 1e999").as_bytes(),
        "not finite",
    );
    expect_err(
        "letters",
        GOOD.replace("4 5 6", "4 five 6").as_bytes(),
        "line 20: value 7 of frame 1 is not a number: `five`",
    );
    expect_err(
        "short middle row",
        GOOD.replace("4 5 6", "4 5").as_bytes(),
        "line 20: frame 1 has 8 values, expected 9",
    );
    expect_err(
        "missing offset",
        GOOD.replace("\t\tOFFSET 0 10 0\n", "").as_bytes(),
        "`Chest` has no OFFSET",
    );
    expect_err(
        "offset beyond f32",
        GOOD.replace("OFFSET 0 10 0", "OFFSET 0 1e39 0").as_bytes(),
        "line 8: `1e39` is not a valid OFFSET value (beyond 3.4e38)",
    );
    expect_err(
        "duplicated channel",
        GOOD.replace(
            "CHANNELS 3 Zrotation Xrotation Yrotation",
            "CHANNELS 3 Zrotation Zrotation Yrotation",
        )
        .as_bytes(),
        "line 9: joint `Chest` lists channel Zrotation twice",
    );
    expect_err(
        "offset with 2 numbers",
        GOOD.replace("OFFSET 0 10 0", "OFFSET 0 10").as_bytes(),
        "OFFSET with 3 numbers",
    );
    expect_err(
        "second root",
        GOOD.replace("MOTION", "ROOT B\n{\n}\nMOTION").as_bytes(),
        "expected MOTION",
    );
    expect_err(
        "unbalanced",
        GOOD.replace("\t}\n}\nMOTION", "\t}\nMOTION").as_bytes(),
        "line 15",
    );
    let mut latin1 = GOOD.as_bytes().to_vec();
    let at = GOOD.find("Chest").unwrap();
    latin1[at + 1] = 0xE9;
    expect_err(
        "non-UTF-8 name",
        &latin1,
        "line 6: the text is not valid UTF-8",
    );
    let mut binary_motion = GOOD.as_bytes().to_vec();
    let at = GOOD.find("7 8 9").unwrap();
    binary_motion[at] = 0xFF;
    expect_err(
        "non-UTF-8 motion",
        &binary_motion,
        "line 21: value 6 of frame 2 is not a number",
    );
}

#[test]
fn a_huge_frame_count_with_two_rows_loads_two_frames_without_a_giant_allocation() {
    let text = GOOD
        .replace("Frames: 3", "Frames: 999999999")
        .replace("1 90 0 20 0 0 7 8 9\n", "");
    let (result, peak) = peak_during(|| parse(text.as_bytes()));
    assert_bounded("Frames: 999999999", text.len(), peak);
    let bvh = result.unwrap();
    assert_eq!(bvh.frame_count(), 2);
    assert!(bvh.warnings[0].contains("999999999") && bvh.warnings[0].contains("holds 2"));
}

#[test]
fn a_truncated_last_row_is_dropped_with_a_warning() {
    let text = &GOOD[..GOOD.len() - 4];
    let bvh = parse(text.as_bytes()).unwrap();
    assert_eq!(bvh.frame_count(), 2);
    assert!(
        bvh.warnings
            .iter()
            .any(|w| w.contains("line 21") && w.contains("7 of 9")),
        "{:?}",
        bvh.warnings
    );
}

#[test]
fn a_100000_deep_hierarchy_neither_overflows_nor_loads() {
    let depth = 100_000;
    let mut text = String::from(
        "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n",
    );
    for i in 0..depth {
        let _ = write!(
            text,
            "JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
        );
    }
    text.push_str(&"}\n".repeat(depth + 1));
    text.push_str("MOTION\nFrames: 1\nFrame Time: 0.01\n");
    text.push_str(&"0 ".repeat(3 * (depth + 1)));
    text.push('\n');
    let (bvh, peak) = peak_during(|| parse(text.as_bytes()));
    assert_bounded("deep", text.len(), peak);
    let bvh = bvh.unwrap();
    assert_eq!(bvh.skeleton.len(), depth + 1);
    // It has none of the roles Ringside needs: the loader says which.
    let err = load_bvh_bytes(
        Path::new("deep.bvh"),
        text.as_bytes(),
        &LoadOptions::default(),
    )
    .unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, LoadError::MissingRoles { .. }));
    assert!(
        message.starts_with("deep.bvh: the skeleton has no joint for Head, LeftUpperArm"),
        "{message}"
    );
}

#[test]
fn a_skeleton_without_roles_names_the_missing_ones() {
    let err = load_bvh_bytes(
        Path::new("tiny.bvh"),
        GOOD.as_bytes(),
        &LoadOptions::default(),
    )
    .unwrap_err();
    let message = err.to_string();
    assert!(
        message.contains("LeftHand") && message.contains("RightFoot"),
        "{message}"
    );
    let missing = message.split(" (best").next().unwrap();
    assert!(!missing.contains("Hips"), "Hips is present: {message}");
}

const MVNX_HEAD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<mvnx version="4"><subject frameRate="60" segmentCount="2"><segments>
<segment label="Pelvis" id="1"><points><point label="pHipOrigin"><pos_b>0 0 0</pos_b></point><point label="jL5S1"><pos_b>0 0 0.1</pos_b></point></points></segment>
<segment label="L5" id="2"><points><point label="jL5S1"><pos_b>0 0 0</pos_b></point><point label="top"><pos_b>0 0 0.1</pos_b></point></points></segment>
</segments><joints><joint label="jL5S1"><connector1>Pelvis/jL5S1</connector1><connector2>L5/jL5S1</connector2></joint></joints>
<frames segmentCount="2">"#;

fn mvnx(frames: &str) -> String {
    format!("{MVNX_HEAD}{frames}</frames></subject></mvnx>")
}

const GOOD_FRAME: &str = r#"<frame time="0" index="0" type="normal"><orientation>1 0 0 0 1 0 0 0</orientation><position>0 0 1 0 0 1.1</position><footContacts>1 0 0 1</footContacts></frame>"#;

fn mvnx_err(name: &str, text: &str, needle: &str) {
    let (result, peak) =
        peak_during(|| ringside_core::io::mvnx::read_mvnx(Cursor::new(text.as_bytes())));
    assert_bounded(name, text.len(), peak);
    let message = result
        .err()
        .unwrap_or_else(|| panic!("{name}: parsed"))
        .to_string();
    println!("{name}: {message}");
    assert!(
        message.contains(needle),
        "{name}: `{message}` lacks `{needle}`"
    );
}

#[test]
fn a_two_segment_mvnx_reads_and_converts_axes() {
    let file =
        ringside_core::io::mvnx::read_mvnx(Cursor::new(mvnx(GOOD_FRAME).into_bytes())).unwrap();
    assert_eq!(file.clip.frame_count(), 1);
    // Z up (pelvis 1 m high) becomes Y up.
    assert!((file.clip.root_positions[0] - glam::Vec3::new(0.0, 1.0, 0.0)).length() < 1e-6);
    assert!((file.clip.skeleton.joints[1].offset - glam::Vec3::new(0.0, 0.1, 0.0)).length() < 1e-6);
    assert_eq!(file.contacts.unwrap().flags, [true, false, false, true]);
}

#[test]
fn broken_mvnx_files_are_refused_with_the_reason() {
    mvnx_err("no frames", &mvnx(""), "normal <frame> elements is missing");
    mvnx_err(
        "frame without position",
        &mvnx(
            r#"<frame index="7" type="normal"><orientation>1 0 0 0 1 0 0 0</orientation></frame>"#,
        ),
        "frame 7: `<position>` is missing",
    );
    mvnx_err(
        "short orientation",
        &mvnx(
            r#"<frame index="3" type="normal"><orientation>1 0 0 0 1 0 0</orientation><position>0 0 1 0 0 1</position></frame>"#,
        ),
        "frame 3: `<orientation>` has 7 values, expected 8",
    );
    mvnx_err(
        "nan position",
        &mvnx(
            r#"<frame index="2" type="normal"><orientation>1 0 0 0 1 0 0 0</orientation><position>0 0 nan 0 0 1</position></frame>"#,
        ),
        "frame 2: `<position>` has a value that is not a finite number",
    );
    mvnx_err(
        "contact flags other than 0 and 1",
        &mvnx(&GOOD_FRAME.replace("<footContacts>1 0 0 1", "<footContacts>2 1 -1 7")),
        "`<footContacts>` has 2, expected 0 or 1 for each contact",
    );
    mvnx_err(
        "no frame rate",
        &mvnx(GOOD_FRAME).replace("frameRate=\"60\"", ""),
        "frameRate",
    );
    mvnx_err("truncated", &mvnx(GOOD_FRAME)[..MVNX_HEAD.len() + 40], "");
    mvnx_err("empty", "", "missing");
    mvnx_err("not xml", "\u{0}\u{1}garbage<<<", "");
    let deep = format!("{}{}", "<a>".repeat(100_000), "</a>".repeat(100_000));
    mvnx_err("deeply nested", &deep, "deeper than 64 levels");
    let huge_attribute = format!(
        "<mvnx><subject frameRate=\"60\" junk=\"{}\"></subject></mvnx>",
        "x".repeat(5_000_000)
    );
    mvnx_err("huge attribute", &huge_attribute, "<segments> is missing");
    let entity_bomb = format!(
        "<?xml version=\"1.0\"?><!DOCTYPE lolz [<!ENTITY lol \"lol\"><!ENTITY lol2 \"&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;\">]><mvnx><subject frameRate=\"60\">&lol2;{}</subject></mvnx>",
        "&lol2;".repeat(1000)
    );
    mvnx_err("entity bomb", &entity_bomb, "<segments> is missing");
}

#[test]
fn mvnx_load_errors_name_the_file() {
    let err = load_mvnx_reader(
        Path::new("take.mvnx"),
        Cursor::new(mvnx("").into_bytes()),
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(err.to_string().starts_with("take.mvnx: "), "{err}");
}

/// Frame times no capture system records are refused before resampling allocates for them
/// (a 10,000 s frame time made 24 GB of frames; 1e-9 s a billion-hertz clip).
#[test]
fn absurd_frame_rates_are_refused_before_resampling() {
    let sample = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh"),
    )
    .unwrap();
    let line = sample
        .lines()
        .find(|l| l.starts_with("Frame Time:"))
        .unwrap()
        .to_owned();
    for (frame_time, needle) in [
        ("10000", "(0.0001 frames per second)"),
        ("100", "(0.01 frames per second)"),
        ("0.000000001", "1e9 frames per second"),
        ("1e308", "a frame time of 1e308 s"),
    ] {
        let text = sample.replacen(&line, &format!("Frame Time: {frame_time}"), 1);
        let (result, peak) = peak_during(|| {
            load_bvh_bytes(
                Path::new("slow.bvh"),
                text.as_bytes(),
                &LoadOptions::default(),
            )
        });
        let message = result.unwrap_err().to_string();
        assert!(
            message.starts_with("slow.bvh: a frame time of")
                && message.contains("is outside 1-2000 Hz")
                && message.contains(needle),
            "{message}"
        );
        // No more than a few copies of the file's own size.
        assert_bounded("slow.bvh", text.len(), peak);
    }
}

/// A typo in a params file is refused naming the key, instead of silently keeping the
/// defaults (`speed_on` for `speed_on_m_s`), at every level of nesting.
#[test]
fn params_with_unknown_keys_are_refused_by_name() {
    use ringside_core::annotate::AnnotationParams;
    use ringside_core::cleanup::CleanupParams;
    use ringside_core::features::dataset::DatasetParams;
    let e = serde_json::from_str::<CleanupParams>(r#"{"contacts": {"speed_on": 0.1}}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `speed_on`"), "{e}");
    let e = serde_json::from_str::<AnnotationParams>(r#"{"punch": {"speed": 2.0}}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `speed`"), "{e}");
    let e = serde_json::from_str::<DatasetParams>(r#"{"window": 10}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `window`"), "{e}");
    // Known keys and partial files still read, the rest defaulted.
    let ok: CleanupParams =
        serde_json::from_str(r#"{"blend_frames": 6, "contacts": {"speed_on_m_s": 0.25}}"#).unwrap();
    assert_eq!(ok.blend_frames, 6);
    assert_eq!(ok.contacts.speed_on_m_s, 0.25);
}

/// Values a params file may hold but no algorithm can use are refused naming the field:
/// zero-length windows and filters, windows of `u64::MAX` frames, a floor 1e30 m away.
#[test]
fn params_out_of_range_are_refused_naming_the_field() {
    use ringside_core::annotate::AnnotationParams;
    use ringside_core::cleanup::CleanupParams;
    let cleanup = |json: &str| {
        serde_json::from_str::<CleanupParams>(json)
            .unwrap()
            .validate(1000)
            .map_err(|e| e.to_string())
    };
    let annotation = |json: &str| {
        serde_json::from_str::<AnnotationParams>(json)
            .unwrap()
            .validate()
            .map_err(|e| e.to_string())
    };
    let max = u64::MAX;
    for (result, field) in [
        (
            cleanup(r#"{"root_smoothing_frames": 0}"#),
            "root_smoothing_frames",
        ),
        (
            cleanup(&format!(r#"{{"blend_frames": {max}}}"#)),
            "blend_frames",
        ),
        (
            cleanup(r#"{"contacts": {"min_span_frames": 0}}"#),
            "contacts.min_span_frames",
        ),
        (
            cleanup(&format!(
                r#"{{"contacts": {{"speed_window_frames": {max}}}}}"#
            )),
            "contacts.speed_window_frames",
        ),
        (
            cleanup(r#"{"contacts": {"floor_m": 1e30}}"#),
            "contacts.floor_m",
        ),
        (
            annotation(&format!(r#"{{"punch": {{"speed_window_frames": {max}}}}}"#)),
            "punch.speed_window_frames",
        ),
        (
            annotation(&format!(
                r#"{{"step": {{"min_duration_frames": 4, "max_duration_frames": {max}}}}}"#
            )),
            "step.max_duration_frames",
        ),
        (
            annotation(&format!(r#"{{"facing_smoothing_frames": {max}}}"#)),
            "facing_smoothing_frames",
        ),
    ] {
        let message = result.expect_err(field);
        assert!(
            message.starts_with(&format!("{field} must be in [")),
            "{message}"
        );
    }
    // The defaults pass.
    assert!(cleanup("{}").is_ok());
    assert!(annotation("{}").is_ok());
}

#[test]
fn the_writer_refuses_what_the_reader_would_refuse() {
    use ringside_core::io::bvh_write::{WriteError, check_writable};
    let clip = ringside_core::synth::synthesize(&ringside_core::synth::SynthParams {
        minutes: 0.05,
        ..ringside_core::synth::SynthParams::default()
    })
    .expect("a 3-second take")
    .clip;
    assert_eq!(check_writable(&clip), Ok(()));
    let mut zero = clip.clone();
    zero.rotations[4] = glam::Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    let joints = clip.joint_count();
    assert_eq!(
        check_writable(&zero),
        Err(WriteError::Rotation {
            frame: 4 / joints,
            joint: clip.skeleton.joints[4 % joints].name.clone(),
        }),
        "a zero quaternion would write NaN angles"
    );
    let mut far = clip.clone();
    far.skeleton.joints[1].offset.y = f32::INFINITY;
    assert!(matches!(
        check_writable(&far),
        Err(WriteError::Offset { .. })
    ));
    let mut drift = clip.clone();
    drift.root_positions[1].x = f32::NAN;
    assert_eq!(
        check_writable(&drift),
        Err(WriteError::RootPosition { frame: 1 })
    );
    let mut empty = clip.clone();
    empty.rotations.clear();
    empty.root_positions.clear();
    assert_eq!(check_writable(&empty), Err(WriteError::NoFrames));
    let mut slow = clip;
    slow.frame_time_s = f64::INFINITY;
    assert!(matches!(
        check_writable(&slow),
        Err(WriteError::FrameTime(_))
    ));
}

#[test]
fn an_mvnx_cut_inside_a_frame_keeps_the_whole_frames_with_a_warning() {
    let whole = mvnx(&GOOD_FRAME.repeat(3));
    let complete = ringside_core::io::mvnx::read_mvnx(Cursor::new(whole.as_bytes())).unwrap();
    assert_eq!(complete.clip.frame_count(), 3);
    assert!(complete.warnings.is_empty(), "{:?}", complete.warnings);
    // Cut inside the third frame's orientation text, as a copy that stopped early would be.
    let third = whole.match_indices("<orientation>").nth(2).unwrap().0;
    let cut = &whole[..third + "<orientation>1 0 0".len()];
    let read = ringside_core::io::mvnx::read_mvnx(Cursor::new(cut.as_bytes())).unwrap();
    assert_eq!(read.clip.frame_count(), 2);
    assert!(
        read.warnings
            .iter()
            .any(|w| w.contains("cut short") && w.contains("the 2 complete frames")),
        "{:?}",
        read.warnings
    );
}

#[test]
fn a_named_pipe_is_refused_with_its_path_rather_than_read_forever() {
    // `ringside inspect pipe.mvnx` once blocked forever on a FIFO. The load runs on a
    // thread so that a regression fails the test instead of hanging it.
    let dir = ringside_tests::temp_folder("fifo");
    let pipe = dir.join("pipe.mvnx");
    let made = std::process::Command::new("mkfifo").arg(&pipe).status();
    if !made.is_ok_and(|s| s.success()) {
        println!("mkfifo is not available here; skipped");
        return;
    }
    let (tx, rx) = std::sync::mpsc::channel();
    let path = pipe.clone();
    std::thread::Builder::new()
        .name("fifo-load".to_owned())
        .spawn(move || {
            let r = ringside_core::load_capture(&path, &ringside_core::LoadOptions::default());
            tx.send(r.map(|_| ()).map_err(|e| e.to_string())).ok();
        })
        .unwrap();
    let result = rx
        .recv_timeout(std::time::Duration::from_secs(10))
        .expect("the load returned instead of blocking on the pipe");
    let err = result.expect_err("a pipe is not a capture");
    assert!(
        err.contains("pipe.mvnx") && err.contains("not a regular file"),
        "{err}"
    );
    let folder = dir.join("folder.bvh");
    std::fs::create_dir_all(&folder).unwrap();
    let err = ringside_core::load_capture(&folder, &ringside_core::LoadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("folder.bvh") && err.contains("a folder"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).ok();
}

//! Training-set rows: column counts, replay equals export, mirroring, targets and root
//! updates against the synthesizer's truth, `.npy` files, bad input.

use std::sync::OnceLock;

use glam::Vec3;
use ringside_core::annotate::Label;
use ringside_core::cleanup::contacts::ContactTrack;
use ringside_core::features::dataset::{
    DatasetParams, EdgeMode, RecordedTake, build_dataset, layout_for, load_dataset, mirror_pairs,
    save_dataset,
};
use ringside_core::features::{FeatureLayout, FrameSource, RowBuilder};
use ringside_core::kinematics::local_frame::LocalFrame;
use ringside_core::synth::SynthTake;

struct Fixture {
    take: SynthTake,
    contacts: ContactTrack,
    labels: Vec<Label>,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let a = ringside_tests::annotated_take(1.0, 3);
        Fixture {
            take: a.synth,
            contacts: a.contacts,
            labels: a.labels,
        }
    })
}

fn recorded(edges: EdgeMode) -> RecordedTake {
    let f = fixture();
    RecordedTake::new(
        "synth",
        &f.take.clean,
        &f.take.roles,
        &f.contacts,
        &f.labels,
        edges,
    )
    .expect("recorded")
}

fn layout(w: usize, fs: usize) -> FeatureLayout {
    let f = fixture();
    layout_for(
        &f.take.clean,
        &f.take.roles,
        &DatasetParams {
            window_frames: w,
            step_frames: fs,
            ..DatasetParams::default()
        },
    )
    .expect("layout")
}

#[test]
fn column_counts_follow_the_formula() {
    let joints = 23;
    for (w, fs) in [(14, 3), (10, 2), (6, 6), (12, 4), (9, 1)] {
        let l = layout(w, fs);
        let s = 2 * (w / fs) + 1;
        let future = w / fs + 1;
        let x = s * 6 + 2 * s * 6 + 2 + 6 + joints * 6;
        let g = 2 * s + 2 * s + 6 * s + 6 + 2 + 12 + 12;
        let y = future * 6 + 2 * future * 6 + 2 + 6 + 3 + 4 + joints * 6;
        let (dx, dg, dy) = RowBuilder::new(l.clone()).dims();
        assert_eq!((dx, dg, dy), (x, g, y), "w={w} fs={fs}");
        assert_eq!(l.x_columns().len(), dx);
        if (w, fs) == (14, 3) {
            println!(
                "w=14, fs=3: X {dx}, G {dg}, Y {dy} columns; 9 samples {:?}",
                l.offsets()
            );
        }
    }
    let l = layout(14, 3);
    assert!(
        l.x_columns()
            .iter()
            .any(|c| c.name == "traj.root.pos.x[-9]")
    );
    assert!(
        l.x_columns()
            .iter()
            .any(|c| c.name == "joint.LeftWrist.vel.y")
    );
}

/// A source that only knows frames pushed so far, as the live controller does.
struct Replay<'a> {
    full: &'a RecordedTake,
    pushed: usize,
}

impl FrameSource for Replay<'_> {
    fn frame_time_s(&self) -> f64 {
        self.full.frame_time_s()
    }
    fn local(&self, f: usize) -> LocalFrame {
        assert!(
            f < self.pushed,
            "frame {f} read before it was pushed ({})",
            self.pushed
        );
        self.full.local(f)
    }
    fn joint_position(&self, f: usize, j: usize) -> Vec3 {
        assert!(f < self.pushed);
        self.full.joint_position(f, j)
    }
    fn punch(&self, f: usize, hand: usize) -> (f32, Vec3) {
        assert!(f < self.pushed);
        self.full.punch(f, hand)
    }
    fn contact(&self, f: usize, e: usize) -> bool {
        assert!(f < self.pushed);
        self.full.contact(f, e)
    }
}

#[test]
fn replaying_a_take_through_the_builder_gives_the_exported_rows() {
    let take = recorded(EdgeMode::Skip);
    let l = layout(14, 3);
    let params = DatasetParams {
        validation_fraction: 0.0,
        ..DatasetParams::default()
    };
    let d = build_dataset(&l, &[(take.clone(), None)], None, &params).unwrap();
    let builder = RowBuilder::new(l.clone());
    let (dx, dg, dy) = builder.dims();
    let frames = take.row_frames(&l);
    let mut replay = Replay {
        full: &take,
        pushed: 0,
    };
    let (mut x, mut g, mut y) = (Vec::new(), Vec::new(), Vec::new());
    let reach = l.reach().1;
    for (row, f) in frames.enumerate() {
        replay.pushed = f + reach + 1;
        builder.build(&replay, f, &mut x, &mut g, &mut y);
        assert_eq!(x, d.train.x[row * dx..(row + 1) * dx], "x of frame {f}");
        assert_eq!(g, d.train.g[row * dg..(row + 1) * dg]);
        assert_eq!(y, d.train.y[row * dy..(row + 1) * dy]);
    }
    assert!(
        d.train
            .x
            .iter()
            .chain(&d.train.g)
            .chain(&d.train.y)
            .all(|v| v.is_finite())
    );
    println!("replayed {} rows", d.header.train_rows);
}

#[test]
fn mirroring_twice_is_the_identity_and_once_swaps_the_hands() {
    let f = fixture();
    let take = recorded(EdgeMode::Skip);
    let pairs = mirror_pairs(&f.take.clean, &f.take.roles);
    let twice = take.mirrored(&pairs).mirrored(&pairs);
    let l = layout(14, 3);
    let b = RowBuilder::new(l.clone());
    let (mut a, mut ga, mut ya) = (Vec::new(), Vec::new(), Vec::new());
    let (mut c, mut gc, mut yc) = (Vec::new(), Vec::new(), Vec::new());
    for fr in take.row_frames(&l).step_by(37) {
        b.build(&take, fr, &mut a, &mut ga, &mut ya);
        b.build(&twice, fr, &mut c, &mut gc, &mut yc);
        assert_eq!((&a, &ga, &ya), (&c, &gc, &yc), "frame {fr}");
    }
    // Once: the left hand's punch label is the right hand's.
    let once = take.mirrored(&pairs);
    for fr in 0..take.frame_count() {
        assert_eq!(once.punch(fr, 0).0, take.punch(fr, 1).0);
    }
    let params = DatasetParams {
        mirror: true,
        validation_fraction: 0.0,
        ..DatasetParams::default()
    };
    let d = build_dataset(&l, &[(take.clone(), None)], Some(&pairs), &params).unwrap();
    assert_eq!(d.header.train_rows, 2 * take.row_frames(&l).len());
}

#[test]
fn target_columns_match_the_truth_and_root_updates_integrate_to_the_path() {
    let f = fixture();
    let take = recorded(EdgeMode::Skip);
    let l = layout(14, 3);
    let b = RowBuilder::new(l.clone());
    let cols = l.y_columns();
    let col = |name: &str| cols.iter().position(|c| c.name == name).unwrap();
    let (lt, rt, dxc, dzc, dyawc) = (
        col("action.left.target.x"),
        col("action.right.target.x"),
        col("root.update.dx"),
        col("root.update.dz"),
        col("root.update.dyaw"),
    );
    let (mut x, mut g, mut y) = (Vec::new(), Vec::new(), Vec::new());
    let mut worst = 0.0_f32;
    let mut checked = 0;
    for p in &f.take.truth.punches {
        let start = p.apex.saturating_sub(3);
        for fr in start..=(p.apex + 3).min(p.end) {
            if !take.row_frames(&l).contains(&fr) || take.punch(fr, p.hand.index()).0 <= 0.0 {
                continue;
            }
            b.build(&take, fr, &mut x, &mut g, &mut y);
            let c = if p.hand.index() == 0 { lt } else { rt };
            let ours = Vec3::new(y[c], y[c + 1], y[c + 2]);
            let truth = take.local(fr).point_to_local(Vec3::from(p.target_world));
            worst = worst.max((ours - truth).length());
            checked += 1;
        }
    }
    println!(
        "target columns: {checked} punch frames, worst {:.1} mm from the truth",
        worst * 1000.0
    );
    assert!(checked > 100);
    assert!(worst < 0.03);

    // Integrate the root updates over 10 s (600 frames) from a start frame.
    let frames = take.row_frames(&l);
    let start = frames.start;
    let mut pos = take.local(start).origin;
    let mut yaw = take.local(start).yaw;
    let mut worst_path = 0.0_f32;
    for fr in start..start + 600 {
        b.build(&take, fr, &mut x, &mut g, &mut y);
        let step = LocalFrame { origin: pos, yaw }.rotation() * Vec3::new(y[dxc], 0.0, y[dzc]);
        pos += step;
        yaw += y[dyawc];
        worst_path = worst_path.max((pos - take.local(fr + 1).origin).length());
    }
    println!(
        "root updates integrated over 600 frames: worst {:.3} mm off the path",
        worst_path * 1000.0
    );
    assert!(worst_path < 0.01);
}

#[test]
fn the_dataset_folder_round_trips_and_numpy_reads_it() {
    let f = fixture();
    let take = recorded(EdgeMode::Mirror);
    let l = layout(14, 3);
    let pairs = mirror_pairs(&f.take.clean, &f.take.roles);
    let params = DatasetParams {
        mirror: true,
        edges: EdgeMode::Mirror,
        ..DatasetParams::default()
    };
    let d = build_dataset(&l, &[(take.clone(), None)], Some(&pairs), &params).unwrap();
    assert_eq!(
        d.header.train_rows + d.header.validation_rows,
        2 * take.frame_count() - 2 * (l.reach().0 + l.reach().1).min(take.frame_count() / 20)
    );
    let dir = ringside_tests::temp_folder("dataset");
    save_dataset(&dir, &d).unwrap();
    let back = load_dataset(&dir).unwrap();
    assert_eq!(back, d);
    // numpy, where present, reads the files as they are.
    let script = format!(
        "import json, numpy as np\nh = json.load(open('{0}/header.json'))\nx = np.load('{0}/X_train.npy')\ny = np.load('{0}/Y_val.npy')\nassert x.dtype == np.float32 and x.shape == (h['train_rows'], len(h['x_columns'])), x.shape\nassert y.shape == (h['validation_rows'], len(h['y_columns'])), y.shape\nprint('numpy', x.shape, y.shape)",
        dir.display()
    );
    match std::process::Command::new("python3")
        .args(["-c", &script])
        .output()
    {
        Ok(out) if out.status.success() => println!("{}", String::from_utf8_lossy(&out.stdout)),
        Ok(out) if String::from_utf8_lossy(&out.stderr).contains("No module named 'numpy'") => {
            println!("numpy not installed; our reader checked the files");
        }
        Ok(out) => panic!(
            "numpy check failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ),
        Err(e) => println!("python3 not available ({e}); our reader checked the files"),
    }
    // A truncated file is refused with its shape.
    let y = dir.join("Y_train.npy");
    let bytes = std::fs::read(&y).unwrap();
    std::fs::write(&y, &bytes[..bytes.len() - 8]).unwrap();
    let err = load_dataset(&dir).unwrap_err().to_string();
    assert!(
        err.contains("Y_train.npy") && err.contains("bytes of data"),
        "{err}"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_input_is_refused_clearly() {
    let f = fixture();
    let no_labels = RecordedTake::new(
        "empty",
        &f.take.clean,
        &f.take.roles,
        &f.contacts,
        &[],
        EdgeMode::Skip,
    )
    .unwrap_err()
    .to_string();
    assert!(no_labels.contains("no punch labels"), "{no_labels}");
    let bad = |w, fs| {
        layout_for(
            &f.take.clean,
            &f.take.roles,
            &DatasetParams {
                window_frames: w,
                step_frames: fs,
                ..DatasetParams::default()
            },
        )
        .unwrap_err()
        .to_string()
    };
    assert!(bad(2, 3).contains("w (2) must be at least fs (3)"));
    assert!(bad(14, 0).contains("fs (frame step) must be at least 1"));
    // A window longer than 10 s is refused before anything is allocated for it.
    assert!(bad(usize::MAX, 3).contains("must be at most 600 frames"));
    let e = layout_for(
        &f.take.clean,
        &f.take.roles,
        &DatasetParams {
            gating_groups: Some(vec!["tail".into()]),
            ..DatasetParams::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("unknown gating group `tail`"), "{e}");
}

/// The one path from takes to a dataset: the same rows as building by hand, and takes on
/// another skeleton (or none at all) refused by name.
#[test]
fn datasets_from_takes_check_the_skeleton_and_match_the_builder() {
    let f = fixture();
    let take = ringside_core::features::dataset::LabelledClip {
        name: "synth",
        clip: &f.take.clean,
        roles: &f.take.roles,
        contacts: &f.contacts,
        labels: &f.labels,
        fingerprint: None,
    };
    let params = DatasetParams {
        mirror: true,
        ..DatasetParams::default()
    };
    let d =
        ringside_core::features::dataset::dataset_from_takes(&[take], &params).expect("dataset");
    let pairs = mirror_pairs(&f.take.clean, &f.take.roles);
    let by_hand = build_dataset(
        &layout(14, 3),
        &[(recorded(EdgeMode::Skip), None)],
        Some(&pairs),
        &params,
    )
    .expect("dataset");
    assert_eq!(d, by_hand);
    let mut other = f.take.clean.clone();
    other.skeleton.joints[3].name = "Renamed".to_owned();
    let second = ringside_core::features::dataset::LabelledClip {
        name: "other.bvh",
        clip: &other,
        ..take
    };
    let e = ringside_core::features::dataset::dataset_from_takes(&[take, second], &params)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("other.bvh: its skeleton (23 joints) differs")
            && e.contains("at joint 3 (`Renamed` against"),
        "{e}"
    );
    let none = ringside_core::features::dataset::dataset_from_takes(&[], &params).unwrap_err();
    assert!(matches!(
        none,
        ringside_core::features::dataset::DatasetError::NoTakes
    ));
}

/// A `.npy` header whose shape is too big to count in memory (rows x cols x 4 overflows a
/// usize) is refused with the shape named, not a panic while the message is written.
#[test]
fn a_npy_shape_past_usize_is_refused_and_named() {
    // The writer puts down whatever shape it is told: 8 bytes of data under a huge one.
    let huge = usize::MAX / 2;
    let mut data = Vec::new();
    ringside_core::io::npy::write_npy(&mut data, &[1.0, 2.0], huge, 3).unwrap();
    let err =
        ringside_core::io::npy::read_npy(&mut data.as_slice()).expect_err("a shape past memory");
    let message = err.to_string();
    println!("{message}");
    assert!(message.contains(&huge.to_string()), "{message}");
    assert!(message.contains("the file has 8"), "{message}");
}

/// An edit of a dataset header's JSON.
type HeaderEdit = fn(&mut serde_json::Value);

#[test]
fn an_edited_dataset_header_is_refused_naming_the_file_and_field() {
    // Edits each of which once trained or panicked on the closed-loop path:
    // a short normalization, a zero step, an effector outside the joints, a negative or
    // infinite spread, a garbled column name.
    let take = recorded(EdgeMode::Skip);
    let l = layout(14, 3);
    let d = build_dataset(&l, &[(take, None)], None, &DatasetParams::default()).unwrap();
    let dir = ringside_tests::temp_folder("header");
    save_dataset(&dir, &d).unwrap();
    let header = dir.join("header.json");
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&header).unwrap()).unwrap();
    let cases: [(&str, HeaderEdit, &str); 6] = [
        (
            "short mean",
            |h| {
                h["x_norm"]["mean"].as_array_mut().unwrap().pop();
            },
            "x_norm: mean has 307",
        ),
        (
            "step 0",
            |h| h["layout"]["step_frames"] = 0.into(),
            "layout:",
        ),
        (
            "hand 999",
            |h| h["layout"]["effectors"]["hands"][1] = 999.into(),
            "layout:",
        ),
        (
            "negative std",
            |h| h["y_norm"]["std"][5] = (-1.0).into(),
            "y_norm[5]:",
        ),
        (
            "infinite std",
            |h| h["g_norm"]["std"][0] = 1e39.into(),
            "g_norm[0]:",
        ),
        (
            "garbled column",
            |h| h["x_columns"][7]["name"] = "zzz".into(),
            "x_columns[7]:",
        ),
    ];
    for (what, edit, needle) in cases {
        let mut h = good.clone();
        edit(&mut h);
        std::fs::write(&header, serde_json::to_vec(&h).unwrap()).unwrap();
        let err = load_dataset(&dir).unwrap_err().to_string();
        println!("{what}: {err}");
        assert!(
            err.contains("header.json") && err.contains(needle),
            "{what}: {err}"
        );
    }
    std::fs::write(&header, serde_json::to_vec(&good).unwrap()).unwrap();
    assert!(load_dataset(&dir).is_ok());
    std::fs::remove_dir_all(dir).ok();
}

/// Every byte of an `.npy` file's header, flipped (each bit pattern turned into two others),
/// gives an error that names the file, or, where the byte does not matter (the padding),
/// the very same matrix: a flip never loads a different matrix silently and never panics.
#[test]
fn a_byte_flip_in_an_npy_header_is_an_error_naming_the_file_or_changes_nothing() {
    let take = recorded(EdgeMode::Skip);
    let l = layout(14, 3);
    let d = build_dataset(&l, &[(take, None)], None, &DatasetParams::default()).unwrap();
    let dir = ringside_tests::temp_folder("npy-flip");
    save_dataset(&dir, &d).unwrap();
    let file = dir.join("X_train.npy");
    let good = std::fs::read(&file).unwrap();
    // The header: 10 bytes of magic, version and length, then the dict and its padding.
    let header_len = 10 + usize::from(u16::from_le_bytes([good[8], good[9]]));
    let (mut refused, mut same) = (0, 0);
    for at in 0..header_len {
        for flip in [0x01_u8, 0x20] {
            let mut bytes = good.clone();
            bytes[at] ^= flip;
            std::fs::write(&file, &bytes).unwrap();
            match load_dataset(&dir) {
                Err(e) => {
                    let message = e.to_string();
                    assert!(
                        message.contains("X_train.npy"),
                        "byte {at} ^ {flip:#x}: {message}"
                    );
                    refused += 1;
                }
                Ok(loaded) => {
                    assert!(
                        loaded.train.x == d.train.x,
                        "byte {at} ^ {flip:#x} ({:?} -> {:?}) loaded a different matrix",
                        good[at] as char,
                        bytes[at] as char
                    );
                    same += 1;
                }
            }
        }
    }
    println!(
        "{header_len} header bytes, 2 flips each: {refused} refused naming the file, {same} loaded the same matrix"
    );
    assert!(refused > header_len / 4, "{refused}");
    std::fs::write(&file, &good).unwrap();
    assert!(load_dataset(&dir).is_ok());
    std::fs::remove_dir_all(dir).ok();
}

//! Real captures: every file in `../shared/mocap` loads with the right roles, units and rate;
//! our BVH reader agrees with `bvh_anim`; the MVNX and BVH of the same take agree.

use std::path::{Path, PathBuf};

use ringside_core::io::bvh_read::parse_bvh;
use ringside_core::io::normalize::{BONE_CHAIN_PER_HEIGHT, bone_height};
use ringside_core::kinematics::fk;
use ringside_core::{CaptureFormat, JointRole, LoadOptions, load_capture};
use ringside_tests::{mocap_dir, mocap_file};

/// (file, source fps, joints, unit symbol, height range in m, toes present)
type Case = (&'static str, f64, usize, &'static str, (f64, f64), bool);

#[test]
fn every_real_capture_loads_with_roles_units_and_60_hz() {
    let Some(dir) = mocap_dir("every_real_capture_loads") else {
        return;
    };
    // (file, source fps, joints, expected unit symbol, height range m, toes present)
    let cases: [Case; 6] = [
        ("boxing_warmup_100hz.bvh", 100.0, 21, "cm", (1.5, 2.0), true),
        // CMU's 3ds-Max BVH has a shortened torso: at 0.0564 m/unit it stands 1.37 m.
        (
            "cmu_131_01_walk_start_stop_120hz.bvh",
            120.0,
            31,
            "cmu",
            (1.3, 1.45),
            true,
        ),
        (
            "cmu_131_03_hop_start_stop_120hz.bvh",
            120.0,
            31,
            "cmu",
            (1.3, 1.45),
            true,
        ),
        ("mocapbank_30hz_crlf.bvh", 30.0, 19, "cm", (1.5, 2.0), false),
        (
            "xsens_upper_body_60hz.bvh",
            60.0,
            23,
            "cm",
            (1.5, 2.0),
            true,
        ),
        (
            "xsens_upper_body_60hz.mvnx",
            60.0,
            23,
            "m",
            (1.5, 2.0),
            true,
        ),
    ];
    for (name, fps, joints, unit, (lo, hi), toes) in cases {
        let c = load_capture(&dir.join(name), &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let r = &c.report;
        println!(
            "{name}: {} -> {} frames, {:.2} m, unit {}",
            r.source_frames,
            r.frames,
            r.unit.standing_height_m,
            r.unit.unit.symbol()
        );
        assert!(
            (r.source_fps - fps).abs() < 0.01 * fps,
            "{name}: fps {}",
            r.source_fps
        );
        assert!((r.fps - 60.0).abs() < 1e-9);
        assert_eq!(c.clip.joint_count(), joints, "{name}");
        assert_eq!(r.unit.unit.symbol(), unit, "{name}");
        assert!(
            (lo..=hi).contains(&r.unit.standing_height_m),
            "{name}: height {}",
            r.unit.standing_height_m
        );
        assert!(c.roles.missing_required().is_empty(), "{name}");
        assert_eq!(c.roles.get(JointRole::LeftToe).is_some(), toes, "{name}");
        assert!(
            !r.warnings.iter().any(|w| w.contains("sides swapped")),
            "{name}: its left and right agree with its feet: {:?}",
            r.warnings
        );
        // Duration is kept: 60 Hz frames cover the source duration to within one frame.
        assert!(
            (r.duration_s - r.source_duration_s).abs() <= 1.0 / 60.0 + 1e-9,
            "{name}"
        );
        assert!(
            c.clip
                .rotations
                .iter()
                .all(|q| q.is_finite() && (q.length() - 1.0).abs() < 1e-3)
        );
    }
}

/// The height the bone lengths give (thigh, shin, spine to the top of the head; not the rest
/// pose) agrees with the rest pose's on every real capture, whose rest poses are upright:
/// within 6 %, so a rig whose rest pose is not upright gets its unit from its bones.
#[test]
fn bone_lengths_give_the_rest_pose_height_on_real_captures() {
    let Some(dir) = mocap_dir("bone_lengths_give_the_height") else {
        return;
    };
    let mut off = Vec::new();
    for name in [
        "boxing_warmup_100hz.bvh",
        "cmu_131_01_walk_start_stop_120hz.bvh",
        "mocapbank_30hz_crlf.bvh",
        "xsens_upper_body_60hz.bvh",
        "xsens_upper_body_60hz.mvnx",
    ] {
        let c = load_capture(&dir.join(name), &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let rest = c.report.unit.standing_height_m;
        let bones = bone_height(&c.clip, &c.roles).expect("a foot-to-head chain");
        println!(
            "{name}: rest pose {rest:.3} m, bones {bones:.3} m (chain / rest height {:.3})",
            bones * BONE_CHAIN_PER_HEIGHT / rest
        );
        if (bones / rest - 1.0).abs() >= 0.06 {
            off.push(format!(
                "{name}: bones {bones:.3} m against rest {rest:.3} m"
            ));
        }
    }
    assert!(off.is_empty(), "{off:#?}");
}

#[test]
fn boxing_file_warns_about_its_frame_count() {
    let Some(path) = mocap_file("boxing_file_warns", "boxing_warmup_100hz.bvh") else {
        return;
    };
    let c = load_capture(&path, &LoadOptions::default()).unwrap();
    assert_eq!(c.report.source_frames, 3070);
    assert_eq!(c.report.declared_frames, Some(3069));
    assert!(
        c.report
            .warnings
            .iter()
            .any(|w| w.contains("3069") && w.contains("3070")),
        "{:?}",
        c.report.warnings
    );
    // 30.69 s at 60 Hz.
    assert_eq!(c.report.frames, 1842);
}

/// Our reader and `bvh_anim` agree on names, offsets, channels and every motion value (1e-4).
#[test]
fn bvh_reader_matches_bvh_anim_on_every_file_it_accepts() {
    let Some(dir) = mocap_dir("bvh_reader_matches_bvh_anim") else {
        return;
    };
    let mut compared = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for path in entries
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
    {
        let bytes = std::fs::read(path).unwrap();
        let name = path.file_name().unwrap().to_string_lossy();
        let Ok(oracle) = bvh_anim::from_bytes(&bytes) else {
            println!("{name}: bvh_anim rejects it; skipped");
            continue;
        };
        let ours = parse_bvh(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        let theirs: Vec<_> = oracle.joints().collect();
        assert_eq!(theirs.len(), ours.skeleton.len(), "{name}: joint count");
        for (t, o) in theirs.iter().zip(&ours.skeleton.joints) {
            let data = t.data();
            assert_eq!(data.name().to_string(), o.name, "{name}");
            let off = data.offset();
            let off = glam::Vec3::new(off.x, off.y, off.z);
            assert!(
                (off - o.offset).abs().max_element() < 1e-4,
                "{name}: offset of {}",
                o.name
            );
            let their_channels: Vec<&str> = data
                .channels()
                .iter()
                .map(|c| c.channel_type().as_str())
                .collect();
            let our_channels: Vec<&str> = o.channels.iter().map(|c| c.name()).collect();
            assert_eq!(
                their_channels, our_channels,
                "{name}: channels of {}",
                o.name
            );
            if let Some(end) = data.end_site() {
                let ours_end = o.end_site.expect("end site");
                let end = glam::Vec3::new(end.x, end.y, end.z);
                assert!(
                    (end - ours_end).abs().max_element() < 1e-4,
                    "{name}: end of {}",
                    o.name
                );
            }
        }
        assert_eq!(oracle.frames().len(), ours.frame_count(), "{name}: frames");
        let cc = ours.skeleton.channel_count();
        let mut worst = 0.0_f32;
        for (f, frame) in oracle.frames().enumerate() {
            for (k, v) in frame.as_slice().iter().enumerate() {
                let d = (v - ours.motion[f * cc + k]).abs() / v.abs().max(1.0);
                worst = worst.max(d);
            }
        }
        println!(
            "{name}: {} frames, largest relative difference {worst:e}",
            ours.frame_count()
        );
        assert!(worst < 1e-4, "{name}");
        assert!((oracle.frame_time().as_secs_f64() - ours.frame_time_s).abs() < 1e-6);
        compared += 1;
    }
    assert!(compared >= 4, "only {compared} files compared");
}

/// The MVNX and BVH exports of the same take give the same world joint positions.
#[test]
fn mvnx_and_bvh_of_one_take_agree_within_1_cm() {
    let Some(dir) = mocap_dir("mvnx_and_bvh_agree") else {
        return;
    };
    let bvh = load_capture(
        &dir.join("xsens_upper_body_60hz.bvh"),
        &LoadOptions::default(),
    )
    .unwrap();
    let mvnx = load_capture(
        &dir.join("xsens_upper_body_60hz.mvnx"),
        &LoadOptions::default(),
    )
    .unwrap();
    assert_eq!(mvnx.report.format, CaptureFormat::Mvnx);
    assert_eq!(bvh.clip.frame_count(), mvnx.clip.frame_count());
    let pb = fk::world_positions(&bvh.clip);
    let pm = fk::world_positions(&mvnx.clip);
    let (nb, nm) = (bvh.clip.joint_count(), mvnx.clip.joint_count());
    let mut worst = 0.0_f32;
    let mut pairs = 0;
    for f in 1..bvh.clip.frame_count() {
        for role in JointRole::ALL {
            let (Some(jb), Some(jm)) = (bvh.roles.get(role), mvnx.roles.get(role)) else {
                continue;
            };
            let d = (pb[f * nb + jb] - pm[f * nm + jm]).length();
            worst = worst.max(d);
            pairs += 1;
        }
    }
    println!(
        "MVNX vs BVH: {pairs} joint-frames, worst {:.4} mm",
        worst * 1000.0
    );
    assert_eq!(pairs, 111 * 23);
    assert!(worst < 0.01, "worst {worst} m");
    // Xsens' own contacts survive the import: 4 per frame, all set in this upper-body take.
    let contacts = mvnx.xsens_contacts.as_ref().expect("footContacts");
    assert_eq!(
        contacts.labels,
        [
            "LeftFoot_Heel",
            "LeftFoot_Toe",
            "RightFoot_Heel",
            "RightFoot_Toe"
        ]
    );
    assert_eq!(contacts.frame_count(), mvnx.clip.frame_count());
    assert!(contacts.flags.iter().all(|&c| c));
}

#[test]
fn unit_override_is_applied_and_reported() {
    let Some(path) = mocap_file("unit_override", "mocapbank_30hz_crlf.bvh") else {
        return;
    };
    let mut options = LoadOptions::default();
    options.normalize.unit = Some(ringside_core::io::normalize::LengthUnit::Millimetre);
    let c = load_capture(Path::new(&path), &options).unwrap();
    assert_eq!(c.report.unit.metres_per_unit, 0.001);
    assert!(c.report.unit.reason.contains("set by the user"));
    assert!((c.report.unit.standing_height_m - 0.16726).abs() < 1e-3);
    // ...and out-of-range heights are flagged.
    assert!(c.report.warnings.iter().any(|w| w.contains("outside")));
}

/// The shipped sample, and a copy of it with every `Left` joint renamed `Right` and back in
/// a fresh temporary folder: (sample, folder, copy).
fn swapped_sample(test: &str) -> (PathBuf, PathBuf, PathBuf) {
    let sample =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh");
    let text = std::fs::read_to_string(&sample).expect("read the sample");
    let swapped = text
        .replace("JOINT Left", "JOINT Tmp")
        .replace("JOINT Right", "JOINT Left")
        .replace("JOINT Tmp", "JOINT Right");
    let dir = ringside_tests::temp_folder(test);
    let path = dir.join("swapped.bvh");
    std::fs::write(&path, swapped).expect("write the copy");
    (sample, dir, path)
}

/// A capture whose Left and Right joint names are swapped gets a warning that its sides
/// disagree with its feet (the shipped sample with every `Left` joint renamed `Right` and
/// back); the sample itself gets none.
#[test]
fn swapped_side_names_are_reported() {
    let (sample, dir, path) = swapped_sample("swapped");
    let warned = |p: &std::path::Path| {
        load_capture(p, &LoadOptions::default())
            .unwrap()
            .report
            .warnings
            .iter()
            .any(|w| w.contains("8 of 8 frames") && w.contains("sides swapped"))
    };
    assert!(warned(&path), "swapped names are reported");
    assert!(!warned(&sample), "the sample's sides agree");
    std::fs::remove_dir_all(&dir).ok();
}

/// Every real BVH with a full body (and the shipped sample), every joint renamed `J0`,
/// `J1`, ... so no name helps: the hierarchy's shape gives the roles the names gave, joint
/// for joint (the spine's joints compared as a set: maps number them differently).
#[test]
fn renamed_real_captures_get_their_roles_from_the_hierarchy() {
    let sample =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh");
    let mut files = vec![sample];
    if let Some(dir) = mocap_dir("renamed_real_captures") {
        let mut real: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
            .collect();
        real.sort();
        files.extend(real);
    }
    let dir = ringside_tests::temp_folder("renamed");
    let spine = [
        JointRole::Spine,
        JointRole::Spine1,
        JointRole::Spine2,
        JointRole::Spine3,
    ];
    let split = |c: &ringside_core::Capture| {
        let (s, mut rest): (Vec<_>, Vec<_>) = c.roles.found().partition(|(r, _)| spine.contains(r));
        rest.sort();
        let mut s: Vec<usize> = s.into_iter().map(|(_, j)| j).collect();
        s.sort_unstable();
        (rest, s)
    };
    let mut compared = 0;
    for file in &files {
        let named = load_capture(file, &LoadOptions::default()).unwrap();
        let legs = named.roles.get(JointRole::LeftFoot).is_some();
        if !legs {
            println!("{}: no legs, skipped", file.display());
            continue;
        }
        let text = std::fs::read_to_string(file).unwrap();
        let mut next = 0;
        let renamed: Vec<String> = text
            .lines()
            .map(|line| {
                let t = line.trim_start();
                match ["ROOT ", "JOINT "].into_iter().find(|k| t.starts_with(k)) {
                    Some(k) => {
                        next += 1;
                        format!("{}{k}J{}", &line[..line.len() - t.len()], next - 1)
                    }
                    None => line.to_owned(),
                }
            })
            .collect();
        let path = dir.join(file.file_name().unwrap());
        std::fs::write(&path, renamed.join("\n") + "\n").unwrap();
        let anonymous = load_capture(&path, &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        println!(
            "{}: {} roles by {}",
            file.display(),
            anonymous.roles.found().count(),
            anonymous.roles.map_name
        );
        assert_eq!(split(&anonymous), split(&named), "{}", file.display());
        compared += 1;
    }
    assert!(compared >= 1);
    std::fs::remove_dir_all(&dir).ok();
}

/// Names checked against the hierarchy's shape: the sample with Left and Right swapped in
/// its names gets a warning for each of its 16 limb joints that the shape and the motion
/// put on the other side; the sample and every real capture get none.
#[test]
fn names_that_contradict_the_hierarchy_are_reported() {
    let (sample, dir, path) = swapped_sample("contradicted");
    let contradicted = |p: &std::path::Path| -> Vec<String> {
        load_capture(p, &LoadOptions::default())
            .unwrap()
            .report
            .warnings
            .into_iter()
            .filter(|w| w.contains("the hierarchy's shape and the motion put it"))
            .collect()
    };
    let found = contradicted(&path);
    println!("{found:#?}");
    // Collar, upper arm, forearm, hand and upper leg, lower leg, foot, toe, both sides.
    assert_eq!(found.len(), 16, "{found:#?}");
    assert!(
        found.iter().any(
            |w| w.contains("LeftHand by its name (left arm)") && w.contains("in the right arm")
        ),
        "{found:#?}"
    );
    let mut files = vec![sample];
    if let Some(dir) = mocap_dir("names_that_contradict") {
        files.extend(
            std::fs::read_dir(&dir)
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|e| e == "bvh" || e == "mvnx")),
        );
    }
    for file in &files {
        assert_eq!(
            contradicted(file),
            Vec::<String>::new(),
            "{}",
            file.display()
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The root's translation checked against the bones: on the sample and every real capture
/// that travels, the standing foot holds still at a root scale within 0.6-1.6 (0.999 on
/// the sample; 0.76-0.82 on the CMU walk and hop and the boxing take, where the lower foot
/// is not always the planted one), so no warning (it takes 0.5-2); the sample's root motion
/// shrunk 100 times (metres stored beside centimetre bones) needs about 100.
#[test]
fn the_roots_translation_is_checked_against_the_bones() {
    use ringside_core::io::normalize::root_translation_scale;
    let sample =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sample_data/sparring_2min.bvh");
    let mut files = vec![sample.clone()];
    if let Some(dir) = mocap_dir("the_roots_translation") {
        let mut real: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "bvh" || e == "mvnx"))
            .collect();
        real.sort();
        files.extend(real);
    }
    for file in &files {
        let c = load_capture(file, &LoadOptions::default()).unwrap();
        let s = root_translation_scale(&c.clip, &c.roles);
        println!("{}: {s:?}", file.display());
        if let Some(s) = s {
            assert!((0.6..=1.6).contains(&s), "{}: {s}", file.display());
        }
        assert!(
            !c.report
                .warnings
                .iter()
                .any(|w| w.contains("root's translation")),
            "{}: {:?}",
            file.display(),
            c.report.warnings
        );
    }
    let c = load_capture(&sample, &LoadOptions::default()).unwrap();
    let mut shrunk = c.clip.clone();
    for p in &mut shrunk.root_positions {
        *p *= 0.01;
    }
    let s = root_translation_scale(&shrunk, &c.roles).expect("the sample travels");
    println!("shrunk: {s}");
    assert!((80.0..=125.0).contains(&s), "{s}");
}

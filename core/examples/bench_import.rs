//! Import benchmark: our BVH reader next to `bvh_anim` on the real files (MB/s), and the
//! time to load, normalize and run FK over a synthetic 10-minute 60 Hz take.
//!
//! Run: `cargo run --release -p ringside_core --example bench_import`

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{EulerRot, Quat, Vec3};
use ringside_core::io::bvh_read::parse_bvh;
use ringside_core::io::bvh_write::bvh_string;
use ringside_core::io::capture::load_bvh_bytes;
use ringside_core::kinematics::fk;
use ringside_core::{Clip, LoadOptions};

/// Median seconds of `runs` calls of `f`.
fn median_s(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[runs / 2]
}

fn main() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/mocap");
    let files = [
        "boxing_warmup_100hz.bvh",
        "cmu_131_01_walk_start_stop_120hz.bvh",
        "cmu_131_03_hop_start_stop_120hz.bvh",
    ];
    println!(
        "{:<40} {:>8} {:>12} {:>12} {:>7}",
        "file", "MB", "ours MB/s", "bvh_anim", "ratio"
    );
    for name in files {
        let path = dir.join(name);
        let Ok(bytes) = std::fs::read(&path) else {
            println!("{name}: missing ({}), skipped", path.display());
            continue;
        };
        let mb = bytes.len() as f64 / 1e6;
        let ours = median_s(15, || {
            std::hint::black_box(parse_bvh(&bytes).expect("parse"));
        });
        // bvh_anim rejects the boxing file (header frame count one short); give it the same
        // bytes with the count corrected so both parse identical data.
        let fixed = fix_frame_count(&bytes);
        let theirs = median_s(15, || {
            std::hint::black_box(bvh_anim::from_bytes(&fixed).expect("bvh_anim"));
        });
        println!(
            "{name:<40} {mb:>8.2} {:>12.1} {:>12.1} {:>6.2}x",
            mb / ours,
            mb / theirs,
            theirs / ours
        );
    }

    // A synthetic 10-minute take on the Xsens skeleton: 36,000 frames, 23 joints.
    let skeleton_source = dir.join("xsens_upper_body_60hz.bvh");
    let skeleton = if let Ok(b) = std::fs::read(&skeleton_source) {
        parse_bvh(&b).expect("xsens").skeleton
    } else {
        println!(
            "{} missing; synthetic take skipped",
            skeleton_source.display()
        );
        return;
    };
    let frames = 36_000;
    let n = skeleton.len();
    let mut rotations = Vec::with_capacity(frames * n);
    let mut root_positions = Vec::with_capacity(frames);
    for f in 0..frames {
        let t = f as f32 / 60.0;
        for j in 0..n {
            let s = 1.0 + j as f32 * 0.1;
            rotations.push(Quat::from_euler(
                EulerRot::YXZ,
                (t * s).sin() * 0.5,
                (t * 1.3 * s).cos() * 0.3,
                0.2 * (t * s).sin(),
            ));
        }
        root_positions.push(Vec3::new(t.sin() * 50.0, 90.0, t.cos() * 50.0));
    }
    let clip = Clip {
        skeleton,
        frame_time_s: 1.0 / 60.0,
        rotations,
        root_positions,
    };
    let text = bvh_string(&clip);
    let mb = text.len() as f64 / 1e6;
    let path = Path::new("synthetic_10min.bvh");
    let load = median_s(5, || {
        std::hint::black_box(
            load_bvh_bytes(path, text.as_bytes(), &LoadOptions::default()).expect("load"),
        );
    });
    let capture = load_bvh_bytes(path, text.as_bytes(), &LoadOptions::default()).expect("load");
    let fk_s = median_s(5, || {
        std::hint::black_box(fk::world_positions(&capture.clip));
    });
    // The same frames declared as 100 Hz, to time resampling as well.
    let mut clip100 = clip.clone();
    clip100.frame_time_s = 0.01;
    let text100 = bvh_string(&clip100);
    let load100 = median_s(5, || {
        std::hint::black_box(
            load_bvh_bytes(path, text100.as_bytes(), &LoadOptions::default()).expect("load"),
        );
    });
    println!(
        "synthetic 10 min 60 Hz ({frames} frames x {n} joints, {mb:.1} MB): load+normalize {:.3} s, FK {:.3} s, total {:.3} s",
        load,
        fk_s,
        load + fk_s
    );
    println!(
        "same frames as a 100 Hz file ({:.1} MB, {frames} frames -> {} at 60 Hz): load+resample {:.3} s",
        text100.len() as f64 / 1e6,
        (frames - 1) * 60 / 100 + 1,
        load100
    );
}

/// Rewrites `Frames:` to the number of motion rows actually present.
fn fix_frame_count(bytes: &[u8]) -> Vec<u8> {
    let text = String::from_utf8_lossy(bytes);
    let Some(motion) = text.find("MOTION") else {
        return bytes.to_vec();
    };
    let after = &text[motion..];
    let rows = after
        .lines()
        .skip(3)
        .filter(|l| !l.trim().is_empty())
        .count();
    let mut out = String::with_capacity(text.len());
    out.push_str(&text[..motion]);
    let mut lines = after.lines();
    for line in lines.by_ref().take(3) {
        if line.trim_start().starts_with("Frames:") {
            out.push_str("Frames: ");
            out.push_str(&rows.to_string());
            out.push('\n');
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    for line in lines {
        out.push_str(line);
        out.push('\n');
    }
    out.into_bytes()
}

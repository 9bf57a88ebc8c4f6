//! Driven motion out as BVH on the take's skeleton, for the Drive tab's Record and
//! `ringside evaluate --record`: joint rotations solved from the driven poses, the file
//! checked and written atomically.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use glam::Vec3;
use ringside_core::Skeleton;

/// Writes `poses` (world joint positions per frame, metres) as BVH on `skeleton`; returns
/// the frames written and the largest distance, metres, between a joint of the written
/// rotations' FK and its driven position.
pub fn write_driven_bvh(
    path: &Path,
    skeleton: &Skeleton,
    frame_time_s: f64,
    poses: &[Vec<Vec3>],
) -> anyhow::Result<(usize, f32)> {
    let (clip, worst_m) = ringside_core::kinematics::from_positions::clip_from_positions(
        skeleton,
        frame_time_s,
        poses,
    );
    ringside_core::io::bvh_write::check_writable(&clip)
        .with_context(|| format!("{}: the driven motion cannot be written", path.display()))?;
    ringside_core::io::atomic::write_atomic(
        path,
        ringside_core::io::bvh_write::bvh_string(&clip).as_bytes(),
    )
    .with_context(|| format!("writing {}", path.display()))?;
    Ok((clip.frame_count(), worst_m))
}

/// The first free `STEM.drive-NNN.bvh` beside `take` (`take.bvh` -> `take.drive-001.bvh`),
/// so a recording never replaces a file.
#[must_use]
pub fn next_recording_path(take: &Path) -> PathBuf {
    let stem = take
        .file_stem()
        .map_or_else(|| "take".to_owned(), |s| s.to_string_lossy().into_owned());
    let dir = take.parent().unwrap_or_else(|| Path::new("."));
    (1..100_000)
        .map(|i| dir.join(format!("{stem}.drive-{i:03}.bvh")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| dir.join(format!("{stem}.drive.bvh")))
}

#[cfg(test)]
mod tests {
    use super::next_recording_path;

    #[test]
    fn recordings_are_numbered_and_never_replace_a_file() {
        let dir = std::env::temp_dir().join(format!("ringside-rec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let take = dir.join("take.bvh");
        let first = next_recording_path(&take);
        assert_eq!(first, dir.join("take.drive-001.bvh"));
        std::fs::write(&first, "x").expect("write");
        assert_eq!(next_recording_path(&take), dir.join("take.drive-002.bvh"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

//! Outputs never replace inputs: every file a command writes is compared with every file it
//! read, as the same file on disk (device and inode where the platform has them, else the
//! canonical path), not as path strings, so `./take.bvh`, `../dir/take.bvh` and a symlink are
//! caught; and the output's folder is checked writable before long work starts.

use std::path::{Path, PathBuf};

/// True when `a` and `b` name the same existing file.
#[must_use]
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt as _;
        ma.dev() == mb.dev() && ma.ino() == mb.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (ma, mb);
        matches!(
            (a.canonicalize(), b.canonicalize()),
            (Ok(x), Ok(y)) if x == y
        )
    }
}

/// Refuses when `out` (described as `what`, e.g. `--out`) is one of `inputs` (each with what
/// it is, e.g. "the source capture").
pub fn refuse_overwrite(out: &Path, what: &str, inputs: &[(&str, PathBuf)]) -> anyhow::Result<()> {
    for (role, input) in inputs {
        if same_file(out, input) {
            anyhow::bail!(
                "{what} {} is {role} ({}); a command never replaces what it read: choose another file",
                out.display(),
                input.display()
            );
        }
    }
    Ok(())
}

/// Checks that a file can be created beside `out` (its folder exists or can be made, and
/// takes a new file), so a long run does not find out only at its end.
pub fn check_writable(out: &Path) -> anyhow::Result<()> {
    let dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir)
        .map_err(|e| anyhow::anyhow!("{}: cannot create the folder: {e}", dir.display()))?;
    let probe = dir.join(format!(".ringside-write-check-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .map_err(|e| anyhow::anyhow!("{}: cannot write there: {e}", out.display()))?;
    std::fs::remove_file(&probe).ok();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{check_writable, refuse_overwrite};

    #[test]
    fn the_same_file_under_another_name_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        let input = dir.join("take.bvh");
        std::fs::write(&input, b"HIERARCHY").unwrap();
        let inputs = [("the source capture", input.clone())];
        // Another spelling of the same path.
        let spelled = dir.join("sub").join("..").join("take.bvh");
        let e = refuse_overwrite(&spelled, "--out", &inputs).unwrap_err();
        assert!(e.to_string().contains("is the source capture"), "{e}");
        // A symlink to it.
        #[cfg(unix)]
        {
            let link = dir.join("link.bvh");
            std::os::unix::fs::symlink(&input, &link).unwrap();
            assert!(refuse_overwrite(&link, "--out", &inputs).is_err());
        }
        // A new file, or another existing one, passes.
        assert!(refuse_overwrite(&dir.join("new.bvh"), "--out", &inputs).is_ok());
        let other = dir.join("other.bvh");
        std::fs::write(&other, b"x").unwrap();
        assert!(refuse_overwrite(&other, "--out", &inputs).is_ok());
        // Writable checks make the folder; a file in the way of a folder is refused.
        assert!(check_writable(&dir.join("made").join("m.safetensors")).is_ok());
        assert!(check_writable(&other.join("m.safetensors")).is_err());
    }
}

//! The check every reader makes before it opens a file: a regular file, not a pipe, a
//! device or a folder; and the read of a small text file (settings, a role map, a target
//! set) behind it.

use std::path::Path;

/// Refuses to read what is not a regular file: a named pipe would block the reader forever,
/// a device would stream without end, a folder cannot be read.
pub fn regular_file(path: &Path) -> std::io::Result<()> {
    regular_metadata(path).map(|_| ())
}

/// The most a small text file may hold (64 MB): a larger one is refused before it is read.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;

/// Reads a small text file (settings, a role map, a target set): what is not a regular
/// file, or holds more than [`MAX_TEXT_BYTES`], is refused before anything is read.
pub fn read_small_text(path: &Path) -> std::io::Result<String> {
    let len = regular_metadata(path)?.len();
    if len > MAX_TEXT_BYTES {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("{len} bytes, more than a settings file holds (64 MB)"),
        ));
    }
    std::fs::read_to_string(path)
}

/// The metadata of `path` when it is a regular file (see [`regular_file`]).
fn regular_metadata(path: &Path) -> std::io::Result<std::fs::Metadata> {
    let meta = std::fs::metadata(path)?;
    if meta.is_file() {
        Ok(meta)
    } else {
        let kind = if meta.is_dir() {
            "a folder"
        } else {
            "a named pipe, socket or device"
        };
        Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("not a regular file ({kind})"),
        ))
    }
}

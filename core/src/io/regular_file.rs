//! The check every reader makes before it opens a file: a regular file, not a pipe, a
//! device or a folder.

use std::path::Path;

/// Refuses to read what is not a regular file: a named pipe would block the reader forever,
/// a device would stream without end, a folder cannot be read.
pub fn regular_file(path: &Path) -> std::io::Result<()> {
    let meta = std::fs::metadata(path)?;
    if meta.is_file() {
        Ok(())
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

//! The take file: everything a user did to one capture (trim, cleanup, contact and
//! annotation parameters, labels), stored beside it as versioned JSON. The capture itself is
//! never modified; a fingerprint ties the take file to it.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::annotate::{AnnotationParams, Label};
use crate::cleanup::CleanupParams;
use crate::io::atomic::write_atomic;

/// Schema version this build writes and reads. Version 2 stores label frames as frames of
/// the source capture; version 1 stored frames of the working clip (which starts at the
/// trim's start when cleanup is on) and is read by shifting them by that start.
pub const TAKE_SCHEMA_VERSION: u32 = 2;

/// What identifies a capture file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fingerprint {
    /// File name (no directory).
    pub file_name: String,
    /// Size in bytes.
    pub size_bytes: u64,
    /// Frames after import (60 Hz).
    pub frames: usize,
    /// FNV-1a 64 of the bytes, hex (a change detector, not a security hash).
    pub hash: String,
}

impl Fingerprint {
    /// Fingerprint of a capture's bytes.
    #[must_use]
    pub fn of(path: &Path, bytes: &[u8], frames: usize) -> Self {
        Self {
            file_name: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            size_bytes: bytes.len() as u64,
            frames,
            hash: format!("{:016x}", fnv1a64(bytes)),
        }
    }

    /// A sentence naming what differs from `other`, or `None` when they match.
    #[must_use]
    pub fn mismatch(&self, other: &Fingerprint) -> Option<String> {
        let mut diffs = Vec::new();
        if self.size_bytes != other.size_bytes {
            diffs.push(format!(
                "size {} bytes, take file expects {}",
                other.size_bytes, self.size_bytes
            ));
        }
        if self.frames != other.frames {
            diffs.push(format!(
                "{} frames, take file expects {}",
                other.frames, self.frames
            ));
        }
        if self.hash != other.hash {
            diffs.push(format!(
                "content hash {}, take file expects {}",
                other.hash, self.hash
            ));
        }
        (!diffs.is_empty()).then(|| {
            format!(
                "the capture changed since its take file was saved ({}); labels were kept, check them",
                diffs.join("; ")
            )
        })
    }
}

/// FNV-1a, 64 bit.
#[must_use]
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Everything done to a take.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TakeFile {
    /// Schema version ([`TAKE_SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// The capture this belongs to.
    pub capture: Fingerprint,
    /// Cleanup (including contacts and trim).
    pub cleanup: CleanupParams,
    /// Whether cleanup is applied.
    #[serde(default = "default_true")]
    pub cleanup_enabled: bool,
    /// Annotation thresholds.
    pub annotation: AnnotationParams,
    /// Labels, auto and manual.
    pub labels: Vec<Label>,
    /// The joint-role map given for this capture once (`--roles`), used by every later
    /// command on it; absent when the built-in tables or the joint names found the roles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub role_map: Option<crate::RoleMap>,
    /// How many edits the workstation has made to the take: a recovery file is offered back
    /// only when it holds a later revision than the take file (file times cannot tell: two
    /// writes within the clock's tick, a few milliseconds, get the same time).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub revision: u64,
}

#[expect(
    clippy::trivially_copy_pass_by_ref,
    reason = "serde's skip_serializing_if passes a reference"
)]
fn is_zero(n: &u64) -> bool {
    *n == 0
}

fn default_true() -> bool {
    true
}

/// Labels split by the working clip's window: those inside it in the clip's frames, and
/// those outside it (kept, in source frames, shown as hidden).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WorkingLabels {
    /// Labels wholly inside the window, in working-clip frames.
    pub shown: Vec<Label>,
    /// Labels outside it (or across its edges), in source-capture frames.
    pub hidden: Vec<Label>,
}

impl TakeFile {
    /// The source frame of the working clip's frame 0: the trim's start when cleanup is on
    /// and trims, else 0.
    #[must_use]
    pub fn label_offset(&self) -> usize {
        match (self.cleanup_enabled, self.cleanup.trim) {
            (true, Some(t)) => t.start,
            _ => 0,
        }
    }

    /// The labels (source frames) as the working clip of `frames` frames sees them.
    #[must_use]
    pub fn working_labels(&self, frames: usize) -> WorkingLabels {
        split_labels(&self.labels, self.label_offset(), frames)
    }

    /// Stores labels given in working-clip frames, keeping `hidden` (source frames).
    pub fn set_working_labels(&mut self, shown: &[Label], hidden: &[Label]) {
        self.labels = join_labels(shown, hidden, self.label_offset());
    }

    /// Checks every field later steps rely on that the file alone can answer for: the
    /// annotation thresholds, the cleanup settings (the trim's end is checked against the
    /// capture when it is opened) and each label's own fields.
    pub fn validate(&self) -> Result<(), (String, crate::ParamError)> {
        self.annotation
            .validate()
            .map_err(|e| ("annotation".to_owned(), e))?;
        self.cleanup
            .validate(usize::MAX)
            .map_err(|e| ("cleanup".to_owned(), e))?;
        for (i, l) in self.labels.iter().enumerate() {
            l.validate().map_err(|e| (format!("labels[{i}]"), e))?;
        }
        Ok(())
    }

    /// A fresh take file for a capture.
    #[must_use]
    pub fn new(capture: Fingerprint) -> Self {
        Self {
            schema_version: TAKE_SCHEMA_VERSION,
            capture,
            cleanup: CleanupParams::default(),
            cleanup_enabled: true,
            annotation: AnnotationParams::default(),
            labels: Vec::new(),
            role_map: None,
            revision: 0,
        }
    }
}

/// Why a take file could not be read or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TakeError {
    /// Reading or writing failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The take file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not valid take-file JSON, or a field of the wrong type or range.
    #[error("{}: {source}", path.display())]
    Json {
        /// The take file.
        path: PathBuf,
        /// The key, its line and column, and what is wrong.
        source: crate::io::json::JsonError,
    },
    /// A field outside what the steps that read it accept.
    #[error("{}: `{field}`: {source}", path.display())]
    Field {
        /// The take file.
        path: PathBuf,
        /// The field (`labels[3]`, `annotation`, `cleanup`).
        field: String,
        /// What is wrong.
        source: crate::ParamError,
    },
    /// Written by a newer Ringside.
    #[error("{}: written by a newer Ringside (schema version {found}, this build reads up to {supported}); it was not loaded and is left untouched", path.display())]
    NewerSchema {
        /// The take file.
        path: PathBuf,
        /// Its version.
        found: u64,
        /// Ours.
        supported: u32,
    },
}

/// Splits labels in source frames by the window `offset..offset + frames`.
#[must_use]
pub fn split_labels(source: &[Label], offset: usize, frames: usize) -> WorkingLabels {
    let mut out = WorkingLabels::default();
    for l in source {
        if l.start >= offset && l.end < offset.saturating_add(frames) {
            out.shown.push(Label {
                start: l.start - offset,
                apex: l.apex - offset,
                end: l.end - offset,
                ..l.clone()
            });
        } else {
            out.hidden.push(l.clone());
        }
    }
    out
}

/// Labels in source frames from the shown ones (working frames, window starting at
/// `offset`) and the hidden ones (source frames), ordered by start.
#[must_use]
pub fn join_labels(shown: &[Label], hidden: &[Label], offset: usize) -> Vec<Label> {
    let mut all: Vec<Label> = shown
        .iter()
        .map(|l| Label {
            start: l.start + offset,
            apex: l.apex + offset,
            end: l.end + offset,
            ..l.clone()
        })
        .chain(hidden.iter().cloned())
        .collect();
    all.sort_by_key(|l| (l.start, l.id));
    all
}

/// Where the take file of a capture lives: `take.bvh` -> `take.bvh.ringside.json`.
#[must_use]
pub fn take_path(capture: &Path) -> PathBuf {
    let mut name = capture
        .file_name()
        .map(std::ffi::OsStr::to_os_string)
        .unwrap_or_default();
    name.push(".ringside.json");
    capture.with_file_name(name)
}

/// Reads a take file; a newer schema is refused without touching the file.
pub fn load_take(path: &Path) -> Result<TakeFile, TakeError> {
    let text = crate::io::regular_file::regular_file(path)
        .and_then(|()| std::fs::read_to_string(path))
        .map_err(|source| TakeError::Io {
            path: path.to_owned(),
            source,
        })?;
    let json_err = |source| TakeError::Json {
        path: path.to_owned(),
        source,
    };
    let value: serde_json::Value = crate::io::json::from_str(&text).map_err(json_err)?;
    let version = value
        .get("schema_version")
        .and_then(serde_json::Value::as_u64)
        .unwrap_or(0);
    if version > u64::from(TAKE_SCHEMA_VERSION) {
        return Err(TakeError::NewerSchema {
            path: path.to_owned(),
            found: version,
            supported: TAKE_SCHEMA_VERSION,
        });
    }
    let mut take: TakeFile = crate::io::json::from_str(&text).map_err(json_err)?;
    if take.schema_version < 2 {
        // Version 1 counted label frames from the working clip's first frame.
        let offset = take.label_offset();
        for l in &mut take.labels {
            l.start = l.start.saturating_add(offset);
            l.apex = l.apex.saturating_add(offset);
            l.end = l.end.saturating_add(offset);
        }
        take.schema_version = TAKE_SCHEMA_VERSION;
    }
    checked(&take, path)?;
    Ok(take)
}

/// [`TakeFile::validate`] with the error naming the file at `path`.
fn checked(take: &TakeFile, path: &Path) -> Result<(), TakeError> {
    take.validate().map_err(|(field, source)| TakeError::Field {
        path: path.to_owned(),
        field,
        source,
    })
}

/// Writes a take file atomically (temp file, fsync, rename).
pub fn save_take(path: &Path, take: &TakeFile) -> Result<(), TakeError> {
    // Nothing the reader would refuse is written.
    checked(take, path)?;
    let bytes = serde_json::to_vec_pretty(take).map_err(|e| TakeError::Io {
        path: path.to_owned(),
        source: std::io::Error::other(e),
    })?;
    write_atomic(path, &bytes).map_err(|source| TakeError::Io {
        path: path.to_owned(),
        source,
    })
}

/// A capture opened together with its take file.
#[derive(Clone, Debug)]
pub struct OpenedTake {
    /// The normalized capture.
    pub capture: crate::Capture,
    /// Its fingerprint now.
    pub fingerprint: Fingerprint,
    /// The take file (a fresh one when there was none).
    pub take: TakeFile,
    /// Whether a take file existed.
    pub existed: bool,
    /// Things the user should know (import warnings, a changed capture).
    pub notices: Vec<String>,
}

/// Why a take could not be opened.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OpenError {
    /// The capture did not load.
    #[error(transparent)]
    Capture(#[from] crate::LoadError),
    /// The take file did not load.
    #[error(transparent)]
    Take(#[from] TakeError),
}

/// Loads a capture and its take file (if any); a capture that changed since the take file
/// was saved is reported in `notices`, and its labels are kept. The role map in `options`
/// (a `--roles` given now) is used and stored in the take; without one, the take file's
/// stored map is used.
pub fn open_take(path: &Path, options: &crate::LoadOptions) -> Result<OpenedTake, OpenError> {
    let bytes = crate::io::regular_file::regular_file(path)
        .and_then(|()| std::fs::read(path))
        .map_err(|source| crate::LoadError::Io {
            path: path.to_owned(),
            source,
        })?;
    let file = take_path(path);
    let existed = file.exists();
    let stored = if existed {
        Some(load_take(&file)?)
    } else {
        None
    };
    let mut options = options.clone();
    if options.role_map.is_none() {
        options.role_map = stored.as_ref().and_then(|t| t.role_map.clone());
    }
    let capture = crate::io::capture::load_bvh_or_mvnx(path, &bytes, &options)?;
    let fingerprint = Fingerprint::of(path, &bytes, capture.clip.frame_count());
    let mut notices = capture.report.warnings.clone();
    let mut take = if let Some(take) = stored {
        if let Some(m) = take.capture.mismatch(&fingerprint) {
            notices.push(m);
        }
        take
    } else {
        TakeFile::new(fingerprint.clone())
    };
    take.role_map = options.role_map;
    Ok(OpenedTake {
        capture,
        fingerprint,
        take,
        existed,
        notices,
    })
}

/// The clip a take works on (cleaned when its cleanup is on, else the source) and that
/// clip's foot contacts.
pub fn working_clip(
    capture: &crate::Capture,
    take: &TakeFile,
) -> Result<(crate::Clip, crate::cleanup::contacts::ContactTrack), crate::ParamError> {
    if take.cleanup_enabled {
        let r = crate::cleanup::clean(&capture.clip, &capture.roles, &take.cleanup)?;
        Ok((r.clip, r.contacts))
    } else {
        let contacts = crate::cleanup::contacts::detect_contacts(
            &capture.clip,
            &capture.roles,
            &take.cleanup.contacts,
        )?;
        Ok((capture.clip.clone(), contacts))
    }
}

//! Error types of capture loading: each says which file, which line and what was expected.

use std::path::PathBuf;

use crate::rig::roles::JointRole;

/// A problem in a BVH file; every variant carries the 1-based line number.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BvhError {
    /// The file ended where more was required.
    #[error("line {line}: the file ends here, expected {expected}")]
    UnexpectedEof {
        /// Last line read.
        line: usize,
        /// What should have come next.
        expected: &'static str,
    },
    /// Something other than what the grammar allows.
    #[error("line {line}: expected {expected}, found `{found}`")]
    Expected {
        /// Line of the offending text.
        line: usize,
        /// What the grammar allows here.
        expected: &'static str,
        /// The text found (shortened).
        found: String,
    },
    /// A header number that does not parse.
    #[error("line {line}: `{token}` is not a valid {what}")]
    BadNumber {
        /// Line of the number.
        line: usize,
        /// Which number (`OFFSET value`, `frame count`, ...).
        what: &'static str,
        /// The token (shortened).
        token: String,
    },
    /// The header's frame time is zero or negative.
    #[error("line {line}: frame time must be positive, found {value}")]
    BadFrameTime {
        /// Line of `Frame Time:`.
        line: usize,
        /// The value found.
        value: f64,
    },
    /// `CHANNELS n` lists a different number of channel names.
    #[error(
        "line {line}: joint `{joint}` declares CHANNELS {declared} but lists {listed} channel names"
    )]
    ChannelCount {
        /// Line of `CHANNELS`.
        line: usize,
        /// Joint name.
        joint: String,
        /// The number after `CHANNELS`.
        declared: usize,
        /// How many names follow it.
        listed: usize,
    },
    /// A channel name that is not one of the six BVH channels.
    #[error(
        "line {line}: joint `{joint}` has unknown channel `{channel}` (expected Xposition..Zrotation)"
    )]
    UnknownChannel {
        /// Line of `CHANNELS`.
        line: usize,
        /// Joint name.
        joint: String,
        /// The unknown name.
        channel: String,
    },
    /// A channel listed twice for one joint (its motion values would be ambiguous).
    #[error("line {line}: joint `{joint}` lists channel {channel} twice")]
    DuplicateChannel {
        /// Line of `CHANNELS`.
        line: usize,
        /// Joint name.
        joint: String,
        /// The repeated channel.
        channel: &'static str,
    },
    /// A joint or End Site closed without an OFFSET.
    #[error("line {line}: `{joint}` has no OFFSET")]
    MissingOffset {
        /// Line of the closing brace.
        line: usize,
        /// Joint (or End Site) name.
        joint: String,
    },
    /// Text that is not UTF-8 where names are expected.
    #[error("line {line}: the text is not valid UTF-8")]
    NotUtf8 {
        /// Line of the bytes.
        line: usize,
    },
    /// A construct Ringside does not read.
    #[error("line {line}: {what} is not supported")]
    Unsupported {
        /// Line of the construct.
        line: usize,
        /// What it is.
        what: String,
    },
    /// The skeleton has no channels at all.
    #[error("line {line}: the skeleton declares no channels, so there is no motion to read")]
    NoChannels {
        /// Line of `Frame Time:`.
        line: usize,
    },
    /// A motion value that does not parse.
    #[error("line {line}: value {index} of frame {frame} is not a number: `{token}`")]
    BadValue {
        /// Line of the row.
        line: usize,
        /// 0-based frame.
        frame: usize,
        /// 0-based value within the row.
        index: usize,
        /// The token (shortened).
        token: String,
    },
    /// A motion value that is NaN or infinite.
    #[error("line {line}: value {index} of frame {frame} is not finite: `{token}`")]
    NonFinite {
        /// Line of the row.
        line: usize,
        /// 0-based frame.
        frame: usize,
        /// 0-based value within the row.
        index: usize,
        /// The token.
        token: String,
    },
    /// A motion row with the wrong number of values (not the last line).
    #[error("line {line}: frame {frame} has {found} values, expected {expected} (one per channel)")]
    RowLength {
        /// Line of the row.
        line: usize,
        /// 0-based frame.
        frame: usize,
        /// Channels in the hierarchy.
        expected: usize,
        /// Values on the line.
        found: usize,
    },
    /// No complete frame of motion.
    #[error("line {line}: no complete frame of motion data (header says {declared})")]
    NoFrames {
        /// Last line.
        line: usize,
        /// `Frames:` of the header.
        declared: usize,
    },
}

/// A problem in an MVNX file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MvnxError {
    /// The XML itself is malformed.
    #[error("byte {position}: XML error: {message}")]
    Xml {
        /// Byte offset where the parser stopped.
        position: u64,
        /// quick-xml's message.
        message: String,
    },
    /// A required element or attribute is missing.
    #[error("{what} is missing")]
    Missing {
        /// What is missing (`<subject frameRate>`, `<segments>`, ...).
        what: String,
    },
    /// A value that does not parse or has the wrong size.
    #[error("frame {frame}: `<{element}>` {message}")]
    BadFrame {
        /// `index` attribute of the frame (or its position).
        frame: usize,
        /// Element name.
        element: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A structural problem outside frames.
    #[error("{0}")]
    Invalid(String),
    /// Nesting deeper than any real MVNX file.
    #[error("byte {position}: XML nesting deeper than {limit} levels")]
    TooDeep {
        /// Byte offset.
        position: u64,
        /// The limit.
        limit: usize,
    },
}

/// Why a capture could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A BVH syntax or content error.
    #[error("{}: {source}", path.display())]
    Bvh {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line.
        source: BvhError,
    },
    /// An MVNX error.
    #[error("{}: {source}", path.display())]
    Mvnx {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: MvnxError,
    },
    /// A glTF error.
    #[error("{}: {source}", path.display())]
    Gltf {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the part of the file.
        source: crate::io::gltf_read::GltfError,
    },
    /// An FBX error.
    #[error("{}: {source}", path.display())]
    Fbx {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the part of the file.
        source: crate::io::fbx_read::FbxError,
    },
    /// The file extension is not one Ringside reads.
    #[error("{}: unknown capture format (expected .bvh, .mvnx, .glb, .gltf or .fbx)", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
    /// The skeleton lacks roles every algorithm needs.
    #[error("{}: the skeleton has no joint for {} (best name map: {map}; joints: {joints})",
        path.display(),
        missing.iter().map(ToString::to_string).collect::<Vec<_>>().join(", "))]
    MissingRoles {
        /// The file.
        path: PathBuf,
        /// The required roles not found.
        missing: Vec<JointRole>,
        /// The name map that matched best.
        map: String,
        /// The skeleton's joint names (shortened).
        joints: String,
    },
    /// The role map file is unreadable.
    #[error("{}: {message}", path.display())]
    RoleMap {
        /// The map file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The frame rate is outside what any capture system records, so resampling it would
    /// make absurdly few or many frames.
    #[error(
        "{}: a frame time of {} s ({} frames per second) is outside {min_fps}-{max_fps} Hz; check the file's frame time",
        path.display(),
        readable(*frame_time_s),
        readable(1.0 / frame_time_s)
    )]
    FrameRate {
        /// The file.
        path: PathBuf,
        /// The frame time read, seconds.
        frame_time_s: f64,
        /// The lowest rate taken, Hz.
        min_fps: f64,
        /// The highest rate taken, Hz.
        max_fps: f64,
    },
    /// Options that make no sense (a unit scale of zero, a negative target rate).
    #[error("{0}")]
    BadOptions(String),
}

/// A number as a reader takes it in: plain where it is of everyday size, scientific where it
/// is huge or tiny (`1e308`, not 309 digits).
fn readable(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        let text = format!("{v:.4e}");
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        format!(
            "{}e{exponent}",
            mantissa.trim_end_matches('0').trim_end_matches('.')
        )
    } else {
        format!("{}", (v * 1e4).round() / 1e4)
    }
}

//! Training sets: rows of the thesis' features cut from labelled takes, optionally mirrored,
//! split by contiguous blocks, normalized, and stored as a folder of little-endian f32 `.npy`
//! files with a JSON header that a Python user can read as they are.

mod build;
mod files;

pub use build::{
    DatasetBuilder, InMemory, Moments, RowSink, Split, build_dataset, dataset_from_takes,
};
pub use files::{
    DatasetFiles, FILES, file_shapes, load_dataset, load_header, open_matrix, save_dataset,
};

use std::io;
use std::path::PathBuf;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::annotate::{Label, punch_signals};
use crate::cleanup::contacts::{ContactTrack, EFFECTORS};
use crate::features::{Column, EffectorJoints, FeatureError, FeatureLayout, FrameSource};
pub use crate::io::npy::NpyError;
use crate::io::take::Fingerprint;
use crate::kinematics::fk::world_positions;
use crate::kinematics::local_frame::{LocalFrame, local_frames};
use crate::rig::clip::Clip;
use crate::rig::name_roles::mirror_partners;
use crate::rig::roles::{JointRole, RoleTable};
use crate::rig::side::Side;

/// Why rows, a dataset folder or a `.npy` file could not be made or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// The take has no punch labels.
    #[error("{take}: the take has no punch labels; annotate it first (`ringside annotate`)")]
    NoPunchLabels {
        /// Take name.
        take: String,
    },
    /// The take is shorter than the rows reach.
    #[error("{take}: too short for w={window_frames} (needs more than {needed} frames)")]
    TooShort {
        /// Take name.
        take: String,
        /// The window `w`.
        window_frames: usize,
        /// Frames the window needs.
        needed: usize,
    },
    /// A setting is outside its range.
    #[error("{field} must be in {allowed}, got {value}")]
    Param {
        /// Field name.
        field: &'static str,
        /// The value given.
        value: String,
        /// The allowed range.
        allowed: &'static str,
    },
    /// The feature layout is not valid.
    #[error(transparent)]
    Layout(#[from] FeatureError),
    /// A dataset header's field does not hold together with the rest.
    #[error("{}: {field}: {message}", path.display())]
    HeaderField {
        /// The header file.
        path: PathBuf,
        /// The field (`x_norm[3]`, `layout`, ...).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A gating group that no column has.
    #[error("unknown gating group `{group}` (known: {known})")]
    UnknownGatingGroup {
        /// The group asked for.
        group: String,
        /// The groups there are, comma-separated.
        known: String,
    },
    /// No take was given.
    #[error("a dataset needs at least one take")]
    NoTakes,
    /// A take's skeleton differs from the first take's.
    #[error(
        "{take}: its skeleton ({joints} joints) differs from the first take's ({first_joints} joints) at joint {joint} (`{name}` against `{first_name}`); one dataset needs one skeleton"
    )]
    SkeletonMismatch {
        /// Take name.
        take: String,
        /// Its joints.
        joints: usize,
        /// The first take's joints.
        first_joints: usize,
        /// The first joint that differs.
        joint: usize,
        /// Its name in this take (empty past its end).
        name: String,
        /// Its name in the first take (empty past its end).
        first_name: String,
    },
    /// Mirroring was asked without mirror pairs.
    #[error("mirroring needs the skeleton's mirror pairs")]
    NoMirrorPairs,
    /// A matrix file holds a NaN or infinite value.
    #[error("{}: row {row}, column {column} is {value}; a dataset holds finite numbers only (rebuild it with `ringside dataset`)", path.display())]
    NonFiniteCell {
        /// The matrix file.
        path: PathBuf,
        /// Row of the first such value.
        row: usize,
        /// Its column.
        column: usize,
        /// The value.
        value: f32,
    },
    /// A row has a NaN or infinite value.
    #[error("{take}: frame {frame} gives a non-finite value (column {column})")]
    NonFinite {
        /// Take name.
        take: String,
        /// Frame.
        frame: usize,
        /// Column index.
        column: usize,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        #[source]
        source: io::Error,
    },
    /// The header is not valid JSON of a dataset header.
    #[error("{}: {source}", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// The key, its line and column, and what is wrong.
        #[source]
        source: crate::io::json::JsonError,
    },
    /// The dataset is newer than this build reads.
    #[error("{}: dataset version {found} is newer than this build reads ({DATASET_VERSION})", path.display())]
    Version {
        /// The folder.
        path: PathBuf,
        /// Its version.
        found: u32,
    },
    /// A `.npy` file is not what the reader takes.
    #[error("{}: {source}", path.display())]
    Npy {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: NpyError,
    },
    /// A matrix has another shape than the header says.
    #[error("{}: shape ({}, {}) but the header says ({}, {})", path.display(), found.0, found.1, expected.0, expected.1)]
    Shape {
        /// The file.
        path: PathBuf,
        /// Rows and columns found.
        found: (usize, usize),
        /// Rows and columns the header gives.
        expected: (usize, usize),
    },
}

/// What happens at a take's ends, where a window would leave the take.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeMode {
    /// Frames whose window leaves the take give no row.
    Skip,
    /// Time is mirrored at the ends (frame -3 reads frame 3).
    Mirror,
}

/// Dataset settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DatasetParams {
    /// Trajectory half-width `w`, frames (14).
    pub window_frames: usize,
    /// Sample step `fs`, frames (3).
    pub step_frames: usize,
    /// Add the left/right mirrored copy of every take (false).
    pub mirror: bool,
    /// Take ends (skip).
    pub edges: EdgeMode,
    /// Fraction of each take kept for validation, as its last contiguous block (0.1).
    pub validation_fraction: f64,
    /// Smallest standard deviation used for normalization (1e-3).
    pub std_floor: f32,
    /// Per-group weights applied after normalization (`{"joint.vel": 0.5}`).
    pub group_weights: std::collections::BTreeMap<String, f32>,
    /// Gating column groups (the design's by default).
    pub gating_groups: Option<Vec<String>>,
}

impl Default for DatasetParams {
    fn default() -> Self {
        Self {
            window_frames: 14,
            step_frames: 3,
            mirror: false,
            edges: EdgeMode::Skip,
            validation_fraction: 0.1,
            std_floor: 1e-3,
            group_weights: std::collections::BTreeMap::new(),
            gating_groups: None,
        }
    }
}

/// A labelled take as the pipeline hands it on: the clip as cleaned, its roles, contacts and
/// labels, borrowed.
#[derive(Clone, Copy, Debug)]
pub struct LabelledClip<'a> {
    /// Name for messages and the header (the capture's path).
    pub name: &'a str,
    /// The clip (cleaned when cleanup is on).
    pub clip: &'a Clip,
    /// Its roles.
    pub roles: &'a RoleTable,
    /// Its foot contacts.
    pub contacts: &'a ContactTrack,
    /// Its labels.
    pub labels: &'a [Label],
    /// The capture's fingerprint, recorded in the header.
    pub fingerprint: Option<&'a Fingerprint>,
}

impl LabelledClip<'_> {
    /// Its recorded tracks for rows.
    pub fn recorded(&self, edges: EdgeMode) -> Result<RecordedTake, DatasetError> {
        RecordedTake::new(
            self.name,
            self.clip,
            self.roles,
            self.contacts,
            self.labels,
            edges,
        )
    }
}

/// A labelled take ready for rows: world tracks per frame, mirrored or not.
#[derive(Clone, Debug)]
pub struct RecordedTake {
    /// Name for messages and the header.
    pub name: String,
    frame_time_s: f64,
    frames: Vec<LocalFrame>,
    /// Feature joint positions, frame-major.
    positions: Vec<Vec3>,
    joints: usize,
    /// Punch label and world target per hand per frame.
    punches: [Vec<(f32, Vec3)>; 2],
    contacts: [Vec<bool>; 4],
    /// Height of each foot effector standing on the floor (the contacts' resting heights).
    rest_height_m: Option<[f32; 4]>,
    edges: EdgeMode,
}

impl RecordedTake {
    /// Records a take: its clip, roles, contacts and labels.
    pub fn new(
        name: &str,
        clip: &Clip,
        roles: &RoleTable,
        contacts: &ContactTrack,
        labels: &[Label],
        edges: EdgeMode,
    ) -> Result<Self, DatasetError> {
        if !labels.iter().any(|l| l.track.is_punch()) {
            return Err(DatasetError::NoPunchLabels {
                take: name.to_owned(),
            });
        }
        let n = clip.frame_count();
        let frames = local_frames(clip, roles, 0);
        let signals = punch_signals(labels, n);
        // World targets of punches per frame.
        let mut punches = [Vec::with_capacity(n), Vec::with_capacity(n)];
        for side in Side::BOTH {
            let s = &signals[side.index()];
            for f in 0..n {
                let target = labels
                    .iter()
                    .filter(|l| l.track == crate::annotate::Track::punch(side) && l.contains(f))
                    .find_map(|l| l.target_world)
                    .map_or(Vec3::ZERO, Vec3::from);
                punches[side.index()].push((s.label[f], target));
            }
        }
        let rest_height_m = <[f32; 4]>::try_from(contacts.rest_height_m.as_slice()).ok();
        let contacts = [0, 1, 2, 3].map(|e| contacts.planted[e].clone());
        Ok(Self {
            name: name.to_owned(),
            frame_time_s: clip.frame_time_s,
            frames,
            positions: world_positions(clip),
            joints: clip.joint_count(),
            punches,
            contacts,
            rest_height_m,
            edges,
        })
    }

    /// Number of frames.
    #[must_use]
    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    /// The left/right mirror image: x reflected, left and right joints, hands and feet
    /// swapped (`pairs[j]` is joint j's mirror partner).
    #[must_use]
    pub fn mirrored(&self, pairs: &[usize]) -> Self {
        let reflect = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
        let n = self.joints;
        let mut positions = Vec::with_capacity(self.positions.len());
        for f in 0..self.frame_count() {
            let row = &self.positions[f * n..(f + 1) * n];
            positions.extend((0..n).map(|j| reflect(row[pairs[j]])));
        }
        let frames = self
            .frames
            .iter()
            .map(|lf| LocalFrame {
                origin: reflect(lf.origin),
                yaw: -lf.yaw,
            })
            .collect();
        let punches = [1, 0].map(|h: usize| {
            self.punches[h]
                .iter()
                .map(|(l, t)| (*l, reflect(*t)))
                .collect()
        });
        let contacts = [2, 3, 0, 1].map(|e: usize| self.contacts[e].clone());
        let rest_height_m = self.rest_height_m.map(|h| [h[2], h[3], h[0], h[1]]);
        Self {
            name: format!("{} (mirrored)", self.name),
            frame_time_s: self.frame_time_s,
            frames,
            positions,
            joints: n,
            punches,
            contacts,
            rest_height_m,
            edges: self.edges,
        }
    }

    fn index(&self, f: usize) -> usize {
        let n = self.frame_count();
        match self.edges {
            EdgeMode::Skip => f.min(n - 1),
            EdgeMode::Mirror => {
                // Frames are offset by `n` so that "negative" frames stay positive.
                let i = f as isize - n as isize;
                let period = 2 * (n as isize - 1);
                let mut m = i.rem_euclid(period.max(1));
                if m >= n as isize {
                    m = period - m;
                }
                m as usize
            }
        }
    }

    /// Frames that give rows, in the builder's indexing (offset by `n` in mirror mode).
    #[must_use]
    pub fn row_frames(&self, layout: &FeatureLayout) -> std::ops::Range<usize> {
        let n = self.frame_count();
        let (before, after) = layout.reach();
        match self.edges {
            EdgeMode::Skip => before.min(n)..n.saturating_sub(after).max(before.min(n)),
            EdgeMode::Mirror => n..2 * n,
        }
    }
}

impl FrameSource for RecordedTake {
    fn frame_time_s(&self) -> f64 {
        self.frame_time_s
    }
    fn local(&self, f: usize) -> LocalFrame {
        self.frames[self.index(f)]
    }
    fn joint_position(&self, f: usize, j: usize) -> Vec3 {
        self.positions[self.index(f) * self.joints + j]
    }
    fn punch(&self, f: usize, hand: usize) -> (f32, Vec3) {
        self.punches[hand][self.index(f)]
    }
    fn contact(&self, f: usize, e: usize) -> bool {
        self.contacts[e][self.index(f)]
    }
    fn rest_heights(&self) -> Option<[f32; 4]> {
        self.rest_height_m
    }
}

/// Mirror partner of every joint: by role, else by the name's side token (see
/// [`mirror_partners`]).
#[must_use]
pub fn mirror_pairs(clip: &Clip, roles: &RoleTable) -> Vec<usize> {
    let names: Vec<&str> = clip.skeleton.names().collect();
    let by_name = mirror_partners(&names);
    (0..names.len())
        .map(|j| {
            if let Some((role, _)) = roles.found().find(|(_, i)| *i == j)
                && let Some(p) = roles.get(role.mirrored())
            {
                return p;
            }
            by_name[j]
        })
        .collect()
}

/// The layout of a take's skeleton.
pub fn layout_for(
    clip: &Clip,
    roles: &RoleTable,
    params: &DatasetParams,
) -> Result<FeatureLayout, DatasetError> {
    let names: Vec<String> = clip.skeleton.names().map(str::to_owned).collect();
    let hands = [
        roles.joint(JointRole::LeftHand),
        roles.joint(JointRole::RightHand),
    ];
    let feet = EFFECTORS.map(|(role, _)| {
        roles.get(role).unwrap_or_else(|| {
            roles.joint(if matches!(role, JointRole::LeftToe) {
                JointRole::LeftFoot
            } else {
                JointRole::RightFoot
            })
        })
    });
    let mut layout = FeatureLayout::new(
        params.window_frames,
        params.step_frames,
        names,
        EffectorJoints { hands, feet },
    )?;
    if let Some(g) = &params.gating_groups {
        let known: std::collections::BTreeSet<String> = layout
            .input_columns()
            .iter()
            .map(|c| c.group.clone())
            .chain(["hand.vel", "foot.vel", "foot.pos"].map(str::to_owned))
            .collect();
        if let Some(bad) = g.iter().find(|x| !known.contains(*x)) {
            return Err(DatasetError::UnknownGatingGroup {
                group: bad.clone(),
                known: known.into_iter().collect::<Vec<_>>().join(", "),
            });
        }
        layout.gating_groups.clone_from(g);
        layout.validate()?;
    }
    Ok(layout)
}

/// Per-column normalization.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// Means.
    pub mean: Vec<f32>,
    /// Standard deviations (floored, divided by group weights).
    pub std: Vec<f32>,
}

impl Normalization {
    /// Mean and std of `rows` (`width` columns), std floored at `floor`, divided by the weight
    /// of each column's group.
    #[must_use]
    pub fn of(
        rows: &[f32],
        width: usize,
        floor: f32,
        columns: &[Column],
        weights: &std::collections::BTreeMap<String, f32>,
    ) -> Self {
        let mut moments = Moments::new(width);
        for r in rows.chunks_exact(width.max(1)) {
            moments.push(r);
        }
        moments.normalization(floor, columns, weights)
    }
}

/// A source take in the header.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SourceTake {
    /// Name.
    pub name: String,
    /// Fingerprint of its capture.
    pub fingerprint: Option<Fingerprint>,
    /// Train rows it gave (mirrored included).
    pub train_rows: usize,
    /// Validation rows it gave.
    pub validation_rows: usize,
}

/// The dataset header (`header.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetHeader {
    /// Format version.
    pub version: u32,
    /// Settings it was built with.
    pub params: DatasetParams,
    /// The feature layout.
    pub layout: FeatureLayout,
    /// X columns.
    pub x_columns: Vec<Column>,
    /// G columns.
    pub g_columns: Vec<Column>,
    /// Y columns.
    pub y_columns: Vec<Column>,
    /// Training rows.
    pub train_rows: usize,
    /// Validation rows.
    pub validation_rows: usize,
    /// Normalization of X, G, Y over the training rows.
    pub x_norm: Normalization,
    /// Normalization of G.
    pub g_norm: Normalization,
    /// Normalization of Y.
    pub y_norm: Normalization,
    /// Source takes.
    pub sources: Vec<SourceTake>,
}

/// A header field that disagrees with the rest of the header (a dataset's or a model's):
/// the field's path (`x_norm[3]`, `dataset.layout`) and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct HeaderFieldError {
    /// The field, with its place in the header.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl HeaderFieldError {
    /// `field` is wrong as `message` says.
    #[must_use]
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl DatasetHeader {
    /// Checks the header as a whole before anything reads by it: the layout (window, step,
    /// effectors), the columns against the ones the layout gives (names and groups, so a
    /// renamed or garbled column is caught), and each normalization's length and values
    /// (finite means, finite positive spreads). Returns the field and what is wrong.
    pub fn validate(&self) -> Result<(), HeaderFieldError> {
        self.layout
            .validate()
            .map_err(|e| HeaderFieldError::new("layout", e.to_string()))?;
        for (field, found, wanted) in [
            ("x_columns", &self.x_columns, self.layout.x_columns()),
            ("g_columns", &self.g_columns, self.layout.g_columns()),
            ("y_columns", &self.y_columns, self.layout.y_columns()),
        ] {
            if found.len() != wanted.len() {
                return Err(HeaderFieldError::new(
                    field,
                    format!("{} columns, the layout gives {}", found.len(), wanted.len()),
                ));
            }
            if let Some(i) = found.iter().zip(&wanted).position(|(a, b)| a != b) {
                return Err(HeaderFieldError::new(
                    format!("{field}[{i}]"),
                    format!(
                        "`{}` (group `{}`), the layout gives `{}` (group `{}`) there",
                        found[i].name, found[i].group, wanted[i].name, wanted[i].group
                    ),
                ));
            }
        }
        for (field, n, width) in [
            ("x_norm", &self.x_norm, self.x_columns.len()),
            ("g_norm", &self.g_norm, self.g_columns.len()),
            ("y_norm", &self.y_norm, self.y_columns.len()),
        ] {
            if n.mean.len() != width || n.std.len() != width {
                return Err(HeaderFieldError::new(
                    field,
                    format!(
                        "mean has {} and std {} values, the columns are {width}",
                        n.mean.len(),
                        n.std.len()
                    ),
                ));
            }
            if let Some(i) = n
                .mean
                .iter()
                .zip(&n.std)
                .position(|(m, s)| !(m.is_finite() && s.is_finite() && *s > 0.0))
            {
                return Err(HeaderFieldError::new(
                    format!("{field}[{i}]"),
                    format!(
                        "mean {} and std {}: the std must be positive and both finite",
                        n.mean[i], n.std[i]
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The matrices, raw (not normalized), row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Matrices {
    /// MPN input.
    pub x: Vec<f32>,
    /// Gating input.
    pub g: Vec<f32>,
    /// Output.
    pub y: Vec<f32>,
}

/// A built dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// Header.
    pub header: DatasetHeader,
    /// Training rows.
    pub train: Matrices,
    /// Validation rows.
    pub validation: Matrices,
}

/// Version of the dataset format.
pub const DATASET_VERSION: u32 = 1;

//! Training sets: rows of the thesis' features cut from labelled takes, optionally mirrored,
//! split by contiguous blocks, normalized, and stored as a folder of little-endian f32 `.npy`
//! files with a JSON header that a Python user can read as they are.

use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::annotate::{Label, punch_signals};
use crate::cleanup::contacts::{ContactTrack, EFFECTORS};
use crate::features::{
    Column, EffectorJoints, FeatureError, FeatureLayout, FrameSource, RowBuilder, RowScratch,
};
use crate::io::atomic::write_atomic;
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

/// Why a `.npy` file could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NpyError {
    /// Reading failed or the file ended early.
    #[error("{what}: {source}")]
    Read {
        /// What was being read.
        what: &'static str,
        /// What failed.
        #[source]
        source: io::Error,
    },
    /// Not a version 1 `.npy` file.
    #[error("not a version 1 .npy file")]
    NotNpy,
    /// A header this reader does not take (`<f4`, C order, 2-D only).
    #[error("unsupported .npy header {0}")]
    Header(String),
    /// The data is not as long as the shape needs.
    #[error(
        "shape ({rows}, {cols}) needs {} bytes of data, the file has {found}",
        *rows as u128 * *cols as u128 * 4
    )]
    Truncated {
        /// Rows.
        rows: usize,
        /// Columns.
        cols: usize,
        /// Bytes found.
        found: usize,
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

/// The one way from labelled takes to a dataset (the command line and the workstation both
/// come here): every take on the first take's skeleton, the layout and mirror pairs of that
/// skeleton, rows as [`build_dataset`] cuts them.
pub fn dataset_from_takes(
    takes: &[LabelledClip<'_>],
    params: &DatasetParams,
) -> Result<Dataset, DatasetError> {
    let first = takes.first().ok_or(DatasetError::NoTakes)?;
    let first_names: Vec<&str> = first.clip.skeleton.names().collect();
    let mut recorded = Vec::with_capacity(takes.len());
    for t in takes {
        let names: Vec<&str> = t.clip.skeleton.names().collect();
        if names != first_names {
            let joint = (0..=names.len().max(first_names.len()))
                .find(|&j| names.get(j) != first_names.get(j))
                .unwrap_or(0);
            let at = |v: &[&str]| v.get(joint).copied().unwrap_or_default().to_owned();
            return Err(DatasetError::SkeletonMismatch {
                take: t.name.to_owned(),
                joints: names.len(),
                first_joints: first_names.len(),
                joint,
                name: at(&names),
                first_name: at(&first_names),
            });
        }
        recorded.push((t.recorded(params.edges)?, t.fingerprint.cloned()));
    }
    let layout = layout_for(first.clip, first.roles, params)?;
    let pairs = mirror_pairs(first.clip, first.roles);
    build_dataset(&layout, &recorded, Some(&pairs), params)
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
        let n = (rows.len() / width.max(1)).max(1);
        let mut mean = vec![0.0_f64; width];
        for r in rows.chunks_exact(width) {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += f64::from(*v);
            }
        }
        for m in &mut mean {
            *m /= n as f64;
        }
        let mut var = vec![0.0_f64; width];
        for r in rows.chunks_exact(width) {
            for ((s, v), m) in var.iter_mut().zip(r).zip(&mean) {
                let d = f64::from(*v) - m;
                *s += d * d;
            }
        }
        let std = var
            .iter()
            .zip(columns)
            .map(|(s, c)| {
                let w = weights.get(&c.group).copied().unwrap_or(1.0).max(1e-6);
                ((s / n as f64).sqrt() as f32).max(floor) / w
            })
            .collect();
        Self {
            mean: mean.into_iter().map(|m| m as f32).collect(),
            std,
        }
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

impl DatasetHeader {
    /// Checks the header as a whole before anything reads by it: the layout (window, step,
    /// effectors), the columns against the ones the layout gives (names and groups, so a
    /// renamed or garbled column is caught), and each normalization's length and values
    /// (finite means, finite positive spreads). Returns the field and what is wrong.
    pub fn validate(&self) -> Result<(), (String, String)> {
        self.layout
            .validate()
            .map_err(|e| ("layout".to_owned(), e.to_string()))?;
        for (field, found, wanted) in [
            ("x_columns", &self.x_columns, self.layout.x_columns()),
            ("g_columns", &self.g_columns, self.layout.g_columns()),
            ("y_columns", &self.y_columns, self.layout.y_columns()),
        ] {
            if found.len() != wanted.len() {
                return Err((
                    field.to_owned(),
                    format!("{} columns, the layout gives {}", found.len(), wanted.len()),
                ));
            }
            if let Some(i) = found.iter().zip(&wanted).position(|(a, b)| a != b) {
                return Err((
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
                return Err((
                    field.to_owned(),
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
                return Err((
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

/// Builds a dataset from recorded takes (all with the same layout).
pub fn build_dataset(
    layout: &FeatureLayout,
    takes: &[(RecordedTake, Option<Fingerprint>)],
    mirror_pairs: Option<&[usize]>,
    params: &DatasetParams,
) -> Result<Dataset, DatasetError> {
    if !(0.0..0.9).contains(&params.validation_fraction) {
        return Err(DatasetError::Param {
            field: "validation_fraction",
            value: params.validation_fraction.to_string(),
            allowed: "[0, 0.9)",
        });
    }
    let builder = RowBuilder::new(layout.clone());
    let (dx, dg, dy) = builder.dims();
    // Count rows first so the matrices are allocated once, exactly.
    let copies = if params.mirror { 2 } else { 1 };
    let gap = layout.reach().0 + layout.reach().1;
    let mut plans = Vec::new();
    let (mut n_train, mut n_val) = (0, 0);
    for (take, _) in takes {
        let range = take.row_frames(layout);
        let len = range.len();
        if len == 0 {
            return Err(DatasetError::TooShort {
                take: take.name.clone(),
                window_frames: layout.window_frames,
                needed: layout.reach().0 + layout.reach().1,
            });
        }
        let val = ((len as f64) * params.validation_fraction).round() as usize;
        let train_end = range.start + len - val;
        let val_start = (train_end + if val > 0 { gap.min(val / 2) } else { 0 }).min(range.end);
        plans.push((range.start..train_end, val_start..range.end));
        n_train += (train_end - range.start) * copies;
        n_val += (range.end - val_start) * copies;
    }
    let mut train = Matrices {
        x: Vec::with_capacity(n_train * dx),
        g: Vec::with_capacity(n_train * dg),
        y: Vec::with_capacity(n_train * dy),
    };
    let mut validation = Matrices {
        x: Vec::with_capacity(n_val * dx),
        g: Vec::with_capacity(n_val * dg),
        y: Vec::with_capacity(n_val * dy),
    };
    let (mut x, mut g, mut y) = (
        Vec::with_capacity(dx),
        Vec::with_capacity(dg),
        Vec::with_capacity(dy),
    );
    let mut scratch = RowScratch::default();
    let mut sources = Vec::new();
    for ((take, fingerprint), (train_frames, val_frames)) in takes.iter().zip(&plans) {
        let mirrored = match (params.mirror, mirror_pairs) {
            (true, Some(pairs)) => Some(take.mirrored(pairs)),
            (true, None) => return Err(DatasetError::NoMirrorPairs),
            _ => None,
        };
        for src in std::iter::once(take).chain(mirrored.as_ref()) {
            for (frames, out) in [
                (train_frames.clone(), &mut train),
                (val_frames.clone(), &mut validation),
            ] {
                for f in frames {
                    builder.build_with(src, f, &mut x, &mut g, &mut y, &mut scratch);
                    if let Some(bad) = x.iter().chain(&g).chain(&y).position(|v| !v.is_finite()) {
                        return Err(DatasetError::NonFinite {
                            take: src.name.clone(),
                            frame: f,
                            column: bad,
                        });
                    }
                    out.x.extend_from_slice(&x);
                    out.g.extend_from_slice(&g);
                    out.y.extend_from_slice(&y);
                }
            }
        }
        sources.push(SourceTake {
            name: take.name.clone(),
            fingerprint: fingerprint.clone(),
            train_rows: train_frames.len() * copies,
            validation_rows: val_frames.len() * copies,
        });
    }
    let x_columns = layout.x_columns();
    let g_columns = layout.g_columns();
    let y_columns = layout.y_columns();
    let header = DatasetHeader {
        version: DATASET_VERSION,
        params: params.clone(),
        layout: layout.clone(),
        x_norm: Normalization::of(
            &train.x,
            dx,
            params.std_floor,
            &x_columns,
            &params.group_weights,
        ),
        g_norm: Normalization::of(
            &train.g,
            dg,
            params.std_floor,
            &g_columns,
            &params.group_weights,
        ),
        y_norm: Normalization::of(
            &train.y,
            dy,
            params.std_floor,
            &y_columns,
            &params.group_weights,
        ),
        x_columns,
        g_columns,
        y_columns,
        train_rows: n_train,
        validation_rows: n_val,
        sources,
    };
    Ok(Dataset {
        header,
        train,
        validation,
    })
}

/// Writes a `.npy` (version 1.0, little-endian f32, C order) of `rows` x `cols`.
pub fn write_npy(w: &mut impl Write, data: &[f32], rows: usize, cols: usize) -> io::Result<()> {
    let dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    let unpadded = 10 + dict.len() + 1;
    let total = unpadded.div_ceil(64) * 64;
    let header_len = total - 10;
    w.write_all(b"\x93NUMPY\x01\x00")?;
    w.write_all(
        &u16::try_from(header_len)
            .map_err(io::Error::other)?
            .to_le_bytes(),
    )?;
    w.write_all(dict.as_bytes())?;
    w.write_all(&vec![b' '; total - unpadded])?;
    w.write_all(b"\n")?;
    let mut bytes = Vec::with_capacity(data.len() * 4);
    for v in data {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    w.write_all(&bytes)
}

/// Reads a `.npy` written by [`write_npy`] (or numpy: `<f4`, C order, 2-D).
pub fn read_npy(r: &mut impl Read) -> Result<(Vec<f32>, usize, usize), NpyError> {
    let read = |what: &'static str| move |source| NpyError::Read { what, source };
    let mut magic = [0u8; 10];
    r.read_exact(&mut magic).map_err(read("the .npy magic"))?;
    if &magic[..6] != b"\x93NUMPY" || magic[6] != 1 {
        return Err(NpyError::NotNpy);
    }
    let len = usize::from(u16::from_le_bytes([magic[8], magic[9]]));
    let mut header = vec![0u8; len];
    r.read_exact(&mut header).map_err(read("the .npy header"))?;
    let header = String::from_utf8_lossy(&header).into_owned();
    if !header.contains("'descr': '<f4'") || !header.contains("'fortran_order': False") {
        return Err(NpyError::Header(header));
    }
    let Some(shape) = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
    else {
        return Err(NpyError::Header(header));
    };
    let dims: Option<Vec<usize>> = shape
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse::<usize>().ok())
        .collect();
    let Some([rows, cols]) = dims.as_deref().and_then(|d| <[usize; 2]>::try_from(d).ok()) else {
        return Err(NpyError::Header(header));
    };
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes).map_err(read("the .npy data"))?;
    if Some(bytes.len()) != rows.checked_mul(cols).and_then(|n| n.checked_mul(4)) {
        return Err(NpyError::Truncated {
            rows,
            cols,
            found: bytes.len(),
        });
    }
    Ok((
        bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
        rows,
        cols,
    ))
}

/// The matrix files of a dataset folder (beside `header.json`).
pub const FILES: [&str; 6] = [
    "X_train.npy",
    "G_train.npy",
    "Y_train.npy",
    "X_val.npy",
    "G_val.npy",
    "Y_val.npy",
];

/// Writes a dataset folder (each file atomically).
pub fn save_dataset(dir: &Path, d: &Dataset) -> Result<(), DatasetError> {
    let io_at = |path: PathBuf| move |source| DatasetError::Io { path, source };
    std::fs::create_dir_all(dir).map_err(io_at(dir.to_owned()))?;
    let h = &d.header;
    let (dx, dg, dy) = (h.x_columns.len(), h.g_columns.len(), h.y_columns.len());
    let mats = [
        (&d.train.x, h.train_rows, dx),
        (&d.train.g, h.train_rows, dg),
        (&d.train.y, h.train_rows, dy),
        (&d.validation.x, h.validation_rows, dx),
        (&d.validation.g, h.validation_rows, dg),
        (&d.validation.y, h.validation_rows, dy),
    ];
    // Nothing the reader would refuse is written: every cell is checked before any file.
    for (name, &(data, _, cols)) in FILES.iter().zip(&mats) {
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(DatasetError::NonFiniteCell {
                path: dir.join(name),
                row: i / cols.max(1),
                column: i % cols.max(1),
                value: data[i],
            });
        }
    }
    for (name, (data, rows, cols)) in FILES.iter().zip(mats) {
        let mut buf = Vec::with_capacity(data.len() * 4 + 128);
        let path = dir.join(name);
        write_npy(&mut buf, data, rows, cols).map_err(io_at(path.clone()))?;
        write_atomic(&path, &buf).map_err(io_at(path.clone()))?;
    }
    let path = dir.join("header.json");
    let json = serde_json::to_vec_pretty(h)
        .map_err(std::io::Error::other)
        .map_err(io_at(path.clone()))?;
    write_atomic(&path, &json).map_err(io_at(path.clone()))
}

/// Reads a dataset folder, checking every shape against the header.
pub fn load_dataset(dir: &Path) -> Result<Dataset, DatasetError> {
    let path = |n: &str| -> PathBuf { dir.join(n) };
    let text = std::fs::read_to_string(path("header.json")).map_err(|source| DatasetError::Io {
        path: path("header.json"),
        source,
    })?;
    let header: DatasetHeader =
        crate::io::json::from_str(&text).map_err(|source| DatasetError::Header {
            path: path("header.json"),
            source,
        })?;
    if header.version > DATASET_VERSION {
        return Err(DatasetError::Version {
            path: dir.to_owned(),
            found: header.version,
        });
    }
    header
        .validate()
        .map_err(|(field, message)| DatasetError::HeaderField {
            path: path("header.json"),
            field,
            message,
        })?;
    let (dx, dg, dy) = (
        header.x_columns.len(),
        header.g_columns.len(),
        header.y_columns.len(),
    );
    let expect = [
        (header.train_rows, dx),
        (header.train_rows, dg),
        (header.train_rows, dy),
        (header.validation_rows, dx),
        (header.validation_rows, dg),
        (header.validation_rows, dy),
    ];
    let mut mats = Vec::new();
    for (name, (rows, cols)) in FILES.iter().zip(expect) {
        let mut f = std::fs::File::open(path(name)).map_err(|source| DatasetError::Io {
            path: path(name),
            source,
        })?;
        let (data, r, c) = read_npy(&mut f).map_err(|source| DatasetError::Npy {
            path: path(name),
            source,
        })?;
        if (r, c) != (rows, cols) {
            return Err(DatasetError::Shape {
                path: path(name),
                found: (r, c),
                expected: (rows, cols),
            });
        }
        // The cause, not the symptom: a NaN here would surface as a NaN loss epochs later.
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(DatasetError::NonFiniteCell {
                path: path(name),
                row: i / cols.max(1),
                column: i % cols.max(1),
                value: data[i],
            });
        }
        mats.push(data);
    }
    let mut it = mats.into_iter();
    let mut next = || it.next().unwrap_or_default();
    let train = Matrices {
        x: next(),
        g: next(),
        y: next(),
    };
    let validation = Matrices {
        x: next(),
        g: next(),
        y: next(),
    };
    Ok(Dataset {
        header,
        train,
        validation,
    })
}

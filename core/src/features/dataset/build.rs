//! Cutting rows: a [`DatasetBuilder`] takes labelled takes one at a time, cuts their rows on
//! every core, accumulates the normalization in one pass ([`Moments`]) and hands the rows on
//! to a [`RowSink`] (memory, or the folder's `.npy` files as they are cut), so building needs
//! memory for one take, not for the whole set.

use crate::features::{FeatureLayout, RowBuilder, RowScratch};
use crate::io::take::Fingerprint;

use super::{
    Column, DATASET_VERSION, Dataset, DatasetError, DatasetHeader, DatasetParams, LabelledClip,
    Matrices, Normalization, RecordedTake, SourceTake, layout_for, mirror_pairs,
};

/// Per-column mean and spread accumulated one row at a time, so that a dataset's statistics
/// need neither a second pass nor its rows kept. The spread is Welford's update in f64
/// (stable where the mean is far from zero); the mean reported is the f64 sum over the rows
/// divided by their number, the value a two-pass computation gives, bit for bit.
#[derive(Clone, Debug, PartialEq)]
pub struct Moments {
    rows: u64,
    sum: Vec<f64>,
    /// Welford's running mean, for `m2`.
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl Moments {
    /// No rows yet, `width` columns.
    #[must_use]
    pub fn new(width: usize) -> Self {
        Self {
            rows: 0,
            sum: vec![0.0; width],
            mean: vec![0.0; width],
            m2: vec![0.0; width],
        }
    }

    /// Rows seen.
    #[must_use]
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Adds one row (as many values as columns).
    pub fn push(&mut self, row: &[f32]) {
        debug_assert_eq!(row.len(), self.mean.len());
        self.rows += 1;
        let n = self.rows as f64;
        for (((t, m), s), v) in self
            .sum
            .iter_mut()
            .zip(&mut self.mean)
            .zip(&mut self.m2)
            .zip(row)
        {
            let x = f64::from(*v);
            *t += x;
            let d = x - *m;
            *m += d / n;
            *s += d * (x - *m);
        }
    }

    /// Means, and standard deviations floored at `floor` and divided by the weight of each
    /// column's group (with no rows: zero means, spreads at the floor).
    #[must_use]
    pub fn normalization(
        &self,
        floor: f32,
        columns: &[Column],
        weights: &std::collections::BTreeMap<String, f32>,
    ) -> Normalization {
        let n = self.rows.max(1) as f64;
        let std = self
            .m2
            .iter()
            .zip(columns)
            .map(|(s, c)| {
                let w = weights.get(&c.group).copied().unwrap_or(1.0).max(1e-6);
                ((s / n).sqrt() as f32).max(floor) / w
            })
            .collect();
        Normalization {
            mean: self.sum.iter().map(|t| (t / n) as f32).collect(),
            std,
        }
    }
}

/// Which block of a take a row belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// The training rows (the normalization is theirs).
    Train,
    /// The validation rows (each take's last block).
    Validation,
}

/// Where rows go as they are cut.
pub trait RowSink {
    /// Appends rows to a split: `x`, `g` and `y` hold the same rows, row-major.
    fn push(&mut self, split: Split, x: &[f32], g: &[f32], y: &[f32]) -> Result<(), DatasetError>;
}

/// Rows kept in memory.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InMemory {
    /// Training rows.
    pub train: Matrices,
    /// Validation rows.
    pub validation: Matrices,
}

impl InMemory {
    /// The dataset of these rows under `header`.
    #[must_use]
    pub fn into_dataset(self, header: DatasetHeader) -> Dataset {
        Dataset {
            header,
            train: self.train,
            validation: self.validation,
        }
    }
}

impl RowSink for InMemory {
    fn push(&mut self, split: Split, x: &[f32], g: &[f32], y: &[f32]) -> Result<(), DatasetError> {
        let out = match split {
            Split::Train => &mut self.train,
            Split::Validation => &mut self.validation,
        };
        out.x.extend_from_slice(x);
        out.g.extend_from_slice(g);
        out.y.extend_from_slice(y);
        Ok(())
    }
}

/// Frames cut per round: each core builds a contiguous share of them.
const CHUNK_FRAMES: usize = 4096;

/// Rows of one share of a round, built by one core.
#[derive(Default)]
struct Share {
    x: Vec<f32>,
    g: Vec<f32>,
    y: Vec<f32>,
    /// One row's X, G and Y as the row builder writes them.
    row: [Vec<f32>; 3],
    scratch: RowScratch,
    /// The first frame whose row is not finite, and its column.
    bad: Option<(usize, usize)>,
}

/// Builds a dataset take by take (see the module's first lines).
pub struct DatasetBuilder<S> {
    params: DatasetParams,
    rows: RowBuilder,
    mirror_pairs: Option<Vec<usize>>,
    /// The first take's joint names: every take must have them.
    skeleton: Option<Vec<String>>,
    sink: S,
    moments: [Moments; 3],
    /// Every take added, with the rows it gave.
    sources: Vec<SourceTake>,
    threads: usize,
    shares: Vec<Share>,
}

impl<S: RowSink> DatasetBuilder<S> {
    /// A builder for `layout` (`mirror_pairs` needed when `params.mirror`), writing to `sink`.
    pub fn new(
        layout: FeatureLayout,
        mirror_pairs: Option<Vec<usize>>,
        params: &DatasetParams,
        sink: S,
    ) -> Result<Self, DatasetError> {
        Self::with_rows(RowBuilder::new(layout), mirror_pairs, params, sink)
    }

    fn with_rows(
        rows: RowBuilder,
        mirror_pairs: Option<Vec<usize>>,
        params: &DatasetParams,
        sink: S,
    ) -> Result<Self, DatasetError> {
        if !(0.0..0.9).contains(&params.validation_fraction) {
            return Err(DatasetError::Param {
                field: "validation_fraction",
                value: params.validation_fraction.to_string(),
                allowed: "[0, 0.9)",
            });
        }
        if params.mirror && mirror_pairs.is_none() {
            return Err(DatasetError::NoMirrorPairs);
        }
        let (dx, dg, dy) = rows.dims();
        Ok(Self {
            params: params.clone(),
            rows,
            mirror_pairs,
            skeleton: None,
            sink,
            moments: [Moments::new(dx), Moments::new(dg), Moments::new(dy)],
            sources: Vec::new(),
            threads: std::thread::available_parallelism().map_or(1, usize::from),
            shares: Vec::new(),
        })
    }

    /// The one way from labelled takes to a dataset (the command line, the workstation and
    /// the sweep all come here): the layout and mirror pairs of `first`'s skeleton, and every
    /// take [`DatasetBuilder::add`]s must have that skeleton.
    /// `sink` makes the sink for rows of the layout's (X, G, Y) widths.
    pub fn for_skeleton_of(
        first: &LabelledClip<'_>,
        params: &DatasetParams,
        sink: impl FnOnce((usize, usize, usize)) -> Result<S, DatasetError>,
    ) -> Result<Self, DatasetError> {
        let rows = RowBuilder::new(layout_for(first.clip, first.roles, params)?);
        let pairs = mirror_pairs(first.clip, first.roles);
        let sink = sink(rows.dims())?;
        let mut builder = Self::with_rows(rows, Some(pairs), params, sink)?;
        builder.skeleton = Some(first.clip.skeleton.names().map(str::to_owned).collect());
        Ok(builder)
    }

    /// Cuts with at most `threads` cores (all of them by default); the rows do not depend
    /// on it.
    #[must_use]
    pub fn threads(mut self, threads: usize) -> Self {
        self.threads = threads.max(1);
        self
    }

    /// Rows cut so far: (training, validation).
    #[must_use]
    pub fn rows(&self) -> (usize, usize) {
        self.sources.iter().fold((0, 0), |(t, v), s| {
            (t + s.train_rows, v + s.validation_rows)
        })
    }

    /// Adds a labelled take after checking its skeleton against the first one's.
    pub fn add(&mut self, take: &LabelledClip<'_>) -> Result<(), DatasetError> {
        if let Some(first) = &self.skeleton {
            let names: Vec<&str> = take.clip.skeleton.names().collect();
            if names.iter().ne(first.iter()) {
                let joint = (0..=names.len().max(first.len()))
                    .find(|&j| names.get(j).copied() != first.get(j).map(String::as_str))
                    .unwrap_or(0);
                return Err(DatasetError::SkeletonMismatch {
                    take: take.name.to_owned(),
                    joints: names.len(),
                    first_joints: first.len(),
                    joint,
                    name: names.get(joint).copied().unwrap_or_default().to_owned(),
                    first_name: first.get(joint).cloned().unwrap_or_default(),
                });
            }
        }
        let recorded = take.recorded(self.params.edges)?;
        self.add_recorded(&recorded, take.fingerprint.cloned())
    }

    /// Adds a recorded take (and its mirror image when the settings ask): its training
    /// rows, then its validation rows, a gap of the window's reach between them.
    pub fn add_recorded(
        &mut self,
        take: &RecordedTake,
        fingerprint: Option<Fingerprint>,
    ) -> Result<(), DatasetError> {
        let (train_frames, val_frames) = plan(&self.rows.layout, take, &self.params)?;
        // `new` made sure there are pairs when the settings mirror.
        let mirrored = (self.mirror_pairs.as_deref())
            .filter(|_| self.params.mirror)
            .map(|pairs| take.mirrored(pairs));
        let copies = if mirrored.is_some() { 2 } else { 1 };
        for src in std::iter::once(take).chain(mirrored.as_ref()) {
            self.cut(src, train_frames.clone(), Split::Train)?;
            self.cut(src, val_frames.clone(), Split::Validation)?;
        }
        self.sources.push(SourceTake {
            name: take.name.clone(),
            fingerprint,
            train_rows: train_frames.len() * copies,
            validation_rows: val_frames.len() * copies,
        });
        Ok(())
    }

    /// Cuts the rows of `frames` in rounds of [`CHUNK_FRAMES`], each core a share of a
    /// round, and hands them on in frame order.
    fn cut(
        &mut self,
        src: &RecordedTake,
        frames: std::ops::Range<usize>,
        split: Split,
    ) -> Result<(), DatasetError> {
        let threads = self.threads.min(frames.len().div_ceil(256)).max(1);
        self.shares.resize_with(threads, Share::default);
        let (dx, dg, dy) = self.rows.dims();
        let rows = &self.rows;
        let mut start = frames.start;
        while start < frames.end {
            let end = (start + CHUNK_FRAMES).min(frames.end);
            let per = (end - start).div_ceil(threads);
            let build = |share: &mut Share, range: std::ops::Range<usize>| {
                share.x.clear();
                share.g.clear();
                share.y.clear();
                share.bad = None;
                let [x, g, y] = &mut share.row;
                for f in range {
                    rows.build_with(src, f, x, g, y, &mut share.scratch);
                    if let Some(c) = x.iter().chain(&*g).chain(&*y).position(|v| !v.is_finite()) {
                        share.bad = Some((f, c));
                        return;
                    }
                    share.x.extend_from_slice(x);
                    share.g.extend_from_slice(g);
                    share.y.extend_from_slice(y);
                }
            };
            let (first, rest) = self.shares.split_at_mut(1);
            std::thread::scope(|scope| {
                for (i, share) in rest.iter_mut().enumerate() {
                    let from = (start + (i + 1) * per).min(end);
                    let to = (from + per).min(end);
                    scope.spawn(move || build(share, from..to));
                }
                build(&mut first[0], start..(start + per).min(end));
            });
            for share in &self.shares {
                if let Some((frame, column)) = share.bad {
                    return Err(DatasetError::NonFinite {
                        take: src.name.clone(),
                        frame,
                        column,
                    });
                }
                if split == Split::Train {
                    for (m, (data, width)) in self.moments.iter_mut().zip([
                        (&share.x, dx),
                        (&share.g, dg),
                        (&share.y, dy),
                    ]) {
                        for r in data.chunks_exact(width.max(1)) {
                            m.push(r);
                        }
                    }
                }
                self.sink.push(split, &share.x, &share.g, &share.y)?;
            }
            start = end;
        }
        Ok(())
    }

    /// The header of the rows cut, and the sink that holds them.
    #[must_use]
    pub fn finish(self) -> (DatasetHeader, S) {
        let layout = &self.rows.layout;
        let x_columns = layout.x_columns();
        let g_columns = layout.g_columns();
        let y_columns = layout.y_columns();
        let (floor, weights) = (self.params.std_floor, &self.params.group_weights);
        let [mx, mg, my] = &self.moments;
        let (train_rows, validation_rows) = self.rows();
        let header = DatasetHeader {
            version: DATASET_VERSION,
            params: self.params.clone(),
            layout: layout.clone(),
            x_norm: mx.normalization(floor, &x_columns, weights),
            g_norm: mg.normalization(floor, &g_columns, weights),
            y_norm: my.normalization(floor, &y_columns, weights),
            x_columns,
            g_columns,
            y_columns,
            train_rows,
            validation_rows,
            sources: self.sources,
        };
        (header, self.sink)
    }
}

/// The training and validation frames of a take: the last `validation_fraction` of its row
/// frames is validation, after a gap of up to the window's reach so that no validation row
/// sees a training frame's window.
fn plan(
    layout: &FeatureLayout,
    take: &RecordedTake,
    params: &DatasetParams,
) -> Result<(std::ops::Range<usize>, std::ops::Range<usize>), DatasetError> {
    let gap = layout.reach().0 + layout.reach().1;
    let range = take.row_frames(layout);
    let len = range.len();
    if len == 0 {
        return Err(DatasetError::TooShort {
            take: take.name.clone(),
            window_frames: layout.window_frames,
            needed: gap,
        });
    }
    let val = ((len as f64) * params.validation_fraction).round() as usize;
    let train_end = range.start + len - val;
    let val_start = (train_end + if val > 0 { gap.min(val / 2) } else { 0 }).min(range.end);
    Ok((range.start..train_end, val_start..range.end))
}

/// Builds a dataset in memory from recorded takes (all with the same layout), the matrices
/// allocated once at their size.
pub fn build_dataset(
    layout: &FeatureLayout,
    takes: &[(RecordedTake, Option<Fingerprint>)],
    mirror_pairs: Option<&[usize]>,
    params: &DatasetParams,
) -> Result<Dataset, DatasetError> {
    let copies = if params.mirror { 2 } else { 1 };
    let (mut n_train, mut n_val) = (0, 0);
    for (take, _) in takes {
        let (train, val) = plan(layout, take, params)?;
        n_train += train.len() * copies;
        n_val += val.len() * copies;
    }
    let rows = RowBuilder::new(layout.clone());
    let (dx, dg, dy) = rows.dims();
    let with = |n: usize| Matrices {
        x: Vec::with_capacity(n * dx),
        g: Vec::with_capacity(n * dg),
        y: Vec::with_capacity(n * dy),
    };
    let sink = InMemory {
        train: with(n_train),
        validation: with(n_val),
    };
    let mut builder =
        DatasetBuilder::with_rows(rows, mirror_pairs.map(<[usize]>::to_vec), params, sink)?;
    for (take, fingerprint) in takes {
        builder.add_recorded(take, fingerprint.clone())?;
    }
    let (header, rows) = builder.finish();
    Ok(rows.into_dataset(header))
}

/// A dataset in memory from labelled takes: every take on the first take's skeleton, the
/// layout and mirror pairs of that skeleton (see [`DatasetBuilder::for_skeleton_of`]).
pub fn dataset_from_takes(
    takes: &[LabelledClip<'_>],
    params: &DatasetParams,
) -> Result<Dataset, DatasetError> {
    let first = takes.first().ok_or(DatasetError::NoTakes)?;
    let mut builder = DatasetBuilder::for_skeleton_of(first, params, |_| Ok(InMemory::default()))?;
    for take in takes {
        builder.add(take)?;
    }
    let (header, rows) = builder.finish();
    Ok(rows.into_dataset(header))
}

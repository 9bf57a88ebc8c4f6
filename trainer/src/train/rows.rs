//! Normalized training rows, in memory or read from the dataset folder's `.npy` files as
//! the batches need them: the same rows by the same index either way, so a run gives the
//! same numbers whether its dataset fits in memory or not.

use std::path::{Path, PathBuf};

use ndarray::{Array2, ArrayView2, Axis};
use ringside_core::features::dataset::{
    Dataset, DatasetError, DatasetHeader, FILES, Normalization, file_shapes, load_header,
    open_matrix,
};
use ringside_core::io::npy::NpyRows;

use super::TrainError;

/// One split's X, G and Y rows.
pub enum Rows {
    /// Normalized, in memory.
    Memory([Array2<f32>; 3]),
    /// Raw in the folder's files, normalized as they are read.
    Disk(Box<DiskRows>),
}

/// A split's three matrix files and the normalization applied as rows are read.
pub struct DiskRows {
    files: [NpyRows; 3],
    paths: [PathBuf; 3],
    norms: [Normalization; 3],
}

/// Batches read ahead of the one being trained on.
const READ_AHEAD: usize = 4;

/// Normalized training and validation rows.
pub struct TrainingData {
    /// Train X, G, Y.
    pub train: Rows,
    /// Validation X, G, Y.
    pub validation: Rows,
}

fn normalize(
    matrix: &'static str,
    data: &[f32],
    cols: usize,
    n: &Normalization,
) -> Result<Array2<f32>, TrainError> {
    let rows = data.len() / cols.max(1);
    let mut a =
        Array2::from_shape_vec((rows, cols), data.to_vec()).map_err(|_| TrainError::Shape {
            matrix,
            len: data.len(),
            columns: cols,
        })?;
    for mut row in a.rows_mut() {
        normalize_row(row.as_slice_mut().unwrap_or(&mut []), n);
    }
    Ok(a)
}

fn normalize_row(row: &mut [f32], n: &Normalization) {
    for ((v, m), s) in row.iter_mut().zip(&n.mean).zip(&n.std) {
        *v = (*v - m) / s;
    }
}

impl TrainingData {
    /// Normalizes a dataset in memory with its own statistics.
    pub fn from_dataset(d: &Dataset) -> Result<Self, TrainError> {
        let h = &d.header;
        let (dx, dg, dy) = (h.x_columns.len(), h.g_columns.len(), h.y_columns.len());
        Ok(Self {
            train: Rows::Memory([
                normalize("train.x", &d.train.x, dx, &h.x_norm)?,
                normalize("train.g", &d.train.g, dg, &h.g_norm)?,
                normalize("train.y", &d.train.y, dy, &h.y_norm)?,
            ]),
            validation: Rows::Memory([
                normalize("validation.x", &d.validation.x, dx, &h.x_norm)?,
                normalize("validation.g", &d.validation.g, dg, &h.g_norm)?,
                normalize("validation.y", &d.validation.y, dy, &h.y_norm)?,
            ]),
        })
    }

    /// Opens a dataset folder to train from its files without loading them: the header is
    /// checked as [`ringside_core::features::dataset::load_dataset`] checks it, and every
    /// file's shape against it; each row's cells are checked as the row is read.
    pub fn open(dir: &Path) -> Result<(DatasetHeader, Self), DatasetError> {
        let header = load_header(dir)?;
        let mut files = Vec::with_capacity(6);
        for (name, shape) in FILES.iter().zip(file_shapes(&header)) {
            files.push((open_matrix(dir, name, shape)?, dir.join(name)));
        }
        let norms = [
            header.x_norm.clone(),
            header.g_norm.clone(),
            header.y_norm.clone(),
        ];
        let mut files = files.into_iter();
        let mut split = || {
            let [a, b, c] = [(); 3].map(|()| files.next().expect("six files were opened"));
            Rows::Disk(Box::new(DiskRows {
                paths: [a.1, b.1, c.1],
                files: [a.0, b.0, c.0],
                norms: norms.clone(),
            }))
        };
        let train = split();
        let validation = split();
        Ok((header, Self { train, validation }))
    }
}

impl Rows {
    /// Number of rows.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Self::Memory(m) => m[0].nrows(),
            Self::Disk(d) => d.files[0].rows(),
        }
    }

    /// No rows.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Columns of X, G and Y.
    #[must_use]
    pub fn widths(&self) -> [usize; 3] {
        match self {
            Self::Memory(m) => [0, 1, 2].map(|i| m[i].ncols()),
            Self::Disk(d) => [0, 1, 2].map(|i| d.files[i].cols()),
        }
    }

    /// The rows `idx`, in that order, normalized.
    pub fn gather(
        &self,
        idx: &[usize],
        scratch: &mut Vec<u8>,
    ) -> Result<[Array2<f32>; 3], TrainError> {
        match self {
            Self::Memory(m) => Ok([0, 1, 2].map(|i| m[i].select(Axis(0), idx))),
            Self::Disk(d) => {
                let mut out = [0, 1, 2].map(|i| Array2::zeros((idx.len(), d.files[i].cols())));
                for (i, a) in out.iter_mut().enumerate() {
                    for (mut row, &r) in a.rows_mut().into_iter().zip(idx) {
                        let row = row.as_slice_mut().unwrap_or(&mut []);
                        d.read(i, r, row, scratch)?;
                    }
                }
                Ok(out)
            }
        }
    }

    /// Calls `f` with rows `start..end`, normalized (views where they are in memory).
    pub fn with_range<R>(
        &self,
        start: usize,
        end: usize,
        scratch: &mut Vec<u8>,
        f: impl FnOnce([ArrayView2<'_, f32>; 3]) -> R,
    ) -> Result<R, TrainError> {
        match self {
            Self::Memory(m) => Ok(f([0, 1, 2].map(|i| m[i].slice(ndarray::s![start..end, ..])))),
            Self::Disk(d) => {
                let mut out = [0, 1, 2].map(|i| Array2::zeros((end - start, d.files[i].cols())));
                for (i, a) in out.iter_mut().enumerate() {
                    let data = a.as_slice_mut().unwrap_or(&mut []);
                    d.read(i, start, data, scratch)?;
                }
                Ok(f([0, 1, 2].map(|i| out[i].view())))
            }
        }
    }

    /// Calls `f` with each batch of `order` (`batch` rows each, the last one shorter) in
    /// turn, its rows normalized, while a reader thread gathers the next few
    /// batches, so that reading from disk overlaps the arithmetic. `f` returns
    /// `ControlFlow::Break` to stop early; the batches do not depend on the reading.
    pub fn for_each_batch(
        &self,
        order: &[usize],
        batch: usize,
        mut f: impl FnMut(usize, [Array2<f32>; 3]) -> Result<std::ops::ControlFlow<()>, TrainError>,
    ) -> Result<(), TrainError> {
        let batch = batch.max(1);
        std::thread::scope(|scope| {
            let (tx, rx) = std::sync::mpsc::sync_channel(READ_AHEAD);
            scope.spawn(move || {
                let mut scratch = Vec::new();
                for idx in order.chunks(batch) {
                    let rows = self.gather(idx, &mut scratch);
                    let failed = rows.is_err();
                    // A closed channel means the trainer stopped early.
                    if tx.send(rows).is_err() || failed {
                        break;
                    }
                }
            });
            for (b, rows) in rx.iter().enumerate() {
                if f(b, rows?)?.is_break() {
                    break;
                }
            }
            // Dropping the receiver here ends the reader at its next batch.
            Ok(())
        })
    }
}

impl DiskRows {
    /// Reads rows from `start` of matrix `i` into `out` (whole rows), checks and normalizes
    /// them.
    fn read(
        &self,
        i: usize,
        start: usize,
        out: &mut [f32],
        scratch: &mut Vec<u8>,
    ) -> Result<(), TrainError> {
        let path = &self.paths[i];
        self.files[i]
            .read_rows(start, out, scratch)
            .map_err(|source| {
                TrainError::Dataset(DatasetError::Npy {
                    path: path.clone(),
                    source,
                })
            })?;
        let cols = self.files[i].cols().max(1);
        for (k, row) in out.chunks_exact_mut(cols).enumerate() {
            if let Some(c) = row.iter().position(|v| !v.is_finite()) {
                return Err(TrainError::Dataset(DatasetError::NonFiniteCell {
                    path: path.clone(),
                    row: start + k,
                    column: c,
                    value: row[c],
                }));
            }
            normalize_row(row, &self.norms[i]);
        }
        Ok(())
    }
}

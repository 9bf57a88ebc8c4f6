//! The dataset folder: `header.json` beside six `.npy` matrices, written whole
//! ([`save_dataset`]) or as the rows are cut ([`DatasetFiles`]), each file atomically and the
//! header last; read whole ([`load_dataset`]) with every shape and cell checked.

use std::path::{Path, PathBuf};

use crate::io::atomic::write_atomic;
use crate::io::npy::{NpyRows, NpyStream};

use super::{
    DATASET_VERSION, Dataset, DatasetBuilder, DatasetError, DatasetHeader, Matrices, RowSink, Split,
};

/// The matrix files of a dataset folder (beside `header.json`).
pub const FILES: [&str; 6] = [
    "X_train.npy",
    "G_train.npy",
    "Y_train.npy",
    "X_val.npy",
    "G_val.npy",
    "Y_val.npy",
];

fn io_at(path: PathBuf) -> impl FnOnce(std::io::Error) -> DatasetError {
    move |source| DatasetError::Io { path, source }
}

/// A dataset folder being written as its rows are cut: each matrix goes to a temporary file
/// beside its name; [`DatasetFiles::finish`] writes the shapes, moves the six files into
/// place and then writes `header.json`. Dropped before that (an error on the way), it
/// removes its temporary files and leaves the folder as it was.
pub struct DatasetFiles {
    dir: PathBuf,
    streams: Vec<NpyStream>,
    /// The folder was made here (and is removed again, if empty, when nothing is kept).
    made_dir: bool,
}

impl DatasetFiles {
    /// Starts the folder `dir` (made if missing) for rows of `dx`, `dg` and `dy` columns.
    pub fn create(dir: &Path, (dx, dg, dy): (usize, usize, usize)) -> Result<Self, DatasetError> {
        let made_dir = !dir.exists();
        std::fs::create_dir_all(dir).map_err(io_at(dir.to_owned()))?;
        let streams = FILES
            .iter()
            .zip([dx, dg, dy, dx, dg, dy])
            .map(|(name, cols)| {
                let path = dir.join(name);
                NpyStream::create(&path, cols).map_err(io_at(path))
            })
            .collect::<Result<_, _>>()?;
        Ok(Self {
            dir: dir.to_owned(),
            streams,
            made_dir,
        })
    }

    /// Finishes the folder of a builder that wrote here: the matrices moved into place, then
    /// the header. Returns the header.
    pub fn finish(builder: DatasetBuilder<Self>) -> Result<DatasetHeader, DatasetError> {
        let (header, files) = builder.finish();
        files.finish_with(&header)?;
        Ok(header)
    }

    fn finish_with(mut self, header: &DatasetHeader) -> Result<(), DatasetError> {
        for (i, (stream, (rows, _))) in self.streams.iter().zip(file_shapes(header)).enumerate() {
            if stream.rows() != rows {
                return Err(DatasetError::HeaderField {
                    path: self.dir.join("header.json"),
                    field: if i < 3 {
                        "train_rows"
                    } else {
                        "validation_rows"
                    }
                    .to_owned(),
                    message: format!(
                        "{rows} rows, but {} holds {}",
                        stream.path().display(),
                        stream.rows()
                    ),
                });
            }
        }
        // From the first file moved into place, the folder is kept.
        self.made_dir = false;
        for stream in std::mem::take(&mut self.streams) {
            let path = stream.path().to_owned();
            stream.finish().map_err(io_at(path))?;
        }
        let path = self.dir.join("header.json");
        let json = serde_json::to_vec_pretty(header)
            .map_err(std::io::Error::other)
            .map_err(io_at(path.clone()))?;
        write_atomic(&path, &json).map_err(io_at(path))
    }
}

impl Drop for DatasetFiles {
    fn drop(&mut self) {
        // The unfinished files go first (each removes its temporary file), then the folder
        // if this made it and it is empty.
        self.streams.clear();
        if self.made_dir {
            let _ = std::fs::remove_dir(&self.dir);
        }
    }
}

impl RowSink for DatasetFiles {
    fn push(&mut self, split: Split, x: &[f32], g: &[f32], y: &[f32]) -> Result<(), DatasetError> {
        let first = match split {
            Split::Train => 0,
            Split::Validation => 3,
        };
        for (stream, data) in self.streams[first..first + 3].iter_mut().zip([x, g, y]) {
            stream.push(data).map_err(|source| DatasetError::Io {
                path: stream.path().to_owned(),
                source,
            })?;
        }
        Ok(())
    }
}

/// Writes a dataset folder (each file atomically, the header last).
pub fn save_dataset(dir: &Path, d: &Dataset) -> Result<(), DatasetError> {
    let h = &d.header;
    let (dx, dg, dy) = (h.x_columns.len(), h.g_columns.len(), h.y_columns.len());
    let mats = [
        (&d.train.x, dx),
        (&d.train.g, dg),
        (&d.train.y, dy),
        (&d.validation.x, dx),
        (&d.validation.g, dg),
        (&d.validation.y, dy),
    ];
    // Nothing the reader would refuse is written: every cell is checked before any file.
    for (name, &(data, cols)) in FILES.iter().zip(&mats) {
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(DatasetError::NonFiniteCell {
                path: dir.join(name),
                row: i / cols.max(1),
                column: i % cols.max(1),
                value: data[i],
            });
        }
    }
    let mut files = DatasetFiles::create(dir, (dx, dg, dy))?;
    files.push(Split::Train, &d.train.x, &d.train.g, &d.train.y)?;
    files.push(
        Split::Validation,
        &d.validation.x,
        &d.validation.g,
        &d.validation.y,
    )?;
    files.finish_with(h)
}

/// Reads and checks a dataset folder's `header.json` (version, layout, columns,
/// normalization), without the matrices.
pub fn load_header(dir: &Path) -> Result<DatasetHeader, DatasetError> {
    let path = dir.join("header.json");
    let text = std::fs::read_to_string(&path).map_err(io_at(path.clone()))?;
    let header: DatasetHeader =
        crate::io::json::from_str(&text).map_err(|source| DatasetError::Header {
            path: path.clone(),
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
        .map_err(
            |super::HeaderFieldError { field, message }| DatasetError::HeaderField {
                path,
                field,
                message,
            },
        )?;
    Ok(header)
}

/// Rows and columns the header gives each of [`FILES`].
#[must_use]
pub fn file_shapes(header: &DatasetHeader) -> [(usize, usize); 6] {
    let (dx, dg, dy) = (
        header.x_columns.len(),
        header.g_columns.len(),
        header.y_columns.len(),
    );
    let (t, v) = (header.train_rows, header.validation_rows);
    [(t, dx), (t, dg), (t, dy), (v, dx), (v, dg), (v, dy)]
}

/// Opens matrix `name` of the folder `dir` for reading by rows, checking its header and that
/// it has the `(rows, cols)` the dataset's header gives.
pub fn open_matrix(
    dir: &Path,
    name: &str,
    (rows, cols): (usize, usize),
) -> Result<NpyRows, DatasetError> {
    let path = dir.join(name);
    let file = std::fs::File::open(&path).map_err(io_at(path.clone()))?;
    let m = NpyRows::new(file).map_err(|source| DatasetError::Npy {
        path: path.clone(),
        source,
    })?;
    if (m.rows(), m.cols()) != (rows, cols) {
        return Err(DatasetError::Shape {
            path,
            found: (m.rows(), m.cols()),
            expected: (rows, cols),
        });
    }
    Ok(m)
}

/// Reads a dataset folder, checking every shape against the header and every cell.
pub fn load_dataset(dir: &Path) -> Result<Dataset, DatasetError> {
    let header = load_header(dir)?;
    let mut mats = Vec::new();
    let mut bytes = Vec::new();
    for (name, shape) in FILES.iter().zip(file_shapes(&header)) {
        let m = open_matrix(dir, name, shape)?;
        let mut data = vec![0.0; shape.0 * shape.1];
        m.read_rows(0, &mut data, &mut bytes)
            .map_err(|source| DatasetError::Npy {
                path: dir.join(name),
                source,
            })?;
        let cols = shape.1;
        // The cause, not the symptom: a NaN here would surface as a NaN loss epochs later.
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(DatasetError::NonFiniteCell {
                path: dir.join(name),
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

//! `NumPy` `.npy` matrices (version 1.0, little-endian f32, C order, 2-D): written whole or
//! streamed row by row with the shape patched in at the end, and read back.
//!
//! Every header this module writes is [`HEADER_BYTES`] long whatever the shape, so a streamed
//! file reserves it before the first row and is byte for byte the file [`write_npy`] gives.

use std::fs::File;
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::io::atomic::AtomicFile;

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
        found: u64,
    },
}

/// Length of every header written here: magic, version, length and the padded dictionary.
/// The longest dictionary (two 20-digit dimensions) is 90 bytes, so 128 always holds it.
pub const HEADER_BYTES: usize = 128;

/// The header of a `rows` x `cols` little-endian f32 matrix, [`HEADER_BYTES`] long.
#[must_use]
pub fn npy_header(rows: usize, cols: usize) -> [u8; HEADER_BYTES] {
    typed_header(f32::DESCR, rows, cols)
}

/// An element type a `.npy` file written here can hold.
pub trait NpyElement: Copy {
    /// Its `NumPy` type string (`<f4`, `<f8`, `<i8`).
    const DESCR: &'static str;
    /// Its little-endian bytes appended to `out`.
    fn put(self, out: &mut Vec<u8>);
}

impl NpyElement for f32 {
    const DESCR: &'static str = "<f4";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl NpyElement for f64 {
    const DESCR: &'static str = "<f8";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

impl NpyElement for i64 {
    const DESCR: &'static str = "<i8";
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
}

/// A whole `.npy` file of `rows` x `cols` values of any [`NpyElement`] (`data` row-major),
/// for small matrices written at once (the reader here takes f32 only).
#[must_use]
pub fn npy_bytes<T: NpyElement>(data: &[T], rows: usize, cols: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_BYTES + size_of_val(data));
    out.extend_from_slice(&typed_header(T::DESCR, rows, cols));
    for &v in data {
        v.put(&mut out);
    }
    out
}

fn typed_header(descr: &str, rows: usize, cols: usize) -> [u8; HEADER_BYTES] {
    let dict =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    let mut out = [b' '; HEADER_BYTES];
    out[..6].copy_from_slice(b"\x93NUMPY");
    out[6] = 1;
    out[7] = 0;
    // HEADER_BYTES - 10 = 118 fits the u16 length field.
    out[8..10].copy_from_slice(&((HEADER_BYTES - 10) as u16).to_le_bytes());
    out[10..10 + dict.len()].copy_from_slice(dict.as_bytes());
    out[HEADER_BYTES - 1] = b'\n';
    out
}

/// Writes a `.npy` of `rows` x `cols` (`data` row-major).
pub fn write_npy(w: &mut impl Write, data: &[f32], rows: usize, cols: usize) -> io::Result<()> {
    w.write_all(&npy_header(rows, cols))?;
    write_f32s(w, data)
}

fn write_f32s(w: &mut impl Write, data: &[f32]) -> io::Result<()> {
    let mut bytes = [0u8; 4096];
    for chunk in data.chunks(bytes.len() / 4) {
        for (b, v) in bytes.chunks_exact_mut(4).zip(chunk) {
            b.copy_from_slice(&v.to_le_bytes());
        }
        w.write_all(&bytes[..chunk.len() * 4])?;
    }
    Ok(())
}

/// A matrix written row by row to a temporary file beside its path; [`NpyStream::finish`]
/// writes the shape into the reserved header and moves the file into place atomically.
/// Dropped unfinished (an error on the way), it removes its temporary file and leaves any
/// earlier file at the path as it was.
pub struct NpyStream {
    file: Option<BufWriter<AtomicFile>>,
    path: PathBuf,
    cols: usize,
    rows: usize,
}

impl NpyStream {
    /// Starts `path` for rows of `cols` values.
    pub fn create(path: &Path, cols: usize) -> io::Result<Self> {
        let mut file = BufWriter::with_capacity(1 << 20, AtomicFile::create(path)?);
        file.write_all(&npy_header(0, cols))?;
        Ok(Self {
            file: Some(file),
            path: path.to_owned(),
            cols,
            rows: 0,
        })
    }

    /// The file it becomes.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Rows written so far.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Appends rows (`data.len()` a multiple of the column count).
    pub fn push(&mut self, data: &[f32]) -> io::Result<()> {
        let cols = self.cols.max(1);
        if !data.len().is_multiple_of(cols) {
            return Err(io::Error::other(format!(
                "{} values are not whole rows of {cols}",
                data.len()
            )));
        }
        let file = self.file.as_mut().ok_or_else(finished)?;
        write_f32s(file, data)?;
        self.rows += data.len() / cols;
        Ok(())
    }

    /// Writes the shape, makes the file durable and moves it to its path.
    pub fn finish(mut self) -> io::Result<()> {
        let file = self.file.take().ok_or_else(finished)?;
        let mut file = file.into_inner().map_err(io::IntoInnerError::into_error)?;
        file.seek(SeekFrom::Start(0))?;
        file.write_all(&npy_header(self.rows, self.cols))?;
        file.commit()
    }
}

fn finished() -> io::Error {
    io::Error::other("the .npy stream is already finished")
}

/// The shape in a `.npy` header, after checking it is one this module reads.
fn read_header(r: &mut impl Read) -> Result<(usize, usize), NpyError> {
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
    Ok((rows, cols))
}

fn data_bytes(rows: usize, cols: usize) -> Option<u64> {
    (rows as u64).checked_mul(cols as u64)?.checked_mul(4)
}

/// Reads a `.npy` written by [`write_npy`] (or numpy: `<f4`, C order, 2-D).
pub fn read_npy(r: &mut impl Read) -> Result<(Vec<f32>, usize, usize), NpyError> {
    let (rows, cols) = read_header(r)?;
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes).map_err(|source| NpyError::Read {
        what: "the .npy data",
        source,
    })?;
    if Some(bytes.len() as u64) != data_bytes(rows, cols) {
        return Err(NpyError::Truncated {
            rows,
            cols,
            found: bytes.len() as u64,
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

/// A `.npy` matrix read in row blocks at any position, without loading it whole.
#[derive(Debug)]
pub struct NpyRows {
    file: File,
    data_start: u64,
    rows: usize,
    cols: usize,
}

impl NpyRows {
    /// Reads `file`'s header and checks that the file holds all its rows.
    pub fn new(mut file: File) -> Result<Self, NpyError> {
        let (rows, cols) = read_header(&mut file)?;
        let data_start = file.stream_position().map_err(|source| NpyError::Read {
            what: "the .npy header",
            source,
        })?;
        let len = file
            .metadata()
            .map_err(|source| NpyError::Read {
                what: "the .npy file's length",
                source,
            })?
            .len();
        let found = len.saturating_sub(data_start);
        if Some(found) != data_bytes(rows, cols) {
            return Err(NpyError::Truncated { rows, cols, found });
        }
        Ok(Self {
            file,
            data_start,
            rows,
            cols,
        })
    }

    /// Rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns.
    #[must_use]
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Reads rows `start..start + out.len() / cols` into `out` (`bytes` is scratch).
    pub fn read_rows(
        &self,
        start: usize,
        out: &mut [f32],
        bytes: &mut Vec<u8>,
    ) -> Result<(), NpyError> {
        let cols = self.cols.max(1);
        let count = out.len() / cols;
        if start + count > self.rows || !out.len().is_multiple_of(cols) {
            return Err(NpyError::Read {
                what: "rows past the end of the .npy file",
                source: io::Error::from(io::ErrorKind::UnexpectedEof),
            });
        }
        bytes.resize(out.len() * 4, 0);
        let offset = self.data_start + (start * self.cols * 4) as u64;
        read_exact_at(&self.file, bytes, offset).map_err(|source| NpyError::Read {
            what: "the .npy data",
            source,
        })?;
        for (v, b) in out.iter_mut().zip(bytes.chunks_exact(4)) {
            *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        Ok(())
    }
}

#[cfg(unix)]
fn read_exact_at(file: &File, buf: &mut [u8], offset: u64) -> io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(file, buf, offset)
}

#[cfg(windows)]
fn read_exact_at(file: &File, mut buf: &mut [u8], mut offset: u64) -> io::Result<()> {
    use std::os::windows::fs::FileExt;
    while !buf.is_empty() {
        match file.seek_read(buf, offset) {
            Ok(0) => return Err(io::Error::from(io::ErrorKind::UnexpectedEof)),
            Ok(n) => {
                buf = &mut buf[n..];
                offset += n as u64;
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

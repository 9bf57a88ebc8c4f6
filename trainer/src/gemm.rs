//! The products of the MANN's expert layers at batch size (a few dozen rows against weight
//! matrices of a few MB), with AVX2/FMA kernels chosen at run time by `pulp`, split over
//! threads: forward `x . w` and input gradient `dy . w^T` by output columns (each thread
//! streams its share of the weights), weight gradient `x^T . dy` by output rows.
//!
//! ndarray's matrixmultiply packs the whole weight matrix on every call, which costs as much
//! as the arithmetic at batch 32, and its threads slow `dy . w^T` down. Here the weights are
//! packed a block of columns at a time into a buffer that stays in cache (a power-of-two row
//! stride would otherwise map every row of a tile to the same cache set), and `dy . w^T` is
//! dot products of rows in explicit vectors. Each output element is computed by one thread in
//! a fixed order, so results do not depend on the thread count. Figures:
//! `cargo run --release -p ringside_trainer --example bench_gemm` (README).

use std::sync::OnceLock;

use ndarray::{ArrayView2, ArrayViewMut2, Axis};
use pulp::{Arch, Simd, WithSimd};

/// Output columns of a micro-tile (two 8-lane vectors).
const NR: usize = 16;
/// Columns packed together from the weights (128: fewer page walks than 64, steadier on two
/// threads: 48-52 against 39-59 GFLOP/s here).
const NB: usize = 128;
/// Products smaller than this many multiply-adds are left to ndarray.
const MIN_WORK: usize = 1 << 18;

/// Threads used by the products: `MATMUL_NUM_THREADS` (as for ndarray's matrixmultiply),
/// default 1.
#[must_use]
pub fn threads() -> usize {
    static THREADS: OnceLock<usize> = OnceLock::new();
    *THREADS.get_or_init(|| {
        std::env::var("MATMUL_NUM_THREADS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(1usize)
            .clamp(1, 64)
    })
}

/// `out = a . b` for row-major `a`, and `b` either row-major with its columns a multiple of
/// 16 or the transpose of a row-major matrix with its columns a multiple of 4, and enough
/// work; otherwise `false`, `out` untouched, for the caller's fallback. `out` must already have shape `(a.rows, b.cols)`.
#[must_use]
pub fn matmul(a: ArrayView2<'_, f32>, b: ArrayView2<'_, f32>, out: ArrayViewMut2<'_, f32>) -> bool {
    matmul_on(threads(), a, b, out)
}

/// [`matmul`] on `threads` threads.
fn matmul_on(
    threads: usize,
    a: ArrayView2<'_, f32>,
    b: ArrayView2<'_, f32>,
    out: ArrayViewMut2<'_, f32>,
) -> bool {
    let (m, k) = a.dim();
    let n = b.ncols();
    if b.nrows() != k || out.dim() != (m, n) || m * n * k < MIN_WORK || m == 0 {
        return false;
    }
    if a.is_standard_layout() && b.t().is_standard_layout() && n.is_multiple_of(4) {
        // b = w^T with w (n x k) row-major: dot products of rows.
        let wt = b.reversed_axes();
        let (Some(a), Some(w)) = (a.to_slice(), wt.to_slice()) else {
            return false;
        };
        split_columns(threads, out, n, 4, |col0, part| {
            Arch::new().dispatch(RowsDotRows {
                a,
                w,
                k,
                col0,
                out: part,
            });
        });
        return true;
    }
    if b.is_standard_layout() && n.is_multiple_of(NR) {
        let b = b.as_slice().unwrap_or(&[]);
        if a.is_standard_layout() {
            // x . w: split by columns, so each thread streams its share of the weights.
            let panels = pack_rows(&a);
            split_columns(threads, out, n, NR, |col0, part| {
                through_buffer(part, |width, buf| {
                    Arch::new().dispatch(RowsTimesB {
                        panels: &panels,
                        rows: m,
                        b,
                        k,
                        n,
                        col0,
                        width,
                        sink: |i: usize, at: usize, values: &[f32; NR]| {
                            buf[i * width + at..i * width + at + NR].copy_from_slice(values);
                        },
                    });
                });
            });
            return true;
        }
        if a.t().is_standard_layout() && threads > 1 {
            // x^T . dy: split by rows (a short reduction, a large output written once). On
            // one thread matrixmultiply does this one a little faster (35 against 31 GFLOP/s).
            let Some(out) = out.into_slice() else {
                return false;
            };
            let per = rows_per_part(m, threads);
            let parts: Vec<(usize, &mut [f32])> = out
                .chunks_mut(per * n)
                .enumerate()
                .map(|(t, chunk)| (t * per, chunk))
                .collect();
            parallel(parts, |(row0, chunk)| {
                let rows = chunk.len() / n;
                let panels = pack_rows(&a.slice(ndarray::s![row0..row0 + rows, ..]));
                Arch::new().dispatch(RowsTimesB {
                    panels: &panels,
                    rows,
                    b,
                    k,
                    n,
                    col0: 0,
                    width: n,
                    sink: |i: usize, at: usize, values: &[f32; NR]| {
                        chunk[i * n + at..i * n + at + NR].copy_from_slice(values);
                    },
                });
            });
            return true;
        }
    }
    false
}

/// The weight gradient `x^T . dy` consumed as it is made: each finished 16-wide piece of a
/// row goes straight to `update(w, g, m, v)` with the same piece of the weights and their
/// optimizer moments (`w`, `m`, `v` row-major like the gradient, `x.ncols() x dy.ncols()`),
/// so the gradient is never stored and the optimizer's pass over the weights runs while
/// the products are computed. The updated weights are also written to `packed`, the layout
/// [`matmul_packed`] reads, for the next forward pass. Split by rows over `threads` (1 or
/// more; on one thread this is 3 % faster per training step than matrixmultiply's product
/// and a separate update pass: 906 -> 936 samples/s in `bench_train`). `false` when
/// `threads` is 0 or the shapes do not fit, with nothing changed.
#[must_use]
pub fn weight_gradient_update(
    threads: usize,
    x: ArrayView2<'_, f32>,
    dy: ArrayView2<'_, f32>,
    (w, m, v): (&mut [f32], &mut [f32], &mut [f32]),
    update: &(impl Fn(&mut [f32], &[f32], &mut [f32], &mut [f32]) + Sync),
    packed: &mut PackedWeights,
) -> bool {
    let (batch, rows) = x.dim();
    let n = dy.ncols();
    if threads == 0
        || dy.nrows() != batch
        || !n.is_multiple_of(NR)
        || !dy.is_standard_layout()
        || w.len() != rows * n
        || m.len() != w.len()
        || v.len() != w.len()
        || rows * n * batch < MIN_WORK
    {
        return false;
    }
    let a = x.t();
    // dy packed once as 16-column tiles (`batch x 16` each), shared by the threads.
    let dy = dy.as_slice().unwrap_or(&[]);
    let mut tiles = vec![0.0_f32; batch * n];
    pack_tiles(dy, (batch, n), (0, n), &mut tiles);
    let per = rows_per_part(rows, threads);
    packed.reshape(rows, n, per);
    let parts: Vec<_> = w
        .chunks_mut(per * n)
        .zip(m.chunks_mut(per * n))
        .zip(v.chunks_mut(per * n))
        .zip(packed.parts.iter_mut())
        .map(|(((w, m), v), (row0, p))| (*row0, w, m, v, p))
        .collect();
    parallel(parts, |(row0, w, m, v, p)| {
        let count = w.len() / n;
        let panels = pack_rows(&a.slice(ndarray::s![row0..row0 + count, ..]));
        Arch::new().dispatch(RowsTimesTiles {
            panels: &panels,
            rows: count,
            tiles: &tiles,
            k: batch,
            sink: |i: usize, at: usize, g: &[f32; NR]| {
                let span = i * n + at..i * n + at + NR;
                update(
                    &mut w[span.clone()],
                    g,
                    &mut m[span.clone()],
                    &mut v[span.clone()],
                );
                let to = (at / NR) * count * NR + i * NR;
                p[to..to + NR].copy_from_slice(&w[span]);
            },
        });
    });
    true
}

/// Rows per thread when a product is split by rows: whole micro-tile blocks (the split
/// [`PackedWeights`] records).
fn rows_per_part(rows: usize, threads: usize) -> usize {
    rows.div_ceil(threads).next_multiple_of(MR)
}

/// A weight matrix (`rows x n`) laid out for [`matmul_packed`]: split by rows into the
/// parts [`weight_gradient_update`] gives its threads, each part stored as 16-column tiles
/// (`count x 16`, row-major), so the forward product reads every tile contiguously.
#[derive(Clone, Debug, Default)]
pub struct PackedWeights {
    rows: usize,
    n: usize,
    /// First row of each part and its tiles.
    parts: Vec<(usize, Vec<f32>)>,
}

impl PackedWeights {
    /// Sizes the parts for a `rows x n` matrix split every `per` rows.
    fn reshape(&mut self, rows: usize, n: usize, per: usize) {
        let layout: Vec<(usize, usize)> = (0..rows)
            .step_by(per.max(1))
            .map(|r0| (r0, per.min(rows - r0)))
            .collect();
        let same = self.rows == rows
            && self.n == n
            && self.parts.len() == layout.len()
            && self
                .parts
                .iter()
                .zip(&layout)
                .all(|((r0, p), (l0, c))| r0 == l0 && p.len() == c * n);
        if !same {
            self.rows = rows;
            self.n = n;
            self.parts = layout
                .into_iter()
                .map(|(r0, c)| (r0, vec![0.0; c * n]))
                .collect();
        }
    }

    /// Shape `(rows, n)` of the matrix held.
    #[must_use]
    pub fn dim(&self) -> (usize, usize) {
        (self.rows, self.n)
    }
}

/// `out = a . w` with `w` given packed (see [`PackedWeights`]), split by columns over
/// [`threads`]; `false` when the shapes do not match.
#[must_use]
pub fn matmul_packed(
    a: ArrayView2<'_, f32>,
    w: &PackedWeights,
    out: ArrayViewMut2<'_, f32>,
) -> bool {
    let (m, k) = a.dim();
    let n = w.n;
    if w.rows != k || out.dim() != (m, n) || !a.is_standard_layout() || w.parts.is_empty() || m == 0
    {
        return false;
    }
    let panels = pack_rows(&a);
    split_columns(threads(), out, n, NR, |col0, part| {
        through_buffer(part, |width, buf| {
            Arch::new().dispatch(RowsTimesPacked {
                panels: &panels,
                rows: m,
                k,
                n,
                parts: &w.parts,
                col0,
                width,
                out: buf,
            });
        });
    });
    true
}

/// `out = a . w[:, col0..col0 + width]` from packed row panels of `a` and packed `w` (`n`
/// columns in all).
struct RowsTimesPacked<'a> {
    panels: &'a [f32],
    rows: usize,
    k: usize,
    n: usize,
    parts: &'a [(usize, Vec<f32>)],
    col0: usize,
    width: usize,
    out: &'a mut [f32],
}

impl WithSimd for RowsTimesPacked<'_> {
    type Output = ();

    // pulp compiles this with AVX2/FMA only if it (and the kernel) inline into its dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let Self {
            panels,
            rows,
            k,
            n,
            parts,
            col0,
            width,
            out,
        } = self;
        for t in 0..width / NR {
            let tile_index = col0 / NR + t;
            for (block, panel) in panels.chunks_exact(k * MR).enumerate() {
                let mut acc = [[0.0_f32; NR]; MR];
                for (row0, p) in parts {
                    let count = p.len() / n;
                    micro_tile_acc(
                        &panel[row0 * MR..(row0 + count) * MR],
                        &p[tile_index * count * NR..(tile_index + 1) * count * NR],
                        &mut acc,
                    );
                }
                for_rows(&acc, block, rows, |i, values| {
                    out[i * width + t * NR..i * width + (t + 1) * NR].copy_from_slice(values);
                });
            }
        }
    }
}

/// `a . b` with `b` already packed as 16-column tiles, a block of 6 output rows at a time
/// across all columns, each finished piece handed to `sink(row, column, values)`: the sink
/// sees rows in order, so what it updates streams through memory.
struct RowsTimesTiles<'a, Sk> {
    panels: &'a [f32],
    rows: usize,
    tiles: &'a [f32],
    k: usize,
    sink: Sk,
}

impl<Sk: FnMut(usize, usize, &[f32; NR])> WithSimd for RowsTimesTiles<'_, Sk> {
    type Output = ();

    // pulp compiles this with AVX2/FMA only if it (and the kernel) inline into its dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let Self {
            panels,
            rows,
            tiles,
            k,
            mut sink,
        } = self;
        let mut tile = [[0.0_f32; NR]; MR];
        for (block, panel) in panels.chunks_exact(k * MR).enumerate() {
            for (t, tile_b) in tiles.chunks_exact(k * NR).enumerate() {
                micro_tile(panel, tile_b, &mut tile);
                for_rows(&tile, block, rows, |i, values| sink(i, t * NR, values));
            }
        }
    }
}

/// Reduction length per pass of [`RowsDotRows`] (its rows of `a` stay in L2).
const KC: usize = 1024;

/// `out[:, c] = a . w[col0 + c, :]^T` for every column `c` of `out`: dot products of 3 rows
/// of `a` with 4 rows of `w` at a time, in explicit vectors (the autovectorizer does not
/// find this one).
struct RowsDotRows<'a, 'o> {
    a: &'a [f32],
    w: &'a [f32],
    k: usize,
    col0: usize,
    out: ArrayViewMut2<'o, f32>,
}

impl WithSimd for RowsDotRows<'_, '_> {
    type Output = ();

    // pulp compiles this with AVX2/FMA only if it inlines into its dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let Self {
            a,
            w,
            k,
            col0,
            mut out,
        } = self;
        let (m, width) = out.dim();
        out.fill(0.0);
        let mut k0 = 0;
        while k0 < k {
            let kc = KC.min(k - k0);
            for i in (0..width).step_by(4) {
                let wrows: [&[f32]; 4] = std::array::from_fn(|c| {
                    let row = col0 + i + c;
                    &w[row * k + k0..row * k + k0 + kc]
                });
                let mut r = 0;
                while r < m {
                    let rows = (m - r).min(3);
                    // Short blocks repeat their last row; only `rows` results are kept.
                    let arows: [&[f32]; 3] = std::array::from_fn(|q| {
                        let row = r + q.min(rows - 1);
                        &a[row * k + k0..row * k + k0 + kc]
                    });
                    let sums = dots_3x4(simd, arows, wrows);
                    for (q, row_sums) in sums.iter().enumerate().take(rows) {
                        for (c, v) in row_sums.iter().enumerate() {
                            out[[r + q, i + c]] += *v;
                        }
                    }
                    r += rows;
                }
            }
            k0 += kc;
        }
    }
}

/// Dot products of 3 rows with 4 rows, all of one length.
#[allow(clippy::inline_always)]
#[inline(always)]
fn dots_3x4<S: Simd>(simd: S, a: [&[f32]; 3], w: [&[f32]; 4]) -> [[f32; 4]; 3] {
    let x = a.map(|row| S::as_simd_f32s(row));
    let y = w.map(|row| S::as_simd_f32s(row));
    let mut acc = [simd.splat_f32s(0.0); 12];
    for j in 0..x[0].0.len() {
        let xv = [x[0].0[j], x[1].0[j], x[2].0[j]];
        let yv = [y[0].0[j], y[1].0[j], y[2].0[j], y[3].0[j]];
        for q in 0..3 {
            for c in 0..4 {
                acc[q * 4 + c] = simd.mul_add_f32s(xv[q], yv[c], acc[q * 4 + c]);
            }
        }
    }
    let mut out = [[0.0_f32; 4]; 3];
    for (q, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            let tail: f32 = x[q].1.iter().zip(y[c].1).map(|(p, r)| p * r).sum();
            *v = simd.reduce_sum_f32s(acc[q * 4 + c]) + tail;
        }
    }
    out
}

/// Splits `out` by columns (in multiples of `align`) over `threads` and runs `work` on each
/// part with its first column.
fn split_columns(
    threads: usize,
    out: ArrayViewMut2<'_, f32>,
    n: usize,
    align: usize,
    work: impl Fn(usize, ArrayViewMut2<'_, f32>) + Sync,
) {
    let t = threads.min(n / align).max(1);
    let units = n / align;
    let mut parts = Vec::with_capacity(t);
    let mut rest = out;
    let mut start = 0;
    for i in 0..t {
        let end = if i + 1 == t {
            n
        } else {
            (units * (i + 1) / t) * align
        };
        let (head, tail) = rest.split_at(Axis(1), end - start);
        parts.push((start, head));
        rest = tail;
        start = end;
    }
    parallel(parts, |(col0, part)| work(col0, part));
}

/// Runs `work` on every part: the first on the calling thread, the others on a pool of
/// `threads - 1` named threads that lives as long as the process (spawning threads per call
/// cost about 40 us each here, ten times a training step). A panic in any part is passed on.
pub(crate) fn parallel<T: Send>(parts: Vec<T>, work: impl Fn(T) + Sync) {
    let mut parts = parts.into_iter();
    let Some(first) = parts.next() else {
        return;
    };
    let rest: Vec<T> = parts.collect();
    if rest.is_empty() {
        work(first);
        return;
    }
    if let Some(pool) = pool() {
        pool.in_place_scope(|s| {
            for part in rest {
                let work = &work;
                s.spawn(move |_| work(part));
            }
            work(first);
        });
    } else {
        work(first);
        for part in rest {
            work(part);
        }
    }
}

/// The worker threads behind [`parallel`]; `None` (work runs on the caller) if the
/// operating system refuses them.
fn pool() -> Option<&'static rayon::ThreadPool> {
    static POOL: OnceLock<Option<rayon::ThreadPool>> = OnceLock::new();
    POOL.get_or_init(|| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads().saturating_sub(1).max(1))
            .thread_name(|i| format!("ringside-gemm-{i}"))
            .build()
            .map_err(|e| log::warn!("no GEMM threads ({e}); running on one"))
            .ok()
    })
    .as_ref()
}

/// Runs `fill(width, buf)` on a row-major buffer the shape of `part` (a column block of a
/// row-major matrix, whose rows are contiguous), then copies it into `part` row by row.
fn through_buffer(mut part: ArrayViewMut2<'_, f32>, fill: impl FnOnce(usize, &mut [f32])) {
    let width = part.ncols();
    let mut buf = vec![0.0_f32; part.nrows() * width];
    fill(width, &mut buf);
    for (mut row, values) in part.rows_mut().into_iter().zip(buf.chunks_exact(width)) {
        if let Some(row) = row.as_slice_mut() {
            row.copy_from_slice(values);
        } else {
            row.iter_mut().zip(values).for_each(|(d, v)| *d = *v);
        }
    }
}

/// Rows of `a` in panels of 6: `panel[block][kk * 6 + r] = a[block * 6 + r, kk]`, the last
/// panel padded with zeros.
fn pack_rows(a: &ArrayView2<'_, f32>) -> Vec<f32> {
    let (m, k) = a.dim();
    let blocks = m.div_ceil(MR);
    let mut panels = vec![0.0_f32; blocks * k * MR];
    for (i, row) in a.rows().into_iter().enumerate() {
        let base = (i / MR) * k * MR + i % MR;
        for (dst, v) in panels[base..].iter_mut().step_by(MR).zip(row) {
            *dst = *v;
        }
    }
    panels
}

/// Rows per micro-tile of `a . b` (12 accumulators of 8 lanes).
const MR: usize = 6;

/// `a . b[:, col0..col0 + width]` from packed row panels of `a`, each finished 16-column piece
/// of a row handed to `sink(row, column, values)` (columns counted from `col0`).
struct RowsTimesB<'a, Sk> {
    panels: &'a [f32],
    rows: usize,
    b: &'a [f32],
    k: usize,
    n: usize,
    col0: usize,
    width: usize,
    sink: Sk,
}

impl<Sk: FnMut(usize, usize, &[f32; NR])> WithSimd for RowsTimesB<'_, Sk> {
    type Output = ();

    // pulp compiles this with AVX2/FMA only if it (and the kernel) inline into its dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let Self {
            panels,
            rows,
            b,
            k,
            n,
            col0,
            width,
            mut sink,
        } = self;
        let mut packed = vec![0.0_f32; k * NB];
        let mut tile = [[0.0_f32; NR]; MR];
        let mut j0 = 0;
        while j0 < width {
            let nb = NB.min(width - j0);
            pack_tiles(b, (k, n), (col0 + j0, nb), &mut packed);
            for t in 0..nb / NR {
                let tile_b = &packed[t * k * NR..(t + 1) * k * NR];
                for (block, panel) in panels.chunks_exact(k * MR).enumerate() {
                    micro_tile(panel, tile_b, &mut tile);
                    for_rows(&tile, block, rows, |i, values| sink(i, j0 + t * NR, values));
                }
            }
            j0 += nb;
        }
    }
}

/// Columns `c0..c0 + width` of a row-major `k x n` matrix `b` as 16-column tiles, each
/// `k x 16` row-major, one after another at the start of `out`.
#[allow(clippy::inline_always)]
#[inline(always)]
fn pack_tiles(b: &[f32], (k, n): (usize, usize), (c0, width): (usize, usize), out: &mut [f32]) {
    for kk in 0..k {
        let src = &b[kk * n + c0..kk * n + c0 + width];
        for (t, chunk) in src.chunks_exact(NR).enumerate() {
            out[t * k * NR + kk * NR..t * k * NR + kk * NR + NR].copy_from_slice(chunk);
        }
    }
}

/// Hands each row of a finished micro-tile of row block `block` to `emit(row, values)`,
/// leaving out the padding rows at or past `rows`.
#[allow(clippy::inline_always)]
#[inline(always)]
fn for_rows(
    tile: &[[f32; NR]; MR],
    block: usize,
    rows: usize,
    mut emit: impl FnMut(usize, &[f32; NR]),
) {
    for (r, values) in tile.iter().enumerate() {
        let i = block * MR + r;
        if i >= rows {
            break;
        }
        emit(i, values);
    }
}

/// `tile = panel^T . tile_b` over the whole reduction: `panel` is `k x MR`, `tile_b` `k x NR`.
#[allow(clippy::inline_always)]
#[inline(always)]
fn micro_tile(panel: &[f32], tile_b: &[f32], tile: &mut [[f32; NR]; MR]) {
    *tile = [[0.0_f32; NR]; MR];
    micro_tile_acc(panel, tile_b, tile);
}

/// `acc += panel^T . tile_b` (shapes as [`micro_tile`]).
#[allow(clippy::inline_always)]
#[inline(always)]
fn micro_tile_acc(panel: &[f32], tile_b: &[f32], tile: &mut [[f32; NR]; MR]) {
    let mut acc = *tile;
    for (a, brow) in panel.chunks_exact(MR).zip(tile_b.chunks_exact(NR)) {
        for r in 0..MR {
            for c in 0..NR {
                acc[r][c] = a[r].mul_add(brow[c], acc[r][c]);
            }
        }
    }
    *tile = acc;
}

#[cfg(test)]
mod tests {
    use super::{PackedWeights, matmul_on, matmul_packed, weight_gradient_update};
    use ndarray::Array2;
    use ndarray::linalg::general_mat_mul;

    fn filled(r: usize, c: usize, seed: u32) -> Array2<f32> {
        Array2::from_shape_fn((r, c), |(i, j)| {
            let h = (i as u32 * 7919 + j as u32 * 104_729 + seed).wrapping_mul(2_654_435_761);
            (h >> 8) as f32 / (1 << 24) as f32 - 0.5
        })
    }

    /// The kernels agree with ndarray's product to float rounding in all three layouts,
    /// including a row count that is not a multiple of the micro-tile and a column count that
    /// is not a multiple of the packing block; shapes they do not take are refused.
    #[test]
    fn kernels_match_the_reference_product() {
        for (m, k, n) in [(32, 400, 4096), (7, 96, 2800), (13, 512, 1024)] {
            let a = filled(m, k, 1);
            let b = filled(k, n, 2);
            let mut want = Array2::zeros((m, n));
            general_mat_mul(1.0, &a, &b, 0.0, &mut want);
            let check = |got: &Array2<f32>, what: &str| {
                let worst = got
                    .iter()
                    .zip(&want)
                    .map(|(g, w)| (g - w).abs())
                    .fold(0.0_f32, f32::max);
                assert!(worst < 1e-4 * k as f32, "{what} {m}x{k}x{n}: {worst}");
            };
            for threads in [1, 2] {
                let mut got = Array2::zeros((m, n));
                assert!(matmul_on(threads, a.view(), b.view(), got.view_mut()));
                check(&got, "a.b");
                let bt = b.t().as_standard_layout().into_owned();
                let mut got = Array2::zeros((m, n));
                assert!(matmul_on(threads, a.view(), bt.t(), got.view_mut()));
                check(&got, "a.b^T");
                // On one thread a^T.b is left to matrixmultiply.
                let at = a.t().as_standard_layout().into_owned();
                let mut got = Array2::zeros((m, n));
                assert_eq!(
                    matmul_on(threads, at.t(), b.view(), got.view_mut()),
                    threads > 1
                );
                if threads > 1 {
                    check(&got, "a^T.b");
                }
                let cut = ndarray::s![.., ..n - 8];
                let mut got = Array2::zeros((m, n - 8));
                assert!(!matmul_on(threads, a.view(), b.slice(cut), got.view_mut()));
            }
        }
    }

    /// The fused weight-gradient update hands every element its own gradient exactly once:
    /// the same result as forming `x^T . dy` and then updating, on 1, 2 and 3 threads and with
    /// a row count that is not a multiple of the micro-tile; its packed copy of the updated
    /// weights gives the same forward product as the weights themselves.
    #[test]
    fn fused_update_sees_each_gradient_once() {
        let (batch, rows, n) = (32, 70, 2048);
        let x = filled(batch, rows, 3);
        let dy = filled(batch, n, 4);
        let mut g = Array2::zeros((rows, n));
        general_mat_mul(1.0, &x.t(), &dy, 0.0, &mut g);
        let update = |w: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]| {
            for (((w, g), m), v) in w.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
                *w -= 0.5 * g;
                *m += g;
                *v += 1.0;
            }
        };
        for threads in [1, 2, 3] {
            let mut w = filled(rows, n, 5).into_raw_vec_and_offset().0;
            let start = w.clone();
            let (mut m, mut v) = (vec![0.0_f32; rows * n], vec![0.0_f32; rows * n]);
            let mut packed = PackedWeights::default();
            assert!(weight_gradient_update(
                threads,
                x.view(),
                dy.view(),
                (&mut w, &mut m, &mut v),
                &update,
                &mut packed
            ));
            // The packed copy is the updated weights: the forward product from it matches.
            let inputs = filled(9, rows, 6);
            let w_now = Array2::from_shape_vec((rows, n), w.clone()).unwrap();
            let mut want = Array2::zeros((9, n));
            general_mat_mul(1.0, &inputs, &w_now, 0.0, &mut want);
            let mut got = Array2::zeros((9, n));
            assert!(matmul_packed(inputs.view(), &packed, got.view_mut()));
            let off = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0_f32, f32::max);
            assert!(off < 1e-4 * rows as f32, "packed product off by {off}");
            let g = g.as_slice().unwrap();
            let worst = (0..rows * n)
                .map(|i| {
                    (m[i] - g[i])
                        .abs()
                        .max((w[i] - (start[i] - 0.5 * g[i])).abs())
                })
                .fold(0.0_f32, f32::max);
            assert!(worst < 1e-4 * batch as f32, "{threads} threads: {worst}");
            assert!(
                v.iter().all(|c| *c == 1.0),
                "an element updated other than once"
            );
        }
        let (mut w, mut m, mut v) = (
            vec![0.0; rows * n],
            vec![0.0; rows * n],
            vec![0.0; rows * n],
        );
        assert!(!weight_gradient_update(
            0,
            x.view(),
            dy.view(),
            (&mut w, &mut m, &mut v),
            &update,
            &mut PackedWeights::default()
        ));
    }
}

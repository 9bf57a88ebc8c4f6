//! The products of the MANN's expert layers at batch size (a few dozen rows against weight
//! matrices of a few MB), with kernels chosen at run time by `pulp` (AVX-512, AVX2/FMA,
//! NEON or scalar; [`machine`] says which), split over
//! threads: forward `x . w` and input gradient `dy . w^T` by output columns (each thread
//! streams its share of the weights), weight gradient `x^T . dy` by output rows.
//!
//! ndarray's matrixmultiply packs the whole weight matrix on every call, which costs as much
//! as the arithmetic at batch 32, and its threads slow `dy . w^T` down. Here the weights are
//! packed a block of columns at a time into a buffer that stays in cache (a power-of-two row
//! stride would otherwise map every row of a tile to the same cache set), and `dy . w^T` is
//! rows of `w` broadcast against `dy^T` on 16 lanes, dot products of rows on narrower
//! vectors. Each output element is computed by one thread in
//! a fixed order, so results do not depend on the thread count. Figures:
//! `cargo run --release -p ringside_trainer --example bench_gemm` (docs/benchmarks.md).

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

/// The instruction set the kernels run on: the best this CPU has, or the one named by
/// `RINGSIDE_SIMD` (`v4` AVX-512, `v3` AVX2/FMA, `scalar`; to compare levels on one
/// machine) where the CPU has it.
#[must_use]
pub fn arch() -> Arch {
    static ARCH: OnceLock<Arch> = OnceLock::new();
    *ARCH.get_or_init(|| {
        let wanted = std::env::var("RINGSIDE_SIMD").unwrap_or_default();
        levels()
            .into_iter()
            .find(|(name, _)| *name == wanted)
            .map_or_else(Arch::new, |(_, arch)| arch)
    })
}

/// The instruction sets this CPU runs, best first, with their `RINGSIDE_SIMD` names.
#[must_use]
pub fn levels() -> Vec<(&'static str, Arch)> {
    let mut levels = Vec::new();
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(simd) = pulp::x86::V4::try_new() {
            levels.push(("v4", Arch::V4(simd)));
        }
        if let Some(simd) = pulp::x86::V3::try_new() {
            levels.push(("v3", Arch::V3(simd)));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    levels.push(("native", Arch::new()));
    levels.push(("scalar", Arch::Scalar));
    levels
}

/// The CPU (Linux: `/proc/cpuinfo`'s model name) and the instruction set the kernels
/// dispatch to on it, for benchmark output: `Intel(R) Xeon(R) ..., kernels pulp::x86::v4::V4
/// (16 f32 lanes)`.
#[must_use]
pub fn machine() -> String {
    struct Level;
    impl WithSimd for Level {
        type Output = (&'static str, usize);
        fn with_simd<S: Simd>(self, _simd: S) -> Self::Output {
            (std::any::type_name::<S>(), S::F32_LANES)
        }
    }
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, name)| name.trim().to_owned())
        })
        .unwrap_or_else(|| format!("{} CPU", std::env::consts::ARCH));
    let (level, lanes) = arch().dispatch(Level);
    format!("{cpu}, kernels {level} ({lanes} f32 lanes)")
}

/// `out = a . b` for row-major `a`, and `b` either row-major (any width: a last partial
/// tile is padded) or the transpose of a row-major matrix with its columns a multiple of 4,
/// and enough work; otherwise `false`, `out` untouched, for the caller's fallback. `out`
/// must already have shape `(a.rows, b.cols)`.
#[must_use]
pub fn matmul(a: ArrayView2<'_, f32>, b: ArrayView2<'_, f32>, out: ArrayViewMut2<'_, f32>) -> bool {
    matmul_on((threads(), arch()), a, b, out)
}

/// [`matmul`] on `threads` threads and instruction set `arch`.
fn matmul_on(
    (threads, arch): (usize, Arch),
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
        if lanes(arch) == NR {
            // 16 lanes: a^T in tiles of 16 rows (`k x 16` each, zero padded), shared by the
            // threads; each thread broadcasts its rows of w against them.
            with_scratch(m.div_ceil(NR) * k * NR, |a_t| {
                if !m.is_multiple_of(NR) {
                    // The padding rows of the last tile.
                    a_t[(m / NR) * k * NR..].fill(0.0);
                }
                // Sixteen rows at a time, each line of the tile written whole (a row at a
                // time wrote every float to a different line: 1.3 % of a step's samples).
                for (rows16, tile) in a.chunks(k * NR).zip(a_t.chunks_exact_mut(k * NR)) {
                    let rows: Vec<&[f32]> = rows16.chunks_exact(k).collect();
                    for (j, line) in tile.chunks_exact_mut(NR).enumerate() {
                        for (dst, row) in line.iter_mut().zip(&rows) {
                            *dst = row[j];
                        }
                    }
                }
                let a_t = &*a_t;
                split_columns(threads, out, n, 4, |col0, part| {
                    through_buffer(part, |width, buf| {
                        arch.dispatch(WeightRowsTimesTiles {
                            w,
                            k,
                            col0,
                            a_t,
                            rows: m,
                            width,
                            out: buf,
                        });
                    });
                });
            });
            return true;
        }
        split_columns(threads, out, n, 4, |col0, part| {
            arch.dispatch(RowsDotRows {
                a,
                w,
                k,
                col0,
                out: part,
            });
        });
        return true;
    }
    if b.is_standard_layout() {
        let b = b.as_slice().unwrap_or(&[]);
        if a.is_standard_layout() {
            // x . w: split by columns, so each thread streams its share of the weights.
            let micro = Micro::forward(arch);
            let panels = pack_rows(&a, micro.rows);
            split_columns(threads, out, n, NR, |col0, part| {
                through_buffer(part, |width, buf| {
                    with_scratch(micro.packed_len(k), |packed| {
                        arch.dispatch(RowsTimesB {
                            micro,
                            packed,
                            panels: &panels,
                            rows: m,
                            b,
                            k,
                            n,
                            col0,
                            width,
                            sink: |i: usize, at: usize, values: &[f32; NR]| {
                                put_tile(&mut buf[i * width + at..(i + 1) * width], values);
                            },
                        });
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
            // The weight gradient's shape: the reduction is the batch.
            let micro = Micro::gradient(arch);
            let per = rows_per_part(m, threads, micro.rows);
            let parts: Vec<(usize, &mut [f32])> = out
                .chunks_mut(per * n)
                .enumerate()
                .map(|(t, chunk)| (t * per, chunk))
                .collect();
            parallel(parts, |(row0, chunk)| {
                let rows = chunk.len() / n;
                let panels = pack_rows(&a.slice(ndarray::s![row0..row0 + rows, ..]), micro.rows);
                with_scratch(micro.packed_len(k), |packed| {
                    arch.dispatch(RowsTimesB {
                        micro,
                        packed,
                        panels: &panels,
                        rows,
                        b,
                        k,
                        n,
                        col0: 0,
                        width: n,
                        sink: |i: usize, at: usize, values: &[f32; NR]| {
                            put_tile(&mut chunk[i * n + at..(i + 1) * n], values);
                        },
                    });
                });
            });
            return true;
        }
    }
    false
}

/// The weight gradient `x^T . dy` consumed as it is made: each finished block of rows goes
/// straight to `update(offset, (w, g, m, v))` with the same rows of the weights and their
/// optimizer moments (`w`, `m`, `v` row-major like the gradient, `x.ncols() x dy.ncols()`;
/// the moments of any element type; `offset` the index of the rows' first element),
/// so the gradient is never stored and the optimizer's pass over the weights runs while
/// the products are computed. (An earlier version also left the updated weights packed for
/// the next forward product; writing that copy cost more than the forward's own packing of
/// cached blocks: 2,145-2,184 against 2,642-2,650 samples/s on an AVX-512 Xeon.) Split by
/// rows over `threads` (1 or more; on one thread this is 3 % faster per training step than
/// matrixmultiply's product and a separate update pass: 906 -> 936 samples/s on Zen 1).
/// `false` when
/// `threads` is 0 or the shapes do not fit, with nothing changed.
#[must_use]
pub fn weight_gradient_update<M: Send + Sync>(
    threads: usize,
    x: ArrayView2<'_, f32>,
    dy: ArrayView2<'_, f32>,
    moments: (&mut [f32], &mut [M], &mut [M]),
    update: &(impl Fn(usize, Rows<'_, M>) + Sync),
) -> bool {
    weight_gradient_update_on((threads, arch()), x, dy, moments, update)
}

/// [`weight_gradient_update`] on instruction set `arch`.
fn weight_gradient_update_on<M: Send + Sync>(
    (threads, arch): (usize, Arch),
    x: ArrayView2<'_, f32>,
    dy: ArrayView2<'_, f32>,
    (w, m, v): (&mut [f32], &mut [M], &mut [M]),
    update: &(impl Fn(usize, Rows<'_, M>) + Sync),
) -> bool {
    let (batch, rows) = x.dim();
    let n = dy.ncols();
    if threads == 0
        || dy.nrows() != batch
        || !dy.is_standard_layout()
        || w.len() != rows * n
        || m.len() != w.len()
        || v.len() != w.len()
        || rows * n * batch < MIN_WORK
    {
        return false;
    }
    let a = x.t();
    // dy packed once as 16-column tiles (`batch x 16` each, the last zero padded), shared
    // by the threads.
    let dy = dy.as_slice().unwrap_or(&[]);
    with_scratch(batch * n.next_multiple_of(NR), |tiles| {
        pack_tiles(dy, (batch, n), (0, n), tiles);
        update_by_rows((threads, arch), a, (tiles, n), (w, m, v), update);
    });
    true
}

/// Rows of the weights, their gradient and their two optimizer moments (`w`, `g`, `m`, `v`),
/// one length, as [`weight_gradient_update`] hands them to the update.
pub type Rows<'a, M> = (&'a mut [f32], &'a [f32], &'a mut [M], &'a mut [M]);

/// Writes a tile row's 16 values at the start of `dst`, cut to `dst`'s length at the end of
/// a row whose width is not a multiple of 16. (A copy of a length not known at compile
/// time is a `memmove` call: a quarter of a training step's samples when every piece went
/// through one.)
#[allow(clippy::inline_always)]
#[inline(always)]
fn put_tile(dst: &mut [f32], values: &[f32; NR]) {
    if let Some(dst) = dst.first_chunk_mut::<NR>() {
        *dst = *values;
    } else {
        for (d, v) in dst.iter_mut().zip(values) {
            *d = *v;
        }
    }
}

/// The part of [`weight_gradient_update_on`] after `dy` is packed in `tiles`.
fn update_by_rows<M: Send + Sync>(
    (threads, arch): (usize, Arch),
    a: ArrayView2<'_, f32>,
    (tiles, n): (&[f32], usize),
    (w, m, v): (&mut [f32], &mut [M], &mut [M]),
    update: &(impl Fn(usize, Rows<'_, M>) + Sync),
) {
    let (rows, batch) = a.dim();
    // The gradient's rows come `padded` wide (whole tiles); the weights' are `n`.
    let padded = n.next_multiple_of(NR);
    let micro = Micro::gradient(arch);
    let per = rows_per_part(rows, threads, micro.rows);
    let parts: Vec<_> = w
        .chunks_mut(per * n)
        .zip(m.chunks_mut(per * n))
        .zip(v.chunks_mut(per * n))
        .enumerate()
        .map(|(t, ((w, m), v))| (t * per, w, m, v))
        .collect();
    parallel(parts, |(row0, w, m, v)| {
        let count = w.len() / n;
        let panels = pack_rows(&a.slice(ndarray::s![row0..row0 + count, ..]), micro.rows);
        with_scratch(micro.rows * padded, |block_rows| {
            arch.dispatch(RowsTimesTiles {
                panels: &panels,
                rows: count,
                tiles,
                k: batch,
                block_rows,
                sink: |first: usize, g: &[f32]| {
                    let base = row0 * n;
                    if padded == n {
                        let span = first * n..first * n + g.len();
                        let rows = (
                            &mut w[span.clone()],
                            g,
                            &mut m[span.clone()],
                            &mut v[span.clone()],
                        );
                        update(base + span.start, rows);
                        return;
                    }
                    for (r, g) in g.chunks_exact(padded).enumerate() {
                        let span = (first + r) * n..(first + r + 1) * n;
                        let rows = (
                            &mut w[span.clone()],
                            &g[..n],
                            &mut m[span.clone()],
                            &mut v[span.clone()],
                        );
                        update(base + span.start, rows);
                    }
                },
            });
        });
    });
}

/// Rows per thread when a product is split by rows: whole blocks of `block` rows.
fn rows_per_part(rows: usize, threads: usize, block: usize) -> usize {
    rows.div_ceil(threads).next_multiple_of(block)
}

/// The micro-tile a kernel runs on: `rows` rows of `a` (its packed panels) times `tiles`
/// 16-column tiles at once. On 16 lanes (AVX-512) both shapes fill 24 of the 32 vector
/// registers with accumulators. The forward product (`a` = the batch) takes 8 x 3: at batch
/// 32 that is four whole blocks where 6 x 4 computes a sixth block two thirds padding
/// (forward 4.79 -> 4.61 ms a training step on an Ice Lake Xeon, 2 threads). The weight
/// gradient (`a` = the weight rows, the reduction the batch) keeps 6 x 4: 12 x 2, faster in
/// a scratch benchmark with the data in cache (122 against 90 GFLOP/s), made the training
/// step's backward slower (10.7 -> 11.5 ms). Narrower vectors keep the 6-row tile tuned on
/// AVX2, one tile (two 8-lane vectors per row) at a time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Micro {
    rows: usize,
    tiles: usize,
}

impl Micro {
    /// For `x . w` (and the stored `x^T . dy`).
    fn forward(arch: Arch) -> Self {
        if lanes(arch) == NR {
            Self { rows: 8, tiles: 3 }
        } else {
            Self { rows: MR, tiles: 1 }
        }
    }

    /// Columns of `b` packed at a time for groups of `tiles` tiles: whole groups.
    fn block_cols(tiles: usize) -> usize {
        NB.next_multiple_of(tiles * NR)
    }

    /// Floats of the packed columns of a `k`-row `b`.
    fn packed_len(self, k: usize) -> usize {
        k * Self::block_cols(self.tiles)
    }

    /// For the weight gradient, stored or consumed by the optimizer.
    fn gradient(arch: Arch) -> Self {
        if lanes(arch) == NR {
            Self { rows: 6, tiles: 4 }
        } else {
            Self { rows: MR, tiles: 1 }
        }
    }
}

/// f32 lanes of `arch`'s vectors.
fn lanes(arch: Arch) -> usize {
    struct Lanes;
    impl WithSimd for Lanes {
        type Output = usize;
        fn with_simd<S: Simd>(self, _simd: S) -> usize {
            S::F32_LANES
        }
    }
    arch.dispatch(Lanes)
}

/// `a . b` with `b` already packed as 16-column tiles, a block of 6 output rows at a time
/// across all columns, each finished block handed to `sink(first row, rows)` (row-major,
/// all columns): the sink sees rows in order, so what it updates streams through memory,
/// and whole rows, so what it does with them is one call the sink can dispatch to vectors
/// itself (the sink is a closure, which pulp's target features do not reach).
struct RowsTimesTiles<'a, Sk> {
    panels: &'a [f32],
    rows: usize,
    tiles: &'a [f32],
    k: usize,
    /// Scratch for one finished row block: at least `rows x n` of [`Micro::gradient`].
    block_rows: &'a mut [f32],
    sink: Sk,
}

impl<Sk: FnMut(usize, &[f32])> WithSimd for RowsTimesTiles<'_, Sk> {
    type Output = ();

    // pulp compiles this for the dispatched instruction set only if it (and the kernel) inline
    // into its dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        // The shapes of `Micro::gradient`.
        if S::F32_LANES == NR {
            self.run::<S, 6, 4>(simd);
        } else {
            self.run::<S, MR, 1>(simd);
        }
    }
}

impl<Sk: FnMut(usize, &[f32])> RowsTimesTiles<'_, Sk> {
    /// [`WithSimd::with_simd`] on micro-tiles of `R` rows x `W` tiles.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn run<S: Simd, const R: usize, const W: usize>(self, simd: S) {
        let Self {
            panels,
            rows,
            tiles,
            k,
            block_rows,
            mut sink,
        } = self;
        let count = tiles.len() / (k * NR);
        let n = count * NR;
        let block_rows = &mut block_rows[..R * n];
        for (block, panel) in panels.chunks_exact(k * R).enumerate() {
            for group in tile_groups(count, W) {
                tile_group::<S, R, W>(
                    simd,
                    group,
                    panel,
                    |t| &tiles[t * k * NR..(t + 1) * k * NR],
                    |t, acc| {
                        for (r, values) in acc.iter().enumerate() {
                            block_rows[r * n + t * NR..r * n + (t + 1) * NR]
                                .copy_from_slice(values);
                        }
                    },
                );
            }
            let first = block * R;
            let valid = R.min(rows - first);
            sink(first, &block_rows[..valid * n]);
        }
    }
}

/// `out[i * width + c] = a[i] . w[col0 + c]` for every row `i < rows` of `a` and column `c <
/// width`, 16 lanes only: a block of 12 rows of `w` at a time, each element broadcast
/// against a row of `a_t` (`a^T` in tiles of 16 rows of `a`, `k x 16` each), two tiles at
/// once: 24 accumulators hold finished sums (no horizontal reduction), and the rows of `w`
/// stream from memory in order, 12 streams the prefetchers follow. (The dot products of
/// [`RowsDotRows`], tuned on AVX2, reach about 66 GFLOP/s on 2 threads of an Ice Lake Xeon.)
struct WeightRowsTimesTiles<'a> {
    w: &'a [f32],
    k: usize,
    col0: usize,
    a_t: &'a [f32],
    rows: usize,
    width: usize,
    out: &'a mut [f32],
}

/// Rows of `w` per block of [`WeightRowsTimesTiles`].
const WR: usize = 12;

impl WithSimd for WeightRowsTimesTiles<'_> {
    type Output = ();

    // pulp compiles this for the dispatched instruction set only if it inlines into its
    // dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let Self {
            w,
            k,
            col0,
            a_t,
            rows,
            width,
            out,
        } = self;
        assert_eq!(
            S::F32_LANES,
            NR,
            "dispatched on 16 lanes only (see `matmul_on`)"
        );
        let tiles: Vec<&[S::f32s]> = a_t
            .chunks_exact(k * NR)
            .map(|t| &S::as_simd_f32s(t).0[..k])
            .collect();
        let mut c0 = 0;
        while c0 < width {
            let valid = WR.min(width - c0);
            // Short blocks repeat their last row; only `valid` columns are written.
            let w_rows: [&[f32]; WR] = std::array::from_fn(|r| {
                let row = col0 + c0 + r.min(valid - 1);
                &w[row * k..(row + 1) * k]
            });
            let mut emit = |t: usize, sums: &[S::f32s]| {
                for (r, sum) in sums.iter().enumerate().take(valid) {
                    let mut lanes = [0.0_f32; NR];
                    S::as_mut_simd_f32s(&mut lanes).0[0] = *sum;
                    for (q, value) in lanes.iter().enumerate() {
                        let i = t * NR + q;
                        if i < rows {
                            out[i * width + c0 + r] = *value;
                        }
                    }
                }
            };
            let mut t = 0;
            while t + 2 <= tiles.len() {
                let (b0, b1) = (tiles[t], tiles[t + 1]);
                let mut v = [[simd.splat_f32s(0.0); 2]; WR];
                for j in 0..k {
                    let bv = [b0[j], b1[j]];
                    for (acc, row) in v.iter_mut().zip(&w_rows) {
                        let av = simd.splat_f32s(row[j]);
                        acc[0] = simd.mul_add_f32s(av, bv[0], acc[0]);
                        acc[1] = simd.mul_add_f32s(av, bv[1], acc[1]);
                    }
                }
                emit(t, &v.map(|acc| acc[0]));
                emit(t + 1, &v.map(|acc| acc[1]));
                t += 2;
            }
            if t < tiles.len() {
                let b0 = tiles[t];
                let mut v = [simd.splat_f32s(0.0); WR];
                for (j, bv) in b0.iter().enumerate() {
                    for (acc, row) in v.iter_mut().zip(&w_rows) {
                        *acc = simd.mul_add_f32s(simd.splat_f32s(row[j]), *bv, *acc);
                    }
                }
                emit(t, &v);
            }
            c0 += valid;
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

    // pulp compiles this for the dispatched instruction set only if it inlines into its
    // dispatch.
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
/// `fill` must write every element of the buffer (it starts with unspecified contents).
fn through_buffer(mut part: ArrayViewMut2<'_, f32>, fill: impl FnOnce(usize, &mut [f32])) {
    let width = part.ncols();
    with_scratch(part.nrows() * width, |buf| {
        fill(width, buf);
        for (mut row, values) in part.rows_mut().into_iter().zip(buf.chunks_exact(width)) {
            if let Some(row) = row.as_slice_mut() {
                row.copy_from_slice(values);
            } else {
                row.iter_mut().zip(values).for_each(|(d, v)| *d = *v);
            }
        }
    });
}

/// Runs `f` on a buffer of `len` floats kept per thread between calls (its contents are
/// what an earlier call left: `f` writes what it reads). The packing buffers of a training
/// step, about 7 MB in all, were allocated and zeroed on every call: 1.6 % of a step's
/// samples went to `memset` alone, on the calling thread while the other waited. Calls nest
/// (each takes its own buffer).
fn with_scratch<R>(len: usize, f: impl FnOnce(&mut [f32]) -> R) -> R {
    thread_local! {
        static POOL: std::cell::RefCell<Vec<Vec<f32>>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let mut buf = POOL.with_borrow_mut(Vec::pop).unwrap_or_default();
    if buf.len() < len {
        buf.resize(len, 0.0);
    }
    let result = f(&mut buf[..len]);
    POOL.with_borrow_mut(|pool| pool.push(buf));
    result
}

/// Rows of `a` in panels of `r`: `panel[block][kk * r + i] = a[block * r + i, kk]`, the last
/// panel padded with zeros.
fn pack_rows(a: &ArrayView2<'_, f32>, r: usize) -> Vec<f32> {
    let (m, k) = a.dim();
    let blocks = m.div_ceil(r);
    let mut panels = vec![0.0_f32; blocks * k * r];
    for (i, row) in a.rows().into_iter().enumerate() {
        let base = (i / r) * k * r + i % r;
        for (dst, v) in panels[base..].iter_mut().step_by(r).zip(row) {
            *dst = *v;
        }
    }
    panels
}

/// Rows per micro-tile of `a . b` on vectors narrower than a tile row (AVX2: 12
/// accumulators of 8 lanes).
const MR: usize = 6;

/// `a . b[:, col0..col0 + width]` from packed row panels of `a`, each finished 16-column piece
/// of a row handed to `sink(row, column, values)` (columns counted from `col0`).
struct RowsTimesB<'a, Sk> {
    /// The shape `panels` were packed for ([`Micro::forward`] or [`Micro::gradient`]).
    micro: Micro,
    /// Scratch for the packed columns of `b`: at least [`Micro::packed_len`].
    packed: &'a mut [f32],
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

    // pulp compiles this for the dispatched instruction set only if it (and the kernel) inline
    // into its dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        // The shapes of `Micro::forward` and `Micro::gradient`.
        match (S::F32_LANES == NR, self.micro.rows) {
            (true, 8) => self.run::<S, 8, 3>(simd),
            (true, _) => self.run::<S, 6, 4>(simd),
            (false, _) => self.run::<S, MR, 1>(simd),
        }
    }
}

impl<Sk: FnMut(usize, usize, &[f32; NR])> RowsTimesB<'_, Sk> {
    /// [`WithSimd::with_simd`] on micro-tiles of `R` rows x `W` tiles.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn run<S: Simd, const R: usize, const W: usize>(self, simd: S) {
        let Self {
            micro: _,
            packed,
            panels,
            rows,
            b,
            k,
            n,
            col0,
            width,
            mut sink,
        } = self;
        let block_cols = Micro::block_cols(W);
        let packed = &mut packed[..k * block_cols];
        let mut j0 = 0;
        while j0 < width {
            let nb = block_cols.min(width - j0);
            pack_tiles(b, (k, n), (col0 + j0, nb), packed);
            for group in tile_groups(nb.div_ceil(NR), W) {
                for (block, panel) in panels.chunks_exact(k * R).enumerate() {
                    tile_group::<S, R, W>(
                        simd,
                        group,
                        panel,
                        |t| &packed[t * k * NR..(t + 1) * k * NR],
                        |t, acc| {
                            for_rows(acc, block, rows, |i, values| {
                                sink(i, j0 + t * NR, values);
                            });
                        },
                    );
                }
            }
            j0 += nb;
        }
    }
}

/// Columns `c0..c0 + width` of a row-major `k x n` matrix `b` as 16-column tiles, each
/// `k x 16` row-major, one after another at the start of `out`; where `width` is not a
/// multiple of 16 the last tile's missing columns are zeros (the real output width of the
/// thesis' last layer, 8 x 243, is one).
#[allow(clippy::inline_always)]
#[inline(always)]
fn pack_tiles(b: &[f32], (k, n): (usize, usize), (c0, width): (usize, usize), out: &mut [f32]) {
    let tiles = width.div_ceil(NR);
    let full = width / NR * NR;
    if k <= SHORT_PACK {
        // A tile at a time, written in order (rows in cache: the batch's gradient).
        for (t, tile) in out[..k * tiles * NR].chunks_exact_mut(k * NR).enumerate() {
            for (kk, dst) in tile.chunks_exact_mut(NR).enumerate() {
                let at = kk * n + c0 + t * NR;
                if t * NR < full {
                    dst.copy_from_slice(&b[at..at + NR]);
                } else {
                    last_tile(dst, &b[at..kk * n + c0 + width]);
                }
            }
        }
        return;
    }
    for kk in 0..k {
        let src = &b[kk * n + c0..kk * n + c0 + width];
        let (whole, rest) = src.split_at(full);
        for (t, chunk) in whole.chunks_exact(NR).enumerate() {
            out[t * k * NR + kk * NR..t * k * NR + kk * NR + NR].copy_from_slice(chunk);
        }
        if !rest.is_empty() {
            let at = (full / NR) * k * NR + kk * NR;
            last_tile(&mut out[at..at + NR], rest);
        }
    }
}

/// `dst` (16 floats) = the last columns of a row (`src`, fewer than 16), padded with zeros.
fn last_tile(dst: &mut [f32], src: &[f32]) {
    dst[..src.len()].copy_from_slice(src);
    dst[src.len()..].fill(0.0);
}

/// Rows up to which [`pack_tiles`] writes a tile at a time (a batch of output gradients)
/// rather than reads a row at a time (weights streaming from memory).
const SHORT_PACK: usize = 64;

/// Hands each row of a finished micro-tile of row block `block` to `emit(row, values)`,
/// leaving out the padding rows at or past `rows`.
#[allow(clippy::inline_always)]
#[inline(always)]
fn for_rows<const R: usize>(
    tile: &[[f32; NR]; R],
    block: usize,
    rows: usize,
    mut emit: impl FnMut(usize, &[f32; NR]),
) {
    for (r, values) in tile.iter().enumerate() {
        let i = block * R + r;
        if i >= rows {
            break;
        }
        emit(i, values);
    }
}

/// The groups `(first tile, tiles)` that tiles `0..count` are computed in, `wide` at a time
/// and the rest one by one.
#[allow(clippy::inline_always)]
#[inline(always)]
fn tile_groups(count: usize, wide: usize) -> impl Iterator<Item = (usize, usize)> {
    let full = count / wide * wide;
    (0..full)
        .step_by(wide)
        .map(move |t| (t, wide))
        .chain((full..count).map(|t| (t, 1)))
}

/// One group of tiles of a row block: `panel^T . tile(t)` for each tile `t` of the group
/// (`panel` is `k x R`, each tile `k x NR`), handed to `emit(t, result)`; a group of `W`
/// tiles in one kernel call.
#[allow(clippy::inline_always)]
#[inline(always)]
fn tile_group<'p, S: Simd, const R: usize, const W: usize>(
    simd: S,
    (first, tiles): (usize, usize),
    panel: &[f32],
    tile: impl Fn(usize) -> &'p [f32],
    mut emit: impl FnMut(usize, &[[f32; NR]; R]),
) {
    if tiles == W && W > 1 {
        let mut acc = [[[0.0_f32; NR]; R]; W];
        let b = std::array::from_fn(|c| tile(first + c));
        micro_tiles_acc::<S, W, R>(simd, panel, b, &mut acc);
        for (c, result) in acc.iter().enumerate() {
            emit(first + c, result);
        }
    } else {
        for t in first..first + tiles {
            let mut acc = [[[0.0_f32; NR]; R]; 1];
            micro_tiles_acc::<S, 1, R>(simd, panel, [tile(t)], &mut acc);
            emit(t, &acc[0]);
        }
    }
}

/// `acc[c] += panel^T . tiles[c]` for `C` tiles at once: `panel` is `k x R`, each tile
/// `k x NR`. In explicit vectors where one holds a tile row (AVX-512), else per tile in
/// arrays the compiler vectorizes (tuned on AVX2: two 8-lane vectors per row).
#[allow(clippy::inline_always)]
#[inline(always)]
fn micro_tiles_acc<S: Simd, const C: usize, const R: usize>(
    simd: S,
    panel: &[f32],
    tiles: [&[f32]; C],
    acc: &mut [[[f32; NR]; R]; C],
) {
    if S::F32_LANES != NR {
        for (tile_b, tile) in tiles.iter().zip(acc.iter_mut()) {
            micro_tile_acc(panel, tile_b, tile);
        }
        return;
    }
    let k = panel.len() / R;
    let panel = &panel[..k * R];
    let b: [&[S::f32s]; C] = tiles.map(|t| &S::as_simd_f32s(t).0[..k]);
    let mut v: [[S::f32s; C]; R] =
        std::array::from_fn(|r| std::array::from_fn(|c| S::as_simd_f32s(&acc[c][r]).0[0]));
    for (kk, a) in panel.chunks_exact(R).enumerate() {
        let bv: [S::f32s; C] = std::array::from_fn(|c| b[c][kk]);
        for (row, av) in v.iter_mut().zip(a) {
            let av = simd.splat_f32s(*av);
            for (sum, bv) in row.iter_mut().zip(&bv) {
                *sum = simd.mul_add_f32s(av, *bv, *sum);
            }
        }
    }
    for (r, row) in v.iter().enumerate() {
        for (c, sum) in row.iter().enumerate() {
            S::as_mut_simd_f32s(&mut acc[c][r]).0[0] = *sum;
        }
    }
}

/// `acc += panel^T . tile_b` (`panel` `k x R`, `tile_b` `k x NR`) in arrays the compiler
/// vectorizes.
#[allow(clippy::inline_always)]
#[inline(always)]
fn micro_tile_acc<const R: usize>(panel: &[f32], tile_b: &[f32], tile: &mut [[f32; NR]; R]) {
    let mut acc = *tile;
    for (a, brow) in panel.chunks_exact(R).zip(tile_b.chunks_exact(NR)) {
        for r in 0..R {
            for c in 0..NR {
                acc[r][c] = a[r].mul_add(brow[c], acc[r][c]);
            }
        }
    }
    *tile = acc;
}

#[cfg(test)]
mod tests {
    use super::{levels, matmul_on, weight_gradient_update_on};
    use ndarray::Array2;
    use ndarray::linalg::general_mat_mul;

    fn filled(r: usize, c: usize, seed: u32) -> Array2<f32> {
        Array2::from_shape_fn((r, c), |(i, j)| {
            let h = (i as u32 * 7919 + j as u32 * 104_729 + seed).wrapping_mul(2_654_435_761);
            (h >> 8) as f32 / (1 << 24) as f32 - 0.5
        })
    }

    /// The kernels agree with ndarray's product to float rounding in all three layouts, on
    /// every instruction set this CPU runs, including a row count that is not a multiple of
    /// the micro-tile and a column count that is not a multiple of the packing block or of
    /// the tile group; shapes they do not take are refused.
    #[test]
    fn kernels_match_the_reference_product() {
        for ((m, k, n), (level, arch)) in [
            (32, 400, 4096),
            (7, 96, 2800),
            (13, 512, 1024),
            (32, 512, 1944),
            (5, 300, 1000),
        ]
        .into_iter()
        .flat_map(|shape| levels().into_iter().map(move |l| (shape, l)))
        {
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
                assert!(
                    worst < 1e-4 * k as f32,
                    "{what} {m}x{k}x{n} on {level}: {worst}"
                );
            };
            for threads in [1, 2] {
                let mut got = Array2::zeros((m, n));
                assert!(matmul_on(
                    (threads, arch),
                    a.view(),
                    b.view(),
                    got.view_mut()
                ));
                check(&got, "a.b");
                let bt = b.t().as_standard_layout().into_owned();
                let mut got = Array2::zeros((m, n));
                assert!(matmul_on((threads, arch), a.view(), bt.t(), got.view_mut()));
                check(&got, "a.b^T");
                // On one thread a^T.b is left to matrixmultiply.
                let at = a.t().as_standard_layout().into_owned();
                let mut got = Array2::zeros((m, n));
                assert_eq!(
                    matmul_on((threads, arch), at.t(), b.view(), got.view_mut()),
                    threads > 1
                );
                if threads > 1 {
                    check(&got, "a^T.b");
                }
                let cut = ndarray::s![.., ..n - 8];
                let mut got = Array2::zeros((m, n - 8));
                assert!(!matmul_on(
                    (threads, arch),
                    a.view(),
                    b.slice(cut),
                    got.view_mut()
                ));
            }
        }
    }

    /// The fused weight-gradient update hands every element its own gradient exactly once:
    /// the same result as forming `x^T . dy` and then updating, on 1, 2 and 3 threads of
    /// every instruction set, with a row count that is not a multiple of the micro-tile and a
    /// width that is not a multiple of 16 (the padded gradient's extra columns must not
    /// reach the update), and each at its own index;
    /// on one instruction set the result does not depend on the thread count, to the bit.
    #[test]
    fn fused_update_sees_each_gradient_once() {
        for (batch, rows, n) in [(32, 70, 2048), (21, 65, 1944)] {
            let x = filled(batch, rows, 3);
            let dy = filled(batch, n, 4);
            let mut g = Array2::zeros((rows, n));
            general_mat_mul(1.0, &x.t(), &dy, 0.0, &mut g);
            // v counts the updates of each element, weighted by the index the update was
            // told: once, at the right index, leaves v[i] = i + 1.
            let update = |offset: usize, (w, g, m, v): super::Rows<'_, f32>| {
                for (j, (((w, g), m), v)) in w
                    .iter_mut()
                    .zip(g)
                    .zip(m.iter_mut())
                    .zip(v.iter_mut())
                    .enumerate()
                {
                    *w -= 0.5 * g;
                    *m += g;
                    *v += (offset + j) as f32 + 1.0;
                }
            };
            let mut on_one_thread = std::collections::HashMap::new();
            for (threads, (level, arch)) in [1, 2, 3]
                .into_iter()
                .flat_map(|t| levels().into_iter().map(move |l| (t, l)))
            {
                let mut w = filled(rows, n, 5).into_raw_vec_and_offset().0;
                let start = w.clone();
                let (mut m, mut v) = (vec![0.0_f32; rows * n], vec![0.0_f32; rows * n]);
                assert!(weight_gradient_update_on(
                    (threads, arch),
                    x.view(),
                    dy.view(),
                    (&mut w, &mut m, &mut v),
                    &update,
                ));
                let first = on_one_thread.entry(level).or_insert_with(|| w.clone());
                assert!(
                    *first == w,
                    "{level}: {threads} threads differ from one thread"
                );
                let g = g.as_slice().unwrap();
                let worst = (0..rows * n)
                    .map(|i| {
                        (m[i] - g[i])
                            .abs()
                            .max((w[i] - (start[i] - 0.5 * g[i])).abs())
                    })
                    .fold(0.0_f32, f32::max);
                assert!(
                    worst < 1e-4 * batch as f32,
                    "{threads} threads on {level}: {worst}"
                );
                assert!(
                    v.iter().enumerate().all(|(i, c)| *c == (i + 1) as f32),
                    "an element updated other than once, or told the wrong index"
                );
            }
            let (mut w, mut m, mut v) = (
                vec![0.0; rows * n],
                vec![0.0; rows * n],
                vec![0.0; rows * n],
            );
            assert!(!weight_gradient_update_on(
                (0, super::arch()),
                x.view(),
                dy.view(),
                (&mut w, &mut m, &mut v),
                &update,
            ));
        }
    }
}

//! The forward product of the MANN's expert layers, `x . w` (a batch of a few dozen rows
//! against a weight matrix of a few MB), with an AVX2/FMA kernel chosen at run time by
//! `pulp` and split over threads by output columns.
//!
//! ndarray's matrixmultiply packs the whole weight matrix for every call, which costs as
//! much as the arithmetic at batch 32; here the weights are packed 64 columns at a time into
//! a buffer that stays in cache (a power-of-two row stride would otherwise map every row of a
//! tile to the same cache set). Measured at 32 x 400 x 4096 on the 2-core Zen 1 EPYC this was
//! written on: 33.2 GFLOP/s on one thread and 42.8 on two, against matrixmultiply's 26.1 and
//! 32.0 (`cargo run --release -p ringside_trainer --example bench_gemm`). The transposed
//! products of the backward pass are left to matrixmultiply, which does them at 32-36
//! GFLOP/s on one thread, as fast as this kernel would. Each output element is
//! computed by one thread in a fixed order, so results do not depend on the thread count.

use std::sync::OnceLock;

use ndarray::{ArrayView2, ArrayViewMut2, Axis};
use pulp::{Arch, Simd, WithSimd};

/// Output columns of a micro-tile (two 8-lane vectors).
const NR: usize = 16;
/// Columns packed together from the weights.
const NB: usize = 64;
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

/// `out = a . b` for row-major `a` and `b` with `b`'s columns a multiple of 16 and enough
/// work; otherwise `false`, `out` untouched, for the caller's fallback. `out` must already have shape `(a.rows, b.cols)`.
#[must_use]
pub fn matmul(a: ArrayView2<'_, f32>, b: ArrayView2<'_, f32>, out: ArrayViewMut2<'_, f32>) -> bool {
    let (m, k) = a.dim();
    let n = b.ncols();
    if b.nrows() != k || out.dim() != (m, n) || m * n * k < MIN_WORK || m == 0 {
        return false;
    }
    if a.is_standard_layout() && b.is_standard_layout() && n.is_multiple_of(NR) {
        let panels = pack_rows(&a);
        let b = b.as_slice().unwrap_or(&[]);
        split_columns(out, n, NR, |col0, part| {
            Arch::new().dispatch(RowsTimesB {
                panels: &panels,
                rows: m,
                b,
                k,
                n,
                col0,
                out: part,
            });
        });
        return true;
    }
    false
}

/// Splits `out` by columns (in multiples of `align`) over [`threads`] and runs `work` on each
/// part with its first column; the calling thread takes the first part.
fn split_columns(
    out: ArrayViewMut2<'_, f32>,
    n: usize,
    align: usize,
    work: impl Fn(usize, ArrayViewMut2<'_, f32>) + Sync,
) {
    let t = threads().min(n / align).max(1);
    if t == 1 {
        work(0, out);
        return;
    }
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
    std::thread::scope(|s| {
        let mut parts = parts.into_iter();
        let first = parts.next();
        let handles: Vec<_> = parts
            .map(|(col0, part)| {
                let work = &work;
                std::thread::Builder::new()
                    .name("ringside-gemm".to_owned())
                    .spawn_scoped(s, move || work(col0, part))
            })
            .collect();
        if let Some((col0, part)) = first {
            work(col0, part);
        }
        for h in handles {
            match h {
                Ok(h) => {
                    if let Err(panic) = h.join() {
                        std::panic::resume_unwind(panic);
                    }
                }
                Err(e) => panic!("could not start a GEMM thread: {e}"),
            }
        }
    });
}

/// Rows of `a` in panels of 6: `panel[block][kk * 6 + r] = a[block * 6 + r, kk]`, the last
/// panel padded with zeros.
fn pack_rows(a: &ArrayView2<'_, f32>) -> Vec<f32> {
    let (m, k) = a.dim();
    let blocks = m.div_ceil(MR);
    let mut panels = vec![0.0_f32; blocks * k * MR];
    for ((i, kk), v) in a.indexed_iter() {
        panels[(i / MR) * k * MR + kk * MR + i % MR] = *v;
    }
    panels
}

/// Rows per micro-tile of `a . b` (12 accumulators of 8 lanes).
const MR: usize = 6;

/// `out[:, cols] = a . b[:, col0..]` from packed row panels of `a`.
struct RowsTimesB<'a, 'o> {
    panels: &'a [f32],
    rows: usize,
    b: &'a [f32],
    k: usize,
    n: usize,
    col0: usize,
    out: ArrayViewMut2<'o, f32>,
}

impl WithSimd for RowsTimesB<'_, '_> {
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
            mut out,
        } = self;
        let width = out.ncols();
        let mut packed = vec![0.0_f32; k * NB];
        let mut tile = [[0.0_f32; NR]; MR];
        let mut j0 = 0;
        while j0 < width {
            let nb = NB.min(width - j0);
            for kk in 0..k {
                let src = &b[kk * n + col0 + j0..kk * n + col0 + j0 + nb];
                for (t, chunk) in src.chunks_exact(NR).enumerate() {
                    packed[t * k * NR + kk * NR..t * k * NR + kk * NR + NR].copy_from_slice(chunk);
                }
            }
            for t in 0..nb / NR {
                let tile_b = &packed[t * k * NR..(t + 1) * k * NR];
                for (block, panel) in panels.chunks_exact(k * MR).enumerate() {
                    micro_tile(panel, tile_b, &mut tile);
                    for (r, values) in tile.iter().enumerate() {
                        let i = block * MR + r;
                        if i >= rows {
                            break;
                        }
                        let at = j0 + t * NR;
                        let mut row = out.row_mut(i);
                        if let Some(dst) = row.as_slice_mut() {
                            dst[at..at + NR].copy_from_slice(values);
                        } else {
                            for (o, v) in row.iter_mut().skip(at).zip(values) {
                                *o = *v;
                            }
                        }
                    }
                }
            }
            j0 += nb;
        }
    }
}

/// `tile = panel^T . tile_b` over the whole reduction: `panel` is `k x MR`, `tile_b` `k x NR`.
#[allow(clippy::inline_always)]
#[inline(always)]
fn micro_tile(panel: &[f32], tile_b: &[f32], tile: &mut [[f32; NR]; MR]) {
    let mut acc = [[0.0_f32; NR]; MR];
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
    use super::matmul;
    use ndarray::Array2;
    use ndarray::linalg::general_mat_mul;

    fn filled(r: usize, c: usize, seed: u32) -> Array2<f32> {
        Array2::from_shape_fn((r, c), |(i, j)| {
            let h = (i as u32 * 7919 + j as u32 * 104_729 + seed).wrapping_mul(2_654_435_761);
            (h >> 8) as f32 / (1 << 24) as f32 - 0.5
        })
    }

    /// The kernel agrees with ndarray's product to float rounding, including a row count that
    /// is not a multiple of the micro-tile and a column count that is not a multiple of the
    /// packing block; layouts it does not take are refused.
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
            let mut got = Array2::zeros((m, n));
            assert!(matmul(a.view(), b.view(), got.view_mut()));
            check(&got, "a.b");
            let at = a.t().as_standard_layout().into_owned();
            let mut got = Array2::zeros((m, n));
            assert!(!matmul(at.t(), b.view(), got.view_mut()));
        }
    }
}

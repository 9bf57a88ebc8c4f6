//! The float types the network runs in ([`Real`]: `f32` for training and driving, `f64`
//! for gradient checks), with the row kernels the expert blend uses, SIMD for `f32`.

use ndarray::{ArrayView2, ArrayViewMut2};

/// The float types the network runs in.
pub trait Real:
    num_traits::Float
    + ndarray::LinalgScalar
    + ndarray::ScalarOperand
    + std::iter::Sum
    + Default
    + std::ops::AddAssign
    + std::ops::MulAssign
    + Send
    + Sync
    + std::fmt::Debug
    + 'static
{
    /// Conversion from f64.
    fn of(v: f64) -> Self;

    /// `out = a . b` with the crate's own kernels where they apply (see [`crate::gemm`]);
    /// `false` when the caller should use ndarray's product.
    #[must_use]
    fn fast_matmul(
        _a: ArrayView2<'_, Self>,
        _b: ArrayView2<'_, Self>,
        _out: ArrayViewMut2<'_, Self>,
    ) -> bool {
        false
    }

    /// One expert's share of a blended output row: `dst[i] += a (v[i] + bias[i])` (all one
    /// length).
    fn blend_into(a: Self, dst: &mut [Self], v: &[Self], bias: &[Self]) {
        for ((d, &v), &b) in dst.iter_mut().zip(v).zip(bias) {
            *d += a * (v + b);
        }
    }

    /// One expert's share of a blended row's backward pass from its output gradient `d`:
    /// `ds[i] = a d[i]`, `db[i] += a d[i]`; returns `sum_i d[i] (s[i] + bias[i])`, the
    /// gradient of the expert's blending weight `a`.
    fn unblend(
        a: Self,
        ds: &mut [Self],
        db: &mut [Self],
        d: &[Self],
        s: &[Self],
        bias: &[Self],
    ) -> Self {
        let mut acc = Self::zero();
        for ((((ds, db), &d), &s), &b) in ds.iter_mut().zip(db.iter_mut()).zip(d).zip(s).zip(bias) {
            *ds = a * d;
            *db += a * d;
            acc += d * (s + b);
        }
        acc
    }
}

impl Real for f32 {
    fn of(v: f64) -> Self {
        v as f32
    }

    fn fast_matmul(
        a: ArrayView2<'_, f32>,
        b: ArrayView2<'_, f32>,
        out: ArrayViewMut2<'_, f32>,
    ) -> bool {
        crate::gemm::matmul(a, b, out)
    }

    fn blend_into(a: f32, dst: &mut [f32], v: &[f32], bias: &[f32]) {
        crate::gemm::arch().dispatch(BlendInto { a, dst, v, bias });
    }

    fn unblend(a: f32, ds: &mut [f32], db: &mut [f32], d: &[f32], s: &[f32], bias: &[f32]) -> f32 {
        crate::gemm::arch().dispatch(Unblend {
            a,
            ds,
            db,
            d,
            s,
            bias,
        })
    }
}

/// [`Real::blend_into`] in the dispatched vectors (the same arithmetic as the scalar one, no
/// fused multiply-add).
struct BlendInto<'a> {
    a: f32,
    dst: &'a mut [f32],
    v: &'a [f32],
    bias: &'a [f32],
}

impl pulp::WithSimd for BlendInto<'_> {
    type Output = ();

    // Compiled for the dispatched instruction set only when inlined into the dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let Self { a, dst, v, bias } = self;
        let n = dst.len();
        let (dh, dt) = S::as_mut_simd_f32s(dst);
        let (vh, vt) = S::as_simd_f32s(&v[..n]);
        let (bh, bt) = S::as_simd_f32s(&bias[..n]);
        let av = simd.splat_f32s(a);
        for ((d, v), b) in dh.iter_mut().zip(vh).zip(bh) {
            *d = simd.add_f32s(*d, simd.mul_f32s(av, simd.add_f32s(*v, *b)));
        }
        for ((d, &v), &b) in dt.iter_mut().zip(vt).zip(bt) {
            *d += a * (v + b);
        }
    }
}

/// [`Real::unblend`] in the dispatched vectors (the sum is kept per lane, then reduced).
struct Unblend<'a> {
    a: f32,
    ds: &'a mut [f32],
    db: &'a mut [f32],
    d: &'a [f32],
    s: &'a [f32],
    bias: &'a [f32],
}

impl pulp::WithSimd for Unblend<'_> {
    type Output = f32;

    // Compiled for the dispatched instruction set only when inlined into the dispatch.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> f32 {
        let Self {
            a,
            ds,
            db,
            d,
            s,
            bias,
        } = self;
        let n = ds.len();
        let (dsh, dst) = S::as_mut_simd_f32s(ds);
        let (dbh, dbt) = S::as_mut_simd_f32s(&mut db[..n]);
        let (dh, dt) = S::as_simd_f32s(&d[..n]);
        let (sh, st) = S::as_simd_f32s(&s[..n]);
        let (bh, bt) = S::as_simd_f32s(&bias[..n]);
        let av = simd.splat_f32s(a);
        let mut acc = simd.splat_f32s(0.0);
        for ((((ds, db), d), s), b) in dsh.iter_mut().zip(dbh.iter_mut()).zip(dh).zip(sh).zip(bh) {
            let ad = simd.mul_f32s(av, *d);
            *ds = ad;
            *db = simd.add_f32s(*db, ad);
            acc = simd.add_f32s(acc, simd.mul_f32s(*d, simd.add_f32s(*s, *b)));
        }
        let mut tail = 0.0;
        for ((((ds, db), &d), &s), &b) in dst.iter_mut().zip(dbt.iter_mut()).zip(dt).zip(st).zip(bt)
        {
            *ds = a * d;
            *db += a * d;
            tail += d * (s + b);
        }
        simd.reduce_sum_f32s(acc) + tail
    }
}

impl Real for f64 {
    fn of(v: f64) -> Self {
        v
    }
}

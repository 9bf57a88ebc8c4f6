//! Many characters' frames in one pass: each expert layer's weights are streamed once for
//! all of them instead of once per character, and the rows are split over the cores. A
//! row's arithmetic is that of a one-thread [`crate::predictor::Predictor::predict`] (the
//! same kernel, sums in the same order), so a character's prediction is bit for bit the one
//! it would get alone, whatever else shares its batch.

use crate::bf16::Bf16;
use crate::model::Model;
use crate::predictor::{Precision, denormalize, gate_into, normalize_into, vec_mat_rows};

/// Rows below this go on one core: a thread's start costs more than it saves.
const ROWS_PER_THREAD: usize = 2;

/// Scratch for the rows one core computes.
#[derive(Default)]
struct Scratch {
    xn: Vec<f32>,
    gn: Vec<f32>,
    gh: [Vec<f32>; 2],
    stacked: Vec<f32>,
    h: [Vec<f32>; 2],
}

/// Batched inference over one model (see the module's first lines).
pub struct BatchPredictor<'a> {
    model: &'a Model,
    /// The expert weights in bf16, when asked for.
    reduced: Option<[Vec<Bf16>; 3]>,
    threads: usize,
    scratch: Vec<Scratch>,
}

impl<'a> BatchPredictor<'a> {
    /// A predictor splitting each batch's rows over up to `threads` cores, the expert
    /// weights at `precision` (one bf16 copy here for all rows).
    #[must_use]
    pub fn new(model: &'a Model, threads: usize, precision: Precision) -> Self {
        let reduced = (precision == Precision::Bf16).then(|| {
            model
                .network
                .layers()
                .experts
                .map(|l| l.weight_slice().iter().map(|&v| Bf16::of(v)).collect())
        });
        Self {
            model,
            reduced,
            threads: threads.clamp(1, 16),
            scratch: Vec::new(),
        }
    }

    /// Predicts every row: raw `x` and `g` row-major at the model's widths, each row's
    /// normalized inputs clamped to `clamps[r]` standard deviations when given; writes the
    /// raw outputs into `y` and the expert weights into `alpha`, row-major.
    ///
    /// # Panics
    /// When the slices are not `clamps.len()` rows of the model's widths.
    pub fn predict(
        &mut self,
        x: &[f32],
        g: &[f32],
        clamps: &[Option<f32>],
        y: &mut [f32],
        alpha: &mut [f32],
    ) {
        let d = self.model.network.dims;
        let rows = clamps.len();
        assert!(
            x.len() == rows * d.x
                && g.len() == rows * d.g
                && y.len() == rows * d.y
                && alpha.len() == rows * d.experts,
            "a batch of {rows} rows needs x {}, g {}, y {}, alpha {} values",
            rows * d.x,
            rows * d.g,
            rows * d.y,
            rows * d.experts
        );
        if rows == 0 {
            return;
        }
        let parts = self.threads.min(rows / ROWS_PER_THREAD).max(1);
        self.scratch.resize_with(parts, Scratch::default);
        let per = rows.div_ceil(parts);
        let (model, reduced) = (self.model, self.reduced.as_ref());
        std::thread::scope(|scope| {
            let mut work = self
                .scratch
                .iter_mut()
                .zip(x.chunks(per * d.x))
                .zip(g.chunks(per * d.g))
                .zip(clamps.chunks(per))
                .zip(y.chunks_mut(per * d.y))
                .zip(alpha.chunks_mut(per * d.experts))
                .map(|(((((s, x), g), c), y), a)| (s, x, g, c, y, a));
            let first = work.next();
            for (s, x, g, c, y, a) in work {
                scope.spawn(move || forward_rows(model, reduced, s, x, g, c, y, a));
            }
            if let Some((s, x, g, c, y, a)) = first {
                forward_rows(model, reduced, s, x, g, c, y, a);
            }
        });
    }
}

/// The network for the rows of one core.
#[allow(clippy::too_many_arguments)]
fn forward_rows(
    model: &Model,
    reduced: Option<&[Vec<Bf16>; 3]>,
    s: &mut Scratch,
    x: &[f32],
    g: &[f32],
    clamps: &[Option<f32>],
    y: &mut [f32],
    alpha: &mut [f32],
) {
    let d = model.network.dims;
    let ds = &model.header.dataset;
    let rows = clamps.len();
    let k = d.experts;
    s.xn.resize(rows * d.x, 0.0);
    s.gn.resize(d.g, 0.0);
    for h in &mut s.gh {
        h.resize(d.gating_hidden, 0.0);
    }
    s.stacked.resize(rows * k * d.hidden.max(d.y), 0.0);
    for h in &mut s.h {
        h.resize(rows * d.hidden, 0.0);
    }
    for (r, clamp) in clamps.iter().enumerate() {
        normalize_into(
            &x[r * d.x..(r + 1) * d.x],
            &ds.x_norm,
            *clamp,
            &mut s.xn[r * d.x..(r + 1) * d.x],
        );
        gate_into(
            model,
            *clamp,
            &g[r * d.g..(r + 1) * d.g],
            &mut s.gn,
            &mut s.gh,
            &mut alpha[r * k..(r + 1) * k],
        );
    }
    let layers = model.network.layers().experts;
    let product =
        |layer: usize, input: &[f32], n_in: usize, out: &mut [f32], cols: usize| match reduced {
            Some(r) => vec_mat_rows(input, n_in, &r[layer], out, cols),
            None => vec_mat_rows(input, n_in, layers[layer].weight_slice(), out, cols),
        };
    let finish_rows = |layer: usize, stacked: &[f32], out: &mut [f32], n_out: usize| {
        let cols = k * n_out;
        for (r, out) in out.chunks_exact_mut(n_out).enumerate() {
            layers[layer].finish(
                &stacked[r * cols..(r + 1) * cols],
                &alpha[r * k..(r + 1) * k],
                out,
            );
        }
    };
    let (hk, yk) = (k * d.hidden, k * d.y);
    let [h0, h1] = &mut s.h;
    product(0, &s.xn, d.x, &mut s.stacked[..rows * hk], hk);
    finish_rows(0, &s.stacked, h0, d.hidden);
    product(1, h0, d.hidden, &mut s.stacked[..rows * hk], hk);
    finish_rows(1, &s.stacked, h1, d.hidden);
    product(2, h1, d.hidden, &mut s.stacked[..rows * yk], yk);
    finish_rows(2, &s.stacked, y, d.y);
    for out in y.chunks_exact_mut(d.y) {
        denormalize(out, &ds.y_norm);
    }
}

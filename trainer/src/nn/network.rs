//! The Mode-Adaptive Neural Network: a gating network (3 dense layers, ELU, softmax over K
//! experts) whose output blends K expert networks (3 layers, ELU after the first two).
//!
//! Blending weights and blending outputs are the same for a linear layer
//! (`sum_k a_k (W_k x + b_k)`), so each expert layer is one GEMM against all K experts
//! stacked side by side, then a per-sample weighted sum; backward is likewise a few large
//! GEMMs. Generic over `f32` (training) and `f64` (gradient checks).

use ndarray::linalg::general_mat_mul;
use ndarray::{Array2, ArrayView2, Axis, Zip};

use crate::nn::layers::{Dense, Experts, Layers, elu};

pub use crate::numerics::real::Real;

/// Sizes of a network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Dims {
    /// MPN input width.
    pub x: usize,
    /// Gating input width.
    pub g: usize,
    /// Output width.
    pub y: usize,
    /// MPN hidden units.
    pub hidden: usize,
    /// Gating hidden units.
    pub gating_hidden: usize,
    /// Number of experts K.
    pub experts: usize,
}

/// Index of each parameter tensor in [`Mann::params`].
pub mod param {
    /// Gating layer 0 weights (g x gh).
    pub const V0: usize = 0;
    /// Gating layer 0 bias (1 x gh).
    pub const C0: usize = 1;
    /// Gating layer 1 weights.
    pub const V1: usize = 2;
    /// Gating layer 1 bias.
    pub const C1: usize = 3;
    /// Gating layer 2 weights (gh x K).
    pub const V2: usize = 4;
    /// Gating layer 2 bias.
    pub const C2: usize = 5;
    /// Expert layer 0 weights (x x K*h), experts side by side.
    pub const W0: usize = 6;
    /// Expert layer 0 biases (K x h).
    pub const B0: usize = 7;
    /// Expert layer 1 weights (h x K*h).
    pub const W1: usize = 8;
    /// Expert layer 1 biases.
    pub const B1: usize = 9;
    /// Expert layer 2 weights (h x K*y).
    pub const W2: usize = 10;
    /// Expert layer 2 biases (K x y).
    pub const B2: usize = 11;
    /// Names in the model file.
    pub const NAMES: [&str; 12] = [
        "gating.0.weight",
        "gating.0.bias",
        "gating.1.weight",
        "gating.1.bias",
        "gating.2.weight",
        "gating.2.bias",
        "experts.0.weight",
        "experts.0.bias",
        "experts.1.weight",
        "experts.1.bias",
        "experts.2.weight",
        "experts.2.bias",
    ];
}

/// The network's parameters: twelve matrices (biases are 1 x n or K x n).
#[derive(Clone, Debug, PartialEq)]
pub struct Mann<F: Real> {
    /// Sizes.
    pub dims: Dims,
    /// Parameters in [`param`] order.
    pub params: Vec<Array2<F>>,
}

/// Shapes of the parameters, in [`param`] order.
#[must_use]
pub fn shapes(d: &Dims) -> [(usize, usize); 12] {
    let k = d.experts;
    [
        (d.g, d.gating_hidden),
        (1, d.gating_hidden),
        (d.gating_hidden, d.gating_hidden),
        (1, d.gating_hidden),
        (d.gating_hidden, k),
        (1, k),
        (d.x, k * d.hidden),
        (k, d.hidden),
        (d.hidden, k * d.hidden),
        (k, d.hidden),
        (d.hidden, k * d.y),
        (k, d.y),
    ]
}

/// What one layer's forward pass keeps for its backward pass.
#[derive(Clone, Debug, Default)]
struct LayerCache<F: Real> {
    /// The layer's input after dropout.
    input: Array2<F>,
    /// The dropout mask of that input (scaled: 0 or 1/keep); empty when dropout is off.
    mask: Array2<F>,
    /// The layer's output before its ELU (hidden layers; empty for the output layers).
    pre: Array2<F>,
}

/// What forward keeps for backward (reused between batches of one size).
#[derive(Clone, Debug, Default)]
pub struct Cache<F: Real> {
    /// The gating network's three layers (inputs g, gh0, gh1).
    gating: [LayerCache<F>; 3],
    /// The motion prediction network's three blended expert layers (inputs x, h0, h1).
    experts: [LayerCache<F>; 3],
    /// Stacked expert outputs (before blending) of the three expert layers.
    stacked: [Array2<F>; 3],
    /// Gating output.
    pub alpha: Array2<F>,
    /// Network output.
    pub output: Array2<F>,
    /// Scratch of [`Mann::backward_and_step`]: the gradients of the tensors the optimizer
    /// does not take as products, and the expert layers' stacked output gradients.
    grads: Vec<Array2<F>>,
    d_stacked: [Array2<F>; 3],
}

/// Source of dropout randomness.
pub trait DropoutRng {
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64;
}

fn matmul<F: Real>(a: ArrayView2<'_, F>, b: ArrayView2<'_, F>, out: &mut Array2<F>) {
    let shape = (a.nrows(), b.ncols());
    if out.dim() != shape {
        *out = Array2::zeros(shape);
    }
    if !F::fast_matmul(a, b, out.view_mut()) {
        general_mat_mul(F::one(), &a, &b, F::zero(), out);
    }
}

/// Calls `f` with each row of `m` (a product [`matmul`] made, so in standard layout).
fn each_row<F: Real>(m: &mut Array2<F>, mut f: impl FnMut(usize, &mut [F])) {
    let cols = m.ncols().max(1);
    let Some(values) = m.as_slice_mut() else {
        unreachable!("products are in standard layout");
    };
    for (r, row) in values.chunks_exact_mut(cols).enumerate() {
        f(r, row);
    }
}

/// Every row's blend of an expert layer (before its activation) into `out`.
fn blend_rows<F: Real>(
    layer: &Experts<'_, F>,
    stacked: &Array2<F>,
    alpha: &Array2<F>,
    out: &mut Array2<F>,
) {
    let (b, o) = (stacked.nrows(), layer.bias.ncols());
    if out.dim() != (b, o) {
        *out = Array2::zeros((b, o));
    }
    let (stacked, alpha) = (stacked.as_standard_layout(), alpha.as_standard_layout());
    let (Some(stacked), Some(alpha)) = (stacked.as_slice(), alpha.as_slice()) else {
        unreachable!("standard-layout arrays have slices");
    };
    let k = layer.bias.nrows();
    each_row(out, |r, row| {
        layer.blend(
            &stacked[r * k * o..(r + 1) * k * o],
            &alpha[r * k..(r + 1) * k],
            row,
        );
    });
}

impl<F: Real> Mann<F> {
    /// A network initialized as the original MANN code: expert weights uniform in
    /// `+-sqrt(6 / (fan_in * fan_out))`, gating weights in `+-sqrt(6 / (fan_in + fan_out))`,
    /// zero biases. `uniform` yields values in [0, 1).
    pub fn init(dims: Dims, mut uniform: impl FnMut() -> f64) -> Self {
        let params = shapes(&dims)
            .iter()
            .enumerate()
            .map(|(i, &(r, c))| {
                if i % 2 == 1 {
                    return Array2::zeros((r, c));
                }
                let fan_out = if i >= param::W0 { c / dims.experts } else { c };
                let bound = if i >= param::W0 {
                    (6.0 / (r * fan_out) as f64).sqrt()
                } else {
                    (6.0 / (r + fan_out) as f64).sqrt()
                };
                Array2::from_shape_fn((r, c), |_| F::of((uniform() * 2.0 - 1.0) * bound))
            })
            .collect();
        Self { dims, params }
    }

    /// Number of parameters.
    #[must_use]
    pub fn parameter_count(&self) -> usize {
        self.params.iter().map(Array2::len).sum()
    }

    /// `out = f(input)` through dropout (each kept with probability `keep` and scaled by
    /// `1 / keep`, the scale or 0 recorded in `mask`), in one pass without an intermediate
    /// array (`f` is the previous layer's ELU, or the identity for the network's inputs).
    fn dropout(
        input: ArrayView2<'_, F>,
        f: impl Fn(F) -> F,
        keep: f64,
        rng: &mut Option<&mut dyn DropoutRng>,
        mask: &mut Array2<F>,
        out: &mut Array2<F>,
    ) {
        if out.dim() != input.dim() {
            *out = Array2::zeros(input.dim());
        }
        match rng {
            Some(rng) if keep < 1.0 => {
                let scale = F::of(1.0 / keep);
                if mask.dim() != input.dim() {
                    *mask = Array2::zeros(input.dim());
                }
                for (m, (o, &i)) in mask.iter_mut().zip(out.iter_mut().zip(input.iter())) {
                    *m = if rng.unit() < keep { scale } else { F::zero() };
                    *o = f(i) * *m;
                }
            }
            _ => {
                *mask = Array2::zeros((0, 0));
                out.zip_mut_with(&input, |o, &i| *o = f(i));
            }
        }
    }

    /// `stacked[l] = experts[l].input . w`.
    fn expert_product(c: &mut Cache<F>, l: usize, w: &Array2<F>) {
        matmul(c.experts[l].input.view(), w.view(), &mut c.stacked[l]);
    }

    /// Forward pass of a batch; with `rng`, dropout keeps each input with probability `keep`.
    /// Each hidden layer's ELU is taken inside the next layer's dropout (one pass), and its
    /// input before the ELU is kept for the backward pass.
    pub fn forward(
        &self,
        x: ArrayView2<'_, F>,
        g: ArrayView2<'_, F>,
        keep: f64,
        mut rng: Option<&mut dyn DropoutRng>,
        c: &mut Cache<F>,
    ) {
        let layers = self.layers();
        // Gating network.
        Self::dropout(
            g,
            |v| v,
            keep,
            &mut rng,
            &mut c.gating[0].mask,
            &mut c.gating[0].input,
        );
        for (l, layer) in layers.gating[..2].iter().enumerate() {
            matmul(
                c.gating[l].input.view(),
                layer.weight.view(),
                &mut c.gating[l].pre,
            );
            each_row(&mut c.gating[l].pre, |_, row| layer.add_bias(row));
            let pre = std::mem::take(&mut c.gating[l].pre);
            Self::dropout(
                pre.view(),
                elu,
                keep,
                &mut rng,
                &mut c.gating[l + 1].mask,
                &mut c.gating[l + 1].input,
            );
            c.gating[l].pre = pre;
        }
        let mut logits = Array2::zeros((0, 0));
        matmul(
            c.gating[2].input.view(),
            layers.gating[2].weight.view(),
            &mut logits,
        );
        each_row(&mut logits, |_, row| layers.gating[2].finish(row));
        c.alpha = logits;
        // Motion prediction network.
        Self::dropout(
            x,
            |v| v,
            keep,
            &mut rng,
            &mut c.experts[0].mask,
            &mut c.experts[0].input,
        );
        for (l, layer) in layers.experts[..2].iter().enumerate() {
            Self::expert_product(c, l, layer.weight);
            let mut pre = std::mem::take(&mut c.experts[l].pre);
            blend_rows(layer, &c.stacked[l], &c.alpha, &mut pre);
            Self::dropout(
                pre.view(),
                elu,
                keep,
                &mut rng,
                &mut c.experts[l + 1].mask,
                &mut c.experts[l + 1].input,
            );
            c.experts[l].pre = pre;
        }
        let last = &layers.experts[2];
        Self::expert_product(c, 2, last.weight);
        let mut out = std::mem::take(&mut c.output);
        blend_rows(last, &c.stacked[2], &c.alpha, &mut out);
        each_row(&mut out, |_, row| last.activation.apply(row));
        c.output = out;
    }

    /// Backward pass from `d_output` (gradient of the loss with respect to the output)
    /// into `grads` (same shapes as `params`, overwritten).
    pub fn backward(&self, c: &Cache<F>, d_output: &Array2<F>, grads: &mut [Array2<F>]) {
        self.backward_keeping(c, d_output, grads, None);
    }

    /// [`Self::backward`]; with `keep`, the gradients of the expert weights `W0..W2` are not
    /// formed (left as they are in `grads`): each is `experts[l].input^T . keep[l]`, the layer
    /// inputs in the cache and `keep[l]` the layer's stacked output gradient written here, so
    /// the optimizer can consume the products as they are made
    /// ([`crate::optimizer::AdamW::step_with_products`]).
    fn backward_keeping(
        &self,
        c: &Cache<F>,
        d_output: &Array2<F>,
        grads: &mut [Array2<F>],
        mut keep: Option<&mut [Array2<F>; 3]>,
    ) {
        use param::{B0, B1, B2, C0, C1, C2, V0, V1, V2, W0, W1, W2};
        let p = &self.params;
        let k = self.dims.experts;
        let batch = d_output.nrows();
        let mut d_alpha = Array2::<F>::zeros((batch, k));
        // Expert layers, last to first.
        let mut delta = d_output.clone();
        for (layer, (w, b)) in [(W2, B2), (W1, B1), (W0, B0)].into_iter().enumerate() {
            let l = 2 - layer;
            let o = p[b].ncols();
            // d stacked = alpha (x) delta; d alpha += sum_o delta * (stacked + bias); d bias.
            let mut d_stacked = Array2::<F>::zeros((batch, k * o));
            let mut d_bias = Array2::<F>::zeros((k, o));
            {
                let (delta, stacked, bias) = (
                    delta.as_standard_layout(),
                    c.stacked[l].as_standard_layout(),
                    p[b].as_standard_layout(),
                );
                let (Some(delta), Some(stacked), Some(bias), Some(d_st), Some(d_b)) = (
                    delta.as_slice(),
                    stacked.as_slice(),
                    bias.as_slice(),
                    d_stacked.as_slice_mut(),
                    d_bias.as_slice_mut(),
                ) else {
                    unreachable!("standard-layout arrays have slices");
                };
                for (r, ((dv, s), d_row)) in delta
                    .chunks_exact(o)
                    .zip(stacked.chunks_exact(k * o))
                    .zip(d_st.chunks_exact_mut(k * o))
                    .enumerate()
                {
                    for (e, (((ds, db), s), bias)) in d_row
                        .chunks_exact_mut(o)
                        .zip(d_b.chunks_exact_mut(o))
                        .zip(s.chunks_exact(o))
                        .zip(bias.chunks_exact(o))
                        .enumerate()
                    {
                        d_alpha[[r, e]] += F::unblend(c.alpha[[r, e]], ds, db, dv, s, bias);
                    }
                }
            }
            grads[b] = d_bias;
            if l > 0 {
                let mut d_in = Array2::zeros((0, 0));
                matmul(d_stacked.view(), p[w].t(), &mut d_in);
                delta = Self::through_dropout_and_elu(d_in, &c.experts[l], &c.experts[l - 1].pre);
            }
            match keep.as_deref_mut() {
                Some(kept) => kept[l] = d_stacked,
                None => matmul(c.experts[l].input.t(), d_stacked.view(), &mut grads[w]),
            }
        }
        // Softmax.
        let mut d_logits = Array2::<F>::zeros((batch, k));
        for r in 0..batch {
            let dot: F = (0..k).map(|e| c.alpha[[r, e]] * d_alpha[[r, e]]).sum();
            for e in 0..k {
                d_logits[[r, e]] = c.alpha[[r, e]] * (d_alpha[[r, e]] - dot);
            }
        }
        // Gating layers, last to first.
        let mut delta = d_logits;
        for (layer, (w, b)) in [(V2, C2), (V1, C1), (V0, C0)].into_iter().enumerate() {
            let l = 2 - layer;
            matmul(c.gating[l].input.t(), delta.view(), &mut grads[w]);
            grads[b] = delta.sum_axis(Axis(0)).insert_axis(Axis(0));
            if l > 0 {
                let mut d_in = Array2::zeros((0, 0));
                matmul(delta.view(), p[w].t(), &mut d_in);
                delta = Self::through_dropout_and_elu(d_in, &c.gating[l], &c.gating[l - 1].pre);
            }
        }
    }

    /// The gradient `d` of a layer's input `input = dropout(elu(pre))` (dropout's scales in
    /// `mask`, empty without dropout) taken back to `pre`. The ELU's slope below zero,
    /// `exp(pre)`, is `elu(pre) + 1`: with the scale `m`, `input + m`, so no exponential is
    /// taken again.
    fn through_dropout_and_elu(
        mut d: Array2<F>,
        layer: &LayerCache<F>,
        pre: &Array2<F>,
    ) -> Array2<F> {
        let LayerCache { input, mask, .. } = layer;
        if mask.dim() == d.dim() {
            Zip::from(&mut d)
                .and(pre)
                .and(input)
                .and(mask)
                .for_each(|v, &p, &i, &m| *v *= if p > F::zero() { m } else { i + m });
        } else {
            Zip::from(&mut d).and(pre).and(input).for_each(|v, &p, &i| {
                *v *= if p > F::zero() {
                    F::one()
                } else {
                    i + F::one()
                }
            });
        }
        d
    }
}

impl Mann<f32> {
    /// Backward pass and one `AdamW` step after [`Self::forward`]: the expert weight
    /// gradients are consumed as they are made instead of being stored and read back
    /// ([`crate::optimizer::AdamW::step_with_products`]). Returns the learning rate used.
    /// Same updates as `backward` then `AdamW::step`, to float rounding.
    pub fn backward_and_step(
        &mut self,
        c: &mut Cache<f32>,
        d_output: &Array2<f32>,
        optimizer: &mut crate::optimizer::AdamW,
        batches_per_epoch: usize,
    ) -> f64 {
        use param::{W0, W1, W2};
        let mut grads = std::mem::take(&mut c.grads);
        if grads.len() != self.params.len() {
            grads = self.params.iter().map(|p| Array2::zeros(p.dim())).collect();
        }
        let mut d_stacked = std::mem::take(&mut c.d_stacked);
        self.backward_keeping(c, d_output, &mut grads, Some(&mut d_stacked));
        let products = [(W0, 0), (W1, 1), (W2, 2)]
            .map(|(w, l)| (w, c.experts[l].input.view(), d_stacked[l].view()));
        let lr = optimizer.step_with_products(
            &mut self.params,
            &mut grads,
            batches_per_epoch,
            &products,
        );
        c.grads = grads;
        c.d_stacked = d_stacked;
        lr
    }
}

/// Mean squared error of `output` against `target` and its gradient (into `grad`).
pub fn mse<F: Real>(output: &Array2<F>, target: ArrayView2<'_, F>, grad: &mut Array2<F>) -> F {
    let n = F::of(output.len() as f64);
    if grad.dim() != output.dim() {
        *grad = Array2::zeros(output.dim());
    }
    let mut loss = F::zero();
    Zip::from(grad)
        .and(output)
        .and(&target)
        .for_each(|g, &o, &t| {
            let d = o - t;
            loss += d * d;
            *g = F::of(2.0) * d / n;
        });
    loss / n
}

impl<F: Real> Mann<F> {
    /// The network's layers (views of [`Self::params`]).
    #[must_use]
    pub fn layers(&self) -> Layers<'_, F> {
        use crate::nn::layers::Activation::{Elu, Identity, Softmax};
        use param::{B0, B1, B2, C0, C1, C2, V0, V1, V2, W0, W1, W2};
        let p = &self.params;
        let dense = |w: usize, b: usize, activation| Dense {
            weight: &p[w],
            bias: &p[b],
            activation,
        };
        let experts = |w: usize, b: usize, activation| Experts {
            weight: &p[w],
            bias: &p[b],
            activation,
        };
        Layers {
            gating: [
                dense(V0, C0, Elu),
                dense(V1, C1, Elu),
                dense(V2, C2, Softmax),
            ],
            experts: [
                experts(W0, B0, Elu),
                experts(W1, B1, Elu),
                experts(W2, B2, Identity),
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Real;

    /// The vectorized f32 blend and its backward agree with the scalar f64 ones on lengths
    /// that are and are not multiples of the vector width (the tails run in scalar code).
    #[test]
    fn vector_blend_matches_the_scalar_one() {
        for n in [1, 7, 15, 16, 17, 37, 350, 512] {
            let v: Vec<f32> = (0..n)
                .map(|i| ((i * 37 % 23) as f32 - 11.0) / 7.0)
                .collect();
            let s: Vec<f32> = (0..n).map(|i| ((i * 13 % 17) as f32 - 8.0) / 5.0).collect();
            let bias: Vec<f32> = (0..n).map(|i| (i % 5) as f32 * 0.25 - 0.5).collect();
            let wide = |x: &[f32]| x.iter().map(|&v| f64::from(v)).collect::<Vec<f64>>();
            let a = 0.3_f32;

            let mut dst = vec![0.5_f32; n];
            f32::blend_into(a, &mut dst, &v, &bias);
            let mut want = vec![0.5_f64; n];
            f64::blend_into(f64::from(a), &mut want, &wide(&v), &wide(&bias));
            for (i, (got, want)) in dst.iter().zip(&want).enumerate() {
                assert!(
                    (f64::from(*got) - want).abs() < 1e-6,
                    "blend {n}, element {i}"
                );
            }

            let (mut ds, mut db) = (vec![9.0_f32; n], vec![0.25_f32; n]);
            let acc = f32::unblend(a, &mut ds, &mut db, &v, &s, &bias);
            let (mut ds64, mut db64) = (vec![9.0_f64; n], vec![0.25_f64; n]);
            let want_acc = f64::unblend(
                f64::from(a),
                &mut ds64,
                &mut db64,
                &wide(&v),
                &wide(&s),
                &wide(&bias),
            );
            assert!(
                (f64::from(acc) - want_acc).abs() < 1e-5 * (1.0 + want_acc.abs()),
                "unblend {n}: {acc} vs {want_acc}"
            );
            for i in 0..n {
                assert!(
                    (f64::from(ds[i]) - ds64[i]).abs() < 1e-6,
                    "d stacked {n}, {i}"
                );
                assert!((f64::from(db[i]) - db64[i]).abs() < 1e-6, "d bias {n}, {i}");
            }
        }
    }
}

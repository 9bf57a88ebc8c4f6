//! The network's layers, defined once for training, both predictors and the ONNX export: a
//! dense layer, a layer of K experts blended per row by the gating weights, the ELU and the
//! softmax.
//!
//! A layer is a view of its tensors in [`Mann::params`](crate::network::Mann::params) (which stays one flat list, the
//! optimizer's and the model file's order). Each layer's row arithmetic (bias, blend,
//! activation) is written here once; callers differ only in how they form the product
//! `x W` (batched GEMMs in training, weight rows streamed over threads in the predictors).

use ndarray::Array2;

use crate::numerics::real::Real;

/// What follows a layer's affine part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// `elu(v) = v` above zero, `exp(v) - 1` below.
    Elu,
    /// Over the row: `exp(v_i - max) / sum_j exp(v_j - max)`.
    Softmax,
    /// None (the network's output).
    Identity,
}

/// The ELU, `v` above zero and `exp(v) - 1` below (through `exp_m1`, exact near zero, as
/// `PyTorch`'s).
#[must_use]
pub fn elu<F: Real>(v: F) -> F {
    if v > F::zero() { v } else { v.exp_m1() }
}

/// The softmax of `row`, in place (shifted by the row's maximum, so no exponential
/// overflows).
pub fn softmax<F: Real>(row: &mut [F]) {
    let max = row.iter().copied().fold(F::neg_infinity(), F::max);
    let mut sum = F::zero();
    for v in row.iter_mut() {
        *v = (*v - max).exp();
        sum += *v;
    }
    for v in row.iter_mut() {
        *v = *v / sum;
    }
}

impl Activation {
    /// Applies the activation to one row.
    pub fn apply<F: Real>(self, row: &mut [F]) {
        match self {
            Self::Elu => row.iter_mut().for_each(|v| *v = elu(*v)),
            Self::Softmax => softmax(row),
            Self::Identity => {}
        }
    }
}

/// A dense layer, `y = act(x W + b)`: `weight` is `in x out`, `bias` `1 x out`.
#[derive(Clone, Copy, Debug)]
pub struct Dense<'a, F: Real> {
    /// `in x out`.
    pub weight: &'a Array2<F>,
    /// `1 x out`.
    pub bias: &'a Array2<F>,
    /// What follows `x W + b`.
    pub activation: Activation,
}

impl<F: Real> Dense<'_, F> {
    /// The weights, row-major (empty if not in standard layout, which a loaded or trained
    /// network always is).
    #[must_use]
    pub fn weight_slice(&self) -> &[F] {
        self.weight.as_slice().unwrap_or(&[])
    }

    /// Adds the bias to one row holding `x W`.
    pub fn add_bias(&self, row: &mut [F]) {
        for (v, &b) in row.iter_mut().zip(self.bias.iter()) {
            *v += b;
        }
    }

    /// Finishes one row holding `x W`: adds the bias, then applies the activation.
    pub fn finish(&self, row: &mut [F]) {
        self.add_bias(row);
        self.activation.apply(row);
    }
}

/// K experts' dense layers side by side, blended per row by the gating weights `alpha`:
/// `y = act(sum_e alpha_e (x W_e + b_e))`. `weight` is `in x K*out` (expert `e`'s columns
/// `e*out..(e+1)*out`), `bias` `K x out`. Blending the outputs equals blending the weights
/// for a linear layer, so one product against all K experts serves every row.
#[derive(Clone, Copy, Debug)]
pub struct Experts<'a, F: Real> {
    /// `in x K*out`.
    pub weight: &'a Array2<F>,
    /// `K x out`.
    pub bias: &'a Array2<F>,
    /// What follows the blend.
    pub activation: Activation,
}

impl<F: Real> Experts<'_, F> {
    /// The weights, row-major (see [`Dense::weight_slice`]).
    #[must_use]
    pub fn weight_slice(&self) -> &[F] {
        self.weight.as_slice().unwrap_or(&[])
    }

    /// One row's blend before the activation: `out = sum_e alpha[e] (stacked[e] + bias[e])`,
    /// `stacked` the row's K expert products side by side.
    pub fn blend(&self, stacked: &[F], alpha: &[F], out: &mut [F]) {
        let o = out.len();
        out.fill(F::zero());
        let bias = self.bias.as_slice().unwrap_or(&[]);
        for ((&a, s), b) in alpha
            .iter()
            .zip(stacked.chunks_exact(o))
            .zip(bias.chunks_exact(o))
        {
            F::blend_into(a, out, s, b);
        }
    }

    /// One row's output: the blend, then the activation.
    pub fn finish(&self, stacked: &[F], alpha: &[F], out: &mut [F]) {
        self.blend(stacked, alpha, out);
        self.activation.apply(out);
    }
}

/// The network as layers: the gating network's three (ELU, ELU, softmax) and the motion
/// network's three expert layers (ELU, ELU, none).
#[derive(Clone, Copy, Debug)]
pub struct Layers<'a, F: Real> {
    /// Gating input to the experts' blend weights.
    pub gating: [Dense<'a, F>; 3],
    /// Motion input to the output.
    pub experts: [Experts<'a, F>; 3],
}

#[cfg(test)]
mod tests {
    use super::{Activation, elu, softmax};

    #[test]
    fn elu_and_softmax_follow_their_definitions() {
        // elu(1) = 1, elu(-1) = e^-1 - 1 = -0.632120..., elu(-1e-9) = -1e-9 to 1e-18.
        assert_eq!(elu(1.0_f64), 1.0);
        assert!((elu(-1.0_f64) - (-0.632_120_558_828_557_7)).abs() < 1e-15);
        assert!((elu(-1e-9_f64) + 1e-9).abs() < 1e-18);
        // softmax(0, ln 3) = (1/4, 3/4), and a shift by 1000 changes nothing.
        let mut row = [1000.0_f64, 1000.0 + 3.0_f64.ln()];
        softmax(&mut row);
        assert!((row[0] - 0.25).abs() < 1e-12 && (row[1] - 0.75).abs() < 1e-12);
        let mut id = [-2.0_f32, 3.0];
        Activation::Identity.apply(&mut id);
        assert_eq!(id, [-2.0, 3.0]);
    }
}

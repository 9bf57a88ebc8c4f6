//! Adam with decoupled weight decay and cosine warm restarts (`AdamWR`), stepped per batch.
//! The schedule is a pure function of the step, tested against hand-written values.

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

/// How weight decay is scaled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightDecayMode {
    /// `wd` as given.
    Plain,
    /// The original MANN code: `wd * sqrt(1 / (batches_per_epoch * period_epochs))`.
    Normalized,
}

/// Optimizer settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdamWConfig {
    /// Base learning rate.
    pub learning_rate: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
    /// How `weight_decay` is scaled.
    pub weight_decay_mode: WeightDecayMode,
    /// First restart period, epochs (10); each period doubles.
    pub restart_epochs: usize,
    /// Adam beta1 (0.9).
    pub beta1: f64,
    /// Adam beta2 (0.999).
    pub beta2: f64,
    /// Adam epsilon (1e-8).
    pub epsilon: f64,
}

impl Default for AdamWConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-3,
            weight_decay: 2.5e-3,
            weight_decay_mode: WeightDecayMode::Normalized,
            restart_epochs: 10,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }
}

/// Position in the warm-restart schedule at a global batch step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SchedulePoint {
    /// Cosine multiplier in [0, 1] (1 right after a restart).
    pub multiplier: f64,
    /// Length of the current period, epochs.
    pub period_epochs: usize,
}

/// The cosine warm-restart multiplier at `step` (batches since the start):
/// `0.5 (1 + cos(pi t / T))` with `t` batches into a period of `T` batches; periods last
/// `restart_epochs`, then double.
#[must_use]
pub fn schedule(step: usize, batches_per_epoch: usize, restart_epochs: usize) -> SchedulePoint {
    let mut period = restart_epochs.max(1);
    let mut start = 0usize;
    loop {
        let len = period * batches_per_epoch.max(1);
        if step < start + len {
            let t = (step - start) as f64 / len as f64;
            return SchedulePoint {
                multiplier: 0.5 * (1.0 + (std::f64::consts::PI * t).cos()),
                period_epochs: period,
            };
        }
        start += len;
        period *= 2;
    }
}

/// A run of parameters with their gradients and moments (p, g, m, v), updated by one thread.
type Chunk<'a> = (&'a mut [f32], &'a [f32], &'a mut [f32], &'a mut [f32]);

/// Adam moments of every parameter and the step count.
#[derive(Clone, Debug, PartialEq)]
pub struct AdamW {
    /// Settings.
    pub config: AdamWConfig,
    /// First moments.
    pub m: Vec<Array2<f32>>,
    /// Second moments.
    pub v: Vec<Array2<f32>>,
    /// Batches stepped so far.
    pub step: usize,
}

impl AdamW {
    /// Zero state for parameters of these shapes.
    #[must_use]
    pub fn new(config: AdamWConfig, params: &[Array2<f32>]) -> Self {
        let zeros = || params.iter().map(|p| Array2::zeros(p.dim())).collect();
        Self {
            config,
            m: zeros(),
            v: zeros(),
            step: 0,
        }
    }

    /// Learning rate and weight decay that the next step uses.
    #[must_use]
    pub fn rates(&self, batches_per_epoch: usize) -> (f64, f64) {
        let s = schedule(self.step, batches_per_epoch, self.config.restart_epochs);
        let wd = match self.config.weight_decay_mode {
            WeightDecayMode::Plain => self.config.weight_decay,
            WeightDecayMode::Normalized => {
                self.config.weight_decay
                    * (1.0 / (batches_per_epoch.max(1) * s.period_epochs) as f64).sqrt()
            }
        };
        (self.config.learning_rate * s.multiplier, wd * s.multiplier)
    }

    /// One step: Adam on the gradients plus decoupled weight decay, both scaled by the
    /// schedule. Returns the learning rate used.
    pub fn step(
        &mut self,
        params: &mut [Array2<f32>],
        grads: &[Array2<f32>],
        batches_per_epoch: usize,
    ) -> f64 {
        let (lr, update) = self.begin_step(batches_per_epoch);
        self.apply_all(&update, params, grads, &[]);
        lr
    }

    /// [`Self::step`] where the gradients of some parameters are given as products `x^T . dy`
    /// (`(parameter index, x, dy)`) instead of in `grads`: where the shapes fit the kernels each
    /// such gradient is consumed piece by piece as [`crate::gemm::weight_gradient_update`] makes
    /// it (never stored, the optimizer's pass riding on the product), otherwise it is formed
    /// first (in `grads`). The update of every element is the same either way. Returns the
    /// learning rate.
    pub fn step_with_products(
        &mut self,
        params: &mut [Array2<f32>],
        grads: &mut [Array2<f32>],
        batches_per_epoch: usize,
        products: &[(usize, ArrayView2<'_, f32>, ArrayView2<'_, f32>)],
    ) -> f64 {
        let (lr, update) = self.begin_step(batches_per_epoch);
        let apply =
            |p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]| update.apply(p, g, m, v);
        let threads = crate::gemm::threads();
        let mut consumed = Vec::with_capacity(products.len());
        for &(i, x, dy) in products {
            let (Some(p), Some(m), Some(v)) = (
                params[i].as_slice_mut(),
                self.m[i].as_slice_mut(),
                self.v[i].as_slice_mut(),
            ) else {
                unreachable!("parameters and moments are standard-layout arrays");
            };
            if crate::gemm::weight_gradient_update(threads, x, dy, (p, m, v), &apply) {
                consumed.push(i);
            } else {
                let g = &mut grads[i];
                if g.dim() != (x.ncols(), dy.ncols()) {
                    *g = Array2::zeros((x.ncols(), dy.ncols()));
                }
                ndarray::linalg::general_mat_mul(1.0, &x.t(), &dy, 0.0, g);
            }
        }
        self.apply_all(&update, params, grads, &consumed);
        lr
    }

    /// Applies `update` to every parameter but those in `skip`, the large tensors split over
    /// the GEMM threads (memory traffic bounds this: four reads and three writes per
    /// parameter).
    fn apply_all(
        &mut self,
        update: &Update,
        params: &mut [Array2<f32>],
        grads: &[Array2<f32>],
        skip: &[usize],
    ) {
        let threads = crate::gemm::threads();
        let mut jobs: Vec<Vec<Chunk<'_>>> = (0..threads).map(|_| Vec::new()).collect();
        for (i, (((p, g), m), v)) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
            .enumerate()
        {
            if skip.contains(&i) {
                continue;
            }
            let (Some(p), Some(g), Some(m), Some(v)) = (
                p.as_slice_mut(),
                g.as_slice(),
                m.as_slice_mut(),
                v.as_slice_mut(),
            ) else {
                unreachable!("parameters, gradients and moments are standard-layout arrays");
            };
            let chunk = p.len().div_ceil(threads).max(1);
            for (t, (((p, g), m), v)) in p
                .chunks_mut(chunk)
                .zip(g.chunks(chunk))
                .zip(m.chunks_mut(chunk))
                .zip(v.chunks_mut(chunk))
                .enumerate()
            {
                jobs[t].push((p, g, m, v));
            }
        }
        jobs.retain(|job| !job.is_empty());
        crate::gemm::parallel(jobs, |job: Vec<Chunk<'_>>| {
            for (p, g, m, v) in job {
                update.apply(p, g, m, v);
            }
        });
    }

    /// Advances the step count and returns the learning rate and the update this step applies.
    fn begin_step(&mut self, batches_per_epoch: usize) -> (f64, Update) {
        let (lr, wd) = self.rates(batches_per_epoch);
        self.step += 1;
        let c = &self.config;
        let t = self.step as i32;
        let bias1 = 1.0 - c.beta1.powi(t);
        let bias2 = 1.0 - c.beta2.powi(t);
        let update = Update {
            b1: c.beta1 as f32,
            b2: c.beta2 as f32,
            step_size: (lr / bias1) as f32,
            inv_bias2_sqrt: (1.0 / bias2.sqrt()) as f32,
            eps: c.epsilon as f32,
            decay: wd as f32,
        };
        (lr, update)
    }
}

/// The coefficients of one `AdamW` step.
#[derive(Clone, Copy)]
struct Update {
    b1: f32,
    b2: f32,
    step_size: f32,
    inv_bias2_sqrt: f32,
    eps: f32,
    decay: f32,
}

impl Update {
    /// Updates parameters `p` and moments `m`, `v` from gradients `g` (all one length), in
    /// the widest vectors the CPU has (the same arithmetic element by element, so the
    /// result does not depend on the vector width: no fused multiply-adds).
    fn apply(&self, p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32]) {
        struct Apply<'a> {
            update: Update,
            p: &'a mut [f32],
            g: &'a [f32],
            m: &'a mut [f32],
            v: &'a mut [f32],
        }
        impl pulp::WithSimd for Apply<'_> {
            type Output = ();
            // Compiled for the dispatched instruction set only when inlined into the dispatch.
            #[allow(clippy::inline_always)]
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _simd: S) {
                let Apply { update, p, g, m, v } = self;
                let Update {
                    b1,
                    b2,
                    step_size,
                    inv_bias2_sqrt,
                    eps,
                    decay,
                } = update;
                let n = p.len();
                let (g, m, v) = (&g[..n], &mut m[..n], &mut v[..n]);
                for i in 0..n {
                    m[i] = b1 * m[i] + (1.0 - b1) * g[i];
                    v[i] = b2 * v[i] + (1.0 - b2) * g[i] * g[i];
                    let update = step_size * m[i] / (v[i].sqrt() * inv_bias2_sqrt + eps);
                    p[i] -= update + decay * p[i];
                }
            }
        }
        crate::gemm::arch().dispatch(Apply {
            update: *self,
            p,
            g,
            m,
            v,
        });
    }
}

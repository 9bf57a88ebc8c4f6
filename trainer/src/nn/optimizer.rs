//! Adam with decoupled weight decay and cosine warm restarts (`AdamWR`), stepped per batch.
//! The schedule is a pure function of the step, tested against hand-written values.

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use crate::bf16::Bf16;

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
    /// How the moments are stored (f32 unless asked; absent in files from before it).
    #[serde(default)]
    pub moments: MomentPrecision,
}

/// How the optimizer's two moments are stored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MomentPrecision {
    /// f32, as `PyTorch`'s `AdamW`.
    #[default]
    F32,
    /// bfloat16 with stochastic rounding: 16 bytes of optimizer traffic per weight and
    /// step instead of 24 and 2 bytes less memory per weight, the update itself computed
    /// in f32.
    Bf16,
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
            moments: MomentPrecision::F32,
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

/// Adam's first and second moments of every parameter, at their storage precision.
#[derive(Clone, Debug, PartialEq)]
pub enum Moments {
    /// f32 moments.
    F32 {
        /// First moments.
        m: Vec<Array2<f32>>,
        /// Second moments.
        v: Vec<Array2<f32>>,
    },
    /// bfloat16 moments, stochastically rounded.
    Bf16 {
        /// First moments.
        m: Vec<Array2<Bf16>>,
        /// Second moments.
        v: Vec<Array2<Bf16>>,
    },
}

impl Moments {
    /// Zeros for parameters of these shapes.
    #[must_use]
    pub fn zeros(precision: MomentPrecision, params: &[Array2<f32>]) -> Self {
        fn zeros<M: Clone + Default>(params: &[Array2<f32>]) -> Vec<Array2<M>> {
            params
                .iter()
                .map(|p| Array2::from_elem(p.dim(), M::default()))
                .collect()
        }
        match precision {
            MomentPrecision::F32 => Self::F32 {
                m: zeros(params),
                v: zeros(params),
            },
            MomentPrecision::Bf16 => Self::Bf16 {
                m: zeros(params),
                v: zeros(params),
            },
        }
    }

    /// The precision they are stored at.
    #[must_use]
    pub fn precision(&self) -> MomentPrecision {
        match self {
            Self::F32 { .. } => MomentPrecision::F32,
            Self::Bf16 { .. } => MomentPrecision::Bf16,
        }
    }

    /// Both moments as f32 (exact for either precision).
    #[must_use]
    pub fn to_f32(&self) -> (Vec<Array2<f32>>, Vec<Array2<f32>>) {
        match self {
            Self::F32 { m, v } => (m.clone(), v.clone()),
            Self::Bf16 { m, v } => {
                let wide = |t: &Vec<Array2<Bf16>>| t.iter().map(|a| a.mapv(Bf16::value)).collect();
                (wide(m), wide(v))
            }
        }
    }

    /// Moments given as f32, stored at `precision` (rounded to the nearest bfloat16 there).
    #[must_use]
    pub fn from_f32(precision: MomentPrecision, m: Vec<Array2<f32>>, v: Vec<Array2<f32>>) -> Self {
        match precision {
            MomentPrecision::F32 => Self::F32 { m, v },
            MomentPrecision::Bf16 => {
                let narrow = |t: Vec<Array2<f32>>| t.iter().map(|a| a.mapv(Bf16::of)).collect();
                Self::Bf16 {
                    m: narrow(m),
                    v: narrow(v),
                }
            }
        }
    }
}

/// Adam moments of every parameter and the step count.
#[derive(Clone, Debug, PartialEq)]
pub struct AdamW {
    /// Settings.
    pub config: AdamWConfig,
    /// First and second moments, at `config.moments`' precision.
    pub moments: Moments,
    /// Batches stepped so far.
    pub step: usize,
}

impl AdamW {
    /// Zero state for parameters of these shapes.
    #[must_use]
    pub fn new(config: AdamWConfig, params: &[Array2<f32>]) -> Self {
        Self {
            config,
            moments: Moments::zeros(config.moments, params),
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
        match &mut self.moments {
            Moments::F32 { m, v } => apply_all(&update, params, grads, (m, v), &[]),
            Moments::Bf16 { m, v } => apply_all(&update, params, grads, (m, v), &[]),
        }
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
        match &mut self.moments {
            Moments::F32 { m, v } => step_products(&update, params, grads, (m, v), products),
            Moments::Bf16 { m, v } => step_products(&update, params, grads, (m, v), products),
        }
        lr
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
            seed: self.step as u32,
        };
        (lr, update)
    }
}

/// [`AdamW::step_with_products`] on moments of element type `M`.
fn step_products<M: Moment>(
    update: &Update,
    params: &mut [Array2<f32>],
    grads: &mut [Array2<f32>],
    (m, v): (&mut [Array2<M>], &mut [Array2<M>]),
    products: &[(usize, ArrayView2<'_, f32>, ArrayView2<'_, f32>)],
) {
    let threads = crate::gemm::threads();
    let mut consumed = Vec::with_capacity(products.len());
    for &(i, x, dy) in products {
        let (Some(p), Some(mi), Some(vi)) = (
            params[i].as_slice_mut(),
            m[i].as_slice_mut(),
            v[i].as_slice_mut(),
        ) else {
            unreachable!("parameters and moments are standard-layout arrays");
        };
        // The tensor's seed once, not per block of rows.
        let of_tensor = update.of_tensor(i);
        let apply = |offset: usize, rows: crate::gemm::Rows<'_, M>| {
            of_tensor.apply(offset, rows);
        };
        if crate::gemm::weight_gradient_update(threads, x, dy, (p, mi, vi), &apply) {
            consumed.push(i);
        } else {
            let g = &mut grads[i];
            if g.dim() != (x.ncols(), dy.ncols()) {
                *g = Array2::zeros((x.ncols(), dy.ncols()));
            }
            ndarray::linalg::general_mat_mul(1.0, &x.t(), &dy, 0.0, g);
        }
    }
    apply_all(update, params, grads, (m, v), &consumed);
}

/// A run of parameters with their gradients and moments, updated by one thread: the
/// parameter's index, the run's first element, and the run.
type Chunk<'a, M> = (usize, usize, crate::gemm::Rows<'a, M>);

/// Applies `update` to every parameter but those in `skip`, the large tensors split over
/// the GEMM threads (memory traffic bounds this: four reads and three writes per
/// parameter).
fn apply_all<M: Moment>(
    update: &Update,
    params: &mut [Array2<f32>],
    grads: &[Array2<f32>],
    (m, v): (&mut [Array2<M>], &mut [Array2<M>]),
    skip: &[usize],
) {
    let threads = crate::gemm::threads();
    let mut jobs: Vec<Vec<Chunk<'_, M>>> = (0..threads).map(|_| Vec::new()).collect();
    for (i, (((p, g), m), v)) in params.iter_mut().zip(grads).zip(m).zip(v).enumerate() {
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
            jobs[t].push((i, t * chunk, (p, g, m, v)));
        }
    }
    jobs.retain(|job| !job.is_empty());
    crate::gemm::parallel(jobs, |job: Vec<Chunk<'_, M>>| {
        for (i, offset, rows) in job {
            update.of_tensor(i).apply(offset, rows);
        }
    });
}

/// An optimizer moment's storage: f32, or bfloat16 written with stochastic rounding.
pub trait Moment: Copy + Default + Send + Sync + 'static {
    /// The stored value.
    fn get(self) -> f32;
    /// `x` stored; `dither` 16 random bits where the storage rounds.
    fn put(x: f32, dither: u32) -> Self;
}

impl Moment for f32 {
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn get(self) -> f32 {
        self
    }
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn put(x: f32, _dither: u32) -> Self {
        x
    }
}

impl Moment for Bf16 {
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn get(self) -> f32 {
        self.value()
    }
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn put(x: f32, dither: u32) -> Self {
        Self::dithered(x, dither)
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
    /// Where the stochastic rounding's draws start: the step, then mixed with the tensor.
    seed: u32,
}

impl Update {
    /// The update of parameter tensor `index`: the same coefficients, the tensor's own draws.
    fn of_tensor(self, index: usize) -> Self {
        Self {
            seed: crate::bf16::mix(self.seed, index as u32),
            ..self
        }
    }

    /// Updates parameters `p` and moments `m`, `v` from gradients `g` (all one length; `offset`
    /// the index of their first element in the tensor, for the rounding draws), in the
    /// widest vectors the CPU has (the same arithmetic element by element, so the
    /// result does not depend on the vector width: no fused multiply-adds). The step uses
    /// the moments before they are stored.
    fn apply<M: Moment>(&self, offset: usize, (p, g, m, v): crate::gemm::Rows<'_, M>) {
        struct Apply<'a, M> {
            update: Update,
            offset: usize,
            p: &'a mut [f32],
            g: &'a [f32],
            m: &'a mut [M],
            v: &'a mut [M],
        }
        impl<M: Moment> pulp::WithSimd for Apply<'_, M> {
            type Output = ();
            // Compiled for the dispatched instruction set only when inlined into the dispatch.
            #[allow(clippy::inline_always)]
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _simd: S) {
                let Apply {
                    update,
                    offset,
                    p,
                    g,
                    m,
                    v,
                } = self;
                let Update {
                    b1,
                    b2,
                    step_size,
                    inv_bias2_sqrt,
                    eps,
                    decay,
                    seed,
                } = update;
                let n = p.len();
                let (g, m, v) = (&g[..n], &mut m[..n], &mut v[..n]);
                // Element indices wrap at 2^32: the draws only need to differ between
                // neighbours (32-bit indices keep the loop in 16-lane vectors).
                let base = offset as u32;
                for i in 0..n {
                    let mi = b1 * m[i].get() + (1.0 - b1) * g[i];
                    let vi = b2 * v[i].get() + (1.0 - b2) * g[i] * g[i];
                    // One draw per element and step: its low half rounds m, its high half v.
                    let draw = crate::bf16::mix(seed, base.wrapping_add(i as u32));
                    m[i] = M::put(mi, draw);
                    v[i] = M::put(vi, draw >> 16);
                    let update = step_size * mi / (vi.sqrt() * inv_bias2_sqrt + eps);
                    p[i] -= update + decay * p[i];
                }
            }
        }
        crate::gemm::arch().dispatch(Apply {
            update: *self,
            offset,
            p,
            g,
            m,
            v,
        });
    }
}

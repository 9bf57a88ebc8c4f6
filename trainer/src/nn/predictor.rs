//! One-frame inference for the live controller: allocation-free, on one core or several.
//!
//! Batch-1 inference reads every expert weight once per frame (20.7 MB at the thesis
//! sizes), so it is bound by memory bandwidth, not arithmetic. One core streams about
//! 21 GB/s here; a second core streaming the other half of each weight matrix nearly doubles
//! that. [`Model::predictor_on`] with `threads > 1` starts persistent worker threads, each
//! owning a copy of its rows of the three expert weight matrices; per layer the caller posts
//! the layer input, computes its own rows, and adds the workers' partial sums.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

use ndarray::Array2;

use crate::bf16::Bf16;
use crate::model::Model;

/// How long an idle worker spins for the next layer before it sleeps. Layers of one frame
/// come a few hundred microseconds apart; frames of a 60 Hz controller 16.7 ms apart, so the
/// worker sleeps between frames and is woken (at the start of `predict`) for the next.
const SPIN_BEFORE_SLEEP: Duration = Duration::from_millis(1);

/// Posted job word: `(job number << 2) | layer`; layer 3 tells the worker to stop.
const STOP: u64 = 3;

impl Model {
    /// A one-thread predictor with its buffers allocated once.
    #[must_use]
    pub fn predictor(&self) -> Predictor<'_> {
        self.predictor_on(1)
    }

    /// A predictor splitting every expert product over `threads` cores (the caller's and
    /// `threads - 1` workers, which copy their rows of the weights once here). Results
    /// differ from the one-thread predictor only by float rounding (partial sums are added
    /// in a different order). Falls back to fewer threads, with a warning in the log, when
    /// a worker cannot be started.
    #[must_use]
    pub fn predictor_on(&self, threads: usize) -> Predictor<'_> {
        self.predictor_with(threads, Precision::F32)
    }

    /// [`Self::predictor_on`] with the expert weights held at `precision` (a copy made
    /// here for [`Precision::Bf16`]; the gating network stays f32).
    #[must_use]
    pub fn predictor_with(&self, threads: usize, precision: Precision) -> Predictor<'_> {
        let d = self.network.dims;
        let parts = threads.clamp(1, 16);
        let mut helpers = Vec::new();
        for part in 1..parts {
            match Helper::start(self, part, parts, precision) {
                Ok(h) => helpers.push(h),
                Err(e) => {
                    log::warn!("predictor: no worker thread {part} ({e}); running on fewer");
                    break;
                }
            }
        }
        // Rows the caller computes itself: up to the first worker's first row.
        let own_rows = std::array::from_fn(|i| {
            helpers
                .first()
                .map_or(self.network.layers().experts[i].weight.nrows(), |h| {
                    h.rows[i].0
                })
        });
        let reduced = (precision == Precision::Bf16).then(|| {
            std::array::from_fn(|i| {
                let w = &self.network.layers().experts[i].weight;
                let own = own_rows[i] * w.ncols();
                w.as_slice().map_or_else(Vec::new, |s| {
                    s[..own].iter().map(|&v| Bf16::of(v)).collect()
                })
            })
        });
        Predictor {
            model: self,
            reduced,
            xn: vec![0.0; d.x],
            gn: vec![0.0; d.g],
            gh: [vec![0.0; d.gating_hidden], vec![0.0; d.gating_hidden]],
            stacked: vec![0.0; d.experts * d.hidden.max(d.y)],
            h: [vec![0.0; d.hidden], vec![0.0; d.hidden]],
            own_rows,
            helpers,
            input_clamp: None,
        }
    }
}

/// One-frame inference without allocation (for the live controller).
pub struct Predictor<'a> {
    /// Normalized inputs are clamped to this many training standard deviations either side
    /// of the mean (`None`: not clamped), so a controller fed its own drifting predictions
    /// never shows the network values far outside what it was trained on.
    pub input_clamp: Option<f32>,
    model: &'a Model,
    /// The caller's rows of the expert weights in bf16, when asked for.
    reduced: Option<[Vec<Bf16>; 3]>,
    xn: Vec<f32>,
    gn: Vec<f32>,
    gh: [Vec<f32>; 2],
    stacked: Vec<f32>,
    h: [Vec<f32>; 2],
    /// Weight rows of each expert layer the calling thread computes.
    own_rows: [usize; 3],
    helpers: Vec<Helper>,
}

/// How the predictor holds the expert weights.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// As trained (the default).
    #[default]
    F32,
    /// bfloat16 (8 bits of mantissa, rounded to nearest even): half the bytes to stream per
    /// frame, at a small error against f32 (see docs/benchmarks.md).
    Bf16,
}

impl Precision {
    /// bf16 when `bf16` is set, else f32 (for settings that store a flag).
    #[must_use]
    pub fn bf16_if(bf16: bool) -> Self {
        if bf16 { Self::Bf16 } else { Self::F32 }
    }
}

/// A weight element the product kernel reads.
pub(crate) trait Weight: Copy + Send + Sync + 'static {
    fn value(self) -> f32;
}

impl Weight for f32 {
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn value(self) -> f32 {
        self
    }
}

impl Weight for Bf16 {
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn value(self) -> f32 {
        Bf16::value(self)
    }
}

/// A worker's rows of one expert weight matrix, at the predictor's precision.
enum Rows {
    F32(Vec<f32>),
    Bf16(Vec<Bf16>),
}

impl Rows {
    fn len(&self) -> usize {
        match self {
            Self::F32(w) => w.len(),
            Self::Bf16(w) => w.len(),
        }
    }
}

/// `out = input . w` for a row-major `w` (`input.len()` x `out.len()`): [`vec_mat_rows`]
/// for one row.
fn vec_mat<W: Weight>(input: &[f32], w: &[W], out: &mut [f32]) {
    vec_mat_rows(input, input.len(), w, out, out.len());
}

/// `out_r = input_r . w` for every row `r` of `inputs` (rows of `n_in`) and `outs` (rows of
/// `cols`), `w` row-major `n_in` x `cols`, eight weight rows at a time: eight streams from
/// memory in flight and an eighth of the passes over each output, compiled for the best
/// vector unit found at run time. One weight row at a time streams at about 13 GB/s here,
/// eight at about 21 GB/s (1.5 ms -> 0.98 ms per frame on one core). Every input row meets
/// each block of weights while it is in cache, and each output value is summed in the same
/// order whatever the number of rows, so a row's result does not depend on its batch.
pub(crate) fn vec_mat_rows<W: Weight>(
    inputs: &[f32],
    n_in: usize,
    w: &[W],
    outs: &mut [f32],
    cols: usize,
) {
    /// Rows streamed together.
    const R: usize = 8;
    struct VecMat<'a, W> {
        inputs: &'a [f32],
        n_in: usize,
        w: &'a [W],
        outs: &'a mut [f32],
        cols: usize,
    }
    impl<W: Weight> pulp::WithSimd for VecMat<'_, W> {
        type Output = ();
        // pulp compiles this for the dispatched instruction set only if it inlines into
        // its dispatch.
        #[allow(clippy::inline_always)]
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) {
            let Self {
                inputs,
                n_in,
                w,
                outs,
                cols,
            } = self;
            outs.fill(0.0);
            if n_in == 0 || cols == 0 {
                return;
            }
            let full = n_in / R * R;
            for (b, block) in w[..full * cols].chunks_exact(R * cols).enumerate() {
                let r: [&[W]; R] = std::array::from_fn(|q| &block[q * cols..(q + 1) * cols]);
                for (input, out) in inputs.chunks_exact(n_in).zip(outs.chunks_exact_mut(cols)) {
                    let vs = &input[b * R..(b + 1) * R];
                    for j in 0..cols {
                        let mut acc = out[j];
                        for q in 0..R {
                            acc = vs[q].mul_add(r[q][j].value(), acc);
                        }
                        out[j] = acc;
                    }
                }
            }
            for (k, row) in w[full * cols..].chunks_exact(cols).enumerate() {
                for (input, out) in inputs.chunks_exact(n_in).zip(outs.chunks_exact_mut(cols)) {
                    let v = input[full + k];
                    for (o, &a) in out.iter_mut().zip(row) {
                        *o = v.mul_add(a.value(), *o);
                    }
                }
            }
        }
    }
    debug_assert_eq!(w.len(), n_in * cols);
    crate::gemm::arch().dispatch(VecMat {
        inputs,
        n_in,
        w,
        outs,
        cols,
    });
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// What the caller and one worker share.
struct Shared {
    /// The last job posted (see [`STOP`] for the encoding).
    posted: AtomicU64,
    /// Number of the last job the worker finished.
    finished: AtomicU64,
    /// The worker's rows of the current layer's input.
    input: Mutex<Vec<f32>>,
    /// The worker's partial sums of the current layer (`K * out` values).
    output: Mutex<Vec<f32>>,
}

/// The caller's side of one worker thread.
struct Helper {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    /// Per expert layer, the weight rows `lo..hi` the worker computes.
    rows: [(usize, usize); 3],
    /// Jobs posted so far.
    jobs: u64,
}

impl Helper {
    /// Starts the worker for part `part` of `parts` (by weight rows, in multiples of 8).
    fn start(
        model: &Model,
        part: usize,
        parts: usize,
        precision: Precision,
    ) -> std::io::Result<Self> {
        let d = model.network.dims;
        // Part boundaries in multiples of 8 rows (the streaming block); the last part ends
        // at the last row.
        let bound = |n: usize, i: usize| {
            if i == parts {
                n
            } else {
                (n * i / parts / 8 * 8).min(n)
            }
        };
        let rows = model.network.layers().experts.map(|l| {
            let n = l.weight.nrows();
            (bound(n, part), bound(n, part + 1))
        });
        let weights: [(Rows, usize); 3] = std::array::from_fn(|i| {
            let w = &model.network.layers().experts[i].weight;
            let cols = w.ncols();
            let (lo, hi) = rows[i];
            let part = w.as_slice().map_or(&[][..], |s| &s[lo * cols..hi * cols]);
            let part = match precision {
                Precision::F32 => Rows::F32(part.to_vec()),
                Precision::Bf16 => Rows::Bf16(part.iter().map(|&v| Bf16::of(v)).collect()),
            };
            (part, cols)
        });
        let widest_in = rows.iter().map(|(lo, hi)| hi - lo).max().unwrap_or(0);
        let shared = Arc::new(Shared {
            posted: AtomicU64::new(0),
            finished: AtomicU64::new(0),
            input: Mutex::new(vec![0.0; widest_in]),
            output: Mutex::new(vec![0.0; d.experts * d.hidden.max(d.y)]),
        });
        let s = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name(format!("ringside-predict-{part}"))
            .spawn(move || work(&s, &weights))?;
        Ok(Self {
            shared,
            thread: Some(thread),
            rows,
            jobs: 0,
        })
    }

    fn thread(&self) -> Option<&Thread> {
        self.thread.as_ref().map(JoinHandle::thread)
    }

    /// Wakes the worker early so it is spinning when the first layer is posted.
    fn wake(&self) {
        if let Some(t) = self.thread() {
            t.unpark();
        }
    }

    /// Posts layer `layer`: hands the worker its rows of the layer `input`.
    fn post(&mut self, layer: usize, input: &[f32]) {
        let (lo, hi) = self.rows[layer];
        lock(&self.shared.input)[..hi - lo].copy_from_slice(&input[lo..hi]);
        self.jobs += 1;
        self.shared
            .posted
            .store((self.jobs << 2) | layer as u64, Ordering::Release);
        self.wake();
    }

    /// Waits for the posted layer and adds the worker's partial sums into `out`. Should the
    /// worker have died (a bug), its rows are computed here from `w` from then on.
    fn add_into(&mut self, layer: usize, w: &[f32], out: &mut [f32]) {
        let finished = self.thread.is_some()
            && spin_until(
                || (self.shared.finished.load(Ordering::Acquire) >= self.jobs).then_some(true),
                || {
                    if self.thread.as_ref().is_none_or(JoinHandle::is_finished) {
                        return Some(false);
                    }
                    std::thread::yield_now();
                    None
                },
            );
        if !finished {
            if let Some(t) = self.thread.take() {
                let _ = t.join();
                log::error!("predictor worker stopped; computing its rows on the caller");
            }
            let (lo, hi) = self.rows[layer];
            let input = lock(&self.shared.input);
            let mut part = lock(&self.shared.output);
            let cols = out.len();
            vec_mat(
                &input[..hi - lo],
                &w[lo * cols..hi * cols],
                &mut part[..cols],
            );
        }
        let part = lock(&self.shared.output);
        for (o, p) in out.iter_mut().zip(part.iter()) {
            *o += p;
        }
    }
}

impl Drop for Helper {
    fn drop(&mut self) {
        self.shared.posted.store(STOP, Ordering::Release);
        self.wake();
        if let Some(t) = self.thread.take() {
            // A worker that panicked has nothing left to clean up.
            let _ = t.join();
        }
    }
}

/// Spins until `ready` gives a value; after each [`SPIN_BEFORE_SLEEP`] of spinning calls
/// `idle` (which sleeps or yields the core) and returns what `idle` gives, if anything.
fn spin_until<T>(mut ready: impl FnMut() -> Option<T>, mut idle: impl FnMut() -> Option<T>) -> T {
    let mut since = Instant::now();
    let mut spins = 0_u32;
    loop {
        if let Some(v) = ready() {
            return v;
        }
        spins = spins.wrapping_add(1);
        if spins.is_multiple_of(256) && since.elapsed() > SPIN_BEFORE_SLEEP {
            if let Some(v) = idle() {
                return v;
            }
            since = Instant::now();
        }
        std::hint::spin_loop();
    }
}

/// The worker loop: wait for a layer, multiply its rows, publish, until told to stop.
fn work(shared: &Shared, weights: &[(Rows, usize); 3]) {
    let mut done = 0_u64;
    loop {
        let job = spin_until(
            || {
                let p = shared.posted.load(Ordering::Acquire);
                (p & 3 == STOP || p >> 2 > done).then_some(p)
            },
            || {
                std::thread::park();
                None
            },
        );
        if job & 3 == STOP {
            return;
        }
        let (w, cols) = &weights[(job & 3) as usize];
        {
            let input = lock(&shared.input);
            let mut out = lock(&shared.output);
            let rows = w.len() / (*cols).max(1);
            match w {
                Rows::F32(w) => vec_mat(&input[..rows], w, &mut out[..*cols]),
                Rows::Bf16(w) => vec_mat(&input[..rows], w, &mut out[..*cols]),
            }
        }
        done = job >> 2;
        shared.finished.store(done, Ordering::Release);
    }
}

/// `out = input . w` with the rows past `own` given to the helpers (posted beforehand
/// with [`Helper::post`] unless `post` is set).
#[allow(clippy::too_many_arguments)]
fn expert_product(
    helpers: &mut [Helper],
    layer: usize,
    own: usize,
    w: &Array2<f32>,
    reduced: Option<&[Bf16]>,
    input: &[f32],
    out: &mut [f32],
    post: bool,
) {
    let w = w.as_slice().unwrap_or(&[]);
    if post {
        for h in helpers.iter_mut() {
            h.post(layer, input);
        }
    }
    let cols = out.len();
    match reduced {
        Some(r) => vec_mat(&input[..own], &r[..own * cols], out),
        None => vec_mat(&input[..own], &w[..own * cols], out),
    }
    for h in helpers.iter_mut() {
        h.add_into(layer, w, out);
    }
}

impl Predictor<'_> {
    /// Threads this predictor computes on (the caller's included).
    #[must_use]
    pub fn threads(&self) -> usize {
        1 + self.helpers.len()
    }

    /// The gating network alone: the experts' blend weights for the raw gating input `g`
    /// (what [`Self::predict`] computes first; a trace of the experts over a take needs
    /// nothing more, about a hundredth of the whole network's work).
    pub fn gate(&mut self, g: &[f32], alpha: &mut [f32]) {
        gate_into(
            self.model,
            self.input_clamp,
            g,
            &mut self.gn,
            &mut self.gh,
            alpha,
        );
    }

    /// [`Self::predict`] for each row of `x` and `g` (raw, row-major, the model's widths):
    /// the raw outputs and the expert weights, row-major.
    pub fn predict_rows(&mut self, x: &[f32], g: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let d = self.model.network.dims;
        let rows = (x.len() / d.x.max(1)).min(g.len() / d.g.max(1));
        let (mut y, mut alpha) = (vec![0.0; rows * d.y], vec![0.0; rows * d.experts]);
        for (r, (y, alpha)) in y
            .chunks_exact_mut(d.y)
            .zip(alpha.chunks_exact_mut(d.experts))
            .enumerate()
        {
            self.predict(
                &x[r * d.x..(r + 1) * d.x],
                &g[r * d.g..(r + 1) * d.g],
                y,
                alpha,
            );
        }
        (y, alpha)
    }

    /// Predicts one frame from raw (unnormalized) `x` and `g`; writes the raw output into `y`
    /// and the expert weights into `alpha`.
    pub fn predict(&mut self, x: &[f32], g: &[f32], y: &mut [f32], alpha: &mut [f32]) {
        for h in &self.helpers {
            h.wake();
        }
        let m = self.model;
        let d = m.network.dims;
        let ds = &m.header.dataset;
        normalize_into(x, &ds.x_norm, self.input_clamp, &mut self.xn);
        // The workers start on the first expert layer while this thread runs the gating.
        for h in &mut self.helpers {
            h.post(0, &self.xn);
        }
        self.gate(g, alpha);
        let hk = d.experts * d.hidden;
        let own = self.own_rows;
        let [e0, e1, e2] = m.network.layers().experts;
        let stacked = &mut self.stacked[..hk];
        expert_product(
            &mut self.helpers,
            0,
            own[0],
            e0.weight,
            self.reduced.as_ref().map(|r| r[0].as_slice()),
            &self.xn,
            stacked,
            false,
        );
        e0.finish(stacked, alpha, &mut self.h[0]);
        let (h0, h1) = self.h.split_at_mut(1);
        expert_product(
            &mut self.helpers,
            1,
            own[1],
            e1.weight,
            self.reduced.as_ref().map(|r| r[1].as_slice()),
            &h0[0],
            stacked,
            true,
        );
        e1.finish(stacked, alpha, &mut h1[0]);
        let stacked = &mut self.stacked[..d.experts * d.y];
        expert_product(
            &mut self.helpers,
            2,
            own[2],
            e2.weight,
            self.reduced.as_ref().map(|r| r[2].as_slice()),
            &h1[0],
            stacked,
            true,
        );
        e2.finish(stacked, alpha, y);
        denormalize(y, &ds.y_norm);
    }
}

/// `out[i] = (raw[i] - mean[i]) / std[i]`, clamped to `clamp` either side when given.
pub(crate) fn normalize_into(
    raw: &[f32],
    n: &ringside_core::features::dataset::Normalization,
    clamp: Option<f32>,
    out: &mut [f32],
) {
    let clamp = clamp.unwrap_or(f32::INFINITY);
    for (i, v) in out.iter_mut().enumerate() {
        *v = ((raw[i] - n.mean[i]) / n.std[i]).clamp(-clamp, clamp);
    }
}

/// `y[i] = y[i] * std[i] + mean[i]`: a normalized output back to raw.
pub(crate) fn denormalize(y: &mut [f32], n: &ringside_core::features::dataset::Normalization) {
    for (i, v) in y.iter_mut().enumerate() {
        *v = *v * n.std[i] + n.mean[i];
    }
}

/// The gating network for the raw gating input `g`: the experts' blend weights into
/// `alpha` (`gn` and `gh` are scratch of the gating widths).
pub(crate) fn gate_into(
    model: &Model,
    clamp: Option<f32>,
    g: &[f32],
    gn: &mut [f32],
    gh: &mut [Vec<f32>; 2],
    alpha: &mut [f32],
) {
    let [l0, l1, l2] = model.network.layers().gating;
    normalize_into(g, &model.header.dataset.g_norm, clamp, gn);
    let (a, b) = gh.split_at_mut(1);
    vec_mat(gn, l0.weight_slice(), &mut a[0]);
    l0.finish(&mut a[0]);
    vec_mat(&a[0], l1.weight_slice(), &mut b[0]);
    l1.finish(&mut b[0]);
    vec_mat(&b[0], l2.weight_slice(), alpha);
    l2.finish(alpha);
}

//! The three products of an expert layer at batch 32 (32 x 400 x 4096): forward `x . w`,
//! weight gradient `x^T . dy`, input gradient `dy . w^T`; Ringside's kernels against ndarray's
//! matrixmultiply. Threads: `MATMUL_NUM_THREADS` (default 1).
//!
//! Run: `MATMUL_NUM_THREADS=2 cargo run --release -p ringside_trainer --example bench_gemm`

use std::time::Instant;

use ndarray::linalg::general_mat_mul;
use ndarray::{Array2, ArrayView2};

fn time(name: &str, flop: f64, f: &mut dyn FnMut()) {
    f();
    let reps = 50;
    let start = Instant::now();
    for _ in 0..reps {
        f();
    }
    let s = start.elapsed().as_secs_f64() / f64::from(reps);
    println!("{name}: {:.3} ms, {:.1} GFLOP/s", s * 1e3, flop / s / 1e9);
}

/// Times `a . b` on Ringside's kernel (where it takes the product) and on matrixmultiply.
fn compare(name: &str, a: ArrayView2<'_, f32>, b: ArrayView2<'_, f32>, ours: bool) {
    let flop = 2.0 * (a.nrows() * a.ncols() * b.ncols()) as f64;
    let mut out = Array2::<f32>::zeros((a.nrows(), b.ncols()));
    if ours {
        time(&format!("{name}, Ringside kernel"), flop, &mut || {
            assert!(ringside_trainer::gemm::matmul(a, b, out.view_mut()));
        });
    }
    time(&format!("{name}, matrixmultiply"), flop, &mut || {
        general_mat_mul(1.0, &a, &b, 0.0, &mut out);
    });
}

fn main() {
    let threads = ringside_trainer::gemm::threads();
    let (m, k, n) = (32_usize, 400_usize, 4096_usize);
    let x = Array2::<f32>::from_shape_fn((m, k), |(i, j)| ((i * 7 + j) % 13) as f32 * 0.01);
    let w = Array2::<f32>::from_shape_fn((k, n), |(i, j)| ((i * 3 + j) % 17) as f32 * 0.01);
    let dy = Array2::<f32>::from_shape_fn((m, n), |(i, j)| ((i * 5 + j) % 19) as f32 * 0.01);
    println!("{}", ringside_trainer::gemm::machine());
    println!("{m} x {k} x {n}, {threads} thread(s)");
    compare("x . w", x.view(), w.view(), true);
    // On one thread the kernels leave the stored x^T . dy to matrixmultiply.
    compare("x^T . dy", x.t(), dy.view(), threads > 1);
    compare("dy . w^T", dy.view(), w.t(), true);
}

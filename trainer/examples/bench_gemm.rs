//! The three products of an expert layer at batch 32 (32 x 400 x 4096): forward `x . w`,
//! weight gradient `x^T . dy`, input gradient `dy . w^T`; Ringside's kernels against ndarray's
//! matrixmultiply. Threads: `MATMUL_NUM_THREADS` (default 1).
//!
//! Run: `MATMUL_NUM_THREADS=2 cargo run --release -p ringside_trainer --example bench_gemm`

use std::time::Instant;

use ndarray::Array2;
use ndarray::linalg::general_mat_mul;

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

fn main() {
    let threads = ringside_trainer::gemm::threads();
    let (m, k, n) = (32_usize, 400_usize, 4096_usize);
    let x = Array2::<f32>::from_shape_fn((m, k), |(i, j)| ((i * 7 + j) % 13) as f32 * 0.01);
    let w = Array2::<f32>::from_shape_fn((k, n), |(i, j)| ((i * 3 + j) % 17) as f32 * 0.01);
    let dy = Array2::<f32>::from_shape_fn((m, n), |(i, j)| ((i * 5 + j) % 19) as f32 * 0.01);
    let flop = 2.0 * (m * k * n) as f64;
    println!("{m} x {k} x {n}, {threads} thread(s)");
    let mut out = Array2::<f32>::zeros((m, n));
    time("x . w, Ringside kernel", flop, &mut || {
        assert!(ringside_trainer::gemm::matmul(
            x.view(),
            w.view(),
            out.view_mut()
        ));
    });
    time("x . w, matrixmultiply", flop, &mut || {
        general_mat_mul(1.0, &x, &w, 0.0, &mut out);
    });
    let mut dw = Array2::<f32>::zeros((k, n));
    if threads > 1 {
        // On one thread the kernels leave this product to matrixmultiply.
        time("x^T . dy, Ringside kernel", flop, &mut || {
            assert!(ringside_trainer::gemm::matmul(
                x.t(),
                dy.view(),
                dw.view_mut()
            ));
        });
    }
    time("x^T . dy, matrixmultiply", flop, &mut || {
        general_mat_mul(1.0, &x.t(), &dy, 0.0, &mut dw);
    });
    let mut dx = Array2::<f32>::zeros((m, k));
    time("dy . w^T, Ringside kernel", flop, &mut || {
        assert!(ringside_trainer::gemm::matmul(
            dy.view(),
            w.t(),
            dx.view_mut()
        ));
    });
    time("dy . w^T, matrixmultiply", flop, &mut || {
        general_mat_mul(1.0, &dy, &w.t(), 0.0, &mut dx);
    });
}

//! The numerics layer, which knows nothing of networks: the matrix kernels with their
//! thread pool and SIMD dispatch ([`gemm`]), and bfloat16 rounding ([`bf16`]).

pub mod bf16;
pub mod gemm;
pub mod real;

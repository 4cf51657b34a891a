//! Dense f32 kernels the networks are built from: one matmul entry point over
//! row-major slices (the `gemm` crate, which is what candle's CPU backend uses,
//! run single-threaded) and a few fused elementwise helpers.

/// `c[m×n] = (accumulate ? c : 0) + op(a)[m×k] · op(b)[k×n]`, all row-major.
/// With `ta`, `a` is stored as `[k×m]`; with `tb`, `b` is stored as `[n×k]`.
#[allow(clippy::too_many_arguments)]
pub fn matmul(m: usize, k: usize, n: usize, a: &[f32], ta: bool, b: &[f32], tb: bool, c: &mut [f32], accumulate: bool) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n, "matmul: slice too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            c[..m * n].fill(0.0);
        }
        return;
    }
    let (a_rs, a_cs) = if ta { (1, m as isize) } else { (k as isize, 1) };
    let (b_rs, b_cs) = if tb { (1, k as isize) } else { (n as isize, 1) };
    // SAFETY: the asserts above guarantee every index the strides reach is in
    // bounds; `c` does not alias `a` or `b` (distinct borrows).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            a_cs,
            a_rs,
            b.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// Adds the column sums of `x[rows×cols]` into `out[cols]`.
pub fn add_col_sums(x: &[f32], rows: usize, cols: usize, out: &mut [f32]) {
    for r in 0..rows {
        let row = &x[r * cols..(r + 1) * cols];
        for (o, v) in out.iter_mut().zip(row) {
            *o += *v;
        }
    }
}

/// Adds `bias[cols]` to every row of `x[rows×cols]`.
pub fn add_bias(x: &mut [f32], rows: usize, cols: usize, bias: &[f32]) {
    for r in 0..rows {
        for (v, b) in x[r * cols..(r + 1) * cols].iter_mut().zip(bias) {
            *v += *b;
        }
    }
}

/// Resizes a scratch buffer without shrinking its allocation.
pub(crate) fn resize(v: &mut Vec<f32>, n: usize) {
    if v.len() != n {
        v.resize(n, 0.0);
    }
}

/// Writes rows of `x` then `y` side by side into `out` (`[rows × (xc+yc)]`).
pub fn concat_cols(x: &[f32], xc: usize, y: &[f32], yc: usize, rows: usize, out: &mut Vec<f32>) {
    resize(out, rows * (xc + yc));
    let w = xc + yc;
    for r in 0..rows {
        out[r * w..r * w + xc].copy_from_slice(&x[r * xc..(r + 1) * xc]);
        out[r * w + xc..(r + 1) * w].copy_from_slice(&y[r * yc..(r + 1) * yc]);
    }
}

/// Numerically stable `ln(1 + e^x)`.
#[inline]
pub fn softplus(x: f32) -> f32 {
    if x > 20.0 {
        x
    } else if x < -20.0 {
        x.exp()
    } else {
        x.exp().ln_1p()
    }
}

/// e^x with Cody-Waite range reduction and a degree-6 polynomial (relative
/// error ~2e-7). Branch-free, so loops over it vectorise (libm's is a call).
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    const ROUND: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer
    let x = x.clamp(-87.0, 88.0);
    let n = (x * LOG2E + ROUND) - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0 / 720.0;
    let p = p * r + 1.0 / 120.0;
    let p = p * r + 1.0 / 24.0;
    let p = p * r + 1.0 / 6.0;
    let p = p * r + 0.5;
    let p = p * r + 1.0;
    let p = p * r + 1.0;
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// tanh(x) via [`fast_exp`] (absolute error ~3e-7); vectorisable, unlike libm's `tanhf`.
#[inline(always)]
pub fn fast_tanh(x: f32) -> f32 {
    let e = fast_exp(-2.0 * x.abs());
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

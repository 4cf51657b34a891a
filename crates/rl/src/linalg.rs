//! Dense f32 kernels the networks are built from: one matmul entry point over
//! row-major slices and a few fused elementwise helpers.
//!
//! # Reproducibility
//! Training must give the same bits on every machine (Intel with AVX-512, AMD
//! with AVX2 only, ...). A BLAS-style kernel does not: it picks its
//! micro-kernel by SIMD width and its k-blocking by cache size at run time,
//! and both change the order in which a dot product is summed. The default
//! kernel here ([`Kernel::Pinned`]) fixes that order instead: every output
//! element is `fma(a[i,p], b[p,j], s)` accumulated for `p = 0, 1, .., k-1`
//! from `s = 0`, then stored (or added to the destination once). SIMD only
//! spreads *different* output elements over lanes, so the AVX2+FMA path and
//! the scalar path ([`Kernel::Portable`], `f32::mul_add`, correctly rounded
//! everywhere) give identical bits; a test checks it. The `gemm` crate's
//! dispatching kernel is kept as the opt-in, non-reproducible
//! [`Kernel::GemmDispatch`] (`CRL_KERNEL=gemm`) for speed comparisons.

use std::sync::atomic::{AtomicU8, Ordering};

/// Which matmul implementation [`matmul`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// Fixed summation order; AVX2+FMA when the CPU has it, else the portable
    /// scalar loop: the same bits either way. The default.
    Pinned,
    /// The pinned order on scalar code only (slow; for tests that prove the
    /// SIMD path CPU-independent).
    Portable,
    /// The `gemm` crate with its run-time dispatch (AVX-512 / AVX2 / cache-sized
    /// blocking): faster on some shapes, NOT bitwise reproducible across CPUs.
    GemmDispatch,
}

impl Kernel {
    /// Parses `pinned`, `portable` or `gemm`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "pinned" => Some(Self::Pinned),
            "portable" => Some(Self::Portable),
            "gemm" => Some(Self::GemmDispatch),
            _ => None,
        }
    }
    /// The name [`Kernel::parse`] reads.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pinned => "pinned",
            Self::Portable => "portable",
            Self::GemmDispatch => "gemm",
        }
    }
}

/// 0 = not read yet; otherwise 1 + the kernel index.
static KERNEL: AtomicU8 = AtomicU8::new(0);

/// The process-wide kernel: [`set_kernel`]'s, else `CRL_KERNEL` (`pinned`,
/// `portable`, `gemm`), else [`Kernel::Pinned`]. An unknown `CRL_KERNEL`
/// value panics at the first matmul rather than silently running another kernel.
pub fn kernel() -> Kernel {
    match KERNEL.load(Ordering::Relaxed) {
        1 => Kernel::Pinned,
        2 => Kernel::Portable,
        3 => Kernel::GemmDispatch,
        _ => {
            let k = match std::env::var("CRL_KERNEL") {
                Ok(v) => {
                    Kernel::parse(&v).unwrap_or_else(|| panic!("CRL_KERNEL={v:?}: expected pinned, portable or gemm"))
                }
                Err(_) => Kernel::Pinned,
            };
            set_kernel(k);
            k
        }
    }
}

/// Selects the kernel for the whole process (benchmarks and tests).
pub fn set_kernel(k: Kernel) {
    let v = match k {
        Kernel::Pinned => 1,
        Kernel::Portable => 2,
        Kernel::GemmDispatch => 3,
    };
    KERNEL.store(v, Ordering::Relaxed);
}

/// True when the pinned kernel runs its AVX2+FMA path on this CPU.
pub fn pinned_uses_simd() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `c[m×n] = (accumulate ? c : 0) + op(a)[m×k] · op(b)[k×n]`, all row-major.
/// With `ta`, `a` is stored as `[k×m]`; with `tb`, `b` is stored as `[n×k]`.
#[allow(clippy::too_many_arguments)]
pub fn matmul(m: usize, k: usize, n: usize, a: &[f32], ta: bool, b: &[f32], tb: bool, c: &mut [f32], accumulate: bool) {
    matmul_with(kernel(), m, k, n, a, ta, b, tb, c, accumulate);
}

/// [`matmul`] on an explicit kernel (tests compare the paths side by side).
#[allow(clippy::too_many_arguments)]
pub fn matmul_with(
    kernel: Kernel,
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    ta: bool,
    b: &[f32],
    tb: bool,
    c: &mut [f32],
    accumulate: bool,
) {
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
    match kernel {
        Kernel::GemmDispatch => gemm_dispatch(m, k, n, a, ta, b, tb, c, accumulate),
        Kernel::Pinned => pinned::matmul(m, k, n, a, ta, b, tb, c, accumulate, pinned_uses_simd()),
        Kernel::Portable => pinned::matmul(m, k, n, a, ta, b, tb, c, accumulate, false),
    }
}

#[allow(clippy::too_many_arguments)]
fn gemm_dispatch(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    ta: bool,
    b: &[f32],
    tb: bool,
    c: &mut [f32],
    accumulate: bool,
) {
    let (a_rs, a_cs) = if ta { (1, m as isize) } else { (k as isize, 1) };
    let (b_rs, b_cs) = if tb { (1, k as isize) } else { (n as isize, 1) };
    // SAFETY: `matmul`'s asserts guarantee every index the strides reach is in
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

/// The fixed-order kernel: `MR x NR` output tiles; `a` read in place through
/// its strides (rows past `m` repeat the last row and are discarded), `b`
/// read in place when it is row-major and the panel is full, otherwise packed
/// into a zero-padded `k x NR` panel. Nothing is padded or split along `k`,
/// so neither tiling nor SIMD width can change a sum.
mod pinned {
    use std::cell::RefCell;

    pub(super) const MR: usize = 6;
    pub(super) const NR: usize = 16;

    thread_local! {
        static PANEL: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
    }

    /// Where the micro-kernel reads: `a[rows[r] + p * a_cs]` and `b[b_off + p * b_rs + j]`.
    struct Operands<'a> {
        a: &'a [f32],
        rows: [usize; MR],
        a_cs: usize,
        b: &'a [f32],
        b_off: usize,
        b_rs: usize,
        k: usize,
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn matmul(
        m: usize,
        k: usize,
        n: usize,
        a: &[f32],
        ta: bool,
        b: &[f32],
        tb: bool,
        c: &mut [f32],
        accumulate: bool,
        simd: bool,
    ) {
        let (a_rs, a_cs) = if ta { (1, m) } else { (k, 1) };
        PANEL.with(|panel| {
            let mut panel = panel.borrow_mut();
            let mut tile = [0.0f32; MR * NR];
            for j0 in (0..n).step_by(NR) {
                let nw = NR.min(n - j0);
                let direct = !tb && nw == NR;
                if !direct {
                    panel.clear();
                    panel.resize(k * NR, 0.0);
                    if tb {
                        for jj in 0..nw {
                            let col = &b[(j0 + jj) * k..(j0 + jj + 1) * k];
                            for (p, v) in col.iter().enumerate() {
                                panel[p * NR + jj] = *v;
                            }
                        }
                    } else {
                        for p in 0..k {
                            panel[p * NR..p * NR + nw].copy_from_slice(&b[p * n + j0..p * n + j0 + nw]);
                        }
                    }
                }
                let (bs, b_off, b_rs): (&[f32], usize, usize) =
                    if direct { (b, j0, n) } else { (panel.as_slice(), 0, NR) };
                for i0 in (0..m).step_by(MR) {
                    let mh = MR.min(m - i0);
                    let mut rows = [0usize; MR];
                    for (r, row) in rows.iter_mut().enumerate() {
                        *row = (i0 + r).min(m - 1) * a_rs;
                    }
                    let ops = Operands { a, rows, a_cs, b: bs, b_off, b_rs, k };
                    micro(&ops, &mut tile, simd);
                    for r in 0..mh {
                        let crow = &mut c[(i0 + r) * n + j0..(i0 + r) * n + j0 + nw];
                        let trow = &tile[r * NR..r * NR + nw];
                        if accumulate {
                            for (cv, tv) in crow.iter_mut().zip(trow) {
                                *cv += *tv;
                            }
                        } else {
                            crow.copy_from_slice(trow);
                        }
                    }
                }
            }
        });
    }

    /// `tile[r][j] = sum_p A(r, p) * B(p, j)`, fused multiply-adds in p order.
    fn micro(o: &Operands<'_>, tile: &mut [f32; MR * NR], simd: bool) {
        // Every index read below is in bounds (checked once, not per element).
        let last_a = o.rows.iter().max().copied().unwrap_or(0) + (o.k - 1) * o.a_cs;
        assert!(last_a < o.a.len() && o.b_off + (o.k - 1) * o.b_rs + NR <= o.b.len(), "matmul: operand bounds");
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: `simd` is only true when AVX2 and FMA were detected; the
            // assert above bounds every offset the kernel reads.
            unsafe { micro_avx2(o, tile) };
            return;
        }
        let _ = simd;
        tile.fill(0.0);
        for p in 0..o.k {
            let bv = &o.b[o.b_off + p * o.b_rs..o.b_off + p * o.b_rs + NR];
            for r in 0..MR {
                let av = o.a[o.rows[r] + p * o.a_cs];
                let t = &mut tile[r * NR..(r + 1) * NR];
                for j in 0..NR {
                    t[j] = av.mul_add(bv[j], t[j]);
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn micro_avx2(o: &Operands<'_>, tile: &mut [f32; MR * NR]) {
        use std::arch::x86_64::*;
        let mut acc = [_mm256_setzero_ps(); 2 * MR];
        let a = o.a.as_ptr();
        let b = o.b.as_ptr();
        for p in 0..o.k {
            // SAFETY: the caller checked every offset read here is in bounds.
            unsafe {
                let bp = b.add(o.b_off + p * o.b_rs);
                let b0 = _mm256_loadu_ps(bp);
                let b1 = _mm256_loadu_ps(bp.add(8));
                let ap = a.add(p * o.a_cs);
                for r in 0..MR {
                    let av = _mm256_broadcast_ss(&*ap.add(o.rows[r]));
                    acc[2 * r] = _mm256_fmadd_ps(av, b0, acc[2 * r]);
                    acc[2 * r + 1] = _mm256_fmadd_ps(av, b1, acc[2 * r + 1]);
                }
            }
        }
        for r in 0..MR {
            // SAFETY: tile has MR * NR elements; r * NR + 16 <= MR * NR.
            unsafe {
                _mm256_storeu_ps(tile.as_mut_ptr().add(r * NR), acc[2 * r]);
                _mm256_storeu_ps(tile.as_mut_ptr().add(r * NR + 8), acc[2 * r + 1]);
            }
        }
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
        crate::math::exp(x)
    } else {
        crate::math::ln_1p(crate::math::exp(x))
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

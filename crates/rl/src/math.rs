//! The transcendental functions and the normal sampler that feed training
//! numbers, pinned to one implementation on every machine.
//!
//! `f32::exp` and friends call the platform's libm; glibc picks among its
//! implementations at load time by CPU feature (`__expf_fma` vs the SSE2
//! one, ...), and `rand_distr`'s ziggurat normal calls `f64::exp`/`ln` on its
//! slow paths. The `libm` crate is plain Rust compiled for the baseline
//! target, so the same input gives the same bits on any CPU. Everything in
//! `rl` and `continual` that computes training numbers goes through here
//! (`clippy.toml` in both crates disallows the std methods).

use rand::Rng;

/// e^x.
#[inline]
pub fn exp(x: f32) -> f32 {
    libm::expf(x)
}

/// tanh(x).
#[inline]
pub fn tanh(x: f32) -> f32 {
    libm::tanhf(x)
}

/// Natural logarithm.
#[inline]
pub fn ln(x: f32) -> f32 {
    libm::logf(x)
}

/// ln(1 + x), accurate for small x.
#[inline]
pub fn ln_1p(x: f32) -> f32 {
    libm::log1pf(x)
}

/// The standard normal distribution N(0, 1) by Marsaglia's polar method on
/// `f64` uniforms, with `libm`'s logarithm: reproducible bit for bit
/// everywhere (unlike a sampler that calls the platform libm).
#[derive(Clone, Copy, Debug, Default)]
pub struct StandardNormal;

impl rand::distr::Distribution<f32> for StandardNormal {
    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f32 {
        <Self as rand::distr::Distribution<f64>>::sample(self, rng) as f32
    }
}

impl rand::distr::Distribution<f64> for StandardNormal {
    fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        loop {
            let u = 2.0 * rng.random::<f64>() - 1.0;
            let v = 2.0 * rng.random::<f64>() - 1.0;
            let s = u * u + v * v;
            if s > 0.0 && s < 1.0 {
                return u * (-2.0 * libm::log(s) / s).sqrt();
            }
        }
    }
}

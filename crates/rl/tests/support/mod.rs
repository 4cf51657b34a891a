//! Helpers shared by the integration-test binaries (`mod support;`).
#![allow(dead_code)] // each test binary uses its own subset

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn randn(r: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| r.sample::<f32, _>(rand_distr::StandardNormal)).collect()
}

/// Central finite differences of `f` at a sample of coordinates of `x`,
/// compared with `grad`.
pub fn check_fd(name: &str, x: &mut [f32], grad: &[f32], mut f: impl FnMut(&[f32]) -> f32, samples: usize, seed: u64) {
    let mut r = rng(seed);
    let h = 1e-3f32;
    let mut nonzero = 0;
    let mut kinks = 0;
    let f0 = f(x);
    for _ in 0..samples {
        let i = r.random_range(0..x.len());
        let x0 = x[i];
        x[i] = x0 + h;
        let fp = f(x);
        x[i] = x0 - h;
        let fm = f(x);
        x[i] = x0;
        // A ReLU kink or a min() switch inside [x - h, x + h] makes the two
        // one-sided slopes disagree; such coordinates say nothing, skip them.
        let (left, right) = ((f0 - fm) / h, (fp - f0) / h);
        if (left - right).abs() > 0.05 * left.abs().max(right.abs()) + 2e-3 {
            kinks += 1;
            continue;
        }
        let fd = (fp - fm) / (2.0 * h);
        let err = (fd - grad[i]).abs() / (2e-3 + 3e-2 * grad[i].abs().max(fd.abs()));
        if grad[i].abs() > 1e-6 {
            nonzero += 1;
        }
        assert!(err <= 1.0, "{name}: coord {i}: finite difference {fd}, analytic {}", grad[i]);
    }
    assert!(kinks <= samples / 10, "{name}: {kinks}/{samples} coordinates at kinks");
    assert!(nonzero > samples / 4, "{name}: gradient is mostly zero ({nonzero}/{samples})");
}

/// [`check_fd`] at EVERY coordinate of `x` (for short vectors such as log
/// stds, which a random sample could miss).
pub fn check_fd_all(name: &str, x: &mut [f32], grad: &[f32], mut f: impl FnMut(&[f32]) -> f32) {
    let h = 1e-3f32;
    for i in 0..x.len() {
        let x0 = x[i];
        x[i] = x0 + h;
        let fp = f(x);
        x[i] = x0 - h;
        let fm = f(x);
        x[i] = x0;
        let fd = (fp - fm) / (2.0 * h);
        let err = (fd - grad[i]).abs() / (2e-3 + 3e-2 * grad[i].abs().max(fd.abs()));
        assert!(err <= 1.0, "{name}: coord {i}: finite difference {fd}, analytic {}", grad[i]);
    }
}

/// SAC with 64x64 networks and a short warm-up: what solves the point-mass task.
pub fn small_sac(cfg_mod: impl FnOnce(&mut rl::SacConfig)) -> rl::SacConfig {
    let mut c = rl::SacConfig {
        actor: rl::MlpConfig::relu(&[64, 64]),
        critic: rl::MlpConfig::relu(&[64, 64]),
        batch_size: 64,
        buffer_size: 100_000,
        warmup_steps: 1_000,
        update_every_steps: 50,
        target_entropy: None,
        ..rl::SacConfig::default()
    };
    cfg_mod(&mut c);
    c
}

/// PPO with 64x64 networks, 2000-step iterations of 10 epochs: what solves the point-mass task.
pub fn point_mass_ppo() -> rl::PpoConfig {
    rl::PpoConfig {
        policy: rl::MlpConfig::tanh(&[64, 64]),
        value: rl::MlpConfig::tanh(&[64, 64]),
        steps_per_iteration: 2_000,
        epochs: 10,
        minibatch_size: 64,
        ..rl::PpoConfig::default()
    }
}

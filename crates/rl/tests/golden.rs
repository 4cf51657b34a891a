//! Golden digests: the contract that the same seed gives the same bits on
//! every machine (issue 11). A short SAC and a short PPO training on the
//! built-in point mass produce a checkpoint (weights, Adam moments, replay
//! buffer) whose SHA-256 and a few metric bits are written below. They were
//! produced on an AMD EPYC (AVX2+FMA) and must equal what an Intel Xeon with
//! AVX-512, or any other x86-64 CPU with AVX2+FMA, produces; the same
//! training on the scalar `Portable` kernel must give the same bits too,
//! which is what makes the SIMD path CPU-independent.
//!
//! Regenerating after an intended numeric change (anything that alters
//! training numbers: an algorithm change, a new default, another RNG use):
//!   CRL_GOLDEN_PRINT=1 cargo test -p rl --release --test golden -- --nocapture
//! prints the new values; paste them into `GOLDEN` and say why in the commit.
//!
//! One `#[test]` only: the kernel choice is process-wide.
#![allow(clippy::unwrap_used)] // tests may unwrap

use rl::linalg::{set_kernel, Kernel};
use rl::*;
use sha2::{Digest, Sha256};

struct Golden {
    name: &'static str,
    /// SHA-256 of the final checkpoint's `state.safetensors`.
    state_sha256: &'static str,
    /// `f64::to_bits` of the final evaluation's mean return.
    mean_return_bits: u64,
    /// The final evaluation's success rate.
    success_rate: f64,
}

const GOLDEN: &[Golden] = &[
    Golden {
        name: "sac",
        state_sha256: "8d4fc1b82366b3db662d71b8fa5bab7952f9dc2a468a8dabda3e440664892449",
        mean_return_bits: 0xc02d9e84d9680000,
        success_rate: 1.0,
    },
    Golden {
        name: "ppo",
        state_sha256: "fee1b3bb3dbdc4e43765d302e88f31065a57085f15b95ca1e8b0bbbee6860a21",
        mean_return_bits: 0xc02d4b047bd9999a,
        success_rate: 1.0,
    },
];

fn algo(name: &str) -> (AlgoConfig, u64) {
    match name {
        "sac" => (
            AlgoConfig::Sac(SacConfig {
                actor: MlpConfig::relu(&[64, 64]),
                critic: MlpConfig::relu(&[64, 64]),
                batch_size: 64,
                buffer_size: 10_000,
                warmup_steps: 500,
                update_every_steps: 50,
                ..SacConfig::default()
            }),
            2_000,
        ),
        "ppo" => (
            AlgoConfig::Ppo(PpoConfig {
                policy: MlpConfig::tanh(&[32, 32]),
                value: MlpConfig::tanh(&[32, 32]),
                steps_per_iteration: 1_000,
                epochs: 4,
                minibatch_size: 64,
                ..PpoConfig::default()
            }),
            3_000,
        ),
        other => panic!("no golden run {other}"),
    }
}

/// Trains `name` and returns (state digest, mean return bits, success rate).
fn run(name: &str) -> (String, u64, f64) {
    let dir = tempfile::tempdir().unwrap();
    let (algo, steps) = algo(name);
    let mut env = PointMass::new(PointMassConfig::default());
    let opts = TrainOptions {
        total_steps: steps,
        seed: 11,
        out_dir: dir.path().to_path_buf(),
        eval_every_steps: 0,
        eval_episodes: 10,
        log_every_steps: 1_000_000,
        ..TrainOptions::default()
    };
    let s = train(&mut env, &algo, &opts).unwrap();
    let state = std::fs::read(s.checkpoint_dir.join(rl::checkpoint::TENSORS_FILE)).unwrap();
    let digest: String = Sha256::digest(&state).iter().map(|b| format!("{b:02x}")).collect();
    (digest, s.final_eval.mean_return.to_bits(), s.final_eval.success_rate)
}

#[test]
fn same_seed_same_bits_on_every_kernel_path() {
    let print = std::env::var_os("CRL_GOLDEN_PRINT").is_some();
    let mut failures = Vec::new();
    for g in GOLDEN {
        let mut per_kernel = Vec::new();
        for k in [Kernel::Pinned, Kernel::Portable] {
            set_kernel(k);
            let got = run(g.name);
            eprintln!(
                "{} on {} kernel (simd: {}): state_sha256 {} mean_return_bits {:#x} ({}) success {}",
                g.name,
                k.name(),
                k == Kernel::Pinned && rl::linalg::pinned_uses_simd(),
                got.0,
                got.1,
                f64::from_bits(got.1),
                got.2
            );
            per_kernel.push(got);
        }
        set_kernel(Kernel::Pinned);
        assert_eq!(per_kernel[0], per_kernel[1], "{}: the SIMD and the scalar kernel disagree", g.name);
        let got = &per_kernel[0];
        if print {
            println!(
                "    Golden {{ name: {:?}, state_sha256: {:?}, mean_return_bits: {:#x}, success_rate: {:?} }},",
                g.name, got.0, got.1, got.2
            );
        }
        if (got.0.as_str(), got.1, got.2) != (g.state_sha256, g.mean_return_bits, g.success_rate) {
            failures.push(format!(
                "{}: got state_sha256 {} mean_return_bits {:#x} success {}, golden {} {:#x} {}",
                g.name, got.0, got.1, got.2, g.state_sha256, g.mean_return_bits, g.success_rate
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "golden digests differ (see the module doc to regenerate after an intended change):\n{}",
        failures.join("\n")
    );
}

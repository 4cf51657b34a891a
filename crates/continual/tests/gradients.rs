//! Finite-difference checks of the continual methods' loss gradients taken
//! end to end through a policy: EWC's penalty (`Ewc` as a
//! `PolicyRegularizer`) and the behavioural-cloning term `bc_step` (ClonEx,
//! PPO's BC, R&D's expert-buffer term) on SAC's tanh actor in the paper's
//! squashed-mean KL space and on PPO's clipped Gaussian. The KL formulas
//! alone are checked in `kl::tests`, the P&C adaptors in `pandc::tests`.
#![allow(clippy::unwrap_used)] // tests may unwrap

use continual::expert_buffer::HeadBatch;
use continual::kl::KlSpace;
use continual::regularizers::{bc_step, Ewc};
use rl::{Actor, ActorSpec, GaussianPolicy, IndepGaussian, MlpConfig, PolicyRegularizer};

// The same helpers as rl's integration tests.
#[path = "../../rl/tests/support/mod.rs"]
mod support;
use support::{check_fd, check_fd_all, randn, rng};

fn sac_actor(seed: u64) -> Actor {
    let spec = ActorSpec {
        obs_dim: 4,
        act_dim: 2,
        n_heads: 2,
        mlp: MlpConfig::relu(&[16, 16]),
        log_std_min: -5.0,
        log_std_max: 2.0,
    };
    Actor::new(spec, &mut rng(seed)).unwrap()
}

fn ppo_policy(seed: u64) -> IndepGaussian {
    let mut r = rng(seed);
    let mut p = IndepGaussian::init(4, 2, 2, &MlpConfig::tanh(&[16, 16]), -0.3, &mut r).unwrap();
    let n = p.params.len();
    for (k, v) in p.params[n - 4..].iter_mut().enumerate() {
        *v += 0.2 * k as f32 - 0.3; // log stds that differ per entry
    }
    p
}

/// EWC's gradient `2 c F (theta - theta*)` is the gradient of its penalty
/// `c sum F (theta - theta*)^2`, on every kind of parameter.
#[test]
fn ewc_penalty_gradient_matches_finite_differences() {
    let mut actor = sac_actor(1);
    let n = actor.params.len();
    let mut r = rng(2);
    let fisher: Vec<f32> = randn(&mut r, n).iter().map(|v| v * v).collect();
    let anchor: Vec<f32> = actor.params.iter().zip(randn(&mut r, n)).map(|(p, d)| p + 0.1 * d).collect();
    let mut ewc = Ewc { fisher, anchor, coefficient: 0.7 };
    let mut g = vec![0.0f32; n];
    let loss = ewc.add_loss_grad(&mut actor, &mut g, &mut rl::Heads::none(), &mut rng(0)).unwrap();
    assert!((loss - ewc.penalty(&actor.params)).abs() <= 1e-6 * loss.abs().max(1.0));
    let mut p = actor.params.clone();
    check_fd("ewc penalty", &mut p, &g, |x| ewc.penalty(x), 200, 3);
}

/// Two head groups of BC targets for a policy: random states, target means
/// and log stds near the policy's own.
fn bc_groups(policy: &mut dyn GaussianPolicy, seed: u64) -> Vec<HeadBatch> {
    let mut r = rng(seed);
    (0..2)
        .map(|head| {
            let n = 10 + 3 * head;
            let obs = randn(&mut r, n * 4);
            let (m, ls) = policy.gaussian(&obs, n, head);
            let mean = m.iter().zip(randn(&mut r, n * 2)).map(|(m, d)| m + 0.5 * d).collect();
            let log_std = ls.iter().zip(randn(&mut r, n * 2)).map(|(l, d)| l + 0.3 * d).collect();
            HeadBatch { head, n, obs, mean, log_std }
        })
        .collect()
}

/// `bc_step`'s gradient (reverse KL per head group, weighted by the group's
/// share, back through `GaussianPolicy::backward`) against central
/// differences of its loss: SAC's actor in the squashed-mean and pre-tanh
/// spaces, PPO's policy.
#[test]
fn bc_step_gradient_matches_finite_differences() {
    let mut cases: Vec<(String, Box<dyn GaussianPolicy>, KlSpace)> = vec![
        ("sac squashed mean".into(), Box::new(sac_actor(4)), KlSpace::SquashedMean),
        ("sac pre-tanh".into(), Box::new(sac_actor(5)), KlSpace::PreTanh),
        ("ppo".into(), Box::new(ppo_policy(6)), KlSpace::SquashedMean),
    ];
    for (name, policy, space) in cases.iter_mut() {
        let groups = bc_groups(policy.as_mut(), 7);
        let weight = 1.3;
        let n = policy.params().len();
        let (mut dm, mut dls) = (Vec::new(), Vec::new());
        let mut g = vec![0.0f32; n];
        bc_step(policy.as_mut(), &groups, weight, *space, &mut g, &mut dm, &mut dls);
        let mut p = policy.params().to_vec();
        check_fd(
            &format!("bc {name}"),
            &mut p,
            &g,
            |x| {
                policy.params_mut().copy_from_slice(x);
                let mut scratch = vec![0.0f32; n];
                bc_step(policy.as_mut(), &groups, weight, *space, &mut scratch, &mut Vec::new(), &mut Vec::new())
            },
            200,
            8,
        );
        // The last entries (the actor's head biases with its log-std ones,
        // PPO's log stds), which a random sample of coordinates can miss.
        let tail = n - 8;
        let mut t = policy.params()[tail..].to_vec();
        policy.params_mut().copy_from_slice(&p);
        check_fd_all(&format!("bc {name}: last entries"), &mut t, &g[tail..], |x| {
            policy.params_mut()[tail..].copy_from_slice(x);
            let mut scratch = vec![0.0f32; n];
            bc_step(policy.as_mut(), &groups, weight, *space, &mut scratch, &mut Vec::new(), &mut Vec::new())
        });
    }
}

//! Finite-difference checks of the hand-written backward passes that
//! `rl.rs::grad` does not cover: PPO's policy (`IndepGaussian`) and its
//! clipped-surrogate, InFeR and value-loss gradients, the SAC actor's
//! log-std clip, and the lateral path P&C's adaptors use
//! (`Mlp::backward_lateral`'s dL/d(pre-activation)). Each compares the
//! analytic gradient with central differences of the same loss.
#![allow(clippy::unwrap_used)] // tests may unwrap

use rl::*;

mod support;
use support::{check_fd, check_fd_all, randn, rng};

/// `IndepGaussian::backward`: network parameters by sampled coordinates, the
/// log stds at every entry, for a log std per head and one shared one; the
/// head not used gets nothing.
#[test]
fn indep_gaussian_backward_matches_finite_differences() {
    for shared in [false, true] {
        let net = Mlp::new(5, 3, 2, &MlpConfig::tanh(&[16, 12])).unwrap();
        let mut r = rng(21);
        let mut p = net.init(&mut r);
        let groups = if shared { 1 } else { 2 };
        p.extend(randn(&mut r, groups * 3).iter().map(|v| 0.3 * v));
        let mut pol = IndepGaussian::new(net.clone(), p.clone()).unwrap();
        assert_eq!(pol.shared_log_std(), shared);
        let (b, head) = (9, 1);
        let obs = randn(&mut r, b * 5);
        let (wm, wl) = (randn(&mut r, b * 3), randn(&mut r, b * 3));
        let loss = |pol: &mut IndepGaussian, pp: &[f32]| -> f32 {
            pol.params.copy_from_slice(pp);
            let (m, ls) = GaussianPolicy::gaussian(pol, &obs, b, head);
            m.iter().zip(&wm).chain(ls.iter().zip(&wl)).map(|(x, w)| x * w).sum()
        };
        loss(&mut pol, &p);
        let mut g = vec![0.0f32; p.len()];
        GaussianPolicy::backward(&mut pol, &wm, &wl, &mut g);
        let nn = net.n_params();
        let name = if shared { "shared log std" } else { "per-head log std" };
        check_fd(
            &format!("{name}: network"),
            &mut p[..nn].to_vec(),
            &g[..nn],
            |x| {
                let mut q = p.clone();
                q[..nn].copy_from_slice(x);
                loss(&mut pol, &q)
            },
            150,
            5,
        );
        check_fd_all(&format!("{name}: log std"), &mut p[nn..].to_vec(), &g[nn..], |x| {
            let mut q = p.clone();
            q[nn..].copy_from_slice(x);
            loss(&mut pol, &q)
        });
        let used = if shared { 0 } else { head * 3 };
        assert!(g[nn + used..nn + used + 3].iter().all(|v| v.abs() > 1e-4), "{name}: log std without gradient");
        if !shared {
            assert!(g[nn..nn + 3].iter().all(|v| *v == 0.0), "{name}: head 0's log std got a gradient");
        }
    }
}

/// `Actor::backward_gaussian` with the log-std clip active on part of the
/// batch: clipped entries pass no gradient, the rest do (the loss is linear
/// in the mean and the clipped log std).
#[test]
fn actor_backward_gaussian_respects_the_log_std_clip() {
    let spec = ActorSpec {
        obs_dim: 4,
        act_dim: 2,
        n_heads: 1,
        mlp: MlpConfig::tanh(&[16]),
        log_std_min: -0.2,
        log_std_max: 0.2,
    };
    let mut r = rng(5);
    let mut actor = Actor::new(spec, &mut r).unwrap();
    let b = 24;
    let obs: Vec<f32> = randn(&mut r, b * 4).iter().map(|v| 2.0 * v).collect();
    let (wm, wl) = (randn(&mut r, b * 2), randn(&mut r, b * 2));
    let loss = |actor: &mut Actor| -> f32 {
        actor.gaussian(&obs, b, 0);
        actor.mean.iter().zip(&wm).chain(actor.log_std.iter().zip(&wl)).map(|(x, w)| x * w).sum()
    };
    loss(&mut actor);
    let clipped = (0..b * 2)
        .filter(|&k| {
            let raw = actor.tape.out[(k / 2) * 4 + 2 + k % 2];
            !(-0.2..=0.2).contains(&raw)
        })
        .count();
    assert!(clipped > b / 5 && clipped < 2 * b - b / 5, "the clip should bind on part of the batch: {clipped}");
    let mut g = vec![0.0f32; actor.params.len()];
    actor.backward_gaussian(&wm, &wl, None, &mut g);
    let mut p = actor.params.clone();
    check_fd(
        "actor with clipped log std",
        &mut p,
        &g,
        |pp| {
            actor.params.copy_from_slice(pp);
            loss(&mut actor)
        },
        200,
        6,
    );
}

/// `Mlp::backward_lateral`: dL/d(pre-activation) of every hidden layer is the
/// gradient with respect to the lateral inputs of `forward_lateral`, and the
/// parameter gradients still hold with lateral inputs present.
#[test]
fn mlp_backward_lateral_matches_finite_differences() {
    let variants = [
        (Activation::Relu, LayerNormMode::None),
        (Activation::Tanh, LayerNormMode::All),
        (Activation::CRelu, LayerNormMode::First),
        (Activation::LeakyRelu, LayerNormMode::None),
    ];
    for (vi, (act, ln)) in variants.into_iter().enumerate() {
        let cfg = MlpConfig { hidden: vec![12, 10], activation: act, layer_norm: ln, infer_heads: 0 };
        let net = Mlp::new(4, 3, 1, &cfg).unwrap();
        let mut r = rng(40 + vi as u64);
        let p = net.init(&mut r);
        let b = 6;
        let x = randn(&mut r, b * 4);
        let w = randn(&mut r, b * 3);
        // Pre-activation widths: half the layer width for CReLU.
        let lin: Vec<usize> = cfg.hidden.iter().map(|h| if act == Activation::CRelu { h / 2 } else { *h }).collect();
        let lat: Vec<Vec<f32>> = lin.iter().map(|&l| randn(&mut r, b * l).iter().map(|v| 0.5 * v).collect()).collect();
        let loss = |p: &[f32], lat: &[Vec<f32>]| -> f32 {
            let add: Vec<Option<Vec<f32>>> = lat.iter().cloned().map(Some).collect();
            let mut t = Tape::default();
            net.forward_lateral(p, &x, b, 0, Some(&add), &mut t);
            t.out.iter().zip(&w).map(|(a, b)| a * b).sum()
        };
        let add: Vec<Option<Vec<f32>>> = lat.iter().cloned().map(Some).collect();
        let mut t = Tape::default();
        net.forward_lateral(&p, &x, b, 0, Some(&add), &mut t);
        let mut g = vec![0.0f32; net.n_params()];
        let mut d_pre = Vec::new();
        net.backward_lateral(&p, &mut t, &w, None, Some(&mut g), None, Some(&mut d_pre));
        let name = format!("{act:?}/{ln:?}");
        for l in 0..lin.len() {
            assert_eq!(d_pre[l].len(), b * lin[l], "{name}: d_pre[{l}] length");
            let mut v = lat[l].clone();
            check_fd(
                &format!("{name}: lateral input of layer {l}"),
                &mut v,
                &d_pre[l],
                |vv| {
                    let mut lt = lat.clone();
                    lt[l].copy_from_slice(vv);
                    loss(&p, &lt)
                },
                40,
                7 + l as u64,
            );
        }
        check_fd(&format!("{name}: params with lateral inputs"), &mut p.clone(), &g, |pp| loss(pp, &lat), 120, 9);
    }
}

/// A small PPO learner with a policy moved off its init (so InFeR has a
/// gradient) and one minibatch: observations, actions near the policy's
/// mean, old log-probabilities a little off (so the ratio leaves the clip
/// range on both sides), advantages.
struct PpoBatch {
    obs: Vec<f32>,
    act: Vec<f32>,
    lp_old: Vec<f32>,
    adv: Vec<f32>,
}

fn ppo_with_batch(cfg: PpoConfig, head: usize) -> (Ppo, PpoBatch) {
    let (o, a, b) = (5, 3, 32);
    let mut ppo = Ppo::new(cfg, o, a, 3).unwrap();
    let mut r = rng(17);
    for v in ppo.pi.iter_mut() {
        *v = *v * 1.1 + 0.02 * rand::Rng::sample::<f32, _>(&mut r, rand_distr::StandardNormal);
    }
    let obs = randn(&mut r, b * o);
    let act: Vec<f32> = randn(&mut r, b * a).iter().map(|v| 0.7 * v).collect();
    let lp_now = ppo.log_probs(&obs, &act, b, head);
    let noise = randn(&mut r, b);
    let lp_old: Vec<f32> = lp_now.iter().zip(&noise).map(|(l, n)| l + 0.3 * n).collect();
    let adv = randn(&mut r, b);
    (ppo, PpoBatch { obs, act, lp_old, adv })
}

/// The clipped surrogate (`Ppo::surrogate_loss_grad`, which EWC's PPO Fisher
/// also differentiates): one shared log std and a log std per head (head 1 of
/// 2), per-iteration and per-minibatch advantage normalisation, with and
/// without the entropy bonus (its gradient is in the buffer, its value is
/// added here).
#[test]
fn ppo_surrogate_gradient_matches_finite_differences() {
    let cases =
        [(LogStdMode::Shared, AdvNorm::IterationVariance, 0.0), (LogStdMode::PerHead, AdvNorm::MinibatchStd, 0.01)];
    for (mode, norm, ent) in cases {
        let cfg = PpoConfig {
            policy: MlpConfig::tanh(&[16, 16]),
            value: MlpConfig::tanh(&[16, 16]),
            n_heads: 2,
            log_std: mode,
            adv_norm: norm,
            ent_coef: ent,
            ..PpoConfig::default()
        };
        let head = 1;
        let (mut ppo, d) = ppo_with_batch(cfg, head);
        let loss = |ppo: &mut Ppo| -> (f32, SurrogateStats) {
            let mut adv = d.adv.clone();
            let st = ppo.surrogate_loss_grad(&d.obs, &d.act, &d.lp_old, &mut adv, head);
            let bonus: f32 = ppo.log_std(head).iter().sum::<f32>() * ent;
            (st.loss - bonus, st)
        };
        let (_, st) = loss(&mut ppo);
        let b = d.lp_old.len();
        assert!(st.clipped > b / 10 && st.clipped < b - b / 10, "{mode:?}: clip binds on {} of {b}", st.clipped);
        let g = ppo.policy_grads().to_vec();
        let nn = ppo.pi_net.n_params();
        let name = format!("surrogate {mode:?}/{norm:?}/ent {ent}");
        let p = ppo.pi.clone();
        check_fd(
            &format!("{name}: network"),
            &mut p[..nn].to_vec(),
            &g[..nn],
            |x| {
                ppo.pi[..nn].copy_from_slice(x);
                loss(&mut ppo).0
            },
            150,
            11,
        );
        ppo.pi.copy_from_slice(&p);
        check_fd_all(&format!("{name}: log stds"), &mut p[nn..].to_vec(), &g[nn..], |x| {
            ppo.pi[nn..].copy_from_slice(x);
            loss(&mut ppo).0
        });
    }
}

/// The policy step's loss with InFeR's term (the policy's InFeR heads
/// regressed on 10x the initial policy's): surrogate + InFeR.
#[test]
fn ppo_policy_step_with_infer_matches_finite_differences() {
    let cfg = PpoConfig {
        policy: MlpConfig { infer_heads: 4, ..MlpConfig::tanh(&[16, 16]) },
        value: MlpConfig::tanh(&[16, 16]),
        // PyTorch's default init keeps the InFeR term small enough for f32
        // central differences (as in rl.rs's SAC actor check).
        init: InitScheme::TorchDefault,
        ..PpoConfig::default()
    };
    let (mut ppo, d) = ppo_with_batch(cfg, 0);
    let loss = |ppo: &mut Ppo| -> (f32, f32) {
        let mut adv = d.adv.clone();
        let (st, infer) = ppo.policy_step_loss_grad(&d.obs, &d.act, &d.lp_old, &mut adv, 0);
        (st.loss + infer, infer)
    };
    let (_, infer) = loss(&mut ppo);
    assert!(infer > 1e-3, "InFeR term should be active: {infer}");
    let g = ppo.policy_grads().to_vec();
    let mut p = ppo.pi.clone();
    check_fd(
        "policy step with InFeR",
        &mut p,
        &g,
        |x| {
            ppo.pi.copy_from_slice(x);
            loss(&mut ppo).0
        },
        200,
        12,
    );
}

/// The value step (`Ppo::value_loss_and_grad`): the paper's Gaussian NLL with
/// its learned log sigma, the CleanRL `vf_coef * 0.5 * MSE`, and the NLL with
/// InFeR heads on the value network.
#[test]
fn ppo_value_gradient_matches_finite_differences() {
    let cases = [(ValueLoss::GaussianNll, 0), (ValueLoss::Mse, 0), (ValueLoss::GaussianNll, 4)];
    for (vloss, infer) in cases {
        let cfg = PpoConfig {
            policy: MlpConfig::tanh(&[16, 16]),
            value: MlpConfig { infer_heads: infer, ..MlpConfig::tanh(&[16, 16]) },
            value_loss: vloss,
            vf_coef: 0.7,
            init: InitScheme::TorchDefault,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new(cfg, 5, 3, 4).unwrap();
        let mut r = rng(31);
        for v in ppo.v.iter_mut() {
            *v = *v * 1.1 + 0.02 * rand::Rng::sample::<f32, _>(&mut r, rand_distr::StandardNormal);
        }
        if vloss == ValueLoss::GaussianNll {
            *ppo.v.last_mut().unwrap() = 0.3; // log sigma away from 0
        }
        let b = 24;
        let obs = randn(&mut r, b * 5);
        let ret: Vec<f32> = randn(&mut r, b).iter().map(|v| 1.5 * v + 0.5).collect();
        let g = ppo.value_loss_and_grad(&obs, &ret).1.to_vec();
        let name = format!("value {vloss:?} infer{infer}");
        let mut p = ppo.v.clone();
        check_fd_all(&name, &mut p, &g, |x| {
            ppo.v.copy_from_slice(x);
            ppo.value_loss_and_grad(&obs, &ret).0
        });
        assert!(g.iter().filter(|v| v.abs() > 1e-5).count() > g.len() / 2, "{name}: gradient mostly zero");
    }
}

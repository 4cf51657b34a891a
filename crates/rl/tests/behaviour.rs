//! Behavioural tests of the network options: CReLU and InFeR do what they
//! exist for, measured against the plain network on the same seed.
#![allow(clippy::unwrap_used)] // tests may unwrap

use rl::*;

mod support;
use support::{randn, rng};

/// Trains `sac` on the point mass for `steps` env steps.
fn train_sac(sac: &mut Sac, env: &mut PointMass, steps: u64) {
    let mut obs = env.reset(0).unwrap();
    for t in 0..steps {
        let action = sac.act(&obs).unwrap();
        let s = env.step(&action).unwrap();
        sac.observe(&Transition {
            obs: &obs,
            action: &action,
            reward: s.reward,
            next_obs: &s.obs,
            terminated: s.terminated,
            truncated: s.truncated,
        })
        .unwrap();
        obs = if s.terminated || s.truncated { env.reset(t + 1).unwrap() } else { s.obs };
    }
}

/// Fraction of the variance of `y` (`[n × k]`) that a ridge regression on
/// `x` (`[n × d]`, plus a constant) leaves unexplained, in f64.
fn unexplained(x: &[f32], d: usize, y: &[f32], k: usize) -> f64 {
    let n = y.len() / k;
    let d1 = d + 1;
    let row = |r: usize| (0..d1).map(move |j| if j == d { 1.0 } else { f64::from(x[r * d + j]) });
    let mut a = vec![0.0f64; d1 * d1];
    let mut b = vec![0.0f64; d1 * k];
    for r in 0..n {
        let xr: Vec<f64> = row(r).collect();
        for i in 0..d1 {
            for j in 0..d1 {
                a[i * d1 + j] += xr[i] * xr[j];
            }
            for c in 0..k {
                b[i * k + c] += xr[i] * f64::from(y[r * k + c]);
            }
        }
    }
    for i in 0..d1 {
        a[i * d1 + i] += 1e-6 * n as f64;
    }
    // Gaussian elimination (a is symmetric positive definite).
    for p in 0..d1 {
        let piv = a[p * d1 + p];
        for i in p + 1..d1 {
            let f = a[i * d1 + p] / piv;
            for j in p..d1 {
                a[i * d1 + j] -= f * a[p * d1 + j];
            }
            for c in 0..k {
                b[i * k + c] -= f * b[p * k + c];
            }
        }
    }
    let mut w = vec![0.0f64; d1 * k];
    for i in (0..d1).rev() {
        for c in 0..k {
            let s: f64 = (i + 1..d1).map(|j| a[i * d1 + j] * w[j * k + c]).sum();
            w[i * k + c] = (b[i * k + c] - s) / a[i * d1 + i];
        }
    }
    let (mut res, mut tot) = (0.0, 0.0);
    for c in 0..k {
        let mean = (0..n).map(|r| f64::from(y[r * k + c])).sum::<f64>() / n as f64;
        for r in 0..n {
            let pred: f64 = row(r).enumerate().map(|(j, v)| v * w[j * k + c]).sum();
            let yv = f64::from(y[r * k + c]);
            res += (yv - pred).powi(2);
            tot += (yv - mean).powi(2);
        }
    }
    res / tot
}

/// InFeR (SAC, the actor's heads, the official 10x targets): over a
/// sequence of three goals at a high learning rate, the auxiliary heads learn
/// to regress 10x the initial network's outputs, and the features stay
/// linearly predictive of those outputs: a ridge regression from the final
/// features leaves far less of their variance unexplained than from the
/// features of the same run with the InFeR loss off (weight 0), whose
/// features drift away from the initial function.
#[test]
fn infer_keeps_features_predictive_of_the_initial_outputs() {
    const N: usize = 512;
    for seed in [1u64, 2, 3] {
        let mut end = Vec::new();
        for weight in [1.0f32, 0.0] {
            let cfg = SacConfig {
                actor: MlpConfig { infer_heads: 32, ..MlpConfig::relu(&[32, 32]) },
                critic: MlpConfig::relu(&[32, 32]),
                warmup_steps: 500,
                update_every_steps: 50,
                buffer_size: 20_000,
                target_entropy: None,
                infer_weight: weight,
                actor_lr: 3e-3,
                critic_lr: 3e-3,
                ..SacConfig::default()
            };
            let mut sac = Sac::new(cfg, 4, 2, seed).unwrap();
            let init = sac.actor.params.clone(); // what InFeR's frozen copy holds
            let states: Vec<f32> = randn(&mut rng(seed + 100), N * 4).iter().map(|v| 0.6 * v).collect();
            let mut t0 = Tape::default();
            sac.actor.net.forward(&init, &states, N, 0, &mut t0);
            // (InFeR's MSE to 10x the initial outputs, unexplained variance of the initial outputs)
            let measure = |sac: &Sac| {
                let mut t = Tape::default();
                sac.actor.net.forward(&sac.actor.params, &states, N, 0, &mut t);
                let mse = t.aux.iter().zip(&t0.aux).map(|(a, b)| f64::from(a - 10.0 * b).powi(2)).sum::<f64>()
                    / t.aux.len() as f64;
                (mse, unexplained(t.features(), 32, &t0.aux, 32))
            };
            let start = measure(&sac);
            for goal in [[0.5f32, -0.3], [-0.5, 0.5], [0.6, 0.6]] {
                let mut env =
                    PointMass::new(PointMassConfig { goal, observe_goal: false, ..PointMassConfig::default() });
                train_sac(&mut sac, &mut env, 2_500);
                sac.set_task(0).unwrap();
            }
            let (mse, fvu) = measure(&sac);
            eprintln!("seed {seed} weight {weight}: InFeR mse {:.3} -> {mse:.3}, unexplained {fvu:.4}", start.0);
            if weight > 0.0 {
                assert!(mse < 0.3 * start.0, "seed {seed}: the InFeR heads did not learn: {} -> {mse}", start.0);
            }
            end.push(fvu);
        }
        assert!(end[0] < 0.6 * end[1], "seed {seed}: unexplained with InFeR {} vs without {}", end[0], end[1]);
    }
}

/// A CReLU layer is `[relu(u), relu(-u)]` of ONE linear map `u = x W + b`
/// half the configured width: the layer's features are the pre-activation
/// features twice, with both signs.
#[test]
fn crelu_layer_is_relu_of_both_signs_of_one_linear_map() {
    let cfg = MlpConfig { activation: Activation::CRelu, ..MlpConfig::relu(&[8, 6]) };
    let net = Mlp::new(3, 2, 1, &cfg).unwrap();
    let w0 = net.specs().iter().find(|s| s.name == "l0.w").unwrap().clone();
    let b0 = net.specs().iter().find(|s| s.name == "l0.b").unwrap().clone();
    assert_eq!((w0.shape.clone(), b0.shape.clone()), (vec![3, 4], vec![4]), "linear map half the width");
    let p = net.init(&mut rng(3));
    let b = 5;
    let x = randn(&mut rng(4), b * 3);
    let mut t = Tape::default();
    net.forward(&p, &x, b, 0, &mut t);
    let h = t.hidden(0);
    assert_eq!(h.len(), b * 8);
    let (mut pos, mut neg) = (0, 0);
    for r in 0..b {
        for j in 0..4 {
            let u: f32 = p[b0.offset + j] + (0..3).map(|i| x[r * 3 + i] * p[w0.offset + i * 4 + j]).sum::<f32>();
            let (hp, hn) = (h[r * 8 + j], h[r * 8 + 4 + j]);
            assert!((hp - u.max(0.0)).abs() < 1e-5 && (hn - (-u).max(0.0)).abs() < 1e-5, "row {r} unit {j}: u {u}");
            // Exactly one of the pair is non-zero: no information is lost.
            assert!(hp == 0.0 || hn == 0.0);
            pos += (u > 0.0) as usize;
            neg += (u < 0.0) as usize;
        }
    }
    assert!(pos > 0 && neg > 0, "both signs occur ({pos}, {neg})");
}

/// Where every ReLU unit is dead (all pre-activations negative), the first
/// layer gets no gradient and the network can only fit a constant; CReLU's
/// negative half passes the gradient, so the same regression trains.
#[test]
fn crelu_keeps_gradients_alive_where_relu_is_dead() {
    let (b, d) = (64, 3);
    let x = randn(&mut rng(5), b * d);
    let y: Vec<f32> = x.chunks(d).map(|r| r[0] - 0.5 * r[1] + 0.3 * r[2]).collect();
    let mut end = Vec::new();
    for act in [Activation::Relu, Activation::CRelu] {
        let net = Mlp::new(d, 1, 1, &MlpConfig { activation: act, ..MlpConfig::relu(&[16]) }).unwrap();
        let mut p = net.init(&mut rng(6));
        let b0 = net.specs().iter().find(|s| s.name == "l0.b").unwrap().clone();
        p[b0.offset..b0.offset + b0.len()].fill(-20.0); // every unit below zero on these inputs
        let w0 = net.specs().iter().find(|s| s.name == "l0.w").unwrap().clone();
        let mut opt = Adam::new(AdamConfig::with_lr(1e-2), p.len());
        let mut t = Tape::default();
        let (mut g, mut d_out) = (vec![0.0f32; p.len()], vec![0.0f32; b]);
        let mut loss = 0.0;
        for step in 0..300 {
            net.forward(&p, &x, b, 0, &mut t);
            loss = 0.0;
            for r in 0..b {
                let e = t.out[r] - y[r];
                loss += e * e / b as f32;
                d_out[r] = 2.0 * e / b as f32;
            }
            g.fill(0.0);
            net.backward(&p, &mut t, &d_out, None, Some(&mut g), None);
            let first_layer = g[w0.offset..w0.offset + w0.len()].iter().map(|v| v.abs()).sum::<f32>();
            if step == 0 {
                match act {
                    Activation::Relu => assert_eq!(first_layer, 0.0, "dead ReLU units pass no gradient"),
                    _ => assert!(first_layer > 1e-3, "CReLU passes the gradient: {first_layer}"),
                }
            }
            opt.step(&mut p, &g);
        }
        end.push(loss);
    }
    let var = y.iter().map(|v| v * v).sum::<f32>() / b as f32;
    eprintln!("final MSE relu {} crelu {} (target second moment {var})", end[0], end[1]);
    assert!(end[0] > 0.5 * var, "dead ReLU should not fit: {}", end[0]);
    assert!(end[1] < 0.1 * end[0], "CReLU should fit where ReLU cannot: {} vs {}", end[1], end[0]);
}

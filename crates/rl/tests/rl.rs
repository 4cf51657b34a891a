//! Integration tests of the RL core, one module per concern.
#![allow(clippy::unwrap_used)] // tests may unwrap

use rand::Rng;
use rl::*;

mod support;
use support::{check_fd, point_mass_ppo, randn, rng, small_sac};

/// Gradients of the hand-written backward passes against finite differences.
mod grad {
    use super::*;

    #[test]
    fn mlp_backward_matches_finite_differences() {
        let variants = [
            (Activation::Relu, LayerNormMode::None, 0),
            (Activation::Tanh, LayerNormMode::All, 0),
            (Activation::LeakyRelu, LayerNormMode::First, 3),
            (Activation::CRelu, LayerNormMode::None, 2),
            (Activation::CRelu, LayerNormMode::All, 0),
        ];
        for (vi, (act, ln, infer)) in variants.into_iter().enumerate() {
            let cfg = MlpConfig { hidden: vec![16, 12], activation: act, layer_norm: ln, infer_heads: infer };
            let net = Mlp::new(5, 3, 2, &cfg).unwrap();
            let mut r = rng(vi as u64);
            let mut p = net.init(&mut r);
            // Non-trivial layer-norm affine parameters.
            for s in net.specs() {
                if s.name.contains("ln_") {
                    for v in &mut p[s.offset..s.offset + s.len()] {
                        *v += 0.3 * r.sample::<f32, _>(rand_distr::StandardNormal);
                    }
                }
            }
            let b = 7;
            let mut x = randn(&mut r, b * 5);
            let wo = randn(&mut r, b * 3);
            let wa = randn(&mut r, b * infer);
            let head = 1;
            let loss = |net: &Mlp, p: &[f32], x: &[f32], t: &mut Tape| {
                net.forward(p, x, b, head, t);
                let mut l: f32 = t.out.iter().zip(&wo).map(|(a, b)| a * b).sum();
                l += t.aux.iter().zip(&wa).map(|(a, b)| a * b).sum::<f32>();
                l
            };
            let mut t = Tape::default();
            loss(&net, &p, &x, &mut t);
            let mut g = vec![0.0; net.n_params()];
            let mut dx = vec![0.0; b * 5];
            net.backward(&p, &mut t, &wo, (infer > 0).then_some(&wa[..]), Some(&mut g), Some(&mut dx));
            let name = format!("{act:?}/{ln:?}/infer{infer}");
            let xc = x.clone();
            check_fd(
                &format!("{name} params"),
                &mut p.clone(),
                &g,
                |pp| loss(&net, pp, &xc, &mut Tape::default()),
                150,
                1,
            );
            let pc = p.clone();
            check_fd(&format!("{name} input"), &mut x, &dx, |xx| loss(&net, &pc, xx, &mut Tape::default()), 30, 2);
            // The other head got no gradient.
            let hw = net.specs().iter().find(|s| s.name == "head.w").unwrap();
            let per_head = hw.len() / 2;
            assert!(g[hw.offset..hw.offset + per_head].iter().all(|v| *v == 0.0), "{name}: unused head has gradient");
        }
    }

    fn sac_with_data(cfg: SacConfig) -> (Sac, Vec<f32>, Vec<f32>, Vec<f32>) {
        let mut sac = Sac::new(cfg, 6, 3, 7).unwrap();
        let mut r = rng(9);
        let b = 16;
        let obs = randn(&mut r, b * 6);
        let act: Vec<f32> = randn(&mut r, b * 3).iter().map(|v| v.tanh()).collect();
        let y = randn(&mut r, b);
        // Move the critics away from their init so both critics are selected by the min.
        for v in sac.q2.iter_mut() {
            *v += 0.05 * r.sample::<f32, _>(rand_distr::StandardNormal);
        }
        (sac, obs, act, y)
    }

    #[test]
    fn critic_loss_gradient_matches_finite_differences() {
        for infer in [0, 4] {
            let cfg = small_sac(|c| {
                c.critic = MlpConfig { infer_heads: infer, ..MlpConfig::tanh(&[32, 32]) };
            });
            let (mut sac, obs, act, y) = sac_with_data(cfg);
            if infer > 0 {
                // InFeR targets are 10x the init outputs: perturb so the aux loss has a gradient.
                for v in sac.q1.iter_mut() {
                    *v *= 1.1;
                }
            }
            let (_, g) = sac.critic_loss_and_grad(0, &obs, &act, &y).unwrap();
            let g = g.to_vec();
            let mut p = sac.q1.clone();
            check_fd(
                &format!("critic infer{infer}"),
                &mut p,
                &g,
                |pp| {
                    sac.q1.copy_from_slice(pp);
                    sac.critic_loss_and_grad(0, &obs, &act, &y).unwrap().0
                },
                150,
                3,
            );
        }
    }

    #[test]
    fn actor_loss_gradient_matches_finite_differences() {
        for (act, infer) in [(Activation::Tanh, 0), (Activation::LeakyRelu, 3)] {
            let cfg = small_sac(|c| {
                c.actor =
                    MlpConfig { infer_heads: infer, ..MlpConfig { activation: act, ..MlpConfig::relu(&[32, 32]) } };
                c.critic = MlpConfig::tanh(&[32, 32]);
                // PyTorch's default init keeps this loss small enough for f32
                // central differences (Xavier heads make the InFeR term ~30x
                // larger and the difference quotient hits f32 resolution).
                c.actor_init = InitScheme::TorchDefault;
                c.critic_init = InitScheme::TorchDefault;
            });
            let (mut sac, obs, _, _) = sac_with_data(cfg);
            if infer > 0 {
                for v in sac.actor.params.iter_mut() {
                    *v *= 1.1;
                }
            }
            let b = obs.len() / 6;
            let eps = randn(&mut rng(11), b * 3);
            let alpha = 0.3;
            sac.actor_loss_grad(&obs, b, &eps, alpha).unwrap();
            let g = sac.actor_grads().to_vec();
            let mut p = sac.actor.params.clone();
            check_fd(
                &format!("actor {act:?} infer{infer}"),
                &mut p,
                &g,
                |pp| {
                    sac.actor.params.copy_from_slice(pp);
                    sac.actor_loss_grad(&obs, b, &eps, alpha).unwrap().0
                },
                200,
                4,
            );
        }
    }

    #[test]
    fn log_prob_matches_closed_form() {
        // log pi(a) for a = tanh(u), u ~ N(m, s): N(u; m, s) / prod(1 - tanh(u)^2).
        let spec = ActorSpec {
            obs_dim: 2,
            act_dim: 2,
            n_heads: 1,
            mlp: MlpConfig::relu(&[8]),
            log_std_min: -20.0,
            log_std_max: 2.0,
        };
        let mut actor = Actor::new(spec, &mut rng(1)).unwrap();
        let obs = [0.3f32, -0.7];
        actor.gaussian(&obs, 1, 0);
        let eps = [0.5f32, -1.2];
        let mut s = Sampled::default();
        actor.squash(&eps, &mut s);
        let mut expect = 0.0f64;
        for j in 0..2 {
            let (m, ls) = (actor.mean[j] as f64, actor.log_std[j] as f64);
            let u = m + ls.exp() * eps[j] as f64;
            expect += -0.5 * (eps[j] as f64).powi(2)
                - ls
                - 0.5 * (2.0 * std::f64::consts::PI).ln()
                - (1.0 - u.tanh().powi(2)).ln();
        }
        assert!((s.logp[0] as f64 - expect).abs() < 1e-4, "{} vs {expect}", s.logp[0]);
    }
}

/// The learners solve the built-in point-mass task.
mod learn {
    use super::*;

    fn opts(dir: &std::path::Path, total: u64, seed: u64) -> TrainOptions {
        TrainOptions {
            total_steps: total,
            seed,
            out_dir: dir.to_path_buf(),
            eval_every_steps: 0,
            eval_episodes: 20,
            log_every_steps: 1_000_000,
            ..TrainOptions::default()
        }
    }

    #[test]
    fn sac_solves_point_mass() {
        let dir = tempfile::tempdir().unwrap();
        let mut env = PointMass::new(PointMassConfig::default());
        let algo = AlgoConfig::Sac(small_sac(|_| {}));
        let s = train(&mut env, &algo, &opts(dir.path(), 6_000, 1)).unwrap();
        assert!(s.final_eval.success_rate >= 0.9, "SAC success {}", s.final_eval.success_rate);
        let metrics = std::fs::read_to_string(dir.path().join("metrics.jsonl")).unwrap();
        for key in [
            "charts/episodic_return",
            "charts/SPS",
            "losses/qf1_loss",
            "losses/actor_loss",
            "losses/alpha",
            "eval/success_rate",
        ] {
            assert!(metrics.contains(key), "metrics lack {key}");
        }
        assert!(dir.path().join("policy.safetensors").is_file());
    }

    #[test]
    fn ppo_solves_point_mass() {
        let dir = tempfile::tempdir().unwrap();
        let mut env = PointMass::new(PointMassConfig::default());
        let algo = AlgoConfig::Ppo(point_mass_ppo());
        let s = train(&mut env, &algo, &opts(dir.path(), 60_000, 2)).unwrap();
        assert!(s.final_eval.success_rate >= 0.9, "PPO success {}", s.final_eval.success_rate);
        assert!(std::fs::read_to_string(dir.path().join("metrics.jsonl")).unwrap().contains("losses/policy_loss"));
    }

    /// Terminal transitions get no bootstrap (Q -> r); truncated ones do
    /// (the buffer stores only `terminated`, so Q -> r / (1 - gamma)).
    #[test]
    fn terminal_states_are_not_bootstrapped_truncations_are() {
        for (terminated, lo, hi) in [(true, 0.9, 1.1), (false, 5.0, 15.0)] {
            let cfg = small_sac(|c| {
                c.autotune_alpha = false;
                c.initial_log_alpha = -30.0;
                c.gamma = 0.9;
                c.tau = 0.05;
                c.critic_lr = 1e-3;
            });
            let mut sac = Sac::new(cfg, 4, 2, 0).unwrap();
            let mut r = rng(1);
            for _ in 0..256 {
                let o = randn(&mut r, 4);
                let o2 = randn(&mut r, 4);
                let a = [r.random_range(-1.0f32..1.0), r.random_range(-1.0f32..1.0)];
                sac.buffer.push(&o, &a, 1.0, &o2, terminated);
            }
            for _ in 0..1500 {
                sac.update().unwrap();
            }
            let q = sac.update().unwrap().qf1_values;
            assert!(q > lo && q < hi, "terminated={terminated}: Q = {q}, expected in ({lo}, {hi})");
        }
    }

    /// CReLU, InFeR and LayerNorm variants: parameters (including LN gains)
    /// change and the critic regression loss decreases.
    #[test]
    fn variants_train() {
        let variants = [
            ("crelu", MlpConfig { activation: Activation::CRelu, ..MlpConfig::relu(&[64, 64]) }),
            ("infer", MlpConfig { infer_heads: 10, ..MlpConfig::relu(&[64, 64]) }),
            ("layernorm", MlpConfig { layer_norm: LayerNormMode::All, ..MlpConfig::relu(&[64, 64]) }),
        ];
        for (name, mlp) in variants {
            let cfg = small_sac(|c| {
                c.critic = mlp.clone();
                c.critic_lr = 1e-3;
            });
            let mut sac = Sac::new(cfg, 4, 2, 5).unwrap();
            let mut r = rng(5);
            let b = 64;
            let obs = randn(&mut r, b * 4);
            let act = randn(&mut r, b * 2);
            let y: Vec<f32> = (0..b).map(|i| obs[i * 4] * 2.0 - act[i * 2]).collect();
            let before = sac.q1.clone();
            let first = sac.critic_loss_and_grad(0, &obs, &act, &y).unwrap().0;
            let mut opt = Adam::new(AdamConfig::with_lr(1e-3), sac.q1.len());
            let mut last = first;
            for _ in 0..300 {
                let (l, g) = sac.critic_loss_and_grad(0, &obs, &act, &y).unwrap();
                let g = g.to_vec();
                last = l;
                opt.step(&mut sac.q1, &g);
            }
            assert!(last < 0.2 * first, "{name}: loss {first} -> {last}");
            for s in sac.qnet.specs() {
                let changed = (s.offset..s.offset + s.len()).any(|i| sac.q1[i] != before[i]);
                assert!(changed, "{name}: tensor {} did not change", s.name);
            }
        }
    }
}

/// Weights in and out as safetensors bytes, with validation.
mod weights {
    use super::*;

    fn actor(hidden: &[usize], heads: usize) -> Actor {
        let spec = ActorSpec {
            obs_dim: 39,
            act_dim: 4,
            n_heads: heads,
            mlp: MlpConfig::relu(hidden),
            log_std_min: -20.0,
            log_std_max: 2.0,
        };
        Actor::new(spec, &mut rng(0)).unwrap()
    }

    #[test]
    fn roundtrip_and_rebuild_from_bytes() {
        let a = actor(&[32, 32], 3);
        let bytes = a.to_safetensors().unwrap();
        let mut b = actor(&[32, 32], 3);
        b.params.fill(0.0);
        b.load_safetensors(&bytes).unwrap();
        assert_eq!(a.params, b.params);
        let c = Actor::from_safetensors(&bytes).unwrap();
        assert_eq!(c.spec, a.spec);
        assert_eq!(c.params, a.params);
    }

    #[test]
    fn rejects_wrong_shapes_names_and_garbage() {
        let bytes = actor(&[32, 32], 3).to_safetensors().unwrap();
        let mut wrong_width = actor(&[32, 16], 3);
        let before = wrong_width.params.clone();
        match wrong_width.load_safetensors(&bytes) {
            Err(RlError::ShapeMismatch { name, expected, found }) => {
                assert_eq!(name, "actor.l1.w");
                assert_eq!(expected, vec![32, 16]);
                assert_eq!(found, vec![32, 32]);
            }
            other => panic!("expected shape mismatch, got {other:?}"),
        }
        assert_eq!(wrong_width.params, before, "a rejected file must change nothing");
        let mut deeper = actor(&[32, 32, 32], 3);
        assert!(
            matches!(deeper.load_safetensors(&bytes), Err(RlError::MissingTensor { name }) if name == "actor.l2.w")
        );
        let mut shallower = actor(&[32], 3);
        let e = shallower.load_safetensors(&bytes).unwrap_err();
        assert!(matches!(e, RlError::ShapeMismatch { .. } | RlError::UnexpectedTensor { .. }), "{e}");
        let mut fewer_heads = actor(&[32, 32], 2);
        let e = fewer_heads.load_safetensors(&bytes).unwrap_err();
        assert!(e.to_string().contains("actor.head.w"), "{e}");
        assert!(matches!(
            actor(&[32, 32], 3).load_safetensors(b"not a safetensors file"),
            Err(RlError::Safetensors(_))
        ));
    }
}

/// Checkpoints resume exactly and reject other configs.
mod checkpoints {
    use super::*;

    fn opts(dir: &std::path::Path, total: u64) -> TrainOptions {
        TrainOptions {
            total_steps: total,
            seed: 4,
            out_dir: dir.to_path_buf(),
            eval_every_steps: 1_000,
            eval_episodes: 2,
            log_every_steps: 1_000_000,
            resume: true,
            ..TrainOptions::default()
        }
    }

    fn cfg() -> SacConfig {
        small_sac(|c| {
            c.actor = MlpConfig::relu(&[32, 32]);
            c.critic = MlpConfig::relu(&[32, 32]);
            c.warmup_steps = 500;
        })
    }

    #[test]
    fn resume_continues_identically() {
        let algo = AlgoConfig::Sac(cfg());
        let straight = tempfile::tempdir().unwrap();
        train(&mut PointMass::new(PointMassConfig::default()), &algo, &opts(straight.path(), 2_000)).unwrap();
        let split = tempfile::tempdir().unwrap();
        train(&mut PointMass::new(PointMassConfig::default()), &algo, &opts(split.path(), 1_000)).unwrap();
        train(&mut PointMass::new(PointMassConfig::default()), &algo, &opts(split.path(), 2_000)).unwrap();
        let a = std::fs::read(straight.path().join("checkpoint/state.safetensors")).unwrap();
        let b = std::fs::read(split.path().join("checkpoint/state.safetensors")).unwrap();
        assert!(a == b, "resumed run diverged from the uninterrupted one");
        // And the same seed gives the same result (determinism).
        let again = tempfile::tempdir().unwrap();
        train(&mut PointMass::new(PointMassConfig::default()), &algo, &opts(again.path(), 2_000)).unwrap();
        assert!(a == std::fs::read(again.path().join("checkpoint/state.safetensors")).unwrap());
    }

    /// A state file that fails validation anywhere (here: the buffer's
    /// length in the JSON does not match its tensors) changes nothing in the
    /// agent it is loaded into: not the networks, the temperature or the
    /// buffer that come before the bad part.
    #[test]
    fn a_bad_state_file_changes_nothing() {
        let mut a = Sac::new(cfg(), 4, 2, 1).unwrap();
        let mut env = PointMass::new(PointMassConfig::default());
        let mut obs = env.reset(0).unwrap();
        for _ in 0..50 {
            let action = a.act(&obs).unwrap();
            let s = env.step(&action).unwrap();
            let tr = Transition {
                obs: &obs,
                action: &action,
                reward: s.reward,
                next_obs: &s.obs,
                terminated: s.terminated,
                truncated: s.truncated,
            };
            a.observe(&tr).unwrap();
            obs = s.obs;
        }
        a.log_alpha[0] = 0.7;
        let (bytes, mut json) = a.save_state().unwrap();
        json["buffer_len"] = serde_json::json!(51);
        let mut b = Sac::new(cfg(), 4, 2, 2).unwrap();
        let before = (b.actor.params.clone(), b.q1.clone(), b.log_alpha.clone(), b.buffer.len());
        assert!(b.load_state(&bytes, &json).is_err());
        assert!(before == (b.actor.params.clone(), b.q1.clone(), b.log_alpha.clone(), b.buffer.len()));
        // The good file loads.
        json["buffer_len"] = serde_json::json!(50);
        b.load_state(&bytes, &json).unwrap();
        assert!(b.actor.params == a.actor.params && b.log_alpha == a.log_alpha && b.buffer.len() == 50);
    }

    #[test]
    fn other_config_is_rejected_naming_the_field() {
        let dir = tempfile::tempdir().unwrap();
        let algo = AlgoConfig::Sac(cfg());
        train(&mut PointMass::new(PointMassConfig::default()), &algo, &opts(dir.path(), 600)).unwrap();
        let mut other = cfg();
        other.batch_size = 32;
        let e = train(&mut PointMass::new(PointMassConfig::default()), &AlgoConfig::Sac(other), &opts(dir.path(), 700))
            .unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, RlError::ConfigMismatch(_)), "{msg}");
        assert!(msg.contains("sac.batch_size: checkpoint 64, current 32"), "{msg}");
    }
}

/// Non-finite observations or rewards stop the run, naming the step.
mod nan {
    use super::*;

    struct PoisonAt {
        inner: PointMass,
        t: u64,
        at: u64,
        reward: bool,
    }

    impl Env for PoisonAt {
        fn obs_dim(&self) -> usize {
            4
        }
        fn act_dim(&self) -> usize {
            2
        }
        fn reset(&mut self, seed: u64) -> std::result::Result<Vec<f32>, EnvError> {
            self.inner.reset(seed)
        }
        fn step(&mut self, a: &[f32]) -> std::result::Result<Step, EnvError> {
            let mut s = self.inner.step(a)?;
            self.t += 1;
            if self.t == self.at {
                if self.reward {
                    s.reward = f32::INFINITY;
                } else {
                    s.obs[1] = f32::NAN;
                }
            }
            Ok(s)
        }
    }

    #[test]
    fn non_finite_observation_or_reward_is_reported_with_its_step() {
        for (reward, what) in [(false, "next observation"), (true, "reward")] {
            let dir = tempfile::tempdir().unwrap();
            let mut env = PoisonAt { inner: PointMass::new(PointMassConfig::default()), t: 0, at: 137, reward };
            for algo in [AlgoConfig::Sac(small_sac(|_| {})), AlgoConfig::Ppo(PpoConfig::default())] {
                env.t = 0;
                let o =
                    TrainOptions { total_steps: 1_000, out_dir: dir.path().to_path_buf(), ..TrainOptions::default() };
                match train(&mut env, &algo, &o) {
                    Err(RlError::NonFinite { what: w, step }) => {
                        assert_eq!((w, step), (what, 137));
                    }
                    other => panic!("expected NonFinite, got {other:?}"),
                }
            }
        }
    }

    #[test]
    fn observe_rejects_nan_before_storing() {
        let mut sac = Sac::new(small_sac(|_| {}), 4, 2, 0).unwrap();
        let tr = Transition {
            obs: &[0.0, f32::NAN, 0.0, 0.0],
            action: &[0.0, 0.0],
            reward: 0.0,
            next_obs: &[0.0; 4],
            terminated: false,
            truncated: false,
        };
        assert!(matches!(sac.observe(&tr), Err(RlError::NonFinite { what: "observation", step: 1 })));
        assert!(sac.buffer.is_empty());
    }
}

/// Kernels below the networks.
mod kernels {
    #[test]
    fn fast_tanh_matches_libm() {
        let mut worst = 0.0f32;
        for i in -20_000..=20_000 {
            let x = i as f32 * 1e-3;
            worst = worst.max((rl::linalg::fast_tanh(x) - x.tanh()).abs());
        }
        assert!(worst < 2e-6, "max |fast_tanh - tanh| = {worst}");
    }

    /// The pinned kernel's promise: each output is `fma`-accumulated over k in
    /// order from 0, then stored or added once. The SIMD path, the scalar path
    /// and a naive loop written from that sentence agree to the bit on shapes
    /// that exercise every edge (partial tiles in m and n, k = 1, transposes).
    #[test]
    fn pinned_kernel_is_bitwise_the_naive_fixed_order_loop() {
        use rl::linalg::{matmul_with, Kernel};
        let mut r = super::rng(5);
        for &(m, k, n) in &[(1, 1, 1), (5, 7, 3), (6, 16, 16), (7, 33, 17), (64, 39, 256), (13, 256, 8), (64, 1, 5)] {
            for (ta, tb, acc) in [(false, false, false), (true, false, true), (false, true, false), (true, true, true)]
            {
                let a = super::randn(&mut r, m * k);
                let b = super::randn(&mut r, k * n);
                let c0 = super::randn(&mut r, m * n);
                let ai = |i: usize, p: usize| if ta { a[p * m + i] } else { a[i * k + p] };
                let bi = |p: usize, j: usize| if tb { b[j * k + p] } else { b[p * n + j] };
                let mut want = c0.clone();
                for i in 0..m {
                    for j in 0..n {
                        let mut s = 0.0f32;
                        for p in 0..k {
                            s = ai(i, p).mul_add(bi(p, j), s);
                        }
                        want[i * n + j] = if acc { c0[i * n + j] + s } else { s };
                    }
                }
                for kern in [Kernel::Pinned, Kernel::Portable] {
                    let mut c = c0.clone();
                    matmul_with(kern, m, k, n, &a, ta, &b, tb, &mut c, acc);
                    let same = c.iter().zip(&want).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(
                        same,
                        "{kern:?} m{m} k{k} n{n} ta={ta} tb={tb} acc={acc} differs from the fixed-order loop"
                    );
                }
            }
        }
    }

    #[test]
    fn matmul_transposes_match_naive() {
        let (m, k, n) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
        let bt: Vec<f32> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
        let mut want = vec![0.0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                want[i * n + j] = (0..k).map(|p| a[i * k + p] * b[p * n + j]).sum();
            }
        }
        for (ta, tb) in [(false, false), (true, false), (false, true), (true, true)] {
            let mut c = vec![1.0f32; m * n];
            rl::linalg::matmul(m, k, n, if ta { &at } else { &a }, ta, if tb { &bt } else { &b }, tb, &mut c, true);
            for (x, w) in c.iter().zip(&want) {
                assert!((x - 1.0 - w).abs() < 1e-5, "ta={ta} tb={tb}: {x} vs {}", w + 1.0);
            }
        }
    }
}

/// The candle implementation of the actor agrees with the fused kernels.
mod candle_oracle {
    use super::*;

    #[test]
    fn fused_actor_forward_matches_candle() {
        for (act, ln) in [
            (Activation::Relu, LayerNormMode::None),
            (Activation::CRelu, LayerNormMode::All),
            (Activation::Tanh, LayerNormMode::First),
        ] {
            let spec = ActorSpec {
                obs_dim: 39,
                act_dim: 4,
                n_heads: 3,
                mlp: MlpConfig { hidden: vec![64, 32], activation: act, layer_norm: ln, infer_heads: 0 },
                log_std_min: -20.0,
                log_std_max: 2.0,
            };
            let mut actor = Actor::new(spec, &mut rng(3)).unwrap();
            let b = 9;
            let obs = randn(&mut rng(4), b * 39);
            actor.gaussian(&obs, b, 2);
            let dev = candle_core::Device::Cpu;
            let ca = rl::candle_ref::CandleActor::from_actor(&actor, &dev).unwrap();
            let t = candle_core::Tensor::from_slice(&obs, (b, 39), &dev).unwrap();
            let (m, ls) = ca.forward(&t, 2).unwrap();
            let m: Vec<f32> = m.flatten_all().unwrap().to_vec1().unwrap();
            let ls: Vec<f32> = ls.flatten_all().unwrap().to_vec1().unwrap();
            for (x, y) in actor.mean.iter().zip(&m).chain(actor.log_std.iter().zip(&ls)) {
                assert!((x - y).abs() < 1e-4, "{act:?}/{ln:?}: fused {x} vs candle {y}");
            }
        }
    }
}

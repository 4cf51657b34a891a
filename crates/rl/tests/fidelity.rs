//! The protocol choices of the paper's official code that live in `rl`, one
//! test each (the table in FIDELITY.md names them). Each would fail if the
//! default changed.
#![allow(clippy::unwrap_used)] // tests may unwrap

use rl::*;

fn step(agent: &mut dyn Agent, obs: &[f32], truncated: bool) {
    let a = agent.act(obs).unwrap();
    let next: Vec<f32> = obs.iter().map(|x| x + 0.01).collect();
    let tr = Transition { obs, action: &a, reward: 0.5, next_obs: &next, terminated: false, truncated };
    agent.observe(&tr).unwrap();
}

fn small_ppo(heads: usize) -> PpoConfig {
    PpoConfig {
        policy: MlpConfig::tanh(&[16, 16]),
        value: MlpConfig::tanh(&[16, 16]),
        n_heads: heads,
        steps_per_iteration: 64,
        epochs: 2,
        minibatch_size: 32,
        ..PpoConfig::default()
    }
}

/// ONE log-std vector for every head, learned and carried to the next task:
/// the log std head 1 samples with right after the switch is the one head 0
/// ended with (and it moved during training).
#[test]
fn ppo_log_std_is_shared_and_carried_across_tasks() {
    let mut ppo = Ppo::new(small_ppo(2), 3, 2, 0).unwrap();
    let nn = ppo.pi_net.n_params();
    assert_eq!(ppo.pi.len(), nn + 2, "one log-std vector (act_dim values), not one per head");
    let before = ppo.log_std(0).to_vec();
    for i in 0..128 {
        step(&mut ppo, &[0.1 * (i % 7) as f32, 0.2, -0.3], i % 50 == 49);
    }
    let end_of_task0 = ppo.log_std(0).to_vec();
    assert_ne!(before, end_of_task0, "the log std is learned");
    ppo.set_task(1).unwrap();
    assert_eq!(ppo.log_std(1), &end_of_task0[..]);
    // The named CleanRL variant keeps one per head, fresh for a new head.
    let mut v = Ppo::new(
        PpoConfig { n_heads: 2, ..PpoConfig { policy: MlpConfig::tanh(&[16]), ..PpoConfig::cleanrl() } },
        3,
        2,
        0,
    )
    .unwrap();
    assert_eq!(v.pi.len(), v.pi_net.n_params() + 4);
    v.set_task(1).unwrap();
    assert_eq!(v.log_std(1), &[0.0, 0.0]);
}

/// The (shared, per-head) step counts of the policy's Adam, from the state a
/// checkpoint carries.
fn policy_adam_counts(ppo: &Ppo) -> (u64, Vec<u64>) {
    let (_, st) = ppo.save_state().unwrap();
    let heads = st["policy_head_t"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    (st["adam_t"][0].as_u64().unwrap(), heads)
}

/// PyTorch's per-parameter Adam state on a multi-head policy. garage sets
/// every gradient to None before a minibatch (`zero_optim_grads`) and a
/// task's loss reaches only its head, so a head's Adam state starts at its
/// first gradient: after a switch the new head's first step is Adam's FIRST
/// (`lr` per parameter, not the ~3.2 lr of a step with the network's step
/// count and zero moments), the old head does not move, the trunk and the
/// shared log std keep one count. A checkpoint carries the counts; one from
/// before them loads with every head at the shared count (what that
/// optimiser had done).
#[test]
fn ppo_new_head_starts_its_adam_state_at_its_first_gradient() {
    // One Adam step per iteration: 32 steps, one minibatch of 32, one epoch.
    let cfg = PpoConfig { steps_per_iteration: 32, epochs: 1, minibatch_size: 32, ..small_ppo(3) };
    let lr = cfg.policy_lr;
    let mut ppo = Ppo::new(cfg, 3, 2, 0).unwrap();
    let heads = ppo.pi_net.head_ranges();
    let head = |p: &Ppo, k: usize| -> Vec<f32> { heads[k].iter().flat_map(|r| p.pi[r.clone()].to_vec()).collect() };
    for i in 0..96 {
        step(&mut ppo, &[0.1 * (i % 7) as f32, 0.2, -0.3], i % 50 == 49);
    }
    assert_eq!(policy_adam_counts(&ppo), (3, vec![3, 0, 0]));
    let (head0, head1) = (head(&ppo, 0), head(&ppo, 1));
    ppo.set_task(1).unwrap();
    for i in 0..32 {
        step(&mut ppo, &[0.1 * (i % 5) as f32, -0.2, 0.3], false);
    }
    assert_eq!(policy_adam_counts(&ppo), (4, vec![3, 1, 0]));
    assert_eq!(head(&ppo, 0), head0, "the earlier head does not move");
    let moved = head1.iter().zip(head(&ppo, 1)).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(moved > 0.5 * lr && moved <= lr * 1.001, "a head's first Adam step is lr: {moved} vs lr {lr}");
    // Checkpoints carry the counts; an older one (no per-head counts) gets the shared count.
    let (t, mut st) = ppo.save_state().unwrap();
    let mut back = Ppo::new(ppo.cfg.clone(), 3, 2, 9).unwrap();
    back.load_state(&t, &st).unwrap();
    assert_eq!(policy_adam_counts(&back), (4, vec![3, 1, 0]));
    st.as_object_mut().unwrap().remove("policy_head_t");
    back.load_state(&t, &st).unwrap();
    assert_eq!(policy_adam_counts(&back), (4, vec![4, 4, 4]));
}

/// garage's PPO defaults: no gradient clipping, advantages normalised once
/// per iteration by the variance, Gaussian-NLL value function on
/// Monte-Carlo returns, no bootstrap at the time-limit cut, Xavier-uniform
/// weights with zero biases.
#[test]
fn ppo_defaults_are_the_official_code() {
    let c = PpoConfig::default();
    assert_eq!(c.max_grad_norm, None);
    assert_eq!(c.adv_norm, AdvNorm::IterationVariance);
    assert_eq!(c.value_loss, ValueLoss::GaussianNll);
    assert_eq!(c.value_target, ValueTarget::MonteCarlo);
    assert!(!c.bootstrap_truncated);
    assert_eq!(c.log_std, LogStdMode::Shared);
    assert_eq!(c.init, InitScheme::XavierUniform);
    assert_eq!(
        (c.policy_lr, c.value_lr, c.steps_per_iteration, c.epochs, c.minibatch_size),
        (5e-4, 5e-4, 15_000, 32, 128)
    );
    assert_eq!((c.gamma, c.gae_lambda, c.clip_coef, c.ent_coef), (0.99, 0.95, 0.2, 0.0));
    // The value function is single-headed with one learned log std.
    let ppo = Ppo::new(small_ppo(3), 3, 2, 0).unwrap();
    assert_eq!(ppo.v_net.n_heads(), 1);
    assert_eq!(ppo.v.len(), ppo.v_net.n_params() + 1);
}

/// At the 500-step cut the rollout stores next value 0 (garage treats the
/// time limit as the end), and the Monte-Carlo returns stop there.
#[test]
fn ppo_truncation_is_not_bootstrapped_and_returns_are_monte_carlo() {
    let mut ppo = Ppo::new(PpoConfig { steps_per_iteration: 1000, ..small_ppo(1) }, 3, 2, 0).unwrap();
    for i in 0..4 {
        step(&mut ppo, &[0.1, 0.2, 0.3 + i as f32], i == 2);
    }
    assert_eq!(ppo.rollout.next_value[2], 0.0);
    assert_ne!(ppo.rollout.next_value[0], 0.0);
    let ret = ppo.rollout.discounted_returns(0.99);
    // steps 0..2 are one episode cut at step 2: 0.5 + 0.99*0.5 + 0.99^2*0.5; step 3 is a
    // partial episode bootstrapped from V(next) at the rollout's end.
    assert!((ret[0] - (0.5 + 0.99 * 0.5 + 0.99 * 0.99 * 0.5)).abs() < 1e-6, "{ret:?}");
    assert!((ret[2] - 0.5).abs() < 1e-6);
    assert!((ret[3] - (0.5 + 0.99 * ppo.rollout.next_value[3])).abs() < 1e-6);
    let mut b =
        Ppo::new(PpoConfig { bootstrap_truncated: true, steps_per_iteration: 1000, ..small_ppo(1) }, 3, 2, 0).unwrap();
    for i in 0..3 {
        step(&mut b, &[0.1, 0.2, 0.3 + i as f32], i == 2);
    }
    assert_ne!(b.rollout.next_value[2], 0.0);
}

/// At a task change: target critics equal the online critics, alpha and its
/// Adam restart, actor and critic Adam state is kept, the buffer is cleared.
#[test]
fn sac_task_change_resyncs_targets_keeps_adam_resets_alpha() {
    let cfg = SacConfig {
        actor: MlpConfig::relu(&[16, 16]),
        critic: MlpConfig::relu(&[16, 16]),
        n_heads: 2,
        batch_size: 8,
        warmup_steps: 16,
        update_every_steps: 16,
        target_entropy: None,
        ..SacConfig::default()
    };
    let mut sac = Sac::new(cfg, 3, 2, 0).unwrap();
    for i in 0..64 {
        step(&mut sac, &[0.1 * (i % 5) as f32, 0.2, -0.1], i % 20 == 19);
    }
    let steps = sac.optimizer_steps();
    assert!(steps[0] > 0 && steps[3] > 0);
    assert_ne!(sac.q1_targ, sac.q1, "Polyak targets lag the critics during a task");
    assert_ne!(sac.log_alpha[0], 0.0);
    sac.set_task(1).unwrap();
    assert_eq!(sac.q1_targ, sac.q1);
    assert_eq!(sac.q2_targ, sac.q2);
    assert_eq!(sac.optimizer_steps(), [steps[0], steps[1], steps[2], 0]);
    assert_eq!(sac.log_alpha[0], 0.0);
    assert!(sac.buffer.is_empty());
    // The actor's heads keep their own Adam step counts (PyTorch's
    // per-parameter state): head 1 starts at its first gradient and head 0
    // does not move while task 1 trains.
    let head0: Vec<f32> =
        sac.actor.net.head_ranges()[0].iter().flat_map(|r| sac.actor.params[r.clone()].to_vec()).collect();
    for i in 0..64 {
        step(&mut sac, &[0.1 * (i % 5) as f32, -0.2, 0.1], i % 20 == 19);
    }
    let head_t = |s: &Sac| -> Vec<u64> {
        let (_, st) = s.save_state().unwrap();
        st["actor_head_t"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect()
    };
    let now = sac.optimizer_steps()[0];
    assert!(now > steps[0]);
    assert_eq!(head_t(&sac), vec![steps[0], now - steps[0]]);
    let after: Vec<f32> =
        sac.actor.net.head_ranges()[0].iter().flat_map(|r| sac.actor.params[r.clone()].to_vec()).collect();
    assert_eq!(after, head0, "the earlier head does not move");
}

/// garage's initialisation: Xavier-uniform actor (mean and log-std heads as
/// two layers), Xavier-normal critics (MLPModule's default), zero biases.
#[test]
fn sac_init_is_xavier_with_zero_biases() {
    let sac = Sac::new(SacConfig::default(), 39, 4, 3).unwrap();
    let spec = |net: &Mlp, name: &str| net.specs().iter().find(|s| s.name == name).unwrap().clone();
    for (name, fan_in, fan_out) in [("l0.w", 39, 256), ("l1.w", 256, 256), ("head.w", 256, 4)] {
        let s = spec(&sac.actor.net, name);
        let w = &sac.actor.params[s.offset..s.offset + s.len()];
        let bound = (6.0 / (fan_in + fan_out) as f32).sqrt();
        let max = w.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(max <= bound && max > 0.9 * bound, "actor {name}: max |w| {max}, bound {bound}");
    }
    for name in ["l0.b", "l1.b", "head.b"] {
        let s = spec(&sac.actor.net, name);
        assert!(sac.actor.params[s.offset..s.offset + s.len()].iter().all(|&v| v == 0.0), "actor {name}");
        let s = spec(&sac.qnet, name);
        assert!(sac.q1[s.offset..s.offset + s.len()].iter().all(|&v| v == 0.0), "critic {name}");
    }
    let s = spec(&sac.qnet, "l1.w");
    let w = &sac.q1[s.offset..s.offset + s.len()];
    let var = w.iter().map(|v| (v * v) as f64).sum::<f64>() / w.len() as f64;
    let want = 2.0 / 512.0;
    assert!((var / want - 1.0).abs() < 0.05, "critic l1.w variance {var}, Xavier normal {want}");
    let c = SacConfig::default();
    assert_eq!(
        (c.actor_init, c.critic_init, c.resync_targets_on_task),
        (InitScheme::XavierUniform, InitScheme::XavierNormal, true)
    );
}

/// Issue 18: a deterministic policy on an env that resets to one state plays
/// two episodes and gets the 50-episode result exactly; starts drawn from the
/// seed, or a noisy policy, fall back to playing every episode.
#[test]
fn evaluation_plays_a_repeated_episode_once_and_only_then() {
    let fixed = PointMassConfig { start_range: 0.0, ..PointMassConfig::default() };
    let mut pol = |o: &[f32], a: &mut [f32]| {
        a[0] = (o[2] * 3.0).clamp(-1.0, 1.0);
        a[1] = (o[3] * 3.0).clamp(-1.0, 1.0);
    };
    let mut env = PointMass::new(fixed.clone());
    let d = evaluate(&mut env, &mut pol, 50, 7, 1000).unwrap();
    let all = evaluate_all(&mut env, &mut pol, 50, 7, 1000).unwrap();
    assert_eq!(d.played, 2);
    assert_eq!(all.played, 50);
    assert_eq!(
        (d.success_rate, d.mean_return.to_bits(), d.mean_length),
        (all.success_rate, all.mean_return.to_bits(), all.mean_length)
    );
    // Random starts: every episode differs, so all 50 are played.
    let mut env = PointMass::new(PointMassConfig::default());
    assert_eq!(evaluate(&mut env, &mut pol, 50, 7, 1000).unwrap().played, 50);
    // A noisy policy on the fixed start: episodes differ, all played.
    let mut r = 0u32;
    let mut noisy = |o: &[f32], a: &mut [f32]| {
        r = r.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        a[0] = (o[2] * 3.0).clamp(-1.0, 1.0) * (0.5 + (r >> 24) as f32 / 512.0);
        a[1] = (o[3] * 3.0).clamp(-1.0, 1.0);
    };
    let mut env = PointMass::new(fixed);
    assert_eq!(evaluate(&mut env, &mut noisy, 50, 7, 1000).unwrap().played, 50);
}

/// Evaluation on several envs of the task (a batched driver): episodes are
/// played up to num_envs at a time, and the result is the one-env result to
/// the bit, with random starts (all played, episodes of different lengths
/// with terminate_on_success) and with a repeated episode (played once).
#[test]
fn evaluation_on_several_envs_gives_the_one_env_result() {
    let mut pol = |o: &[f32], a: &mut [f32]| {
        a[0] = (o[2] * 3.0).clamp(-1.0, 1.0);
        a[1] = (o[3] * 3.0).clamp(-1.0, 1.0);
    };
    let random = PointMassConfig { terminate_on_success: true, ..PointMassConfig::default() };
    let fixed = PointMassConfig { start_range: 0.0, ..PointMassConfig::default() };
    for cfg in [random, fixed] {
        let mut one = PointMass::new(cfg.clone());
        let want = evaluate(&mut one, &mut pol, 11, 5, 1000).unwrap();
        for k in [1usize, 2, 3, 4, 16] {
            let mut envs: Vec<PointMass> = (0..k).map(|_| PointMass::new(cfg.clone())).collect();
            let mut v = Envs::new(envs.iter_mut().map(|e| e as &mut dyn Env).collect()).unwrap();
            let got = evaluate_vec(&mut v, &mut pol, 11, 5, 1000).unwrap();
            assert_eq!(
                (got.episodes, got.played, got.success_rate, got.mean_return.to_bits(), got.mean_length),
                (want.episodes, want.played, want.success_rate, want.mean_return.to_bits(), want.mean_length),
                "num_envs {k}, {cfg:?}"
            );
        }
    }
    assert!(evaluate(&mut PointMass::new(PointMassConfig::default()), &mut pol, 11, 5, 1000).unwrap().played == 11);
}

/// InFeR on PPO as vpg.py l.204-209, 472-475, 504-507, 530-533: the policy
/// AND the value function each get a linear head on their last hidden layer
/// (PyTorch's default `nn.Linear` init, U(-1/sqrt(width), 1/sqrt(width)))
/// regressing 10x the initial network's head output by MSE, weight 1. With
/// the learning rates at 0 every minibatch sees the initial network, so the
/// loss is exactly mean((a0 - 10 a0)^2) = 81 mean(a0^2) per network; with
/// learning, both networks' InFeR heads move (nothing else trains them).
#[test]
fn ppo_infer_covers_policy_and_value_with_10x_the_initial_head() {
    let k = 16;
    let infer = |lr: f32| PpoConfig {
        policy: MlpConfig { infer_heads: k, ..MlpConfig::tanh(&[16, 16]) },
        value: MlpConfig { infer_heads: k, ..MlpConfig::tanh(&[16, 16]) },
        policy_lr: lr,
        value_lr: lr,
        ..small_ppo(1)
    };
    let obs = [0.3f32, -0.2, 0.5];
    let aux0 = |net: &Mlp, p: &[f32]| {
        let mut t = Tape::default();
        net.forward(&p[..net.n_params()], &obs, 1, 0, &mut t);
        t.aux.iter().map(|a| 81.0 * a * a).sum::<f32>() / k as f32
    };
    let mut ppo = Ppo::new(infer(0.0), 3, 2, 0).unwrap();
    let infer_w = |net: &Mlp| net.specs().iter().find(|s| s.name == "infer.w").unwrap().clone();
    for net in [&ppo.pi_net, &ppo.v_net] {
        let w = infer_w(net);
        let p = if std::ptr::eq(net, &ppo.pi_net) { &ppo.pi } else { &ppo.v };
        let bound = 1.0 / 16f32.sqrt();
        let vals = &p[w.offset..w.offset + w.len()];
        assert_eq!(w.shape, vec![16, k]);
        assert!(vals.iter().all(|v| v.abs() <= bound) && vals.iter().any(|v| v.abs() > 0.8 * bound));
    }
    let want = (aux0(&ppo.pi_net, &ppo.pi) + aux0(&ppo.v_net, &ppo.v)) / 2.0;
    let mut m = None;
    for i in 0..64 {
        let a = ppo.act(&obs).unwrap();
        let tr =
            Transition { obs: &obs, action: &a, reward: 0.5, next_obs: &obs, terminated: false, truncated: i == 63 };
        m = ppo.observe(&tr).unwrap().or(m);
    }
    let got = m.unwrap()["losses/infer_loss"];
    assert!((got - want as f64).abs() < 1e-4 * want as f64, "infer loss {got} vs 81 mean(a0^2) = {want}");

    let mut ppo = Ppo::new(infer(1e-2), 3, 2, 0).unwrap();
    let (wp, wv) = (infer_w(&ppo.pi_net), infer_w(&ppo.v_net));
    let (p0, v0) = (ppo.pi.clone(), ppo.v.clone());
    for i in 0..64 {
        step(&mut ppo, &[0.1 * (i % 7) as f32, 0.2, -0.3], i == 63);
    }
    assert_ne!(&ppo.pi[wp.offset..wp.offset + wp.len()], &p0[wp.offset..wp.offset + wp.len()], "policy InFeR head");
    assert_ne!(&ppo.v[wv.offset..wv.offset + wv.len()], &v0[wv.offset..wv.offset + wv.len()], "value InFeR head");
    assert_eq!((PpoConfig::default().infer_scale, PpoConfig::default().infer_weight), (10.0, 1.0));
}

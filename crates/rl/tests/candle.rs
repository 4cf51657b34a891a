//! SAC's candle update (`Sac::set_device`, the GPU path of issue 17) against
//! the fused CPU kernels: on candle's CPU device (or the one named by
//! `CRL_TEST_DEVICE`, e.g. `cuda` in a `--features cuda` build:
//! `scripts/bench/gpu.sh`) both must train the same networks from the same
//! minibatches and noise, through task switches and checkpoints; what the
//! candle path cannot do is refused.

mod states;
mod support;

use candle_core::Device;
use rl::*;
use states::{assert_states_close, Tol};
use support::{point_mass_ppo, randn, rng, small_sac};

const OBS: usize = 39;
const ACT: usize = 4;

fn cfg(actor: MlpConfig, critic: MlpConfig, cfg_mod: impl FnOnce(&mut SacConfig)) -> SacConfig {
    let mut c = SacConfig {
        actor,
        critic,
        n_heads: 3,
        batch_size: 32,
        buffer_size: 10_000,
        actor_lr: 1e-3,
        critic_lr: 1e-3,
        alpha_lr: 1e-3,
        ..SacConfig::default()
    };
    cfg_mod(&mut c);
    c
}

/// The candle device under test: `CRL_TEST_DEVICE`, default candle's CPU.
fn device() -> Device {
    match std::env::var("CRL_TEST_DEVICE") {
        Ok(name) => rl::candle_ref::device(&name).unwrap(),
        Err(_) => Device::Cpu,
    }
}

/// Two learners from one seed with the same replay buffer: the first on the
/// fused kernels, the second on the candle device under test.
fn pair(c: SacConfig, seed: u64) -> (Sac, Sac) {
    let mut a = Sac::new(c.clone(), OBS, ACT, seed).unwrap();
    let mut b = Sac::new(c, OBS, ACT, seed).unwrap();
    fill(&mut a, &mut b, seed + 100);
    b.set_device(Some(device())).unwrap();
    (a, b)
}

/// The same 500 random transitions into both replay buffers.
fn fill(a: &mut Sac, b: &mut Sac, seed: u64) {
    let mut r = rng(seed);
    for i in 0..500 {
        let (o, n) = (randn(&mut r, OBS), randn(&mut r, OBS));
        let act: Vec<f32> = randn(&mut r, ACT).iter().map(|x| x.tanh()).collect();
        let rew = randn(&mut r, 1)[0];
        for s in [&mut *a, &mut *b] {
            s.buffer.push(&o, &act, rew, &n, i % 97 == 96);
        }
    }
}

/// Largest absolute difference of two parameter vectors.
fn max_diff(x: &[f32], y: &[f32]) -> f32 {
    assert_eq!(x.len(), y.len());
    x.iter().zip(y).map(|(p, q)| (p - q).abs()).fold(0.0, f32::max)
}

/// Every tensor of `a`'s and `b`'s state files agrees: networks and targets
/// to `tol`, optimiser moments to 1e-3 of each tensor's scale, the replay
/// buffer exactly; the counters and the host RNG are equal.
fn assert_same(a: &Sac, b: &Sac, tol: f32, what: &str) {
    let (sa, ta) = a.save_state().unwrap();
    let (sb, tb) = b.save_state().unwrap();
    // The temperature's Adam moments are floats from each path's log pi; the rest is exact.
    let (mut ta, mut tb) = (ta, tb);
    for k in ["alpha_m", "alpha_v"] {
        let (x, y) = (ta[k].take().as_f64().unwrap(), tb[k].take().as_f64().unwrap());
        assert!((x - y).abs() <= 1e-4 * (1.0 + x.abs()), "{what}: {k} {x} vs {y}");
    }
    assert_eq!(ta, tb, "{what}: counters, Adam step counts and the host RNG");
    // Networks and targets to `tol`, Adam moments to 1e-3 of their scale, the replay buffer exactly.
    let rule = |name: &str| match name {
        n if n.starts_with("buffer.") => Tol::Exact,
        n if n.starts_with("opt.") => Tol::Rel(1e-3),
        _ => Tol::Abs(tol),
    };
    assert_states_close(&sa, &sb, rule, what);
}

/// One update on both; its losses agree.
fn update_both(a: &mut Sac, b: &mut Sac, what: &str) {
    let (x, y) = (a.update().unwrap(), b.update().unwrap());
    for (name, p, q) in [
        ("qf1_loss", x.qf1_loss, y.qf1_loss),
        ("qf2_loss", x.qf2_loss, y.qf2_loss),
        ("qf1_values", x.qf1_values, y.qf1_values),
        ("actor_loss", x.actor_loss, y.actor_loss),
        ("log_pi", x.log_pi, y.log_pi),
        ("alpha", x.alpha, y.alpha),
        ("alpha_loss", x.alpha_loss, y.alpha_loss),
    ] {
        assert!((p - q).abs() <= 1e-4 * (1.0 + p.abs()), "{what}: {name} fused {p} vs candle {q}");
    }
}

/// `rounds` rounds of: `b` loads `a`'s state, `between` runs on both, two
/// updates on both (the second on the networks the first left on the
/// device), every tensor compared. Each round starts equal, so the two float
/// paths' rounding (a ReLU or min() choice flipped, which Adam then
/// amplifies over many updates) never accumulates: what is compared is what
/// one update computes, on any CPU.
fn rounds(a: &mut Sac, b: &mut Sac, rounds: usize, mut between: impl FnMut(&mut Sac, &mut Sac), what: &str) {
    for r in 0..rounds {
        let (t, st) = a.save_state().unwrap();
        b.load_state(&t, &st).unwrap();
        between(a, b);
        update_both(a, b, &format!("{what}, round {r}, first update"));
        update_both(a, b, &format!("{what}, round {r}, second update"));
        assert_same(a, b, 1e-5, &format!("{what}, round {r}"));
    }
}

#[test]
fn candle_update_trains_the_same_networks_as_the_fused_kernels() {
    let variants = [
        (MlpConfig::relu(&[64, 64]), MlpConfig::relu(&[64, 64]), 1, 1),
        // CReLU with layer norm (the paper's plasticity variants), delayed actor and targets.
        (
            MlpConfig {
                hidden: vec![64, 32],
                activation: Activation::CRelu,
                layer_norm: LayerNormMode::All,
                infer_heads: 0,
            },
            MlpConfig {
                hidden: vec![32, 32],
                activation: Activation::Tanh,
                layer_norm: LayerNormMode::First,
                infer_heads: 0,
            },
            2,
            3,
        ),
    ];
    for (i, (actor, critic, pf, tf)) in variants.into_iter().enumerate() {
        let c = cfg(actor, critic, |c| (c.policy_frequency, c.target_frequency) = (pf, tf));
        let (mut a, mut b) = pair(c, 7 + i as u64);
        assert!(b.device().is_some() && a.device().is_none());
        let before = a.actor.params.clone();
        rounds(&mut a, &mut b, 15, |_, _| {}, &format!("variant {i}"));
        // 30 updates at lr 1e-3 move weights by up to ~3e-2; one wrong gradient
        // term moves the next Adam step by ~1e-4, far above the tolerance.
        assert!(max_diff(&before, &a.actor.params) > 1e-2, "variant {i}: the actor trained");

        // A task switch (new head, temperature reset, targets re-synced on the
        // host, buffer refilled) reaches the networks already on the device.
        let (t, st) = a.save_state().unwrap();
        b.load_state(&t, &st).unwrap();
        update_both(&mut a, &mut b, &format!("variant {i}, before the switch"));
        a.set_task(2).unwrap();
        b.set_task(2).unwrap();
        fill(&mut a, &mut b, 50 + i as u64);
        for u in 0..2 {
            update_both(&mut a, &mut b, &format!("variant {i}, update {u} on task 2"));
        }
        assert_same(&a, &b, 1e-5, &format!("variant {i} on task 2"));
        rounds(&mut a, &mut b, 2, |_, _| {}, &format!("variant {i} on task 2"));
    }
}

#[test]
fn candle_learner_checkpoints_resume_on_either_path() {
    let c = cfg(MlpConfig::relu(&[32, 32]), MlpConfig::relu(&[32, 32]), |_| {});
    let (mut a, mut b) = pair(c.clone(), 3);
    rounds(&mut a, &mut b, 3, |_, _| {}, "before the checkpoint");
    for _ in 0..4 {
        b.update().unwrap();
    }
    // The candle learner's checkpoint resumes on the fused kernels and on candle.
    let (tb, sb) = b.save_state().unwrap();
    let mut a2 = Sac::new(c.clone(), OBS, ACT, 99).unwrap();
    a2.load_state(&tb, &sb).unwrap();
    let mut b2 = Sac::new(c.clone(), OBS, ACT, 98).unwrap();
    b2.set_device(Some(device())).unwrap();
    b2.load_state(&tb, &sb).unwrap();
    assert_same(&a2, &b2, 0.0, "loaded");
    assert_same(&a2, &b, 0.0, "loaded from the candle learner");
    update_both(&mut a2, &mut b2, "after loading");
    update_both(&mut a2, &mut b2, "after loading");
    assert_same(&a2, &b2, 1e-5, "after loading and 2 updates");
    // A learner whose networks are on the device loads another learner's
    // state, then its networks alone: its next updates start from what it loaded.
    let other = Sac::new(c.clone(), OBS, ACT, 1234).unwrap();
    let (to, so) = other.save_state().unwrap();
    a2.load_state(&to, &so).unwrap();
    b2.load_state(&to, &so).unwrap();
    fill(&mut a2, &mut b2, 77);
    update_both(&mut a2, &mut b2, "after loading another learner's state");
    assert_same(&a2, &b2, 1e-5, "after loading another learner's state");
    let mut o2 = Sac::new(c.clone(), OBS, ACT, 4321).unwrap();
    o2.q1.iter_mut().for_each(|p| *p *= 0.5);
    let (tn, _) = o2.save_state().unwrap();
    a2.load_networks(&tn).unwrap();
    b2.load_networks(&tn).unwrap();
    update_both(&mut a2, &mut b2, "after loading networks");
    assert_same(&a2, &b2, 1e-5, "after loading networks");
    // Back on the fused kernels mid-run: it continues from the candle learner's state.
    b2.set_device(None).unwrap();
    let (t, st) = a2.save_state().unwrap();
    b2.load_state(&t, &st).unwrap();
    update_both(&mut a2, &mut b2, "back on the fused kernels");
    assert_same(&a2, &b2, 0.0, "back on the fused kernels: the same kernels, bit for bit");
}

#[test]
fn candle_update_refuses_what_it_does_not_implement() {
    let infer = MlpConfig { infer_heads: 2, ..MlpConfig::relu(&[32, 32]) };
    let mut s = Sac::new(cfg(infer, MlpConfig::relu(&[32, 32]), |_| {}), OBS, ACT, 0).unwrap();
    let e = s.set_device(Some(Device::Cpu)).unwrap_err().to_string();
    assert!(e.contains("InFeR"), "{e}");
    assert!(s.device().is_none());
    let e = rl::candle_ref::device("cuda:x").unwrap_err().to_string();
    assert!(e.contains("cuda:N"), "{e}");
    let e = rl::candle_ref::device("tpu").unwrap_err().to_string();
    assert!(e.contains("unknown device"), "{e}");
    #[cfg(not(feature = "cuda"))]
    {
        let e = rl::candle_ref::device("cuda").unwrap_err().to_string();
        assert!(e.contains("--features cuda"), "{e}");
    }
}

/// `TrainOptions::device` trains end to end on candle: SAC and PPO solve the
/// built-in point-mass task as the fused kernels do (`sac_solves_point_mass`
/// and `ppo_solves_point_mass` in rl.rs, same configs and seeds).
#[test]
fn sac_and_ppo_train_on_candle_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let c = small_sac(|_| {});
    let opts = TrainOptions {
        total_steps: 6_000,
        seed: 1,
        out_dir: dir.path().to_path_buf(),
        eval_every_steps: 0,
        eval_episodes: 20,
        log_every_steps: 1_000_000,
        device: Some(std::env::var("CRL_TEST_DEVICE").unwrap_or_else(|_| "cpu".into())),
        ..TrainOptions::default()
    };
    let mut env = PointMass::new(PointMassConfig::default());
    let s = train(&mut env, &AlgoConfig::Sac(c), &opts).unwrap();
    assert!(s.final_eval.success_rate >= 0.9, "SAC on candle: success {}", s.final_eval.success_rate);
    let metrics = std::fs::read_to_string(dir.path().join("metrics.jsonl")).unwrap();
    assert!(metrics.contains("losses/qf1_loss"), "the updates ran");

    let dir = tempfile::tempdir().unwrap();
    let ppo = AlgoConfig::Ppo(point_mass_ppo());
    let opts = TrainOptions { total_steps: 60_000, seed: 2, out_dir: dir.path().into(), ..opts };
    let s = train(&mut env, &ppo, &opts).unwrap();
    assert!(s.final_eval.success_rate >= 0.9, "PPO on candle: success {}", s.final_eval.success_rate);
    assert!(std::fs::read_to_string(dir.path().join("metrics.jsonl")).unwrap().contains("losses/policy_loss"));
}

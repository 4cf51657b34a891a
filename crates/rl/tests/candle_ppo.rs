//! PPO's candle update (`Ppo::set_device`, the GPU path of issue 17) against
//! the fused CPU kernels: from equal states, one iteration on each gives the
//! same networks, Adam moments and metrics, for the paper's configuration and
//! the CleanRL one (per-head log std, per-minibatch advantages, gradient
//! clipping, MSE value loss). `CRL_TEST_DEVICE` names the candle device
//! (default candle's CPU; `cuda` in a `--features cuda` build).

mod states;
mod support;

use candle_core::Device;
use rl::*;
use states::{assert_states_close, Tol};
use support::{randn, rng};

const OBS: usize = 39;
const ACT: usize = 4;

fn device() -> Device {
    match std::env::var("CRL_TEST_DEVICE") {
        Ok(name) => rl::candle_ref::device(&name).unwrap(),
        Err(_) => Device::Cpu,
    }
}

fn small(base: PpoConfig) -> PpoConfig {
    PpoConfig {
        policy: MlpConfig::tanh(&[32, 32]),
        value: MlpConfig::tanh(&[32, 32]),
        n_heads: 3,
        steps_per_iteration: 256,
        epochs: 2,
        minibatch_size: 64,
        policy_lr: 3e-3,
        value_lr: 3e-3,
        ..base
    }
}

/// The tensors of two state files agree: parameters to `tol`, Adam moments
/// to 1e-3 of each tensor's scale, the rest (rollout) exactly; counters and
/// the RNG equal.
fn assert_same(a: &Ppo, b: &Ppo, tol: f32, what: &str) {
    let (sa, ta) = a.save_state().unwrap();
    let (sb, tb) = b.save_state().unwrap();
    assert_eq!(ta, tb, "{what}: counters, Adam step counts, RNG");
    let rule = |name: &str| match name {
        n if n.contains("opt") => Tol::Rel(1e-3),
        n if n.starts_with("policy") || n.starts_with("value") => Tol::Abs(tol),
        _ => Tol::Exact,
    };
    assert_states_close(&sa, &sb, rule, what);
}

/// `steps` env steps on both: they act on the same random observations
/// (bitwise the same actions while their states are equal: acting is on the
/// host) and observe the same rewards; each iteration's metrics agree.
fn collect(a: &mut Ppo, b: &mut Ppo, steps: usize, seed: u64, what: &str) {
    let mut r = rng(seed);
    let per = a.cfg.steps_per_iteration;
    for s in 0..steps {
        let (obs, next) = (randn(&mut r, OBS), randn(&mut r, OBS));
        let (x, y) = (a.act(&obs).unwrap(), b.act(&obs).unwrap());
        if s < per {
            assert_eq!(x, y, "{what}: step {s}: acting is the host's on both paths");
        }
        let reward = randn(&mut r, 1)[0];
        let (terminated, truncated) = (s % 61 == 60, s % 50 == 49);
        let tr = Transition { obs: &obs, action: &x, reward, next_obs: &next, terminated, truncated };
        let (ma, mb) = (a.observe(&tr).unwrap(), b.observe(&tr).unwrap());
        assert_eq!(ma.is_some(), (s + 1) % per == 0, "{what}: an iteration runs every {per} steps");
        if let (Some(ma), Some(mb)) = (ma, mb) {
            for (k, x) in &ma {
                let y = mb[k];
                assert!((x - y).abs() <= 1e-3 * (1.0 + x.abs()), "{what}: {k} fused {x} vs candle {y}");
            }
        }
    }
}

/// One iteration on both from `a`'s state (`b` loads it first): the
/// iteration's metrics and the states after it agree.
fn iteration(a: &mut Ppo, b: &mut Ppo, seed: u64, what: &str) {
    let (t, st) = a.save_state().unwrap();
    b.load_state(&t, &st).unwrap();
    iteration_no_load(a, b, seed, what);
}

/// [`iteration`] without copying `a` into `b` first.
fn iteration_no_load(a: &mut Ppo, b: &mut Ppo, seed: u64, what: &str) {
    let steps = a.cfg.steps_per_iteration;
    collect(a, b, steps, seed, what);
    assert_same(a, b, 2e-5, what);
}

#[test]
fn candle_ppo_iteration_equals_the_fused_kernels() {
    for (name, base, task) in
        [("paper", PpoConfig::default(), 0), ("cleanrl", PpoConfig { ent_coef: 0.01, ..PpoConfig::cleanrl() }, 2)]
    {
        let c = small(base);
        let mut a = Ppo::new(c.clone(), OBS, ACT, 5).unwrap();
        let mut b = Ppo::new(c, OBS, ACT, 6).unwrap();
        b.set_device(Some(device())).unwrap();
        a.set_task(task).unwrap();
        let before = a.pi.clone();
        for i in 0..3 {
            iteration(&mut a, &mut b, 10 + i, &format!("{name}, iteration {i}"));
        }
        let moved = before.iter().zip(&a.pi).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
        assert!(moved > 1e-2, "{name}: the policy trained ({moved})");
    }
}

#[test]
fn candle_ppo_keeps_its_device_state_across_iterations() {
    // Two iterations back to back without a load: the second runs on what the
    // first left on the device, and still equals the fused kernels'.
    let c = small(PpoConfig::default());
    let mut a = Ppo::new(c.clone(), OBS, ACT, 1).unwrap();
    let mut b = Ppo::new(c, OBS, ACT, 1).unwrap();
    b.set_device(Some(device())).unwrap();
    let steps = 2 * a.cfg.steps_per_iteration;
    collect(&mut a, &mut b, steps, 3, "two iterations on the device");
    let d = a.pi.iter().zip(&b.pi).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
    assert!(d < 1e-4, "after two iterations the policies differ by {d}");
    assert_eq!(a.iterations, 2);
    assert_eq!(b.iterations, 2);
}

#[test]
fn candle_ppo_refuses_what_it_does_not_implement() {
    let c =
        PpoConfig { policy: MlpConfig { infer_heads: 2, ..MlpConfig::tanh(&[32, 32]) }, ..small(PpoConfig::default()) };
    let mut p = Ppo::new(c, OBS, ACT, 0).unwrap();
    let e = p.set_device(Some(Device::Cpu)).unwrap_err().to_string();
    assert!(e.contains("InFeR"), "{e}");
    assert!(p.device().is_none());
}

#[test]
fn candle_ppo_loads_reach_the_device() {
    // A learner whose networks are already on the device loads another
    // learner's state (a checkpoint, `load_networks` for the two-task study):
    // its next iteration starts from what it loaded.
    let c = small(PpoConfig::default());
    let mut a = Ppo::new(c.clone(), OBS, ACT, 1).unwrap();
    let mut b = Ppo::new(c.clone(), OBS, ACT, 1).unwrap();
    b.set_device(Some(device())).unwrap();
    iteration(&mut a, &mut b, 7, "before the load");
    let other = Ppo::new(c.clone(), OBS, ACT, 42).unwrap();
    let (t, st) = other.save_state().unwrap();
    a.load_state(&t, &st).unwrap();
    b.load_state(&t, &st).unwrap();
    // No reload inside: `iteration` would copy a's state into b again.
    iteration_no_load(&mut a, &mut b, 8, "an iteration after loading another learner's state");
    // The same for the networks alone.
    let mut o2 = Ppo::new(c, OBS, ACT, 43).unwrap();
    o2.pi.iter_mut().for_each(|p| *p *= 0.5);
    let (t2, _) = o2.save_state().unwrap();
    a.load_networks(&t2).unwrap();
    b.load_networks(&t2).unwrap();
    iteration_no_load(&mut a, &mut b, 9, "an iteration after loading networks");
}

/// Across a task switch on a multi-head policy both paths keep PyTorch's
/// per-head Adam state the same way: the new head's step count starts at its
/// first gradient, the old head is not stepped (the states, counts included,
/// agree after each iteration, each started from the fused path's state).
#[test]
fn candle_ppo_keeps_per_head_adam_state_across_a_switch() {
    let c = small(PpoConfig::default());
    let mut a = Ppo::new(c.clone(), OBS, ACT, 2).unwrap();
    let mut b = Ppo::new(c, OBS, ACT, 3).unwrap();
    b.set_device(Some(device())).unwrap();
    iteration(&mut a, &mut b, 20, "task 0");
    for ppo in [&mut a, &mut b] {
        ppo.set_task(1).unwrap();
    }
    iteration(&mut a, &mut b, 21, "task 1, first iteration");
    iteration(&mut a, &mut b, 22, "task 1, second iteration");
    let (_, st) = a.save_state().unwrap();
    let per_iteration = (a.cfg.steps_per_iteration / a.cfg.minibatch_size * a.cfg.epochs) as u64;
    assert_eq!(st["policy_head_t"], serde_json::json!([per_iteration, 2 * per_iteration, 0]));
}

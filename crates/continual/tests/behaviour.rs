//! Behavioural tests: each continual-learning method does what it exists
//! for on the built-in toy tasks, measured against fine-tuning on the same
//! seed. The tasks are `toy-a` then `toy-b` (`ToyTasks`); the methods run
//! through `MethodState` (prepare, train, finish_task), the code the runner
//! and the learner node use. What is measured is how far the deployable
//! policy's `toy-a` head moved on `toy-a`'s states while `toy-b` was learned:
//! the KL from its outputs after `toy-a` (what BC, ClonEx, EWC and P&C's
//! compression exist to keep), with margins, not exact values.
#![allow(clippy::unwrap_used)] // tests may unwrap

use continual::kl::{policy_kl_loss_grad, Direction, KlSpace};
use continual::{Algo, Method, MethodState, SequenceConfig, TaskSet, ToyTasks};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rl::{GaussianPolicy, MlpConfig, Transition};

fn config(method: Method, algo: Algo, seed: u64) -> SequenceConfig {
    let mut c = SequenceConfig::new("behaviour", &["toy-a", "toy-b"], method, algo, 2_000);
    c.seed = seed;
    c.sac.actor = MlpConfig::relu(&[32, 32]);
    c.sac.critic = MlpConfig::relu(&[32, 32]);
    c.sac.warmup_steps = 500;
    c.sac.update_every_steps = 50;
    c.sac.buffer_size = 10_000;
    c.sac.target_entropy = None;
    c.ppo.policy = MlpConfig::tanh(&[32, 32]);
    c.ppo.value = MlpConfig::tanh(&[32, 32]);
    c.ppo.steps_per_iteration = 500;
    c.ppo.epochs = 4;
    c.clonex.states_per_task = 1_000;
    c.clonex.exploration_steps = 300;
    c.ewc.fisher_states = 2_000;
    c.ewc.ppo_rollout_states = 500;
    c.pandc.compression_steps = 1_000;
    c.pandc.fisher_states = 2_000;
    c
}

/// `toy-a`'s observations `[x, y, cue +1, 0]` on a grid over the region its
/// episodes cover (start in [-0.3, 0.3]^2, goal (0.6, 0.6)).
fn toy_a_states() -> Vec<f32> {
    let mut s = Vec::new();
    for i in 0..9 {
        for j in 0..9 {
            s.extend_from_slice(&[-0.4 + 0.135 * i as f32, -0.4 + 0.135 * j as f32, 1.0, 0.0]);
        }
    }
    s
}

/// Mean over `states` of KL(now(head) || before(head)) in the space the
/// methods use (squashed mean).
fn drift(now: &mut dyn GaussianPolicy, before: &mut dyn GaussianPolicy, head: usize, states: &[f32]) -> f64 {
    let b = states.len() / now.obs_dim();
    let (m0, l0) = before.gaussian(states, b, head);
    let (m0, l0) = (m0.to_vec(), l0.to_vec());
    let (m, l) = now.gaussian(states, b, head);
    let (m, l) = (m.to_vec(), l.to_vec());
    let (mut dm, mut dl) = (vec![0.0; m.len()], vec![0.0; m.len()]);
    let squash = now.squash();
    f64::from(policy_kl_loss_grad(
        KlSpace::SquashedMean,
        squash,
        Direction::Reverse,
        &m,
        &l,
        &m0,
        &l0,
        b,
        1.0,
        &mut dm,
        &mut dl,
    ))
}

/// One task as the runner runs it: prepare, ClonEx's exploration, `steps`
/// env steps of the learner (the method's end-of-task step is [`finish`]).
fn train_task(ms: &mut MethodState, i: usize, env: &mut dyn rl::Env, steps: u64, rng: &mut ChaCha8Rng) {
    ms.prepare(i).unwrap();
    if ms.cfg.method == Method::Clonex {
        ms.explore_best_head(i, env, rng).unwrap();
    }
    let agent = ms.learner.as_mut().unwrap().agent();
    let mut obs = env.reset(rng.random()).unwrap();
    for _ in 0..steps {
        let action = agent.act(&obs).unwrap();
        let s = env.step(&action).unwrap();
        agent
            .observe(&Transition {
                obs: &obs,
                action: &action,
                reward: s.reward,
                next_obs: &s.obs,
                terminated: s.terminated,
                truncated: s.truncated,
            })
            .unwrap();
        obs = if s.terminated || s.truncated { env.reset(rng.random()).unwrap() } else { s.obs };
    }
}

fn finish(ms: &mut MethodState, i: usize, env: &mut dyn rl::Env, rng: &mut ChaCha8Rng) -> serde_json::Value {
    ms.finish_task(i, env, ToyTasks.max_episode_steps(), rng).unwrap()
}

/// What a two-task run leaves for the checks.
struct TwoTasks {
    ms: MethodState,
    /// The deployable policy right after `toy-a`.
    after_a: Box<dyn GaussianPolicy>,
    /// KL drift of `toy-a`'s head on its states during `toy-b`.
    drift_a: f64,
    /// EWC's penalty as `toy-b` trained against it (Fisher and anchor of `toy-a`).
    ewc_after_a: Option<continual::regularizers::Ewc>,
}

fn two_tasks(c: &SequenceConfig) -> TwoTasks {
    let mut ms = MethodState::new(c, 4, 2).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed ^ 0x5eed);
    let mut env_a = ToyTasks.make("toy-a", c.seed).unwrap();
    let mut env_b = ToyTasks.make("toy-b", c.seed).unwrap();
    train_task(&mut ms, 0, env_a.as_mut(), c.steps_per_task, &mut rng);
    finish(&mut ms, 0, env_a.as_mut(), &mut rng);
    let mut after_a = ms.with_deployable(|p| p.clone_box()).unwrap();
    let ewc_after_a = ms.ewc.as_ref().map(|(e, _)| e.clone());
    train_task(&mut ms, 1, env_b.as_mut(), c.steps_per_task, &mut rng);
    finish(&mut ms, 1, env_b.as_mut(), &mut rng);
    let head = c.head(0);
    let states = toy_a_states();
    let drift_a = ms.with_deployable(|p| drift(p, after_a.as_mut(), head, &states)).unwrap();
    TwoTasks { ms, after_a, drift_a, ewc_after_a }
}

/// `toy-b`'s observations (cue -1) on the same grid, mirrored toward its goal.
fn toy_b_states() -> Vec<f32> {
    let mut s = toy_a_states();
    for row in s.chunks_mut(4) {
        row[0] = -row[0];
        row[1] = -row[1];
        row[2] = -1.0;
    }
    s
}

/// Seeds every claim is checked on (each seed must pass, no lucky one).
const SEEDS: [u64; 3] = [1, 2, 3];

fn learner_params(ms: &MethodState) -> Vec<f32> {
    ms.learner.as_ref().unwrap().policy_snapshot().unwrap().params().to_vec()
}

/// EWC (SAC, one shared head): its penalty keeps the actor near the
/// `toy-a` anchor where the Fisher is high. On the same seed as
/// fine-tuning (same `toy-a` training, so the same anchor): the Fisher-
/// weighted squared distance to the anchor ends far smaller than
/// fine-tuning's; the pull is selective (the highest-Fisher tenth of the
/// weights is held back relatively more than the lower half); and
/// `toy-a`'s actions drift less.
#[test]
fn ewc_pulls_high_fisher_weights_back_and_keeps_the_old_task() {
    for seed in SEEDS {
        let mut c = config(Method::Ewc, Algo::Sac, seed);
        c.shared_head = true;
        let ewc = two_tasks(&c);
        c.method = Method::Finetune;
        let ft = two_tasks(&c);
        let pen = ewc.ewc_after_a.as_ref().unwrap();
        assert_eq!(pen.anchor, ft.after_a.params(), "seed {seed}: toy-a training should be the same run");
        let (p_ewc, p_ft) = (learner_params(&ewc.ms), learner_params(&ft.ms));
        let (w_ewc, w_ft) = (pen.penalty(&p_ewc), pen.penalty(&p_ft));
        let mut order: Vec<usize> = (0..pen.fisher.len()).collect();
        order.sort_by(|&i, &j| pen.fisher[j].total_cmp(&pen.fisher[i]));
        let moved =
            |p: &[f32], idx: &[usize]| idx.iter().map(|&i| f64::from((p[i] - pen.anchor[i]).abs())).sum::<f64>();
        let n = order.len();
        let (high, low) = (&order[..n / 10], &order[n / 2..]);
        let held_high = moved(&p_ewc, high) / moved(&p_ft, high);
        let held_low = moved(&p_ewc, low) / moved(&p_ft, low);
        eprintln!(
            "seed {seed}: F-weighted distance ewc {w_ewc:.3e} vs finetune {w_ft:.3e}; movement ewc/ft: top 10% F {held_high:.3}, bottom half {held_low:.3}; drift ewc {:.4} ft {:.4}",
            ewc.drift_a, ft.drift_a
        );
        assert!(w_ewc < 0.4 * w_ft, "seed {seed}: EWC penalty {w_ewc} vs fine-tuning's {w_ft}");
        assert!(held_high < 0.8 * held_low, "seed {seed}: not selective: {held_high} vs {held_low}");
        assert!(ewc.drift_a < 0.6 * ft.drift_a, "seed {seed}: drift ewc {} vs ft {}", ewc.drift_a, ft.drift_a);
    }
}

/// ClonEx (SAC, a head per task): the BC term on `toy-a`'s stored states
/// keeps `toy-a`'s head where it was, while fine-tuning's shared trunk moves
/// it.
#[test]
fn clonex_keeps_the_old_tasks_actions() {
    for seed in SEEDS {
        let mut c = config(Method::Clonex, Algo::Sac, seed);
        c.shared_head = false;
        let cx = two_tasks(&c);
        c.method = Method::Finetune;
        let ft = two_tasks(&c);
        eprintln!("seed {seed}: toy-a drift clonex {:.5} finetune {:.5}", cx.drift_a, ft.drift_a);
        assert!(cx.drift_a < 0.2 * ft.drift_a, "seed {seed}: clonex {} vs finetune {}", cx.drift_a, ft.drift_a);
    }
}

/// PPO's BC (one shared head): the BC term keeps `toy-a`'s actions while
/// `toy-b` is learned through the same head, where fine-tuning overwrites them.
#[test]
fn ppo_bc_keeps_the_old_tasks_actions() {
    for seed in SEEDS {
        let mut c = config(Method::Bc, Algo::Ppo, seed);
        c.shared_head = true;
        let bc = two_tasks(&c);
        c.method = Method::Finetune;
        let ft = two_tasks(&c);
        eprintln!("seed {seed}: toy-a drift bc {:.5} finetune {:.5}", bc.drift_a, ft.drift_a);
        assert!(bc.drift_a < 0.3 * ft.drift_a, "seed {seed}: bc {} vs finetune {}", bc.drift_a, ft.drift_a);
    }
}

/// P&C: compression makes the knowledge base's head reproduce the active
/// column on the task's states (KL far below where it started, for both
/// tasks), and the online-EWC penalty of the second compression keeps the
/// first task's head closer to what it was than the same run without it.
#[test]
fn pandc_compression_reproduces_the_active_column_and_keeps_old_heads() {
    let kl_kb_active = |ms: &mut MethodState, head: usize, states: &[f32]| -> f64 {
        let mut active = ms.learner.as_ref().unwrap().policy_snapshot().unwrap();
        ms.with_deployable(|kb| drift(kb, active.as_mut(), head, states)).unwrap()
    };
    for seed in SEEDS {
        let mut drifts = Vec::new();
        for coefficient in [1.0, 0.0] {
            let mut c = config(Method::Pandc, Algo::Sac, seed);
            c.shared_head = false;
            c.pandc.ewc_coefficient = coefficient;
            let mut ms = MethodState::new(&c, 4, 2).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
            let mut env_a = ToyTasks.make("toy-a", seed).unwrap();
            let mut env_b = ToyTasks.make("toy-b", seed).unwrap();
            let (sa, sb) = (toy_a_states(), toy_b_states());
            train_task(&mut ms, 0, env_a.as_mut(), c.steps_per_task, &mut rng);
            let before = kl_kb_active(&mut ms, 0, &sa);
            finish(&mut ms, 0, env_a.as_mut(), &mut rng);
            let after = kl_kb_active(&mut ms, 0, &sa);
            let mut kb_a = ms.with_deployable(|p| p.clone_box()).unwrap();
            train_task(&mut ms, 1, env_b.as_mut(), c.steps_per_task, &mut rng);
            let before_b = kl_kb_active(&mut ms, 1, &sb);
            finish(&mut ms, 1, env_b.as_mut(), &mut rng);
            let after_b = kl_kb_active(&mut ms, 1, &sb);
            let d = ms.with_deployable(|p| drift(p, kb_a.as_mut(), 0, &sa)).unwrap();
            eprintln!(
                "seed {seed} ewc {coefficient}: KL(kb || active) toy-a {before:.4} -> {after:.5}, toy-b {before_b:.4} -> {after_b:.5}; toy-a head drift {d:.5}"
            );
            assert!(after < 0.1 * before, "seed {seed}: toy-a compression {before} -> {after}");
            assert!(after_b < 0.1 * before_b, "seed {seed}: toy-b compression {before_b} -> {after_b}");
            drifts.push(d);
        }
        assert!(drifts[0] < 0.6 * drifts[1], "seed {seed}: drift with EWC {} vs without {}", drifts[0], drifts[1]);
    }
}

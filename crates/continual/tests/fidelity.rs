//! The protocol choices of the paper's official code that live in
//! `continual` (FIDELITY.md names each test). Each would fail if the default
//! or the behaviour changed.
#![allow(clippy::unwrap_used)] // tests may unwrap

use continual::distill::{DistillSet, Distiller};
use continual::kl::KlSpace;
use continual::learner::Learner;
use continual::{Algo, DistillConfig, DistillData, Method, SequenceConfig};
use rand::SeedableRng;

fn cfg(algo: Algo) -> SequenceConfig {
    let mut c = SequenceConfig::new("t", &["toy-a", "toy-b", "toy-c"], Method::Rnd, algo, 1_000);
    c.sac.actor = rl::MlpConfig::relu(&[16, 16]);
    c.ppo.policy = rl::MlpConfig::tanh(&[16, 16]);
    c
}

/// The distillation minibatch comes from one constructor for the in-process
/// runner and the distiller node (`Distiller::for_sequence`): 128 for SAC,
/// 512 for PPO, or the config's value.
#[test]
fn distiller_batch_is_the_papers_and_comes_from_one_constructor() {
    assert_eq!(Distiller::for_sequence(&cfg(Algo::Sac), 4, 2).unwrap().batch_size, 128);
    assert_eq!(Distiller::for_sequence(&cfg(Algo::Ppo), 4, 2).unwrap().batch_size, 512);
    let mut c = cfg(Algo::Ppo);
    c.distill.batch_size = Some(64);
    assert_eq!(Distiller::for_sequence(&c, 4, 2).unwrap().batch_size, 64);
    // Both paths call it: the distiller node's source names it, and so does the runner's.
    for src in [include_str!("../../../nodes/distiller_node/src/lib.rs"), include_str!("../src/method.rs")] {
        assert!(src.contains("Distiller::for_sequence("), "a path builds its distiller another way");
        assert!(!src.contains("Distiller::new("), "a path builds its distiller another way");
    }
}

/// The official R&D defaults: deterministic expert rollouts as distillation
/// data (1e6 states), 5 epochs, Adam 3e-4 kept across tasks, BC weight 1,
/// 10k expert-buffer states per task, KL on the squashed mean.
#[test]
fn distill_defaults_are_the_official_code() {
    let d = DistillConfig::default();
    assert_eq!(d.data, DistillData::ExpertRollouts);
    assert_eq!((d.data_size, d.epochs, d.lr, d.bc_weight, d.expert_states_per_task), (1_000_000, 5, 3e-4, 1.0, 10_000));
    assert_eq!(d.kl_space, KlSpace::SquashedMean);
    assert!(!d.reset_optimizer_per_task);
    assert_eq!(d.batch_size, None);
}

/// The distiller's Adam state carries from one task's distillation to the next.
#[test]
fn distiller_adam_state_is_kept_across_tasks() {
    let c = cfg(Algo::Sac);
    let mut d = Distiller::for_sequence(&c, 4, 2).unwrap();
    d.batch_size = 32;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let mut t_after = Vec::new();
    for task in 0..3 {
        let mut online = Learner::build(&c, 4, 2, 1, 10 + task as u64).unwrap().policy_snapshot().unwrap();
        let obs: Vec<f32> = (0..64 * 4).map(|i| ((i * 37) % 11) as f32 * 0.1 - 0.5).collect();
        let data = DistillSet::label(online.as_mut(), 0, obs);
        let st = d.distill(online.as_mut(), 0, task, task, &data, &mut rng).unwrap();
        t_after.push((d.opt.t, st.steps));
    }
    // Task 0 is a copy (no steps); task 1 and task 2 each take 5 epochs x 2 batches.
    assert_eq!(t_after[0], (0, 0));
    assert_eq!(t_after[1], (10, 10));
    assert_eq!(t_after[2], (20, 10), "Adam's step count restarted: the state was not kept");
    // Every distillation step's BC term reaches every head (the official
    // batch over all stored tasks picks heads from a stack of all of them),
    // so every head's Adam count is the shared one: one Adam, as before.
    assert_eq!(d.opt.head_t, vec![20; 3]);
    let mut r = cfg(Algo::Sac);
    r.distill.reset_optimizer_per_task = true;
    let mut d2 = Distiller::for_sequence(&r, 4, 2).unwrap();
    d2.batch_size = 32;
    for task in 0..3 {
        let mut online = Learner::build(&r, 4, 2, 1, 10 + task as u64).unwrap().policy_snapshot().unwrap();
        let obs: Vec<f32> = (0..64 * 4).map(|i| ((i * 37) % 11) as f32 * 0.1 - 0.5).collect();
        let data = DistillSet::label(online.as_mut(), 0, obs);
        d2.distill(online.as_mut(), 0, task, task, &data, &mut rng).unwrap();
    }
    assert_eq!(d2.opt.t, 10);
}

/// Each Meta-World task's goal comes from the MT50(seed) table (tests/goals.rs
/// checks the table against Python Meta-World): a seed the table lacks is a
/// clear error, not a goal drawn some other way.
#[test]
fn metaworld_goal_comes_from_the_mt50_table() {
    use continual::TaskSet;
    let g = metaworld::goals::mt50_goal("push", 0).unwrap();
    assert_eq!(g.len(), 6);
    if metaworld::make("push").is_ok() {
        assert!(continual::MetaWorldTasks.make("push", 9).is_ok());
        let err = continual::MetaWorldTasks.make("push", 10).err().unwrap().to_string();
        assert!(err.contains("seeds 0-9") && err.contains("mt50-goals"), "{err}");
    }
    let err = metaworld::goals::mt50_goal("push", 10).unwrap_err().to_string();
    assert!(err.contains("seeds 0-9") && err.contains("mt50-goals"), "{err}");
}

/// ClonEx's exploration as the official code: every head 0..=i collects the
/// budget, the best head's data alone becomes the warm-up, every step counts,
/// and no weights are copied (the new head is untouched).
#[test]
fn clonex_exploration_copies_no_weights_and_keeps_the_best_heads_data() {
    use continual::{MethodState, TaskSet};
    let mut c = SequenceConfig::new("t", &["toy-a", "toy-b"], Method::Clonex, Algo::Sac, 1_000);
    c.sac.actor = rl::MlpConfig::relu(&[16, 16]);
    c.sac.critic = rl::MlpConfig::relu(&[16, 16]);
    c.clonex.exploration_steps = 300;
    let mut m = MethodState::new(&c, 4, 2).unwrap();
    m.prepare(0).unwrap();
    m.prepare(1).unwrap();
    let mut env = continual::ToyTasks.make("toy-b", 0).unwrap();
    let Some(Learner::Sac(s)) = m.learner.as_ref() else { panic!("sac") };
    let before = s.actor.params.clone();
    let steps0 = s.env_steps;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let r = m.explore_best_head(1, env.as_mut(), &mut rng).unwrap();
    let Some(Learner::Sac(s)) = m.learner.as_ref() else { panic!("sac") };
    assert_eq!(s.actor.params, before, "exploration changed the actor's weights");
    assert_eq!(s.env_steps - steps0, 600, "heads 0 and 1 each collect the budget, all counted");
    assert_eq!(s.buffer.len(), 300, "only the best head's transitions are kept");
    assert_eq!(s.task, 1);
    assert_eq!(r["last_episode_discounted_returns"].as_array().unwrap().len(), 2);
}

/// EWC's SAC Fisher as ewc.py: per batch of 20 states, the squared gradient of
/// the mean actor loss times 20^2, summed over batches and divided by the
/// number of states (so one batch of 20 gives 20 g^2).
#[test]
fn ewc_sac_fisher_is_the_official_scaling() {
    use rand::Rng;
    let mut c = cfg(Algo::Sac);
    c.method = Method::Ewc;
    let mut l = Learner::build(&c, 4, 2, 1, 3).unwrap();
    let states: Vec<f32> = (0..20 * 4).map(|i| ((i * 13) % 7) as f32 * 0.1 - 0.3).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let mut rng2 = rng.clone();
    let f = l.fisher(&states, 20, &mut rng).unwrap();
    let Learner::Sac(s) = &mut l else { panic!("sac") };
    let eps: Vec<f32> = (0..20 * 2).map(|_| rng2.sample(rl::math::StandardNormal)).collect();
    let alpha = s.alpha();
    s.actor_loss_grad(&states, 20, &eps, alpha).unwrap();
    let g = s.actor_grads().to_vec();
    let mut nonzero = 0;
    for (fi, gi) in f.iter().zip(&g) {
        let want = 20.0 * gi * gi;
        assert!((fi - want).abs() <= 1e-5 * want.abs().max(1e-12), "{fi} vs {want}");
        nonzero += (want > 0.0) as usize;
    }
    assert!(nonzero > f.len() / 4);
}

/// InFeR's head is as wide as the last hidden layer (the official
/// `nn.Linear(feature_size, feature_size)`: 256 on SAC's actor and both
/// critics, 128 on PPO's policy and value function), regressing 10x the
/// initial output with weight 1; `InferOutputs::Fixed` is the named
/// alternative. PPO accepts the option.
#[test]
fn infer_head_is_the_hidden_width_on_every_network() {
    use continual::{InferOutputs, NetworkOption};
    let mut c = SequenceConfig::new("t", &["toy-a"], Method::Finetune, Algo::Sac, 1_000);
    c.network = vec![NetworkOption::Infer];
    assert_eq!(c.infer_outputs, InferOutputs::HiddenWidth);
    let Learner::Sac(s) = Learner::build(&c, 4, 2, 1, 0).unwrap() else { panic!("sac") };
    assert_eq!((s.actor.net.infer_heads(), s.qnet.infer_heads()), (256, 256));
    assert_eq!((s.cfg.infer_scale, s.cfg.infer_weight), (10.0, 1.0));
    c.algo = Algo::Ppo;
    c.validate(&continual::ToyTasks).unwrap();
    let Learner::Ppo(p) = Learner::build(&c, 4, 2, 1, 0).unwrap() else { panic!("ppo") };
    assert_eq!((p.pi_net.infer_heads(), p.v_net.infer_heads()), (128, 128));
    c.infer_outputs = InferOutputs::Fixed(10);
    let Learner::Ppo(p) = Learner::build(&c, 4, 2, 1, 0).unwrap() else { panic!("ppo") };
    assert_eq!((p.pi_net.infer_heads(), p.v_net.infer_heads()), (10, 10));
}

/// EWC's PPO Fisher as ewc.py l.131-188: on whole deterministic episodes the
/// actions are the policy's means and the old policy is the current one, so
/// the clipped surrogate's gradient reaches only the log std, where per
/// minibatch it is mean(A) (A: GAE on the value function, normalised over the
/// rollout batch); each is scaled by the minibatch size (also for the short
/// last minibatch), squared, summed over `epochs` shuffled passes and
/// divided by the Fisher's state count.
#[test]
fn ewc_ppo_fisher_is_the_official_clipped_surrogate() {
    use continual::learner::Episodes;
    use continual::PpoFisher;
    use rand::seq::SliceRandom;
    let d = continual::EwcConfig::default();
    assert_eq!((d.ppo_fisher, d.ppo_rollout_states, d.fisher_states), (PpoFisher::ClippedSurrogate, 2_000, 20_000));
    let mut c = cfg(Algo::Ppo);
    c.method = Method::Ewc;
    c.ppo.minibatch_size = 2;
    c.ppo.epochs = 3;
    let mut l = Learner::build(&c, 4, 2, 1, 5).unwrap();
    let lengths = vec![3usize, 4];
    let n = 7;
    let obs: Vec<f32> = (0..n * 4).map(|i| ((i * 13) % 7) as f32 * 0.2 - 0.5).collect();
    let reward: Vec<f32> = (0..n).map(|i| (i % 3) as f32 * 0.7).collect();
    let ep = Episodes { obs: obs.clone(), reward: reward.clone(), lengths };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut rng2 = rng.clone();
    let f = l.ppo_surrogate_fisher(&[ep], 100, &mut rng).unwrap();
    // Independently: GAE (gamma 0.99, lambda 0.95, no bootstrap at the ends), (A - m) / (var + 1e-8).
    let Learner::Ppo(p) = &mut l else { panic!("ppo") };
    let v = p.values(&obs, n);
    let mut adv = vec![0.0f64; n];
    for (start, end) in [(0usize, 3usize), (3, 7)] {
        let mut last = 0.0f64;
        for t in (start..end).rev() {
            let next = if t + 1 < end { v[t + 1] as f64 } else { 0.0 };
            last = reward[t] as f64 + 0.99 * next - v[t] as f64 + 0.99 * 0.95 * last;
            adv[t] = last;
        }
    }
    let m = adv.iter().sum::<f64>() / n as f64;
    let var = adv.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1) as f64;
    let adv: Vec<f64> = adv.iter().map(|a| (a - m) / (var + 1e-8)).collect();
    let mut want = 0.0f64;
    let mut idx: Vec<usize> = (0..n).collect();
    for _ in 0..3 {
        idx.shuffle(&mut rng2);
        for chunk in idx.chunks(2) {
            let g = chunk.iter().map(|&i| adv[i]).sum::<f64>() / chunk.len() as f64;
            want += (2.0 * g) * (2.0 * g);
        }
    }
    want /= 100.0;
    let nn = p.pi_net.n_params();
    assert_eq!(f.len(), nn + 2);
    for j in 0..2 {
        assert!((f[nn + j] as f64 - want).abs() < 1e-4 * want, "log-std Fisher {} vs {want}", f[nn + j]);
    }
    let net_max = f[..nn].iter().fold(0.0f32, |a, b| a.max(b.abs()));
    assert!(net_max < 1e-6 * f[nn], "network entries are (numerically) zero, got {net_max}");
}

/// P&C as pandc.py: the active column sees raw observations (its critics
/// too), the knowledge base starts as a copy of the active actor, the
/// adaptors feed the active actor's loss from task 1 on only, the KB keeps
/// one Adam, and its online-EWC Fisher is the SAC actor objective's
/// (`(20 g)^2 / states`) averaged over tasks, not summed.
#[test]
fn pandc_is_the_official_adaptors_and_running_mean_fisher() {
    use continual::{MethodState, PandcLateral};
    use rand::Rng;
    let mut c = SequenceConfig::new("t", &["toy-a", "toy-b"], Method::Pandc, Algo::Sac, 1_000);
    c.sac.actor = rl::MlpConfig::relu(&[16, 16]);
    c.sac.critic = rl::MlpConfig::relu(&[16, 16]);
    c.pandc.compression_steps = 0;
    c.pandc.fisher_states = 40;
    assert_eq!(c.pandc.lateral, PandcLateral::Adaptors);
    let mut m = MethodState::new(&c, 4, 2).unwrap();
    assert_eq!(m.learner_obs_dim(), 4, "the active column sees raw observations");
    m.prepare(0).unwrap();
    let Some(Learner::Sac(s)) = m.learner.as_mut() else { panic!("sac") };
    let kb = m.kb.as_ref().unwrap();
    assert_eq!(kb.kb.params, s.actor.params, "the KB starts as a copy of the active actor");
    assert!(s.lateral.is_none(), "no adaptor on the first task");
    assert_eq!(s.qnet.in_dim(), 4 + 2);
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for _ in 0..50 {
        let o: Vec<f32> = (0..4).map(|_| r.random::<f32>() - 0.5).collect();
        s.buffer.push(&o, &[0.1, -0.2], 0.3, &o, false);
    }
    // compress(task) with no steps leaves the KB equal to the active actor, so
    // its Fisher is the active actor's SAC-objective Fisher on the same draws.
    let expect = |s: &mut rl::Sac, rng: &mut rand_chacha::ChaCha8Rng| {
        let _ = rand_chacha::ChaCha8Rng::from_rng(&mut *rng);
        let len = s.buffer.len();
        let mut st = Vec::new();
        for _ in 0..40 {
            let k = rng.random_range(0..len);
            st.extend_from_slice(&s.buffer.obs[k * 4..(k + 1) * 4]);
        }
        continual::learner::sac_actor_fisher(s, &st, 20, rng).unwrap()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut rng2 = rng.clone();
    let kb = m.kb.as_mut().unwrap();
    kb.compress(s, 0, 0, &c.pandc, KlSpace::SquashedMean, &mut rng).unwrap();
    let f0 = expect(s, &mut rng2);
    assert_eq!(kb.ewc.as_ref().unwrap().fisher, f0);
    kb.compress(s, 1, 1, &c.pandc, KlSpace::SquashedMean, &mut rng).unwrap();
    let f1 = expect(s, &mut rng2);
    let mean: Vec<f32> = f0.iter().zip(&f1).map(|(a, b)| (b + a * 1.0) / 2.0).collect();
    assert_eq!(kb.ewc.as_ref().unwrap().fisher, mean, "running mean over tasks");
    assert!(f1.iter().any(|x| *x > 0.0));
    // The KB's Adam is one optimiser kept across compressions.
    let mut c2 = c.clone();
    c2.pandc.compression_steps = 3;
    kb.compress(s, 1, 1, &c2.pandc, KlSpace::SquashedMean, &mut rng).unwrap();
    kb.compress(s, 1, 1, &c2.pandc, KlSpace::SquashedMean, &mut rng).unwrap();
    assert_eq!(kb.opt.as_ref().unwrap().t, 6);
    // From task 1 on the adaptors enter the actor's loss (and only it).
    let obs: Vec<f32> = s.buffer.obs[..8 * 4].to_vec();
    m.prepare(1).unwrap();
    let Some(Learner::Sac(s)) = m.learner.as_mut() else { panic!("sac") };
    assert!(s.lateral.is_some(), "adaptors from task 1");
    let (eps, alpha) = (vec![0.3f32; 16], s.alpha());
    let hook = s.lateral.take();
    let (plain, ..) = s.actor_loss_grad(&obs, 8, &eps, alpha).unwrap();
    let mut a = [0.0f32; 2];
    rl::Agent::act_deterministic(s.as_mut(), &obs[..4], &mut a);
    let before = a;
    s.lateral = hook;
    let (with, ..) = s.actor_loss_grad(&obs, 8, &eps, alpha).unwrap();
    assert_ne!(plain, with, "the adaptors change the actor loss");
    rl::Agent::act_deterministic(s.as_mut(), &obs[..4], &mut a);
    assert_eq!(a, before, "rollouts use the plain active actor");
}

//! Issue 18: a deterministic episode that repeats is played once, with
//! results identical to playing every copy.
#![allow(clippy::unwrap_used)] // tests may unwrap

use continual::distill::{DistillSet, Distiller};
use continual::learner::{rollout_states, Learner, States};
use continual::{Algo, Method, SequenceConfig, TaskSet};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn sac_cfg() -> SequenceConfig {
    let mut c = SequenceConfig::new("t", &["reach", "push"], Method::Rnd, Algo::Sac, 1_000);
    c.sac.actor = rl::MlpConfig::relu(&[32, 32]);
    c
}

/// On a Meta-World task (fixed goal) a deterministic policy's 50-episode
/// evaluation plays 2 episodes and equals playing all 50; its 1200 expert
/// rollout states are one 500-step episode standing for 1200 rows, equal row
/// for row to the states of 3 episodes played by hand, and the RNG ends
/// where drawing every reset would leave it.
#[test]
fn metaworld_evaluation_and_expert_rollouts_are_played_once() {
    let c = sac_cfg();
    let mut env = continual::MetaWorldTasks.make("reach", 0).unwrap();
    let mut pol = Learner::build(&c, 39, 4, 1, 5).unwrap().policy_snapshot().unwrap();
    let d = rl::evaluate(env.as_mut(), &mut |o, a| pol.act_deterministic(o, 0, a), 50, 0, 500).unwrap();
    let all = rl::evaluate_all(env.as_mut(), &mut |o, a| pol.act_deterministic(o, 0, a), 50, 0, 500).unwrap();
    assert_eq!(d.played, 2);
    assert_eq!(all.played, 50);
    assert_eq!(
        (d.success_rate, d.mean_return.to_bits(), d.mean_length),
        (all.success_rate, all.mean_return.to_bits(), all.mean_length)
    );

    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let s = rollout_states(env.as_mut(), pol.as_mut(), 0, 1200, true, 500, true, &mut rng).unwrap();
    assert_eq!((s.obs.len() / 39, s.rows), (500, 1200));
    let mut by_hand = Vec::new();
    let mut rng2 = ChaCha8Rng::seed_from_u64(9);
    let mut a = [0.0f32; 4];
    for _ in 0..3 {
        let mut obs = env.reset(rng2.random()).unwrap();
        for _ in 0..500 {
            if by_hand.len() >= 1200 * 39 {
                break;
            }
            by_hand.extend_from_slice(&obs);
            pol.act_deterministic(&obs, 0, &mut a);
            obs = env.step(&a).unwrap().obs;
        }
    }
    assert_eq!(s.expanded(39), by_hand);
    assert_eq!(rng.random::<u64>(), rng2.random::<u64>(), "the RNG is not where the full collection leaves it");

    // Sampled (stochastic) rollouts are never folded.
    let s = rollout_states(env.as_mut(), pol.as_mut(), 0, 1000, false, 500, true, &mut rng).unwrap();
    assert_eq!((s.obs.len() / 39, s.rows), (1000, 1000));
}

/// Distilling from the folded set takes the same steps with the same batch
/// and gives the same bits as distilling from every copy.
#[test]
fn distillation_on_folded_data_equals_the_full_copies() {
    let c = sac_cfg();
    let mut online = Learner::build(&c, 39, 4, 1, 5).unwrap().policy_snapshot().unwrap();
    let episode: Vec<f32> = (0..50 * 39).map(|i| ((i * 31) % 17) as f32 * 0.05 - 0.4).collect();
    let folded = States { obs: episode.clone(), rows: 1234 };
    let full = States::plain(folded.expanded(39), 39);
    let mut out = Vec::new();
    for s in [folded, full] {
        let mut d = Distiller::for_sequence(&c, 39, 4).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let first = DistillSet::label_states(online.as_mut(), 0, States { obs: episode.clone(), rows: 50 });
        d.distill(online.as_mut(), 0, 0, 0, &first, &mut rng).unwrap();
        let data = DistillSet::label_states(online.as_mut(), 0, s);
        let st = d.distill(online.as_mut(), 0, 1, 1, &data, &mut rng).unwrap();
        out.push((st.steps, st.states, d.offline.params().to_vec(), d.expert.len()));
    }
    assert_eq!(out[0].0, 5 * 1234usize.div_ceil(128));
    assert_eq!(out[0], out[1]);
}

//! Every random stream of a run, derived from the run's one `seed` here and
//! nowhere else, so what each stream drives (and that no two collide) reads
//! in one place. The values are part of the results: changing one changes
//! every run's numbers, so they are not config fields but fixed, named
//! constants (a run's identity is its config plus the code's commit).

/// The run-level stream of the in-process runner and the learner node
/// ([`crate::runner::run_rng`]): reset seeds, ClonEx's exploration, every
/// method step (rollouts, replay sampling, Fisher batches, R&D's in-process
/// distillation minibatches).
pub const RUN_STREAM: u64 = 0x5eed_c0de;
/// The distiller node's stream (its distillation minibatches).
pub const DISTILLER_NODE_STREAM: u64 = 0xd157;
/// The offline actor's initial weights (R&D).
pub const OFFLINE_ACTOR_INIT: u64 = 0x0ff1_1e;
/// P&C's adaptors (the knowledge base's lateral connections).
pub const PANDC_ADAPTORS_INIT: u64 = 0xada;
/// P&C's knowledge base in the `input_features` form.
pub const PANDC_KB_INIT: u64 = 0x0b0b;
/// The two-task study's draw of each pair's tasks (from `pair_seed`).
pub const STUDY_PAIRS: u64 = 0x7a11_7a5c;

/// Seed of a stream: the run's seed with the stream's constant mixed in.
pub fn stream(seed: u64, salt: u64) -> u64 {
    seed ^ salt
}

/// Seed of the online learner of task `i` when it starts fresh (R&D's reset
/// learner), a seed per task.
pub fn fresh_learner(seed: u64, i: usize) -> u64 {
    seed.wrapping_add(1 + i as u64)
}

/// Seed of the learner carried across tasks (every method but R&D).
pub fn carried_learner(seed: u64) -> u64 {
    seed.wrapping_add(1)
}

/// Seed of the evaluation resets (fixed, so evaluations are comparable).
pub fn evaluation(seed: u64) -> u64 {
    seed.wrapping_add(1_000_000)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The streams are distinct for every seed a sweep would use.
    #[test]
    fn no_two_streams_share_a_seed() {
        for seed in 0..64u64 {
            let mut all = vec![
                stream(seed, RUN_STREAM),
                stream(seed, DISTILLER_NODE_STREAM),
                stream(seed, OFFLINE_ACTOR_INIT),
                stream(seed, PANDC_ADAPTORS_INIT),
                stream(seed, PANDC_KB_INIT),
                carried_learner(seed),
                evaluation(seed),
            ];
            all.extend((0..30).map(|i| fresh_learner(seed, i)).filter(|s| *s != carried_learner(seed)));
            let n = all.len();
            all.sort();
            all.dedup();
            assert_eq!(all.len(), n, "seed {seed}");
        }
    }
}

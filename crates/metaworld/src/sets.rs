//! Named task sets users can refer to: the paper's sequences and task groups,
//! Continual World's CW10/CW20, and MT50.

use crate::error::{Error, Result};
use rand::seq::SliceRandom;
use rand::SeedableRng;

/// The paper's Easy sequence (little negative transfer between its tasks).
pub const EASY: [&str; 8] = [
    "faucet-open",
    "door-close",
    "button-press-topdown-wall",
    "handle-pull",
    "window-close",
    "plate-slide-back-side",
    "handle-press",
    "door-lock",
];

/// The paper's Hard sequence (the tasks prone to catastrophic negative transfer).
pub const HARD: [&str; 8] = [
    "faucet-open",
    "push",
    "sweep",
    "button-press-topdown",
    "window-open",
    "sweep-into",
    "button-press-wall",
    "push-wall",
];

/// The tasks of the paper's code's Random sequence, before the per-seed shuffle.
pub const RANDOM_POOL: [&str; 8] = [
    "door-unlock",
    "faucet-open",
    "handle-press-side",
    "handle-pull-side",
    "plate-slide-back-side",
    "plate-slide-side",
    "shelf-place",
    "window-close",
];

/// The 8 task groups of the two-task study: the Meta-World tasks whose names
/// start with the group's word (the paper's appendix selects 24 of these 25).
pub const GROUPS: [(&str, &[&str]); 8] = [
    ("button", &["button-press", "button-press-topdown", "button-press-topdown-wall", "button-press-wall"]),
    ("door", &["door-close", "door-lock", "door-open", "door-unlock"]),
    ("faucet", &["faucet-close", "faucet-open"]),
    ("handle", &["handle-press", "handle-press-side", "handle-pull", "handle-pull-side"]),
    ("plate", &["plate-slide", "plate-slide-back", "plate-slide-back-side", "plate-slide-side"]),
    ("push", &["push", "push-back", "push-wall"]),
    ("sweep", &["sweep", "sweep-into"]),
    ("window", &["window-close", "window-open"]),
];

/// Continual World's CW10.
pub const CW10: [&str; 10] = [
    "hammer",
    "push-wall",
    "faucet-close",
    "push-back",
    "stick-pull",
    "handle-press-side",
    "push",
    "shelf-place",
    "window-close",
    "peg-unplug-side",
];

/// Meta-World's MT50, in Meta-World's order.
pub const MT50: [&str; 50] = [
    "assembly",
    "basketball",
    "bin-picking",
    "box-close",
    "button-press-topdown",
    "button-press-topdown-wall",
    "button-press",
    "button-press-wall",
    "coffee-button",
    "coffee-pull",
    "coffee-push",
    "dial-turn",
    "disassemble",
    "door-close",
    "door-lock",
    "door-open",
    "door-unlock",
    "hand-insert",
    "drawer-close",
    "drawer-open",
    "faucet-open",
    "faucet-close",
    "hammer",
    "handle-press-side",
    "handle-press",
    "handle-pull-side",
    "handle-pull",
    "lever-pull",
    "pick-place-wall",
    "pick-out-of-hole",
    "pick-place",
    "plate-slide",
    "plate-slide-side",
    "plate-slide-back",
    "plate-slide-back-side",
    "peg-insert-side",
    "peg-unplug-side",
    "soccer",
    "stick-push",
    "stick-pull",
    "push",
    "push-wall",
    "push-back",
    "reach",
    "reach-wall",
    "shelf-place",
    "sweep-into",
    "sweep",
    "window-open",
    "window-close",
];

/// Names `resolve` accepts besides the group names.
pub const SET_NAMES: [&str; 6] = ["easy", "hard", "random", "cw10", "cw20", "mt50"];

/// The tasks of a named set, in order. `random` is the Random pool shuffled by
/// `seed` (ChaCha8, so the order is the same on every platform); `cw20` is CW10
/// twice; a group name (`button`, `door`, ...) gives that group's tasks.
pub fn resolve(name: &str, seed: u64) -> Result<Vec<&'static str>> {
    let tasks: Vec<&'static str> = match name {
        "easy" => EASY.to_vec(),
        "hard" => HARD.to_vec(),
        "random" => {
            let mut v = RANDOM_POOL.to_vec();
            v.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
            v
        }
        "cw10" => CW10.to_vec(),
        "cw20" => CW10.iter().chain(CW10.iter()).copied().collect(),
        "mt50" => MT50.to_vec(),
        other => match GROUPS.iter().find(|(g, _)| *g == other) {
            Some((_, tasks)) => tasks.to_vec(),
            None => {
                let mut known: Vec<&'static str> = SET_NAMES.to_vec();
                known.extend(GROUPS.iter().map(|(g, _)| *g));
                return Err(Error::UnknownSet { name: other.to_string(), known });
            }
        },
    };
    Ok(tasks)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_have_the_expected_sizes_and_no_duplicates() {
        let mut all: Vec<_> = MT50.to_vec();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), 50);
        for set in [&EASY[..], &HARD[..], &RANDOM_POOL[..], &CW10[..]] {
            for t in set {
                assert!(MT50.contains(t), "{t} is not an MT50 task");
            }
        }
        let grouped: usize = GROUPS.iter().map(|(_, t)| t.len()).sum();
        assert_eq!(grouped, 25);
        assert_eq!(resolve("cw20", 0).expect("cw20").len(), 20);
    }

    #[test]
    fn random_is_a_seeded_permutation_of_the_pool() {
        let a = resolve("random", 1).expect("random");
        let b = resolve("random", 1).expect("random");
        let c = resolve("random", 2).expect("random");
        assert_eq!(a, b);
        assert_ne!(a, c);
        let mut sorted = a.clone();
        sorted.sort_unstable();
        let mut pool = RANDOM_POOL.to_vec();
        pool.sort_unstable();
        assert_eq!(sorted, pool);
    }

    #[test]
    fn unknown_set_lists_the_known_names() {
        let err = resolve("medium", 0).unwrap_err().to_string();
        assert!(err.contains("easy") && err.contains("hard") && err.contains("window"), "{err}");
    }
}

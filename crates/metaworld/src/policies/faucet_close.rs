use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct FaucetClose;

impl Policy for FaucetClose {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let f = obj1(obs);
        let faucet = [f[0] + 0.04, f[1], f[2] + 0.03];
        let to = if xy_dist(pos, faucet) > 0.04 {
            [faucet[0], faucet[1], faucet[2] + 0.1]
        } else if (pos[2] - faucet[2]).abs() > 0.04 {
            faucet
        } else {
            [faucet[0] - 0.1, faucet[1] + 0.05, faucet[2]]
        };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}

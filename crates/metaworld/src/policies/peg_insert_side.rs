use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct PegInsertSide;

impl Policy for PegInsertSide {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let peg = obj1(obs);
        // The hole: x as low as it goes (overshooting is harmless), y from the goal, z fixed.
        let hole = [-0.35, goal(obs)[1], 0.16];
        let yz_to_hole = ((peg[1] - hole[1]).powi(2) + (peg[2] - hole[2]).powi(2)).sqrt();
        let to = if xy_dist(pos, peg) > 0.04 {
            [peg[0], peg[1], peg[2] + 0.3]
        } else if (pos[2] - peg[2]).abs() > 0.025 {
            peg
        } else if yz_to_hole > 0.03 {
            [hole[0] + 0.4, hole[1], hole[2]]
        } else {
            hole
        };
        let grab = if xy_dist(pos, peg) > 0.04 || (pos[2] - peg[2]).abs() > 0.15 { -1.0 } else { 0.6 };
        action(move_towards(pos, to, 25.0), grab)
    }
}

use super::{action, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct BinPicking;

/// The cube with z raised 0.03 and y pulled towards the bin's middle, so the
/// closing fingers drag it off the bin's edge.
fn cube(obs: &Obs) -> [f64; 3] {
    let c = obj1(obs);
    let y = c[1] + 0.0;
    let y = if y < 0.725 { y } else { 0.725 };
    [c[0] + 0.0, if y > 0.675 { y } else { 0.675 }, c[2] + 0.03]
}

impl Policy for BinPicking {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let cube = cube(obs);
        let bin = [0.12, 0.7, 0.02];
        let to = if xy_dist(pos, cube) > 0.02 {
            [cube[0] + 0.0, cube[1] + 0.0, cube[2] + 0.15]
        } else if (pos[2] - cube[2]).abs() > 0.01 {
            cube
        } else if xy_dist(pos, bin) > 0.02 {
            if pos[2] < 0.15 {
                [pos[0] + 0.0, pos[1] + 0.0, pos[2] + 0.1]
            } else {
                [bin[0], bin[1], 0.18]
            }
        } else {
            bin
        };
        let grab = if xy_dist(pos, cube) > 0.02 || (pos[2] - cube[2]).abs() > 0.02 { -1.0 } else { 0.6 };
        action(move_towards(pos, to, 25.0), grab)
    }
}

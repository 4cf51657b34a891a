use super::{action, hand, move_towards, obj1, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct CoffeeButton;

impl Policy for CoffeeButton {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let b = obj1(obs);
        let button = [b[0] + 0.0, b[1] + 0.0, b[2] + -0.07];
        // Line up in x-z in front of the button, then push it along y.
        let xz = ((pos[0] - button[0]).powi(2) + (pos[2] - button[2]).powi(2)).sqrt();
        let to = if xz > 0.02 {
            [button[0], pos[1], button[2]]
        } else {
            [button[0] + 0.0, button[1] + 0.2, button[2] + 0.0]
        };
        action(move_towards(pos, to, 10.0), -1.0)
    }
}

use super::{action, hand, move_towards, obj1, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct ButtonPress;

/// numpy's `isclose(a, b, atol)` (rtol 1e-5, relative to `b`).
fn isclose(a: f64, b: f64, atol: f64) -> bool {
    (a - b).abs() <= atol + 1e-5 * b.abs()
}

impl Policy for ButtonPress {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let b = obj1(obs);
        let mut to = [b[0], b[1], b[2] - 0.07];
        // Line up with the button in x and z first, then push it in along y.
        if !(isclose(pos[0], to[0], 0.02) && isclose(pos[2], to[2], 0.02)) {
            to[1] = pos[1] - 0.1;
        } else {
            to[1] += 0.02;
        }
        action(move_towards(pos, to, 25.0), 0.0)
    }
}

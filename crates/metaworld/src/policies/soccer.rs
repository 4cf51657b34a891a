use super::{action, goal, hand, move_towards, obj1, xy_dist, Policy};
use crate::env::{Obs, ACT_DIM};

#[derive(Debug)]
pub struct Soccer;

impl Policy for Soccer {
    fn act(&self, obs: &Obs) -> [f64; ACT_DIM] {
        let pos = hand(obs);
        let b = obj1(obs);
        let ball = [b[0] + 0.0, b[1] + 0.0, b[2] + 0.03];
        let goal = goal(obs);
        let desired_z = if xy_dist(pos, ball) < 0.02 { 0.1 } else { 0.03 };
        let offset = 0.03;
        // Behind the ball as seen from the goal: left, right or straight on.
        let mut push = if ball[0] - goal[0] < -0.05 {
            [ball[0] + -offset, ball[1] + 0.0, ball[2] + 0.0]
        } else if ball[0] - goal[0] > 0.05 {
            [ball[0] + offset, ball[1] + 0.0, ball[2] + 0.0]
        } else {
            [ball[0] + 0.0, ball[1] + -offset, ball[2] + 0.0]
        };
        push[2] = desired_z;
        let d = [pos[0] - push[0], pos[1] - push[1], pos[2] - push[2]];
        let to = if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() > 0.01 { push } else { ball };
        action(move_towards(pos, to, 25.0), 1.0)
    }
}

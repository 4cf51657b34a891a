//! The driver contract's lockstep rules (DESIGN.md, "The driver contract"),
//! one copy for every driver node: the simulator (`nodes/sim_node`) and the
//! real-arm adapter (`nodes/arm_node`). Which node is the engaged driver,
//! which (episode, step) an action must answer, what a repeat of the action
//! just answered gets, and why any other action is dropped.
//!
//! What a driver does with an accepted action (step MuJoCo, command an arm)
//! is its own; the verdict and the bookkeeping around it are here.

use crl_msgs::crl_msgs::msg::{Action, Observation};
use crl_msgs::crl_msgs::srv::{Engage_Request, Engage_Response};

/// What to do with one `sim/action`.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// It answers the current step of a running episode: act on it.
    Step,
    /// It is the action for the step just taken, again (its sender lost the
    /// observation on the way): publish this observation again, act on nothing.
    Repeat(Observation),
    /// It comes from a node that is not the engaged driver (or none is engaged).
    NotEngaged,
    /// It answers another (episode, step) than the current one.
    Stale,
    /// The episode has ended (truncated, switched, deactivated): reset first.
    AfterEnd,
    /// Wrong length, or a NaN/inf value.
    Invalid,
}

/// The actions a driver did not carry out, by reason (a repeat is answered
/// again, not carried out). Both drivers report these counters.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Unstepped {
    /// For another (episode, step) than the current one.
    pub stale: u64,
    /// The action just answered, again: its observation went out again.
    pub repeats: u64,
    /// From a node that is not the engaged driver.
    pub not_engaged: u64,
    /// After the episode ended (before the next reset).
    pub after_end: u64,
    /// Of the wrong length or with NaN/inf.
    pub invalid: u64,
}

/// What a driver does with an action, its counters updated ([`Lockstep::admit`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Admit {
    /// Carry it out.
    Step,
    /// Publish this observation again.
    Repeat(Observation),
    /// Nothing (counted).
    Drop,
}

/// One driver's lockstep state: the episode and step it is at, whether the
/// episode runs, the engaged driver and the last observation it answered with.
#[derive(Clone, Debug, Default)]
pub struct Lockstep {
    /// Episode counter (1 after the first reset).
    pub episode: u32,
    /// Step within the episode (0 right after a reset).
    pub step: u32,
    /// The episode is running (reset done, not ended).
    pub live: bool,
    driver: String,
    last: Option<Observation>,
}

impl Lockstep {
    /// The engaged driver's name (empty: none).
    pub fn driver(&self) -> &str {
        &self.driver
    }

    /// The verdict on `a` for a driver whose actions have `act_dim` values.
    pub fn judge(&self, a: &Action, act_dim: usize) -> Verdict {
        if self.driver.is_empty() || a.source != self.driver {
            return Verdict::NotEngaged;
        }
        if a.episode != self.episode || a.step != self.step {
            let repeat = a.episode == self.episode && a.step.checked_add(1) == Some(self.step);
            return match self.last.as_ref().filter(|l| repeat && l.episode == a.episode && l.step == self.step) {
                Some(o) => Verdict::Repeat(o.clone()),
                None => Verdict::Stale,
            };
        }
        if !self.live {
            return Verdict::AfterEnd;
        }
        if a.action.len() != act_dim || a.action.iter().any(|v| !v.is_finite()) {
            return Verdict::Invalid;
        }
        Verdict::Step
    }

    /// [`judge`](Self::judge), with what is not carried out counted in `c`.
    pub fn admit(&self, a: &Action, act_dim: usize, c: &mut Unstepped) -> Admit {
        match self.judge(a, act_dim) {
            Verdict::Step => return Admit::Step,
            Verdict::Repeat(o) => {
                c.repeats += 1;
                return Admit::Repeat(o);
            }
            Verdict::NotEngaged => c.not_engaged += 1,
            Verdict::Stale => c.stale += 1,
            Verdict::AfterEnd => c.after_end += 1,
            Verdict::Invalid => {
                c.invalid += 1;
                tracing::warn!(len = a.action.len(), "invalid action dropped");
            }
        }
        Admit::Drop
    }

    /// A new episode starts (after a reset): step 0, running.
    pub fn begin_episode(&mut self) {
        self.episode += 1;
        self.step = 0;
        self.live = true;
    }

    /// The accepted action was carried out: the next step; the episode ends
    /// when it was truncated.
    pub fn stepped(&mut self, truncated: bool) {
        self.step += 1;
        if truncated {
            self.live = false;
        }
    }

    /// `o` went out as the answer to the current step (a repeat gets it again).
    pub fn answered(&mut self, o: &Observation) {
        self.last = Some(o.clone());
    }

    /// The episode ends without a step (a task switch, a deactivation).
    pub fn end_episode(&mut self) {
        self.live = false;
    }

    /// `sim/engage`: engages `req.driver` (refused when empty), or releases
    /// it (an empty name releases whoever is engaged).
    pub fn engage(&mut self, req: Engage_Request) -> Engage_Response {
        if req.engage {
            if req.driver.is_empty() {
                return Engage_Response {
                    ok: false,
                    message: "engage: driver name is empty".into(),
                    driver: self.driver.clone(),
                };
            }
            if req.driver != self.driver {
                tracing::info!(from = %self.driver, to = %req.driver, "driver engaged");
            }
            self.driver = req.driver;
        } else if req.driver.is_empty() || req.driver == self.driver {
            self.driver.clear();
        }
        Engage_Response { ok: true, message: String::new(), driver: self.driver.clone() }
    }

    /// Releases the engaged driver (a lifecycle cleanup).
    pub fn release(&mut self) {
        self.driver.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn action(source: &str, episode: u32, step: u32, v: &[f64]) -> Action {
        Action { episode, step, action: v.to_vec(), source: source.into(), ..Default::default() }
    }

    #[test]
    fn verdicts_follow_the_contract() {
        let mut l = Lockstep::default();
        let a = |e, s| action("p", e, s, &[0.0; 4]);
        assert_eq!(l.judge(&a(0, 0), 4), Verdict::NotEngaged);
        assert!(!l.engage(Engage_Request { engage: true, driver: String::new() }).ok);
        assert!(l.engage(Engage_Request { engage: true, driver: "p".into() }).ok);
        assert_eq!(l.judge(&action("q", 0, 0, &[0.0; 4]), 4), Verdict::NotEngaged);
        assert_eq!(l.judge(&a(0, 0), 4), Verdict::AfterEnd, "no reset yet");
        l.begin_episode();
        assert_eq!(l.judge(&a(1, 0), 4), Verdict::Step);
        assert_eq!(l.judge(&action("p", 1, 0, &[0.0; 3]), 4), Verdict::Invalid);
        assert_eq!(l.judge(&action("p", 1, 0, &[0.0, f64::NAN, 0.0, 0.0]), 4), Verdict::Invalid);
        l.stepped(false);
        let o = Observation { episode: 1, step: 1, ..Default::default() };
        l.answered(&o);
        assert_eq!(l.judge(&a(1, 0), 4), Verdict::Repeat(o), "the action just answered, again");
        assert_eq!(l.judge(&a(0, 0), 4), Verdict::Stale);
        assert_eq!(l.judge(&a(1, 5), 4), Verdict::Stale);
        l.stepped(true);
        assert_eq!(l.judge(&a(1, 2), 4), Verdict::AfterEnd, "truncated");
        l.begin_episode();
        assert_eq!((l.episode, l.step, l.live), (2, 0, true));
        l.end_episode();
        assert_eq!(l.judge(&a(2, 0), 4), Verdict::AfterEnd);
        assert!(l.engage(Engage_Request { engage: false, driver: "q".into() }).ok);
        assert_eq!(l.driver(), "p", "releasing another name leaves the engaged driver");
        assert!(l.engage(Engage_Request { engage: false, driver: String::new() }).ok);
        assert_eq!(l.driver(), "");
        let mut c = Unstepped::default();
        assert_eq!(l.admit(&a(2, 0), 4, &mut c), Admit::Drop);
        assert_eq!(c, Unstepped { not_engaged: 1, ..Default::default() });
    }
}

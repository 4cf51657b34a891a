//! What the action server and client share: the bounds of the goal, result
//! and feedback types, the serde wrapper that makes them ros2-client
//! messages, the action type name built from the generated parts, goal ids
//! and end statuses, and the malformed-sample counter.

use crate::error::{Error, Result};
use crate::names;
use crl_msgs::RosMessage;
use ros2_client::{ActionTypeName, ReadError};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

pub use ros2_client::action::{GoalEndStatus, GoalId};

/// The bounds of the goal, result and feedback types: the generated `crl_msgs`
/// types satisfy them.
pub trait ActionMessage: RosMessage + Clone + Send + 'static {}
impl<T: RosMessage + Clone + Send + 'static> ActionMessage for T {}

/// Serde-transparent wrapper so generated `crl_msgs` types satisfy
/// ros2-client's `Message` bound.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub(crate) struct Wire<T>(pub(crate) T);
impl<T: RosMessage> ros2_client::Message for Wire<T> {}

pub(crate) type RosServer<G, R, F> = ros2_client::action::ActionServer<Wire<G>, Wire<R>, Wire<F>>;
pub(crate) type RosClient<G, R, F> = ros2_client::action::ActionClient<Wire<G>, Wire<R>, Wire<F>>;

/// The ROS 2 action type of `G`/`R`/`F`: `pkg/action/T_Goal`, `pkg/action/T_Result`
/// and `pkg/action/T_Feedback` give `pkg/action/T`.
pub fn action_type<G: RosMessage, R: RosMessage, F: RosMessage>() -> Result<ActionTypeName> {
    let bad = || Error::TypeName(format!("{} / {} / {}", G::TYPE_NAME, R::TYPE_NAME, F::TYPE_NAME));
    let (pkg, kind, goal) = names::split_type_name(G::TYPE_NAME)?;
    let base = goal.strip_suffix("_Goal").filter(|b| kind == "action" && !b.is_empty()).ok_or_else(bad)?;
    if R::TYPE_NAME != format!("{pkg}/action/{base}_Result") || F::TYPE_NAME != format!("{pkg}/action/{base}_Feedback")
    {
        return Err(bad());
    }
    Ok(ActionTypeName::new(pkg, base))
}

/// A poisoned lock only means another thread panicked while holding it; the
/// state stays usable (every update is a single assignment or push).
pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Counts malformed samples of one action and logs each.
#[derive(Debug, Default)]
pub(crate) struct Malformed(AtomicU64);

impl Malformed {
    /// Returns the error if it is not a decoding failure; counts and logs it if it is.
    pub(crate) fn filter(&self, what: &str, e: ReadError) -> Option<Error> {
        match e {
            ReadError::Deserialization { reason } => {
                let count = self.0.fetch_add(1, Ordering::Relaxed) + 1;
                tracing::warn!(what, count, %reason, "malformed action sample dropped");
                None
            }
            other => Some(Error::Read { topic: what.to_string(), reason: other.to_string() }),
        }
    }

    pub(crate) fn get(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;
    use crl_msgs::crl_msgs::{action, msg, srv};

    type Goal = action::TrainTask_Goal;
    type Res = action::TrainTask_Result;
    type Fb = action::TrainTask_Feedback;

    #[test]
    fn action_type_from_the_generated_parts() {
        let t = action_type::<Goal, Res, Fb>().unwrap();
        assert_eq!((t.package_name(), t.type_name()), ("crl_msgs", "TrainTask"));
        assert!(action_type::<Goal, Fb, Res>().is_err());
        assert!(action_type::<msg::Observation, Res, Fb>().is_err());
        assert!(action_type::<srv::SwitchTask_Request, Res, Fb>().is_err());
    }
}

//! The action client: sends goals, takes their feedback (keeping that of the
//! client's other goals apart), waits for results and asks for cancels.

use super::common::{action_type, lock, ActionMessage, GoalEndStatus, GoalId, Malformed, RosClient, Wire};
use crate::error::{Error, Result};
use crate::node::Node;
use crate::qos;
use crate::timer::with_timeout;
use ros2_client::action::{FeedbackMessage, SendGoalRequest, SendGoalResponse};
use ros2_client::action_msgs::GoalStatusEnum;
use ros2_client::builtin_interfaces::Time;
use std::collections::VecDeque;
use std::sync::Mutex;
use std::time::Duration;

/// Goals whose feedback a client keeps apart (the most recent ones it sent).
pub const KEPT_CLIENT_GOALS: usize = 64;

/// Feedback messages a client keeps per goal until [`ActionClient::feedback`]
/// takes them; the oldest go first.
pub const KEPT_FEEDBACK: usize = 256;

/// The server rejected a goal (nothing was executed and there is no result).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("action {action}: goal {goal_id:?} rejected by the server")]
pub struct GoalRejected {
    /// The resolved action name.
    pub action: String,
    /// The id the goal was sent with.
    pub goal_id: GoalId,
}

/// A goal the server accepted, for [`ActionClient::feedback`],
/// [`ActionClient::result`] and [`ActionClient::cancel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClientGoal {
    id: GoalId,
    stamp: Time,
}

impl ClientGoal {
    /// The goal id.
    pub fn id(&self) -> GoalId {
        self.id
    }

    /// When the server accepted it (server clock).
    pub fn accepted_at(&self) -> Time {
        self.stamp
    }
}

/// How a goal ended, and its result.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalResult<R> {
    /// SUCCEEDED, ABORTED or CANCELED.
    pub status: GoalEndStatus,
    /// The result the server sent (for ABORTED and CANCELED, whatever it had).
    pub result: R,
}

/// A typed action client. Created by [`Node::action_client`].
pub struct ActionClient<G: ActionMessage, R: ActionMessage, F: ActionMessage> {
    inner: RosClient<G, R, F>,
    action: String,
    goal_call: futures::lock::Mutex<()>,
    result_call: futures::lock::Mutex<()>,
    cancel_call: futures::lock::Mutex<()>,
    feedback_take: futures::lock::Mutex<()>,
    /// Feedback per goal this client sent, most recent goal last.
    feedback: Mutex<VecDeque<(GoalId, VecDeque<F>)>>,
    malformed: Malformed,
}

impl<G: ActionMessage, R: ActionMessage, F: ActionMessage> std::fmt::Debug for ActionClient<G, R, F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ActionClient").field("action", &self.action).field("malformed", &self.malformed.get()).finish()
    }
}

impl<G: ActionMessage, R: ActionMessage, F: ActionMessage> ActionClient<G, R, F> {
    /// Creates the client's DDS entities on `node`.
    /// Resolves `name` for `node` (namespace, remaps) and creates the DDS
    /// entities with the node's service mapping.
    pub(crate) fn new(node: &mut Node, name: &str) -> Result<Self> {
        let (resolved, name) = node.ros_name(name)?;
        let mapping = node.service_mapping();
        let ty = action_type::<G, R, F>()?;
        let inner: RosClient<G, R, F> = node
            .ros2()
            .create_action_client(mapping, &name, &ty, qos::action_client())
            .map_err(|e| Error::Create { what: format!("action client {resolved}"), reason: e.to_string() })?;
        Ok(Self {
            inner,
            action: resolved,
            goal_call: futures::lock::Mutex::new(()),
            result_call: futures::lock::Mutex::new(()),
            cancel_call: futures::lock::Mutex::new(()),
            feedback_take: futures::lock::Mutex::new(()),
            feedback: Mutex::new(VecDeque::new()),
            malformed: Malformed::default(),
        })
    }

    fn part(&self, part: &str) -> String {
        format!("{}/_action/{part}", self.action)
    }

    fn timeout(&self, part: &str, timeout: Duration) -> Error {
        Error::Timeout { service: self.part(part), timeout_ms: timeout.as_millis() }
    }

    /// The resolved action name (`/crl/learner/train_task`).
    pub fn action(&self) -> &str {
        &self.action
    }

    /// Feedback samples dropped because they did not decode.
    pub fn malformed(&self) -> u64 {
        self.malformed.get()
    }

    /// Waits up to `timeout` until a server has matched all three services
    /// (request and reply topics) and the feedback and status topics.
    pub async fn wait_for_server(&self, node: &mut Node, timeout: Duration) -> Result<()> {
        let node: &ros2_client::Node = node.ros2();
        let all = async {
            futures::join!(
                self.inner.goal_client().wait_for_service(node),
                self.inner.result_client().wait_for_service(node),
                self.inner.cancel_client().wait_for_service(node),
                self.inner.feedback_subscription().wait_for_publisher(node),
                self.inner.status_subscription().wait_for_publisher(node),
            )
        };
        with_timeout(timeout, all).await.map(|_| ()).ok_or_else(|| self.timeout("send_goal", timeout))
    }

    /// Blocking [`wait_for_server`](Self::wait_for_server) for up to `total`,
    /// in 2 s rounds (as [`crate::Client::wait_ready`]).
    pub fn wait_ready(&self, node: &mut Node, total: Duration) -> Result<()> {
        let t0 = std::time::Instant::now();
        loop {
            let round = total.saturating_sub(t0.elapsed()).min(Duration::from_secs(2));
            if futures::executor::block_on(self.wait_for_server(node, round)).is_ok() {
                return Ok(());
            }
            if t0.elapsed() >= total {
                return Err(self.timeout("send_goal", total));
            }
        }
    }

    fn track(&self, id: GoalId) {
        let mut fb = lock(&self.feedback);
        if fb.len() >= KEPT_CLIENT_GOALS {
            fb.pop_front();
        }
        fb.push_back((id, VecDeque::new()));
    }

    fn untrack(&self, id: GoalId) {
        lock(&self.feedback).retain(|(g, _)| *g != id);
    }

    /// Takes kept feedback of `id`.
    fn pop_feedback(&self, id: GoalId) -> Option<F> {
        lock(&self.feedback).iter_mut().find(|(g, _)| *g == id).and_then(|(_, q)| q.pop_front())
    }

    /// Keeps feedback of a goal this client sent; drops that of others.
    fn keep_feedback(&self, id: GoalId, f: F) {
        if let Some((_, q)) = lock(&self.feedback).iter_mut().find(|(g, _)| *g == id) {
            if q.len() >= KEPT_FEEDBACK {
                q.pop_front();
            }
            q.push_back(f);
        }
    }

    /// Sends `goal` and waits up to `timeout` for the server's decision.
    /// `Ok(Err(GoalRejected))` when the server rejects it. On a timeout the
    /// client also asks the server to cancel the goal, in case it is accepted
    /// late.
    pub async fn send_goal(&self, goal: G, timeout: Duration) -> Result<std::result::Result<ClientGoal, GoalRejected>> {
        let id = GoalId::new_random();
        // Tracked before sending, so feedback that overtakes the reply is kept.
        self.track(id);
        let call = async {
            let _one = self.goal_call.lock().await;
            let client = self.inner.goal_client();
            let req = client
                .async_send_request(SendGoalRequest { goal_id: id, goal: Wire(goal) })
                .await
                .map_err(|e| Error::Write { topic: self.part("send_goal"), reason: e.to_string() })?;
            client
                .async_receive_response(req)
                .await
                .map_err(|e| Error::Read { topic: self.part("send_goal"), reason: e.to_string() })
        };
        match with_timeout(timeout, call).await {
            Some(Ok(SendGoalResponse { accepted: true, stamp })) => Ok(Ok(ClientGoal { id, stamp })),
            Some(Ok(SendGoalResponse { accepted: false, .. })) => {
                self.untrack(id);
                Ok(Err(GoalRejected { action: self.action.clone(), goal_id: id }))
            }
            Some(Err(e)) => {
                self.untrack(id);
                Err(e)
            }
            None => {
                self.untrack(id);
                let _ = self.inner.cancel_goal(id);
                Err(self.timeout("send_goal", timeout))
            }
        }
    }

    /// The next feedback of `goal`, or `None` if none came within `timeout`.
    /// Feedback of the client's other goals that arrives meanwhile is kept for them.
    pub async fn feedback(&self, goal: &ClientGoal, timeout: Duration) -> Result<Option<F>> {
        let next = async {
            loop {
                if let Some(f) = self.pop_feedback(goal.id) {
                    return Ok(f);
                }
                let _one = self.feedback_take.lock().await;
                if let Some(f) = self.pop_feedback(goal.id) {
                    return Ok(f);
                }
                match self.inner.feedback_subscription().async_take().await {
                    Ok((FeedbackMessage { goal_id, feedback: Wire(f) }, _)) => {
                        if goal_id == goal.id {
                            return Ok(f);
                        }
                        self.keep_feedback(goal_id, f);
                    }
                    Err(e) => {
                        if let Some(e) = self.malformed.filter(&self.part("feedback"), e) {
                            return Err(e);
                        }
                    }
                }
            }
        };
        with_timeout(timeout, next).await.transpose()
    }

    /// Waits up to `timeout` for `goal` to end and returns its status and result.
    /// Can be called again after a timeout, or after the goal ended (the server
    /// keeps the last [`KEPT_ENDED_GOALS`] results).
    pub async fn result(&self, goal: &ClientGoal, timeout: Duration) -> Result<GoalResult<R>> {
        let call = async {
            let _one = self.result_call.lock().await;
            self.inner.async_request_result(goal.id).await
        };
        let read_err = |reason: String| Error::Read { topic: self.part("get_result"), reason };
        let (status, Wire(result)) = match with_timeout(timeout, call).await {
            None => return Err(self.timeout("get_result", timeout)),
            Some(Err(e)) => return Err(read_err(e.to_string())),
            Some(Ok(r)) => r,
        };
        let status = match status {
            GoalStatusEnum::Succeeded => GoalEndStatus::Succeeded,
            GoalStatusEnum::Aborted => GoalEndStatus::Aborted,
            GoalStatusEnum::Canceled => GoalEndStatus::Canceled,
            GoalStatusEnum::Unknown => {
                return Err(read_err(format!(
                    "the server does not know goal {:?} (not accepted, or its result expired)",
                    goal.id
                )))
            }
            other => return Err(read_err(format!("result of goal {:?} with non-final status {other:?}", goal.id))),
        };
        Ok(GoalResult { status, result })
    }

    /// Asks the server to cancel `goal`; `true` if it is now canceling it
    /// (the goal then ends, normally as CANCELED: see [`result`](Self::result)),
    /// `false` if the server refused (unknown goal, already ended, rejected).
    pub async fn cancel(&self, goal: &ClientGoal, timeout: Duration) -> Result<bool> {
        let call = async {
            let _one = self.cancel_call.lock().await;
            self.inner.async_cancel_goal(goal.id, Time::ZERO).await
        };
        match with_timeout(timeout, call).await {
            None => Err(self.timeout("cancel_goal", timeout)),
            Some(Err(e)) => Err(Error::Read { topic: self.part("cancel_goal"), reason: e.to_string() }),
            Some(Ok(resp)) => Ok(resp.goals_canceling.iter().any(|g| g.goal_id == goal.id)),
        }
    }

    /// Asks the server to cancel every goal it runs, whoever sent it (the
    /// ROS 2 cancel request with a zero goal id and a zero stamp); returns
    /// how many it is now canceling. A restarted client uses it to stop what
    /// its previous incarnation left running.
    pub async fn cancel_all(&self, timeout: Duration) -> Result<usize> {
        let call = async {
            let _one = self.cancel_call.lock().await;
            self.inner.async_cancel_goal(GoalId::ZERO, Time::ZERO).await
        };
        match with_timeout(timeout, call).await {
            None => Err(self.timeout("cancel_goal", timeout)),
            Some(Err(e)) => Err(Error::Read { topic: self.part("cancel_goal"), reason: e.to_string() }),
            Some(Ok(resp)) => Ok(resp.goals_canceling.len()),
        }
    }
}

//! The action server: a goal state machine over ros2-client's low-level
//! `ActionServer`, served by a thread that polls the goal, result and cancel
//! services (see the [module docs](super) for the protocol).

use super::common::{action_type, lock, ActionMessage, GoalEndStatus, GoalId, Malformed, RosServer, Wire};
use crate::error::{Error, Result};
use crate::node::Node;
use crate::qos;
use futures::channel::mpsc;
use futures::StreamExt;
use ros2_client::action::{GetResultRequest, GetResultResponse, SendGoalRequest, SendGoalResponse};
use ros2_client::action_msgs::{
    CancelGoalRequest, CancelGoalResponse, CancelGoalResponseEnum, GoalInfo, GoalStatus, GoalStatusArray,
    GoalStatusEnum,
};
use ros2_client::builtin_interfaces::Time;
use ros2_client::{ReadError, RmwRequestId};
use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How often the server's service thread looks for goal, result and cancel requests.
pub const SERVER_POLL: Duration = Duration::from_millis(5);

/// Ended (and rejected) goals whose status and result the server keeps for
/// late `get_result` requests; older ones are forgotten (then answered UNKNOWN).
pub const KEPT_ENDED_GOALS: usize = 64;

/// `get_result` requests the server keeps per goal until it ends.
const KEPT_RESULT_REQUESTS: usize = 64;

/// Requests of one service handled per poll, so one busy service cannot starve the others.
const BATCH: usize = 32;

/// `action_msgs/CancelGoal_Request` as ros2-client deserialises it, but with
/// a readable field (ros2-client keeps `goal_info` crate-private).
#[derive(serde::Deserialize)]
struct CancelRequestFields {
    goal_info: GoalInfo,
}

/// The goal id and time of a cancel request, read back through serde (the
/// same serde impls both ways, so nothing is lost).
fn cancel_request_info(req: &CancelGoalRequest) -> Option<GoalInfo> {
    let value = serde_yaml_ng::to_value(req).ok()?;
    serde_yaml_ng::from_value::<CancelRequestFields>(value).ok().map(|f| f.goal_info)
}

/// Where a goal is in its life on the server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Received, not yet accepted or rejected.
    New,
    /// Rejected: never executed, not published.
    Rejected,
    Executing,
    Canceling,
    Ended(GoalEndStatus),
}

impl Phase {
    fn status(self) -> Option<GoalStatusEnum> {
        match self {
            Phase::New | Phase::Rejected => None,
            Phase::Executing => Some(GoalStatusEnum::Executing),
            Phase::Canceling => Some(GoalStatusEnum::Canceling),
            Phase::Ended(end) => Some(end_status(end)),
        }
    }

    fn active(self) -> bool {
        matches!(self, Phase::Executing | Phase::Canceling)
    }
}

fn end_status(end: GoalEndStatus) -> GoalStatusEnum {
    match end {
        GoalEndStatus::Succeeded => GoalStatusEnum::Succeeded,
        GoalEndStatus::Aborted => GoalStatusEnum::Aborted,
        GoalEndStatus::Canceled => GoalStatusEnum::Canceled,
    }
}

#[derive(Debug)]
struct GoalEntry<R> {
    phase: Phase,
    /// When it was accepted (zero before).
    stamp: Time,
    /// `send_goal` requests waiting for the decision (a retrying client sends several).
    goal_requests: Vec<RmwRequestId>,
    /// `get_result` requests waiting for the end.
    result_requests: VecDeque<RmwRequestId>,
    /// The result once ended.
    result: Option<R>,
}

#[derive(Debug)]
struct State<R> {
    goals: BTreeMap<GoalId, GoalEntry<R>>,
    /// Ended and rejected goals, oldest first, for forgetting them.
    ended: VecDeque<GoalId>,
}

impl<R> State<R> {
    fn remember_ended(&mut self, id: GoalId) {
        self.ended.push_back(id);
        while self.ended.len() > KEPT_ENDED_GOALS {
            if let Some(old) = self.ended.pop_front() {
                self.goals.remove(&old);
            }
        }
    }

    fn status_array(&self) -> GoalStatusArray {
        GoalStatusArray {
            status_list: self
                .goals
                .iter()
                .filter_map(|(id, e)| {
                    e.phase
                        .status()
                        .map(|status| GoalStatus { goal_info: GoalInfo { goal_id: *id, stamp: e.stamp }, status })
                })
                .collect(),
        }
    }

    /// Applies a cancel request; returns the reply.
    fn cancel(&mut self, info: &GoalInfo) -> CancelGoalResponse {
        let all = info.goal_id == GoalId::ZERO && info.stamp == Time::ZERO;
        let mut canceling = Vec::new();
        for (id, e) in self.goals.iter_mut() {
            let hit = all || *id == info.goal_id || (info.stamp != Time::ZERO && e.stamp <= info.stamp);
            if hit && e.phase.active() {
                e.phase = Phase::Canceling;
                canceling.push(GoalInfo { goal_id: *id, stamp: e.stamp });
            }
        }
        let return_code = if !canceling.is_empty() {
            CancelGoalResponseEnum::None
        } else if info.goal_id == GoalId::ZERO {
            CancelGoalResponseEnum::Rejected
        } else {
            match self.goals.get(&info.goal_id).map(|e| e.phase) {
                None | Some(Phase::New | Phase::Rejected) => CancelGoalResponseEnum::UnknownGoal,
                Some(Phase::Ended(_)) => CancelGoalResponseEnum::GoalTerminated,
                Some(_) => CancelGoalResponseEnum::Rejected,
            }
        };
        CancelGoalResponse { return_code, goals_canceling: canceling }
    }
}

/// What the server and its goal handles share with the service thread. Lock
/// order: `state`, then `ros`; `ros` alone only for receiving.
struct Shared<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> {
    ros: Mutex<RosServer<G, R, F>>,
    state: Mutex<State<R>>,
    action: String,
    malformed: Malformed,
    read_errors: AtomicU64,
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> Shared<G, R, F> {
    fn part(&self, part: &str) -> String {
        format!("{}/_action/{part}", self.action)
    }

    fn write_err(&self, part: &str) -> impl FnOnce(String) -> Error + '_ {
        let topic = self.part(part);
        move |reason| Error::Write { topic, reason }
    }

    /// Logs a read error of the service thread (the 1st, 2nd, 4th, 8th, ...).
    fn read_error(&self, part: &str, e: ReadError) {
        if let Some(e) = self.malformed.filter(&self.part(part), e) {
            let n = self.read_errors.fetch_add(1, Ordering::Relaxed) + 1;
            if n.is_power_of_two() {
                tracing::warn!(action = %self.action, count = n, error = %e, "action server read error");
            }
        }
    }

    fn publish_statuses(&self, st: &State<R>) {
        if let Err(e) = lock(&self.ros).send_goal_statuses(st.status_array()) {
            tracing::warn!(action = %self.action, error = %e, "publishing goal statuses failed");
        }
    }

    fn send_result(&self, req: RmwRequestId, status: GoalStatusEnum, result: R) -> Result<()> {
        lock(&self.ros)
            .send_result(req, GetResultResponse { status, result: Wire(result) })
            .map_err(|e| self.write_err("get_result")(e.to_string()))
    }

    fn send_goal_response(&self, req: RmwRequestId, accepted: bool, stamp: Time) -> Result<()> {
        lock(&self.ros)
            .send_goal_response(req, SendGoalResponse { accepted, stamp })
            .map_err(|e| self.write_err("send_goal")(e.to_string()))
    }

    /// One round of the service thread; `false` once nobody takes new goals.
    fn poll(&self, new_goals: &mpsc::UnboundedSender<(GoalId, G)>) -> bool {
        for _ in 0..BATCH {
            let got = lock(&self.ros).receive_goal();
            match got {
                Ok(Some((req, SendGoalRequest { goal_id, goal: Wire(goal) }))) => {
                    if !self.on_goal_request(req, goal_id, goal, new_goals) {
                        return false;
                    }
                }
                Ok(None) => break,
                Err(e) => self.read_error("send_goal", e),
            }
        }
        for _ in 0..BATCH {
            let got = lock(&self.ros).receive_result_request();
            match got {
                Ok(Some((req, GetResultRequest { goal_id }))) => self.on_result_request(req, goal_id),
                Ok(None) => break,
                Err(e) => self.read_error("get_result", e),
            }
        }
        for _ in 0..BATCH {
            let got = lock(&self.ros).receive_cancel_request();
            match got {
                Ok(Some((req, cancel))) => self.on_cancel_request(req, &cancel),
                Ok(None) => break,
                Err(e) => self.read_error("cancel_goal", e),
            }
        }
        true
    }

    fn on_goal_request(
        &self,
        req: RmwRequestId,
        id: GoalId,
        goal: G,
        new_goals: &mpsc::UnboundedSender<(GoalId, G)>,
    ) -> bool {
        let mut st = lock(&self.state);
        let answer = match st.goals.get_mut(&id) {
            None => {
                let entry = GoalEntry {
                    phase: Phase::New,
                    stamp: Time::ZERO,
                    goal_requests: vec![req],
                    result_requests: VecDeque::new(),
                    result: None,
                };
                st.goals.insert(id, entry);
                if new_goals.unbounded_send((id, goal)).is_err() {
                    // The server is gone: nobody will decide.
                    if let Some(e) = st.goals.get_mut(&id) {
                        e.phase = Phase::Rejected;
                    }
                    st.remember_ended(id);
                    drop(st);
                    let _ = self.send_goal_response(req, false, Time::now());
                    return false;
                }
                tracing::debug!(action = %self.action, goal = ?id, "goal received");
                None
            }
            Some(e) => match e.phase {
                Phase::New => {
                    e.goal_requests.push(req);
                    None
                }
                Phase::Rejected => Some((false, Time::now())),
                _ => Some((true, e.stamp)),
            },
        };
        if let Some((accepted, stamp)) = answer {
            tracing::debug!(action = %self.action, goal = ?id, accepted, "repeated goal request answered");
            if let Err(e) = self.send_goal_response(req, accepted, stamp) {
                tracing::warn!(error = %e, "answering a repeated goal request failed");
            }
        }
        true
    }

    fn on_result_request(&self, req: RmwRequestId, id: GoalId) {
        let mut st = lock(&self.state);
        let answer = match st.goals.get_mut(&id) {
            Some(GoalEntry { phase: Phase::Ended(end), result, .. }) => {
                Some((end_status(*end), result.clone().unwrap_or_default()))
            }
            Some(e) if e.phase.active() || e.phase == Phase::New => {
                if e.result_requests.len() >= KEPT_RESULT_REQUESTS {
                    e.result_requests.pop_front();
                }
                e.result_requests.push_back(req);
                None
            }
            _ => Some((GoalStatusEnum::Unknown, R::default())),
        };
        drop(st);
        if let Some((status, result)) = answer {
            if let Err(e) = self.send_result(req, status, result) {
                tracing::warn!(error = %e, "answering a result request failed");
            }
        }
    }

    fn on_cancel_request(&self, req: RmwRequestId, cancel: &CancelGoalRequest) {
        let mut st = lock(&self.state);
        let resp = match cancel_request_info(cancel) {
            Some(info) => st.cancel(&info),
            None => {
                tracing::warn!(action = %self.action, "cancel request could not be read; rejected");
                CancelGoalResponse { return_code: CancelGoalResponseEnum::Rejected, goals_canceling: Vec::new() }
            }
        };
        if !resp.goals_canceling.is_empty() {
            tracing::info!(action = %self.action, goals = ?resp.goals_canceling.iter().map(|g| g.goal_id).collect::<Vec<_>>(), "cancel requested");
            self.publish_statuses(&st);
        }
        if let Err(e) = lock(&self.ros).send_cancel_response(req, resp) {
            tracing::warn!(action = %self.action, error = %e, "answering a cancel request failed");
        }
    }

    fn decide(&self, id: GoalId, accept: bool) -> Result<()> {
        let mut st = lock(&self.state);
        let Some(e) = st.goals.get_mut(&id).filter(|e| e.phase == Phase::New) else {
            return Err(self.write_err("send_goal")(format!("goal {id:?} is not waiting for a decision")));
        };
        let stamp = if accept { Time::now() } else { Time::ZERO };
        e.phase = if accept { Phase::Executing } else { Phase::Rejected };
        e.stamp = stamp;
        let goal_requests = std::mem::take(&mut e.goal_requests);
        let result_requests = if accept { VecDeque::new() } else { std::mem::take(&mut e.result_requests) };
        if !accept {
            st.remember_ended(id);
        }
        let mut out = Ok(());
        for req in goal_requests {
            if let Err(e) = self.send_goal_response(req, accept, if accept { stamp } else { Time::now() }) {
                out = Err(e);
            }
        }
        for req in result_requests {
            let _ = self.send_result(req, GoalStatusEnum::Unknown, R::default());
        }
        if accept {
            self.publish_statuses(&st);
        }
        tracing::info!(action = %self.action, goal = ?id, accepted = accept, "goal decided");
        out
    }

    fn publish_feedback(&self, id: GoalId, feedback: F) -> Result<()> {
        let st = lock(&self.state);
        if !st.goals.get(&id).is_some_and(|e| e.phase.active()) {
            return Err(self.write_err("feedback")(format!("goal {id:?} is not active")));
        }
        drop(st);
        lock(&self.ros).send_feedback(id, Wire(feedback)).map_err(|e| self.write_err("feedback")(e.to_string()))
    }

    fn cancel_requested(&self, id: GoalId) -> bool {
        lock(&self.state).goals.get(&id).is_some_and(|e| e.phase == Phase::Canceling)
    }

    fn finish(&self, id: GoalId, end: GoalEndStatus, result: R) -> Result<()> {
        let mut st = lock(&self.state);
        let Some(e) = st.goals.get_mut(&id).filter(|e| e.phase.active()) else {
            return Err(self.write_err("get_result")(format!("goal {id:?} is not active")));
        };
        e.phase = Phase::Ended(end);
        e.result = Some(result.clone());
        let waiting = std::mem::take(&mut e.result_requests);
        st.remember_ended(id);
        let mut out = Ok(());
        for req in waiting {
            if let Err(e) = self.send_result(req, end_status(end), result.clone()) {
                out = Err(e);
            }
        }
        self.publish_statuses(&st);
        tracing::info!(action = %self.action, goal = ?id, ?end, "goal ended");
        out
    }
}

/// A typed action server. Created by [`Node::action_server`]; see the
/// [module docs](self) for the protocol it implements.
pub struct ActionServer<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> {
    shared: Arc<Shared<G, R, F>>,
    new_goals: futures::lock::Mutex<mpsc::UnboundedReceiver<(GoalId, G)>>,
    stop: Option<std::sync::mpsc::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> std::fmt::Debug for ActionServer<G, R, F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ActionServer")
            .field("action", &self.shared.action)
            .field("malformed", &self.shared.malformed.get())
            .finish()
    }
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> ActionServer<G, R, F> {
    /// Creates the server's DDS entities on `node` and starts its service thread.
    /// Resolves `name` for `node` (namespace, remaps) and creates the DDS
    /// entities with the node's service mapping.
    pub(crate) fn new(node: &mut Node, name: &str) -> Result<Self> {
        let (resolved, name) = node.ros_name(name)?;
        let mapping = node.service_mapping();
        let ty = action_type::<G, R, F>()?;
        let ros: RosServer<G, R, F> = node
            .ros2()
            .create_action_server(mapping, &name, &ty, qos::action_server())
            .map_err(|e| Error::Create { what: format!("action server {resolved}"), reason: e.to_string() })?;
        let shared = Arc::new(Shared {
            ros: Mutex::new(ros),
            state: Mutex::new(State { goals: BTreeMap::new(), ended: VecDeque::new() }),
            action: resolved.clone(),
            malformed: Malformed::default(),
            read_errors: AtomicU64::new(0),
        });
        let (goal_tx, goal_rx) = mpsc::unbounded();
        let (stop_tx, stop_rx) = std::sync::mpsc::channel::<()>();
        let thread_shared = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name(format!("action {resolved}"))
            .spawn(move || {
                // Stops when the server drops the sender.
                while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = stop_rx.recv_timeout(SERVER_POLL) {
                    if !thread_shared.poll(&goal_tx) {
                        break;
                    }
                }
            })
            .map_err(|e| Error::Create { what: format!("action server thread {resolved}"), reason: e.to_string() })?;
        tracing::info!(action = %resolved, ty = %format!("{}/action/{}", ty.package_name(), ty.type_name()), ?mapping, "action server created");
        Ok(Self { shared, new_goals: futures::lock::Mutex::new(goal_rx), stop: Some(stop_tx), thread: Some(thread) })
    }

    /// The next goal request, to accept or reject. Waits as long as it takes
    /// (wrap it in [`with_timeout`](crate::timer::with_timeout) for a deadline).
    pub async fn next_goal(&self) -> Result<NewGoal<G, R, F>> {
        let mut rx = self.new_goals.lock().await;
        match rx.next().await {
            Some((id, goal)) => {
                Ok(NewGoal { goal, guard: NewGuard { shared: Arc::clone(&self.shared), id, armed: true } })
            }
            None => Err(Error::Read {
                topic: self.shared.part("send_goal"),
                reason: "the action server's service thread stopped".into(),
            }),
        }
    }

    /// The resolved action name (`/crl/learner/train_task`).
    pub fn action(&self) -> &str {
        &self.shared.action
    }

    /// Requests dropped because they did not decode.
    pub fn malformed(&self) -> u64 {
        self.shared.malformed.get()
    }
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> Drop for ActionServer<G, R, F> {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Rejects the goal unless disarmed.
struct NewGuard<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> {
    shared: Arc<Shared<G, R, F>>,
    id: GoalId,
    armed: bool,
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> Drop for NewGuard<G, R, F> {
    fn drop(&mut self) {
        if self.armed {
            tracing::warn!(action = %self.shared.action, goal = ?self.id, "goal dropped undecided: rejected");
            let _ = self.shared.decide(self.id, false);
        }
    }
}

/// A goal request that the server has not decided on yet. Dropping it rejects it.
pub struct NewGoal<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> {
    goal: G,
    guard: NewGuard<G, R, F>,
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> std::fmt::Debug for NewGoal<G, R, F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NewGoal").field("action", &self.guard.shared.action).field("id", &self.guard.id).finish()
    }
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> NewGoal<G, R, F> {
    /// The goal id the client chose.
    pub fn id(&self) -> GoalId {
        self.guard.id
    }

    /// The goal.
    pub fn goal(&self) -> &G {
        &self.goal
    }

    /// Accepts the goal: the client is told, its status becomes EXECUTING.
    pub fn accept(self) -> Result<ActiveGoal<G, R, F>> {
        let NewGoal { goal, mut guard } = self;
        guard.armed = false;
        let shared = Arc::clone(&guard.shared);
        let id = guard.id;
        let active = ActiveGoal { goal, guard: ActiveGuard { shared, id, armed: true } };
        active.guard.shared.decide(id, true)?;
        Ok(active)
    }

    /// Rejects the goal: the client is told; nothing is executed or published.
    pub fn reject(self) -> Result<()> {
        let NewGoal { guard: mut g, .. } = self;
        g.armed = false;
        g.shared.decide(g.id, false)
    }
}

/// Aborts the goal with a default result unless disarmed.
struct ActiveGuard<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> {
    shared: Arc<Shared<G, R, F>>,
    id: GoalId,
    armed: bool,
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> Drop for ActiveGuard<G, R, F> {
    fn drop(&mut self) {
        if self.armed {
            tracing::warn!(action = %self.shared.action, goal = ?self.id, "active goal dropped: aborted");
            let _ = self.shared.finish(self.id, GoalEndStatus::Aborted, R::default());
        }
    }
}

/// An accepted goal being executed. End it with [`succeed`](Self::succeed),
/// [`abort`](Self::abort) or [`canceled`](Self::canceled); dropping it aborts
/// it with a default result.
pub struct ActiveGoal<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> {
    goal: G,
    guard: ActiveGuard<G, R, F>,
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> std::fmt::Debug for ActiveGoal<G, R, F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ActiveGoal")
            .field("action", &self.guard.shared.action)
            .field("id", &self.guard.id)
            .field("cancel_requested", &self.cancel_requested())
            .finish()
    }
}

impl<G: ActionMessage, R: ActionMessage + Default, F: ActionMessage> ActiveGoal<G, R, F> {
    /// The goal id.
    pub fn id(&self) -> GoalId {
        self.guard.id
    }

    /// The goal.
    pub fn goal(&self) -> &G {
        &self.goal
    }

    /// Publishes feedback for this goal on `…/_action/feedback` (reliable; a
    /// full send window waits up to the [`qos::control`] limit).
    pub fn publish_feedback(&self, feedback: F) -> Result<()> {
        self.guard.shared.publish_feedback(self.guard.id, feedback)
    }

    /// Whether a client asked to cancel this goal (its status is then CANCELING).
    pub fn cancel_requested(&self) -> bool {
        self.guard.shared.cancel_requested(self.guard.id)
    }

    fn end(self, end: GoalEndStatus, result: R) -> Result<()> {
        let ActiveGoal { guard: mut g, .. } = self;
        g.armed = false;
        g.shared.finish(g.id, end, result)
    }

    /// Ends the goal as SUCCEEDED with `result` (answering every `get_result`
    /// request for it, those that came early included).
    pub fn succeed(self, result: R) -> Result<()> {
        self.end(GoalEndStatus::Succeeded, result)
    }

    /// Ends the goal as ABORTED with `result`.
    pub fn abort(self, result: R) -> Result<()> {
        self.end(GoalEndStatus::Aborted, result)
    }

    /// Ends the goal as CANCELED with `result` (normally after
    /// [`cancel_requested`](Self::cancel_requested)).
    pub fn canceled(self, result: R) -> Result<()> {
        self.end(GoalEndStatus::Canceled, result)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;
    use crl_msgs::crl_msgs::action;

    type Res = action::TrainTask_Result;

    #[test]
    fn cancel_requests_are_read_back() {
        let id = GoalId::new_random();
        let info = GoalInfo { goal_id: id, stamp: Time::new(12, 34) };
        // Build a ros2-client CancelGoalRequest the way it deserialises one.
        #[derive(serde::Serialize)]
        struct Fields<'a> {
            goal_info: &'a GoalInfo,
        }
        let v = serde_yaml_ng::to_value(Fields { goal_info: &info }).unwrap();
        let req: CancelGoalRequest = serde_yaml_ng::from_value(v).unwrap();
        let back = cancel_request_info(&req).unwrap();
        assert_eq!((back.goal_id, back.stamp), (id, info.stamp));
    }

    fn entry(phase: Phase, stamp: Time) -> GoalEntry<Res> {
        GoalEntry { phase, stamp, goal_requests: vec![], result_requests: VecDeque::new(), result: None }
    }

    #[test]
    fn cancel_policies() {
        let (a, b, c, d) = (GoalId::new_random(), GoalId::new_random(), GoalId::new_random(), GoalId::new_random());
        let fresh = || {
            let mut st = State::<Res> { goals: BTreeMap::new(), ended: VecDeque::new() };
            st.goals.insert(a, entry(Phase::Executing, Time::new(10, 0)));
            st.goals.insert(b, entry(Phase::Executing, Time::new(20, 0)));
            st.goals.insert(c, entry(Phase::Ended(GoalEndStatus::Succeeded), Time::new(5, 0)));
            st.goals.insert(d, entry(Phase::Rejected, Time::ZERO));
            st
        };
        let ids = |r: &CancelGoalResponse| r.goals_canceling.iter().map(|g| g.goal_id).collect::<Vec<_>>();
        let info = |goal_id, stamp| GoalInfo { goal_id, stamp };

        let mut st = fresh();
        let r = st.cancel(&info(b, Time::ZERO));
        assert_eq!((r.return_code, ids(&r)), (CancelGoalResponseEnum::None, vec![b]));
        assert_eq!(st.goals[&b].phase, Phase::Canceling);
        assert_eq!(st.goals[&a].phase, Phase::Executing);
        // Repeating it is harmless.
        assert_eq!(ids(&st.cancel(&info(b, Time::ZERO))), vec![b]);

        let mut st = fresh();
        let mut all = ids(&st.cancel(&info(GoalId::ZERO, Time::ZERO)));
        all.sort();
        let mut want = vec![a, b];
        want.sort();
        assert_eq!(all, want);

        let mut st = fresh();
        assert_eq!(ids(&st.cancel(&info(GoalId::ZERO, Time::new(10, 0)))), vec![a], "accepted at or before");

        let mut st = fresh();
        assert_eq!(st.cancel(&info(c, Time::ZERO)).return_code, CancelGoalResponseEnum::GoalTerminated);
        assert_eq!(st.cancel(&info(d, Time::ZERO)).return_code, CancelGoalResponseEnum::UnknownGoal);
        assert_eq!(st.cancel(&info(GoalId::new_random(), Time::ZERO)).return_code, CancelGoalResponseEnum::UnknownGoal);
        assert_eq!(st.cancel(&info(GoalId::ZERO, Time::new(1, 0))).return_code, CancelGoalResponseEnum::Rejected);
    }

    #[test]
    fn ended_goals_are_forgotten_oldest_first() {
        let mut st = State::<Res> { goals: BTreeMap::new(), ended: VecDeque::new() };
        let ids: Vec<GoalId> = (0..KEPT_ENDED_GOALS + 3).map(|_| GoalId::new_random()).collect();
        for id in &ids {
            st.goals.insert(*id, entry(Phase::Ended(GoalEndStatus::Aborted), Time::new(1, 0)));
            st.remember_ended(*id);
        }
        assert_eq!(st.goals.len(), KEPT_ENDED_GOALS);
        assert!(!st.goals.contains_key(&ids[2]) && st.goals.contains_key(&ids[3]));
        assert_eq!(st.status_array().status_list.len(), KEPT_ENDED_GOALS);
    }
}

//! Managed (lifecycle) nodes, REP-2006, as `ros2 lifecycle` and a lifecycle
//! manager (nav2's, launch_ros') drive them: the state machine, the services
//! `<node>/change_state`, `get_state`, `get_available_states`,
//! `get_available_transitions`, `get_transition_graph` (lifecycle_msgs types,
//! on the node's service mapping), and the `<node>/transition_event` topic.
//!
//! A node hands its callbacks in as a [`Managed`]; its loops gate their work
//! on [`StateHandle::is_active`]. What rclcpp does and this does too: a
//! transition goes through its transition state (`configuring`, ...) to the
//! goal state when the callback succeeds and back to the start state when it
//! fails, with one `transition_event` for each of the two steps; a
//! `change_state` with id 0 names the transition by label (`ros2 lifecycle
//! set` sends both); a transition not available from the current state is
//! refused (`success: false`) and changes nothing. What differs: a callback
//! either succeeds or fails (no ERROR outcome, so no `errorprocessing`; a
//! failed shutdown ends in `finalized` all the same, as in rcl), and a
//! node reaching `finalized` stops (its [`Lifecycle::finalized`] flag is set;
//! its process then exits 0), where an rclcpp node would idle until destroyed.
//!
//! `autostart:=true` (the default) configures and activates the node at start,
//! through the same transitions (events published), so a graph that knows
//! nothing of lifecycles runs as before; `autostart:=false` leaves it
//! `unconfigured` for a manager.

use std::sync::atomic::{AtomicU8, Ordering};
use std::sync::{Arc, Mutex};

use crl_msgs::lifecycle_msgs::msg::{State, Transition, TransitionDescription, TransitionEvent};
use crl_msgs::lifecycle_msgs::srv::{
    ChangeState_Request, ChangeState_Response, GetAvailableStates_Request, GetAvailableStates_Response,
    GetAvailableTransitions_Request, GetAvailableTransitions_Response, GetState_Request, GetState_Response,
};

use crate::node::{Node, Publisher, Server};
use crate::qos;
use crate::runtime::{serve_until, Shutdown};
use crate::Result;

/// The parameter that brings a managed node to `active` at start (default true).
pub const AUTOSTART_PARAM: &str = "autostart";

/// The primary states and the transition states, as lifecycle_msgs/State numbers them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Primary {
    Unconfigured = State::PRIMARY_STATE_UNCONFIGURED,
    Inactive = State::PRIMARY_STATE_INACTIVE,
    Active = State::PRIMARY_STATE_ACTIVE,
    Finalized = State::PRIMARY_STATE_FINALIZED,
    Configuring = State::TRANSITION_STATE_CONFIGURING,
    CleaningUp = State::TRANSITION_STATE_CLEANINGUP,
    ShuttingDown = State::TRANSITION_STATE_SHUTTINGDOWN,
    Activating = State::TRANSITION_STATE_ACTIVATING,
    Deactivating = State::TRANSITION_STATE_DEACTIVATING,
}

impl Primary {
    const ALL: [Primary; 9] = [
        Primary::Unconfigured,
        Primary::Inactive,
        Primary::Active,
        Primary::Finalized,
        Primary::Configuring,
        Primary::CleaningUp,
        Primary::ShuttingDown,
        Primary::Activating,
        Primary::Deactivating,
    ];

    fn from_id(id: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|s| *s as u8 == id)
    }

    /// rcl_lifecycle's label.
    pub fn label(self) -> &'static str {
        match self {
            Primary::Unconfigured => "unconfigured",
            Primary::Inactive => "inactive",
            Primary::Active => "active",
            Primary::Finalized => "finalized",
            Primary::Configuring => "configuring",
            Primary::CleaningUp => "cleaningup",
            Primary::ShuttingDown => "shuttingdown",
            Primary::Activating => "activating",
            Primary::Deactivating => "deactivating",
        }
    }

    fn msg(self) -> State {
        State { id: self as u8, label: self.label().into() }
    }
}

/// What a transition's callback runs: `Err` is a failure (the node goes back
/// to the transition's start state; the message is logged).
pub type Outcome = std::result::Result<(), String>;

/// A managed node's callbacks (rclcpp's `on_configure`, ...). Each runs in
/// the transition state, under the node's lifecycle lock: no two at once.
pub trait Managed: Send {
    fn on_configure(&mut self) -> Outcome {
        Ok(())
    }
    fn on_activate(&mut self) -> Outcome {
        Ok(())
    }
    fn on_deactivate(&mut self) -> Outcome {
        Ok(())
    }
    fn on_cleanup(&mut self) -> Outcome {
        Ok(())
    }
    /// From `unconfigured`, `inactive` or `active` (the argument).
    fn on_shutdown(&mut self, _from: Primary) -> Outcome {
        Ok(())
    }
}

/// One of the seven transitions a user asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Edge {
    id: u8,
    label: &'static str,
    from: Primary,
    via: Primary,
    to: Primary,
    /// The id of the callback's success; failure is one more.
    success_id: u8,
}

const EDGES: [Edge; 7] = [
    Edge {
        id: Transition::TRANSITION_CONFIGURE,
        label: "configure",
        from: Primary::Unconfigured,
        via: Primary::Configuring,
        to: Primary::Inactive,
        success_id: Transition::TRANSITION_ON_CONFIGURE_SUCCESS,
    },
    Edge {
        id: Transition::TRANSITION_CLEANUP,
        label: "cleanup",
        from: Primary::Inactive,
        via: Primary::CleaningUp,
        to: Primary::Unconfigured,
        success_id: Transition::TRANSITION_ON_CLEANUP_SUCCESS,
    },
    Edge {
        id: Transition::TRANSITION_ACTIVATE,
        label: "activate",
        from: Primary::Inactive,
        via: Primary::Activating,
        to: Primary::Active,
        success_id: Transition::TRANSITION_ON_ACTIVATE_SUCCESS,
    },
    Edge {
        id: Transition::TRANSITION_DEACTIVATE,
        label: "deactivate",
        from: Primary::Active,
        via: Primary::Deactivating,
        to: Primary::Inactive,
        success_id: Transition::TRANSITION_ON_DEACTIVATE_SUCCESS,
    },
    Edge {
        id: Transition::TRANSITION_UNCONFIGURED_SHUTDOWN,
        label: "shutdown",
        from: Primary::Unconfigured,
        via: Primary::ShuttingDown,
        to: Primary::Finalized,
        success_id: Transition::TRANSITION_ON_SHUTDOWN_SUCCESS,
    },
    Edge {
        id: Transition::TRANSITION_INACTIVE_SHUTDOWN,
        label: "shutdown",
        from: Primary::Inactive,
        via: Primary::ShuttingDown,
        to: Primary::Finalized,
        success_id: Transition::TRANSITION_ON_SHUTDOWN_SUCCESS,
    },
    Edge {
        id: Transition::TRANSITION_ACTIVE_SHUTDOWN,
        label: "shutdown",
        from: Primary::Active,
        via: Primary::ShuttingDown,
        to: Primary::Finalized,
        success_id: Transition::TRANSITION_ON_SHUTDOWN_SUCCESS,
    },
];

/// rcl_lifecycle's labels of the callback outcomes.
fn outcome_label(id: u8) -> &'static str {
    match id {
        Transition::TRANSITION_ON_CONFIGURE_SUCCESS
        | Transition::TRANSITION_ON_CLEANUP_SUCCESS
        | Transition::TRANSITION_ON_ACTIVATE_SUCCESS
        | Transition::TRANSITION_ON_DEACTIVATE_SUCCESS
        | Transition::TRANSITION_ON_SHUTDOWN_SUCCESS => "transition_success",
        _ => "transition_failure",
    }
}

fn transition(id: u8, label: &str) -> Transition {
    Transition { id, label: label.into() }
}

/// The current state, readable from any thread without the lifecycle lock.
#[derive(Debug, Clone)]
pub struct StateHandle(Arc<AtomicU8>);

impl StateHandle {
    /// The current state (a transition state while a callback runs).
    pub fn get(&self) -> Primary {
        Primary::from_id(self.0.load(Ordering::Acquire)).unwrap_or(Primary::Unconfigured)
    }

    /// True in `active` only: what gates a node's publishing.
    pub fn is_active(&self) -> bool {
        self.get() == Primary::Active
    }

    fn set(&self, s: Primary) {
        self.0.store(s as u8, Ordering::Release);
    }
}

struct Machine {
    hooks: Box<dyn Managed>,
    state: StateHandle,
    events: Publisher<TransitionEvent>,
    clock: crate::Clock,
    finalized: Shutdown,
    node: String,
}

impl Machine {
    fn event(&self, t: Transition, start: Primary, goal: Primary) {
        let stamp = self.clock.now();
        let timestamp = stamp.sec.max(0) as u64 * 1_000_000_000 + u64::from(stamp.nanosec);
        let ev = TransitionEvent { timestamp, transition: t, start_state: start.msg(), goal_state: goal.msg() };
        if let Err(e) = self.events.publish(ev) {
            tracing::warn!(error = %e, "transition_event publish failed");
        }
    }

    /// The edge a request names from the current state: by id, or with id 0 by label.
    fn edge(&self, t: &Transition) -> std::result::Result<Edge, String> {
        let now = self.state.get();
        let found = if t.id == 0 {
            EDGES.iter().find(|e| e.from == now && e.label == t.label)
        } else {
            EDGES.iter().find(|e| e.from == now && e.id == t.id)
        };
        found.copied().ok_or_else(|| {
            let what = if t.id == 0 { format!("{:?}", t.label) } else { t.id.to_string() };
            format!("transition {what} is not available from state {}", now.label())
        })
    }

    fn change(&mut self, t: &Transition) -> bool {
        let e = match self.edge(t) {
            Ok(e) => e,
            Err(why) => {
                tracing::warn!(node = %self.node, "{why}");
                return false;
            }
        };
        self.event(transition(e.id, e.label), e.from, e.via);
        self.state.set(e.via);
        let r = match e.id {
            Transition::TRANSITION_CONFIGURE => self.hooks.on_configure(),
            Transition::TRANSITION_CLEANUP => self.hooks.on_cleanup(),
            Transition::TRANSITION_ACTIVATE => self.hooks.on_activate(),
            Transition::TRANSITION_DEACTIVATE => self.hooks.on_deactivate(),
            _ => self.hooks.on_shutdown(e.from),
        };
        let (id, end) = match &r {
            Ok(()) => (e.success_id, e.to),
            Err(why) => {
                tracing::warn!(node = %self.node, transition = e.label, error = %why, "lifecycle callback failed");
                // A failed shutdown still ends in finalized (rcl's graph).
                (e.success_id + 1, if e.to == Primary::Finalized { e.to } else { e.from })
            }
        };
        self.event(transition(id, outcome_label(id)), e.via, end);
        self.state.set(end);
        tracing::info!(node = %self.node, transition = e.label, state = end.label(), "lifecycle");
        if end == Primary::Finalized {
            self.finalized.trigger();
        }
        r.is_ok()
    }

    fn available(&self) -> Vec<TransitionDescription> {
        let now = self.state.get();
        EDGES.iter().filter(|e| e.from == now).map(describe).collect()
    }
}

fn describe(e: &Edge) -> TransitionDescription {
    TransitionDescription { transition: transition(e.id, e.label), start_state: e.from.msg(), goal_state: e.via.msg() }
}

/// The whole graph as rcl_lifecycle describes it: every requested transition
/// and every callback outcome.
fn graph() -> Vec<TransitionDescription> {
    let mut out: Vec<TransitionDescription> = EDGES.iter().map(describe).collect();
    for e in EDGES
        .iter()
        .filter(|e| e.id != Transition::TRANSITION_INACTIVE_SHUTDOWN && e.id != Transition::TRANSITION_ACTIVE_SHUTDOWN)
    {
        out.push(TransitionDescription {
            transition: transition(e.success_id, outcome_label(e.success_id)),
            start_state: e.via.msg(),
            goal_state: e.to.msg(),
        });
        let fail = if e.label == "shutdown" { Primary::Finalized } else { e.from };
        out.push(TransitionDescription {
            transition: transition(e.success_id + 1, outcome_label(e.success_id + 1)),
            start_state: e.via.msg(),
            goal_state: fail.msg(),
        });
    }
    out
}

/// A node's lifecycle: its services and event topic, its state machine.
pub struct Lifecycle {
    machine: Arc<Mutex<Machine>>,
    state: StateHandle,
    finalized: Shutdown,
    change: Server<ChangeState_Request, ChangeState_Response>,
    get_state: Server<GetState_Request, GetState_Response>,
    states: Server<GetAvailableStates_Request, GetAvailableStates_Response>,
    transitions: Server<GetAvailableTransitions_Request, GetAvailableTransitions_Response>,
    transition_graph: Server<GetAvailableTransitions_Request, GetAvailableTransitions_Response>,
}

impl std::fmt::Debug for Lifecycle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lifecycle").field("state", &self.state.get()).finish()
    }
}

impl Lifecycle {
    /// The node's lifecycle in `unconfigured`, with `hooks`; `shutdown` is
    /// the node's stop flag ([`Lifecycle::finalized`] is a child of it).
    pub fn new(node: &mut Node, hooks: Box<dyn Managed>, shutdown: &Shutdown) -> Result<Self> {
        let state = StateHandle(Arc::new(AtomicU8::new(Primary::Unconfigured as u8)));
        let finalized = shutdown.child();
        let events = node.publisher::<TransitionEvent>("~/transition_event", qos::control())?;
        let machine = Machine {
            hooks,
            state: state.clone(),
            events,
            clock: node.clock(),
            finalized: finalized.clone(),
            node: node.fully_qualified_name(),
        };
        Ok(Self {
            machine: Arc::new(Mutex::new(machine)),
            state,
            finalized,
            change: node.server("~/change_state")?,
            get_state: node.server("~/get_state")?,
            states: node.server("~/get_available_states")?,
            transitions: node.server("~/get_available_transitions")?,
            transition_graph: node.server("~/get_transition_graph")?,
        })
    }

    /// The state, for the node's loops.
    pub fn state(&self) -> StateHandle {
        self.state.clone()
    }

    /// Set when the node is `finalized` (or its parent flag is): what the
    /// node's loops stop on.
    pub fn finalized(&self) -> &Shutdown {
        &self.finalized
    }

    /// Takes the transition labelled `label` from the current state (as a
    /// `change_state` call would); true when its callback succeeded.
    pub fn trigger(&self, label: &str) -> bool {
        self.machine.lock().unwrap_or_else(|e| e.into_inner()).change(&transition(0, label))
    }

    /// `configure` then `activate` when the node's `autostart` parameter is
    /// true (the default); an error names the transition that failed.
    pub fn autostart(&self, node: &Node) -> Result<()> {
        if !node.params().bool(AUTOSTART_PARAM, true)? {
            tracing::info!(node = %node.fully_qualified_name(), "unconfigured: waiting for a lifecycle manager (autostart:=false)");
            return Ok(());
        }
        for t in ["configure", "activate"] {
            if !self.trigger(t) {
                return Err(crate::Error::Create {
                    what: format!("lifecycle {t}"),
                    reason: "the callback failed (the log says why)".into(),
                });
            }
        }
        Ok(())
    }

    /// Serves the five services on threads of `scope` until [`Lifecycle::finalized`].
    pub fn serve<'s, 'e: 's>(&'e self, scope: &'s std::thread::Scope<'s, 'e>) {
        let sd = &self.finalized;
        let m = &self.machine;
        let lock = move || m.lock().unwrap_or_else(|e| e.into_inner());
        scope.spawn(move || {
            serve_until(&self.change, sd, |req| ChangeState_Response { success: lock().change(&req.transition) })
        });
        scope.spawn(move || {
            serve_until(&self.get_state, sd, |_| GetState_Response { current_state: self.state.get().msg() })
        });
        scope.spawn(move || {
            serve_until(&self.states, sd, |_| GetAvailableStates_Response {
                available_states: Primary::ALL.into_iter().map(Primary::msg).collect(),
            })
        });
        scope.spawn(move || {
            serve_until(&self.transitions, sd, |_| GetAvailableTransitions_Response {
                available_transitions: lock().available(),
            })
        });
        scope.spawn(move || {
            serve_until(&self.transition_graph, sd, |_| GetAvailableTransitions_Response {
                available_transitions: graph(),
            })
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_primary_state_has_its_transitions_and_the_graph_is_rcls() {
        let from = |s: Primary| -> Vec<&str> { EDGES.iter().filter(|e| e.from == s).map(|e| e.label).collect() };
        assert_eq!(from(Primary::Unconfigured), ["configure", "shutdown"]);
        assert_eq!(from(Primary::Inactive), ["cleanup", "activate", "shutdown"]);
        assert_eq!(from(Primary::Active), ["deactivate", "shutdown"]);
        assert!(from(Primary::Finalized).is_empty());
        // 7 requested transitions + success and failure of configure,
        // cleanup, activate, deactivate and shutdown.
        let g = graph();
        assert_eq!(g.len(), 7 + 2 * 5);
        let ids: std::collections::BTreeSet<u8> = g.iter().map(|d| d.transition.id).collect();
        assert_eq!(ids.len(), 7 + 10, "{ids:?}");
        for s in Primary::ALL {
            assert_eq!(Primary::from_id(s as u8), Some(s));
        }
    }
}

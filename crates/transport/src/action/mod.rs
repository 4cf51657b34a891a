//! Typed ROS 2 actions over ros2-client: an [`ActionServer`] and an
//! [`ActionClient`] for the generated `crl_msgs` action types
//! (`pkg/action/T_Goal`, `T_Result`, `T_Feedback`), created by
//! [`Node::action_server`] and [`Node::action_client`].
//!
//! On the wire this is the ROS 2 action protocol that rclpy, rclcpp and
//! `ros2 action` speak: for action `/crl/learner/train_task` of type
//! `crl_msgs/action/TrainTask` the services `…/_action/send_goal`
//! (`crl_msgs::action::dds_::TrainTask_SendGoal_Request_`/`_Response_`),
//! `…/_action/get_result` (`TrainTask_GetResult_…`) and `…/_action/cancel_goal`
//! (`action_msgs::srv::dds_::CancelGoal_…`), and the topics `…/_action/feedback`
//! (`crl_msgs::action::dds_::TrainTask_FeedbackMessage_`) and `…/_action/status`
//! (`action_msgs::msg::dds_::GoalStatusArray_`). ros2-client builds these names
//! and types; names go through the node's resolver (namespace, remaps) like
//! services, and the services use the node's [`ServiceMapping`].
//!
//! # Server
//!
//! The server keeps its own goal state machine on top of ros2-client's
//! low-level `ActionServer` (its `AsyncActionServer` leaves late `get_result`
//! requests unanswered and cannot answer them while no goal is finishing). A
//! service thread polls the three services every few milliseconds and
//!
//! - hands new goals to [`ActionServer::next_goal`]; duplicates of a goal id
//!   (a client retrying) get the decision already made;
//! - answers `get_result`: at once for an ended goal, when it ends for an
//!   active one (requests that arrive early are kept), with status UNKNOWN and
//!   a default result for a goal it does not know (as rclcpp does);
//! - answers `cancel_goal` (all four ROS 2 policies: one goal, all goals, all
//!   goals accepted at or before a time, both): every active goal that matches
//!   goes to CANCELING and [`ActiveGoal::cancel_requested`] turns true. The
//!   executing code decides what to do; normally it stops and ends with
//!   [`ActiveGoal::canceled`]. The reply codes are those of
//!   `action_msgs/CancelGoal` (`ERROR_REJECTED`, `ERROR_UNKNOWN_GOAL_ID`,
//!   `ERROR_GOAL_TERMINATED`).
//!
//! An accepted goal goes straight to EXECUTING (there is no separate
//! execute callback). Statuses of active goals and of the last
//! [`KEPT_ENDED_GOALS`] ended ones are published on `…/_action/status` at every
//! change. A [`NewGoal`] dropped undecided is rejected; an [`ActiveGoal`]
//! dropped unfinished is aborted with a default result.
//!
//! # Client
//!
//! [`ActionClient::send_goal`] returns a [`ClientGoal`] or, when the server
//! rejects the goal, a [`GoalRejected`]; [`ActionClient::feedback`] receives
//! that goal's feedback (feedback of other goals this client sent is kept
//! for them), [`ActionClient::result`] waits for the end, and
//! [`ActionClient::cancel`] asks the server to cancel.
//!
//! Calls of one kind on one client are serialised (ros2-client's service
//! client drops replies meant for a concurrent call), so calls from several
//! tasks wait for each other rather than lose replies.
//!
//! # Files
//!
//! - [`common`]: what both sides share: the message bounds, the action type
//!   name, goal ids and end statuses;
//! - [`server`]: [`ActionServer`] and its goal handles ([`NewGoal`], [`ActiveGoal`]);
//! - [`client`]: [`ActionClient`] and what it returns ([`ClientGoal`],
//!   [`GoalResult`], [`GoalRejected`]).
//!
//! This module depends on [`crate::node`] (it adds [`Node::action_server`] and
//! [`Node::action_client`] here), never the other way round. QoS comes from
//! [`crate::qos::action_server`] and [`crate::qos::action_client`].

pub mod client;
pub mod common;
pub mod server;

pub use client::{ActionClient, ClientGoal, GoalRejected, GoalResult, KEPT_CLIENT_GOALS, KEPT_FEEDBACK};
pub use common::{action_type, ActionMessage, GoalEndStatus, GoalId};
pub use server::{ActionServer, ActiveGoal, NewGoal, KEPT_ENDED_GOALS, SERVER_POLL};

use crate::error::Result;
use crate::node::Node;

impl Node {
    /// An action server for `G`/`R`/`F` (`pkg/action/T_Goal`, `T_Result`,
    /// `T_Feedback`) on `name`, with the node's service mapping; see [`crate::action`].
    pub fn action_server<G, R, F>(&mut self, name: &str) -> Result<ActionServer<G, R, F>>
    where
        G: ActionMessage,
        R: ActionMessage + Default,
        F: ActionMessage,
    {
        ActionServer::new(self, name)
    }

    /// An action client for `G`/`R`/`F` on `name`, with the node's service
    /// mapping; see [`crate::action`].
    pub fn action_client<G, R, F>(&mut self, name: &str) -> Result<ActionClient<G, R, F>>
    where
        G: ActionMessage,
        R: ActionMessage,
        F: ActionMessage,
    {
        ActionClient::new(self, name)
    }
}

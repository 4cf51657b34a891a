//! Every topic, service and action name of the node graph (DESIGN.md) in one
//! place, and their resolution as ROS 2 does it: expansion against the node's
//! namespace (`~` is the node itself), then the first matching `-r from:=to`
//! remap, then the DDS mangling (`rt/`, `rq/..Request`, `rr/..Reply`).

use crate::error::{Error, Result};

/// The namespace every node of the graph runs in unless `-r __ns:=` says otherwise.
pub const NAMESPACE: &str = "/crl";

/// `crl_msgs/Observation`, published by the driver after each step or reset.
pub const SIM_OBSERVATION: &str = "sim/observation";
/// `crl_msgs/Action`, accepted by the driver from the engaged node.
pub const SIM_ACTION: &str = "sim/action";
/// `sensor_msgs/JointState` (absolute, as robot tooling expects it).
pub const JOINT_STATES: &str = "/joint_states";
/// Simulated time (`rosgraph_msgs/msg/Clock`), absolute as in every ROS 2 graph; the simulator publishes it.
pub const CLOCK: &str = "/clock";
/// `geometry_msgs/PoseStamped` of the end effector.
pub const SIM_EE_POSE: &str = "sim/ee_pose";
/// `sensor_msgs/CompressedImage` (PNG) of the driver's camera, when it has one
/// (the sim node's `camera` parameter), named as image_transport's
/// `compressed` transport of the base topic `sim/camera/image`.
pub const SIM_CAMERA: &str = "sim/camera/image/compressed";
/// `tf2_msgs/TFMessage`: a robot's transforms (read by the real-arm adapter, `nodes/arm_node`).
pub const TF: &str = "/tf";
/// `tf2_msgs/TFMessage`: a robot's static transforms (transient-local).
pub const TF_STATIC: &str = "/tf_static";
/// Service `crl_msgs/SwitchTask` of the driver.
pub const SIM_SWITCH_TASK: &str = "sim/switch_task";
/// Service `crl_msgs/Reset` of the driver.
pub const SIM_RESET: &str = "sim/reset";
/// Observations of a batched driver's slots (crl_msgs/ObservationBatch).
pub const SIM_OBSERVATION_BATCH: &str = "sim/observation_batch";
/// Actions for a batched driver's slots (crl_msgs/ActionBatch).
pub const SIM_ACTION_BATCH: &str = "sim/action_batch";
/// Resets slots of a batched driver (crl_msgs/ResetBatch).
pub const SIM_RESET_BATCH: &str = "sim/reset_batch";
/// `crl_msgs/Progress` of the learner.
pub const LEARNER_PROGRESS: &str = "learner/progress";
/// Bulk topic: online actor weights (safetensors bytes).
pub const LEARNER_ONLINE_ACTOR: &str = "learner/online_actor";
/// Bulk topic: distillation data (states + online action distributions).
pub const LEARNER_DISTILL_DATA: &str = "learner/distill_data";
/// Service `crl_msgs/SwitchTask` of the learner.
pub const LEARNER_SWITCH_TASK: &str = "learner/switch_task";
/// Action `crl_msgs/TrainTask` of the learner.
pub const LEARNER_TRAIN_TASK: &str = "learner/train_task";
/// Bulk topic: offline actor weights, published by the distiller.
pub const DISTILLER_OFFLINE_ACTOR: &str = "distiller/offline_actor";
/// The bulk topic the deployable policy travels on: R&D's offline actor from
/// the distiller (`distilled`), else the learner's own policy (the
/// baselines' multi-head learner, P&C's knowledge base). The policy node
/// serves it, the coordinator saves it.
pub fn deployable_weights(distilled: bool) -> &'static str {
    if distilled {
        DISTILLER_OFFLINE_ACTOR
    } else {
        LEARNER_ONLINE_ACTOR
    }
}
/// `crl_msgs/PolicyInfo` (reliable, transient-local).
pub const DISTILLER_POLICY_INFO: &str = "distiller/policy_info";
/// Service `crl_msgs/Distill`.
pub const DISTILLER_DISTILL: &str = "distiller/distill";
/// Service `crl_msgs/Act` (one observation in, one action out).
pub const POLICY_ACT: &str = "policy/act";
/// Service `crl_msgs/Engage`.
pub const POLICY_ENGAGE: &str = "policy/engage";
/// Service `crl_msgs/Engage` of the driver: which node's actions it accepts.
pub const SIM_ENGAGE: &str = "sim/engage";
/// `lifecycle_msgs/TransitionEvent` of the managed driver (its `~/transition_event`
/// under the default node name; `transport::lifecycle`).
pub const SIM_TRANSITION_EVENT: &str = "sim/transition_event";
/// `lifecycle_msgs/TransitionEvent` of the managed policy node (default node name).
pub const POLICY_TRANSITION_EVENT: &str = "policy/transition_event";
/// `crl_msgs/Results` of the coordinator.
pub const COORDINATOR_RESULTS: &str = "coordinator/results";
/// crl_msgs/NodeEvent: `crl launch`'s supervisor reports (started, exited,
/// restarted, gave_up) for every node it runs.
pub const LAUNCH_EVENTS: &str = "launch/events";

/// Parameter of the learner and the coordinator: the number of drivers the
/// learner collects from at once (default 1). Driver 0 has the graph's own
/// names; driver `j` >= 1 is a driver node in the namespace
/// [`driver_namespace`]`(j)` below the graph's ([`driver`]).
pub const DRIVERS_PARAM: &str = "drivers";
/// The most drivers one learner collects from.
pub const MAX_DRIVERS: usize = 16;

/// The namespace of driver `j` >= 1, relative to the graph's: `driver{j}`
/// (a sim node there: `-r __ns:=/crl/driver1`).
pub fn driver_namespace(j: usize) -> String {
    format!("driver{j}")
}

/// Driver `j`'s name for `name` (one of the driver's relative `sim/...`
/// names): `name` itself for driver 0, `driver{j}/name` for the others.
pub fn driver(j: usize, name: &str) -> String {
    if j == 0 {
        name.to_string()
    } else {
        format!("{}/{name}", driver_namespace(j))
    }
}

/// What a driver `j` >= 1 moves into its own namespace (launched with `-r
/// /clock:=clock -r /joint_states:=joint_states`): the graph's `/clock` and
/// `/joint_states` stay driver 0's.
pub const DRIVER_REMAPS: [(&str, &str); 2] = [(CLOCK, "clock"), (JOINT_STATES, "joint_states")];

/// The topics of driver `j` >= 1 with their types, relative to the graph's
/// namespace: each `sim/...` topic of [`ALL`] under [`driver_namespace`]`(j)`,
/// and its clock and joint states there ([`DRIVER_REMAPS`]).
pub fn driver_topics(j: usize) -> Vec<(String, &'static str)> {
    ALL.iter()
        .filter(|(_, kind, _)| matches!(kind, Kind::Topic))
        .filter_map(|(name, _, ty)| {
            if name.starts_with("sim/") {
                Some((driver(j, name), *ty))
            } else {
                DRIVER_REMAPS.iter().find(|(from, _)| from == name).map(|(_, to)| (driver(j, to), *ty))
            }
        })
        .collect()
}

/// The [`DRIVERS_PARAM`] of a node: 1..=[`MAX_DRIVERS`].
pub fn drivers(params: &crate::ros_args::Params) -> Result<usize> {
    let n = params.u64(DRIVERS_PARAM, 1)?;
    match usize::try_from(n) {
        Ok(n) if (1..=MAX_DRIVERS).contains(&n) => Ok(n),
        _ => Err(Error::Param { name: DRIVERS_PARAM.into(), reason: format!("must be 1..={MAX_DRIVERS}, got {n}") }),
    }
}

/// Suffix of the topic on which bulk receivers ask again for chunks
/// (`crl_msgs/BulkRequest`), next to the chunk topic itself.
pub const BULK_REQUEST_SUFFIX: &str = "request";

/// What a name denotes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A plain topic.
    Topic,
    /// A bulk topic (`BulkChunk` on the name, `BulkRequest` on `<name>/request`).
    Bulk,
    /// A service.
    Service,
    /// An action.
    Action,
}

/// Every name of the graph with its kind and ROS 2 type (sorted as in DESIGN.md).
pub const ALL: &[(&str, Kind, &str)] = &[
    (SIM_OBSERVATION, Kind::Topic, "crl_msgs/msg/Observation"),
    (SIM_ACTION, Kind::Topic, "crl_msgs/msg/Action"),
    (JOINT_STATES, Kind::Topic, "sensor_msgs/msg/JointState"),
    (SIM_EE_POSE, Kind::Topic, "geometry_msgs/msg/PoseStamped"),
    (CLOCK, Kind::Topic, "rosgraph_msgs/msg/Clock"),
    (SIM_CAMERA, Kind::Topic, "sensor_msgs/msg/CompressedImage"),
    (SIM_SWITCH_TASK, Kind::Service, "crl_msgs/srv/SwitchTask"),
    (SIM_RESET, Kind::Service, "crl_msgs/srv/Reset"),
    (SIM_OBSERVATION_BATCH, Kind::Topic, "crl_msgs/msg/ObservationBatch"),
    (SIM_ACTION_BATCH, Kind::Topic, "crl_msgs/msg/ActionBatch"),
    (SIM_RESET_BATCH, Kind::Service, "crl_msgs/srv/ResetBatch"),
    (LEARNER_PROGRESS, Kind::Topic, "crl_msgs/msg/Progress"),
    (LEARNER_ONLINE_ACTOR, Kind::Bulk, "crl_msgs/msg/BulkChunk"),
    (LEARNER_DISTILL_DATA, Kind::Bulk, "crl_msgs/msg/BulkChunk"),
    (LEARNER_SWITCH_TASK, Kind::Service, "crl_msgs/srv/SwitchTask"),
    (LEARNER_TRAIN_TASK, Kind::Action, "crl_msgs/action/TrainTask"),
    (DISTILLER_OFFLINE_ACTOR, Kind::Bulk, "crl_msgs/msg/BulkChunk"),
    (DISTILLER_POLICY_INFO, Kind::Topic, "crl_msgs/msg/PolicyInfo"),
    (DISTILLER_DISTILL, Kind::Service, "crl_msgs/srv/Distill"),
    (POLICY_ACT, Kind::Service, "crl_msgs/srv/Act"),
    (POLICY_ENGAGE, Kind::Service, "crl_msgs/srv/Engage"),
    (SIM_ENGAGE, Kind::Service, "crl_msgs/srv/Engage"),
    (COORDINATOR_RESULTS, Kind::Topic, "crl_msgs/msg/Results"),
    (LAUNCH_EVENTS, Kind::Topic, "crl_msgs/msg/NodeEvent"),
    (SIM_TRANSITION_EVENT, Kind::Topic, "lifecycle_msgs/msg/TransitionEvent"),
    (POLICY_TRANSITION_EVENT, Kind::Topic, "lifecycle_msgs/msg/TransitionEvent"),
];

/// The request topic of a bulk topic: `learner/online_actor` -> `learner/online_actor/request`.
pub fn bulk_request_topic(bulk_topic: &str) -> String {
    format!("{bulk_topic}/{BULK_REQUEST_SUFFIX}")
}

/// One `-r [node:]from:=to` rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Applies only to the node of this name (`-r node:from:=to`); `None`: every node.
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// Resolves names for one node: its namespace, its name and the remaps that apply to it.
#[derive(Debug, Clone)]
pub struct Resolver {
    namespace: String,
    node_name: String,
    /// (expanded from, expanded to), in command-line order; the first match wins.
    remaps: Vec<(String, String)>,
}

impl Resolver {
    /// A resolver for node `node_name` in `namespace` (absolute, e.g. `/crl`),
    /// keeping the remaps that apply to this node.
    pub fn new(namespace: &str, node_name: &str, remaps: &[Remap]) -> Result<Self> {
        let namespace = validate_namespace(namespace)?;
        validate_node_name(node_name)?;
        let mut r = Self { namespace, node_name: node_name.to_string(), remaps: Vec::new() };
        for rule in remaps {
            if rule.node.as_deref().is_some_and(|n| n != node_name) {
                continue;
            }
            let from = r.expand(&rule.from)?;
            let to = r.expand(&rule.to)?;
            r.remaps.push((from, to));
        }
        Ok(r)
    }

    /// The node's absolute namespace.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// The node's name.
    pub fn node_name(&self) -> &str {
        &self.node_name
    }

    /// `/namespace/node_name`.
    pub fn fully_qualified_node_name(&self) -> String {
        join(&self.namespace, &self.node_name)
    }

    /// Expands a name to an absolute one without remapping: `/x` stays,
    /// `~/x` is under the node, `x` is under the namespace.
    pub fn expand(&self, name: &str) -> Result<String> {
        let full = if name == "~" {
            self.fully_qualified_node_name()
        } else if let Some(rest) = name.strip_prefix("~/") {
            join(&self.fully_qualified_node_name(), rest)
        } else if name.starts_with('/') {
            name.to_string()
        } else {
            join(&self.namespace, name)
        };
        validate_absolute(name, &full)?;
        Ok(full)
    }

    /// Expands a name and applies the first remap whose `from` matches it.
    pub fn resolve(&self, name: &str) -> Result<String> {
        let expanded = self.expand(name)?;
        Ok(self.remaps.iter().find(|(from, _)| *from == expanded).map(|(_, to)| to.clone()).unwrap_or(expanded))
    }

    /// The DDS topic name of a ROS topic: `rt/crl/sim/observation`.
    pub fn dds_topic(&self, name: &str) -> Result<String> {
        Ok(format!("rt{}", self.resolve(name)?))
    }

    /// The DDS request and reply topic names of a service:
    /// (`rq/crl/sim/switch_taskRequest`, `rr/crl/sim/switch_taskReply`).
    pub fn dds_service(&self, name: &str) -> Result<(String, String)> {
        let r = self.resolve(name)?;
        Ok((format!("rq{r}Request"), format!("rr{r}Reply")))
    }
}

/// The DDS type name ROS 2 uses on the wire: `crl_msgs/msg/Observation` ->
/// `crl_msgs::msg::dds_::Observation_`.
pub fn dds_type_name(type_name: &str) -> Result<String> {
    let (pkg, kind, ty) = split_type_name(type_name)?;
    Ok(format!("{pkg}::{kind}::dds_::{ty}_"))
}

/// Splits `pkg/kind/Type` into its three parts.
pub fn split_type_name(type_name: &str) -> Result<(&str, &str, &str)> {
    let mut it = type_name.split('/');
    match (it.next(), it.next(), it.next(), it.next()) {
        (Some(p), Some(k), Some(t), None) if !p.is_empty() && !k.is_empty() && !t.is_empty() => Ok((p, k, t)),
        _ => Err(Error::TypeName(type_name.to_string())),
    }
}

fn join(prefix: &str, rest: &str) -> String {
    if prefix == "/" {
        format!("/{rest}")
    } else {
        format!("{prefix}/{rest}")
    }
}

fn bad(name: &str, reason: impl Into<String>) -> Error {
    Error::Name { name: name.to_string(), reason: reason.into() }
}

fn validate_token(original: &str, token: &str) -> Result<()> {
    if token.is_empty() {
        return Err(bad(original, "empty token (repeated or trailing '/')"));
    }
    if let Some(c) = token.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_')) {
        return Err(bad(original, format!("character {c:?} is not allowed (only [A-Za-z0-9_] and '/')")));
    }
    if token.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(bad(original, format!("token `{token}` starts with a digit")));
    }
    if token.contains("__") {
        return Err(bad(original, "repeated underscores are not allowed"));
    }
    Ok(())
}

fn validate_absolute(original: &str, full: &str) -> Result<()> {
    let rest = full.strip_prefix('/').ok_or_else(|| bad(original, "not absolute"))?;
    if rest.is_empty() {
        return Err(bad(original, "empty name"));
    }
    rest.split('/').try_for_each(|t| validate_token(original, t))
}

fn validate_namespace(ns: &str) -> Result<String> {
    let ns = if ns.starts_with('/') { ns.to_string() } else { format!("/{ns}") };
    if ns == "/" {
        return Ok(ns);
    }
    let trimmed = ns.strip_suffix('/').unwrap_or(&ns).to_string();
    validate_absolute(&ns, &trimmed)?;
    Ok(trimmed)
}

fn validate_node_name(name: &str) -> Result<()> {
    if name.is_empty() {
        return Err(bad(name, "empty node name"));
    }
    validate_token(name, name)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    #[test]
    fn a_drivers_topics_are_its_sim_topics_clock_and_joint_states_in_its_namespace() {
        let t = driver_topics(2);
        assert!(t.contains(&("driver2/sim/observation_batch".into(), "crl_msgs/msg/ObservationBatch")), "{t:?}");
        assert!(t.contains(&("driver2/sim/action".into(), "crl_msgs/msg/Action")), "{t:?}");
        assert!(t.contains(&("driver2/clock".into(), "rosgraph_msgs/msg/Clock")), "{t:?}");
        assert!(t.contains(&("driver2/joint_states".into(), "sensor_msgs/msg/JointState")), "{t:?}");
        assert!(t.iter().all(|(n, _)| n.starts_with("driver2/")), "{t:?}");
        assert!(!t.iter().any(|(n, _)| n.contains("learner") || n.contains("reset")), "topics only: {t:?}");
        let sim_topics = ALL.iter().filter(|(n, k, _)| matches!(k, Kind::Topic) && n.starts_with("sim/")).count();
        assert_eq!(t.len(), sim_topics + DRIVER_REMAPS.len());
    }

    fn remap(node: Option<&str>, from: &str, to: &str) -> Remap {
        Remap { node: node.map(str::to_string), from: from.into(), to: to.into() }
    }

    #[test]
    fn expansion_follows_ros2_rules() {
        let r = Resolver::new(NAMESPACE, "sim_node", &[]).unwrap();
        assert_eq!(r.expand(SIM_OBSERVATION).unwrap(), "/crl/sim/observation");
        assert_eq!(r.expand(JOINT_STATES).unwrap(), "/joint_states");
        assert_eq!(r.expand("~/debug").unwrap(), "/crl/sim_node/debug");
        assert_eq!(r.fully_qualified_node_name(), "/crl/sim_node");
        let root = Resolver::new("/", "n", &[]).unwrap();
        assert_eq!(root.expand("chatter").unwrap(), "/chatter");
        assert_eq!(root.fully_qualified_node_name(), "/n");
    }

    #[test]
    fn dds_names_are_the_ros2_mangling() {
        let r = Resolver::new(NAMESPACE, "sim_node", &[]).unwrap();
        assert_eq!(r.dds_topic(SIM_OBSERVATION).unwrap(), "rt/crl/sim/observation");
        assert_eq!(r.dds_topic(JOINT_STATES).unwrap(), "rt/joint_states");
        let (rq, rr) = r.dds_service(SIM_SWITCH_TASK).unwrap();
        assert_eq!(rq, "rq/crl/sim/switch_taskRequest");
        assert_eq!(rr, "rr/crl/sim/switch_taskReply");
        assert_eq!(dds_type_name("crl_msgs/msg/Observation").unwrap(), "crl_msgs::msg::dds_::Observation_");
        assert_eq!(
            dds_type_name("crl_msgs/srv/SwitchTask_Request").unwrap(),
            "crl_msgs::srv::dds_::SwitchTask_Request_"
        );
        assert!(dds_type_name("Observation").is_err());
        assert!(dds_type_name("a//b").is_err());
    }

    #[test]
    fn dds_type_names_agree_with_the_generated_types() {
        use crl_msgs::RosMessage;
        type Obs = crl_msgs::crl_msgs::msg::Observation;
        type Req = crl_msgs::crl_msgs::srv::SwitchTask_Request;
        assert_eq!(dds_type_name(Obs::TYPE_NAME).unwrap(), Obs::DDS_TYPE_NAME);
        assert_eq!(dds_type_name(Req::TYPE_NAME).unwrap(), Req::DDS_TYPE_NAME);
    }

    #[test]
    fn first_matching_remap_wins_and_node_specific_rules_filter() {
        let rules = [
            remap(None, "sim/action", "/arm/command"),
            remap(None, "/crl/sim/action", "/never"),
            remap(Some("other_node"), "sim/observation", "/wrong"),
            remap(Some("policy_node"), "sim/observation", "~/obs"),
        ];
        let r = Resolver::new(NAMESPACE, "policy_node", &rules).unwrap();
        assert_eq!(r.resolve(SIM_ACTION).unwrap(), "/arm/command");
        assert_eq!(r.resolve(SIM_OBSERVATION).unwrap(), "/crl/policy_node/obs");
        assert_eq!(r.resolve(SIM_RESET).unwrap(), "/crl/sim/reset");
        assert_eq!(r.dds_topic(SIM_ACTION).unwrap(), "rt/arm/command");
    }

    #[test]
    fn invalid_names_are_rejected_with_the_name() {
        let r = Resolver::new(NAMESPACE, "n", &[]).unwrap();
        for bad in ["", "a//b", "a/", "1abc", "a b", "a__b", "sim/{node}", "~x"] {
            let e = r.expand(bad).expect_err(bad);
            assert!(e.to_string().contains(&format!("`{bad}`")), "{e}");
        }
        assert!(Resolver::new("/crl", "bad-name", &[]).is_err());
        assert!(Resolver::new("/crl//x", "n", &[]).is_err());
        assert_eq!(Resolver::new("crl/", "n", &[]).unwrap().namespace(), "/crl");
    }

    #[test]
    fn every_graph_name_is_valid_and_unique() {
        let r = Resolver::new(NAMESPACE, "n", &[]).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        for (name, kind, ty) in ALL {
            let full = r.resolve(name).unwrap();
            assert!(seen.insert(full.clone()), "duplicate {full}");
            split_type_name(ty).unwrap();
            if *kind == Kind::Bulk {
                r.resolve(&bulk_request_topic(name)).unwrap();
            }
        }
        assert_eq!(seen.len(), 26);
    }
}

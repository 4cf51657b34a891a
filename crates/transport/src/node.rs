//! A small [`Node`] over ros2-client: the context and node with the name and
//! namespace the command line resolves, and typed publishers, subscriptions,
//! service servers and clients for `crl_msgs` types, named through
//! [`crate::names`] and using the profiles of [`crate::qos`].
//!
//! Executor: none is imposed. Every wrapper method is either plain blocking or
//! an `async fn` built only on ros2-client's executor-agnostic futures and
//! `async-io` timers, so it runs under `futures::executor::block_on`, smol or
//! tokio alike. The ros2-client spinner (discovery, graph events, the
//! `wait_for_*` helpers) runs on a thread of its own that [`Node::new`] starts
//! and that ends when the node is dropped.
//!
//! Malformed samples (CDR that does not decode as the topic's type) are
//! logged and counted per subscription or server, never returned as errors:
//! one bad peer must not stop a subscriber.

use crate::clock::Clock;
pub use crate::clock::USE_SIM_TIME_PARAM;
use crate::error::{Error, Result};
use crate::names::{self, Resolver};
use crate::param_services;
use crate::qos;
use crate::ros_args::{ParamValue, Params, RosArgs};
use crl_msgs::rosgraph_msgs::msg::Clock as ClockMsg;
use crl_msgs::RosMessage;
use ros2_client::{Context, MessageTypeName, Name, NodeName, NodeOptions, QosProfile, ReadError, ServiceTypeName};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Re-exported: the waits every receive loop uses (defined in [`crate::timer`]).
pub use crate::timer::{with_timeout, Ticker};
pub use ros2_client::{MessageInfo, RmwRequestId, ServiceMapping};

/// The parameter that selects the service mapping: `cyclone` (default, what
/// rclpy/rclcpp on rmw_cyclonedds speak) or `enhanced` (Fast DDS, RPC over DDS).
pub const SERVICE_MAPPING_PARAM: &str = "service_mapping";

/// Tries at creating a node's DDS participant before [`Node::new`] fails.
const CREATE_ATTEMPTS: u32 = 3;

/// Reads [`SERVICE_MAPPING_PARAM`].
pub fn service_mapping(params: &Params) -> Result<ServiceMapping> {
    match params.string(SERVICE_MAPPING_PARAM, "cyclone")?.as_str() {
        "cyclone" => Ok(ServiceMapping::Cyclone),
        "enhanced" => Ok(ServiceMapping::Enhanced),
        other => Err(Error::Param {
            name: SERVICE_MAPPING_PARAM.into(),
            reason: format!("`{other}` is not one of cyclone, enhanced"),
        }),
    }
}

/// Which peers a node's participant reaches: ROS 2's
/// `ROS_AUTOMATIC_DISCOVERY_RANGE` (`SUBNET`, `LOCALHOST`; `SYSTEM_DEFAULT`
/// or unset: `SUBNET`) and the older `ROS_LOCALHOST_ONLY=1` (= `LOCALHOST`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Every interface (the default).
    Subnet,
    /// Loopback only: only peers on this host. Besides keeping a graph off
    /// the network, it makes same-host bulk transfers several times faster:
    /// RustDDS sizes its datagrams to the smallest MTU among the addresses a
    /// reader advertises, so with a NIC advertised a 1 MB chunk goes out as
    /// ~800 NIC-sized datagrams even over loopback, and with loopback alone
    /// as ~16 of 64 KB.
    Localhost,
}

/// Reads [`DiscoveryRange`] from the values of `ROS_AUTOMATIC_DISCOVERY_RANGE`
/// and `ROS_LOCALHOST_ONLY` (either asking for localhost is enough, as in rcl).
pub fn discovery_range(automatic_range: Option<&str>, localhost_only: Option<&str>) -> Result<DiscoveryRange> {
    let localhost_only = match localhost_only.map(str::trim) {
        None | Some("" | "0") => false,
        Some("1") => true,
        Some(other) => {
            return Err(Error::Param { name: "ROS_LOCALHOST_ONLY".into(), reason: format!("`{other}` is not 0 or 1") })
        }
    };
    let range = match automatic_range.map(str::trim) {
        None | Some("" | "SUBNET" | "SYSTEM_DEFAULT") => DiscoveryRange::Subnet,
        Some("LOCALHOST") => DiscoveryRange::Localhost,
        Some(other) => {
            return Err(Error::Param {
                name: "ROS_AUTOMATIC_DISCOVERY_RANGE".into(),
                reason: format!("`{other}` is not one of SUBNET, LOCALHOST, SYSTEM_DEFAULT (OFF is not supported)"),
            })
        }
    };
    Ok(if localhost_only { DiscoveryRange::Localhost } else { range })
}

fn env_discovery_range() -> Result<DiscoveryRange> {
    let var = |name: &str| std::env::var(name).ok();
    discovery_range(var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref(), var("ROS_LOCALHOST_ONLY").as_deref())
}

/// Serde-transparent wrapper so generated `crl_msgs` types satisfy
/// ros2-client's `Message` bound (the orphan rule forbids implementing it on
/// them here).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
struct Ros<T>(T);
impl<T: RosMessage> ros2_client::Message for Ros<T> {}

fn create_err(what: impl Into<String>) -> impl FnOnce(ros2_client::CreateError) -> Error {
    let what = what.into();
    move |e| Error::Create { what, reason: e.to_string() }
}

fn message_type<T: RosMessage>() -> Result<MessageTypeName> {
    let (pkg, kind, ty) = names::split_type_name(T::TYPE_NAME)?;
    if kind != "msg" {
        return Err(Error::TypeName(T::TYPE_NAME.to_string()));
    }
    let t = MessageTypeName::new(pkg, ty);
    debug_assert_eq!(t.dds_msg_type(), T::DDS_TYPE_NAME);
    Ok(t)
}

fn service_type<Req: RosMessage, Resp: RosMessage>() -> Result<ServiceTypeName> {
    let (pkg, kind, req) = names::split_type_name(Req::TYPE_NAME)?;
    let base = req.strip_suffix("_Request").filter(|_| kind == "srv");
    match base {
        Some(base) if Resp::TYPE_NAME == format!("{pkg}/srv/{base}_Response") => Ok(ServiceTypeName::new(pkg, base)),
        _ => Err(Error::TypeName(format!("{} / {}", Req::TYPE_NAME, Resp::TYPE_NAME))),
    }
}

/// Counts malformed samples of one reader and logs each.
#[derive(Debug, Clone, Default)]
struct Malformed(Arc<AtomicU64>);

impl Malformed {
    /// Returns the error if it is not a decoding failure; counts and logs it if it is.
    fn filter(&self, topic: &str, e: ReadError) -> Option<Error> {
        match e {
            ReadError::Deserialization { reason } => {
                let count = self.0.fetch_add(1, Ordering::Relaxed) + 1;
                tracing::warn!(topic, count, %reason, "malformed sample dropped");
                None
            }
            other => Some(Error::Read { topic: topic.to_string(), reason: other.to_string() }),
        }
    }

    fn get(&self) -> u64 {
        self.0.load(Ordering::Relaxed)
    }
}

/// A ROS 2 node.
pub struct Node {
    inner: ros2_client::Node,
    resolver: Resolver,
    params: Params,
    /// The parameters as the parameter services see them (`crate::param_services`).
    param_store: Arc<Mutex<param_services::Store>>,
    mapping: ServiceMapping,
    range: DiscoveryRange,
    clock: Clock,
    /// Dropped after `inner` (fields drop in order).
    _teardown: Teardown,
}

/// The end of a node, in an order RustDDS accepts: `inner` (the ros2-client
/// node) drops first and tells its spinner to stop; this waits for the
/// spinner thread to end, then lets this last handle on the DDS context go.
/// ros2-client's node and spinner each drop their context handle before their
/// own endpoints (rosout, parameter events, the parameter services); when
/// that handle was the last one, the participant was gone by then and RustDDS
/// logged "Cannot remove Writer/Reader" as an ERROR for every one of them.
/// The `/clock` listener thread of a node with `use_sim_time` (it owns the
/// subscription) is stopped and joined first, the same way.
struct Teardown {
    spinner: Option<std::thread::JoinHandle<()>>,
    clock_listener: Option<(Arc<AtomicBool>, std::thread::JoinHandle<()>)>,
    param_services: Option<(Arc<AtomicBool>, std::thread::JoinHandle<()>)>,
    /// The only strong reference: [`ReaderCount`]s hold weak ones, so they do
    /// not keep the participant up after the node is dropped.
    _context: Arc<Context>,
}

/// Joins `h` if it ends within 2 s (a stuck thread is left behind, not waited for).
fn join_briefly(h: std::thread::JoinHandle<()>) {
    let t0 = std::time::Instant::now();
    while !h.is_finished() && t0.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    if h.is_finished() {
        let _ = h.join();
    }
}

impl Drop for Teardown {
    fn drop(&mut self) {
        for (stop, h) in [self.clock_listener.take(), self.param_services.take()].into_iter().flatten() {
            stop.store(true, Ordering::Release);
            join_briefly(h);
        }
        if let Some(h) = self.spinner.take() {
            join_briefly(h);
        }
    }
}

impl std::fmt::Debug for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Node")
            .field("name", &self.resolver.fully_qualified_node_name())
            .field("domain_id", &self.inner.domain_id())
            .field("service_mapping", &self.mapping)
            .finish()
    }
}

/// How long [`Node::linger`] keeps a finishing node up: ten of RustDDS's fast
/// heartbeat periods (100 ms, while a reader lags), so a sample survives ten
/// lost repair rounds.
pub const LINGER: Duration = Duration::from_secs(1);

impl Node {
    /// Starts node `default_name` in [`names::NAMESPACE`] (both overridable by
    /// `-r __node:=` / `-r __ns:=`), on `domain_id` if given, else on
    /// `$ROS_DOMAIN_ID`, else 0, reaching the peers [`DiscoveryRange`] says
    /// (from the environment).
    ///
    /// Secured (DDS Security) when the environment says so
    /// ([`crate::security::enclave_from_env`]).
    pub fn new(default_name: &str, args: &RosArgs, domain_id: Option<u16>) -> Result<Self> {
        let name = args.node_name.as_deref().unwrap_or(default_name);
        let namespace = args.namespace.as_deref().unwrap_or(names::NAMESPACE);
        let resolver = Resolver::new(namespace, name, &args.remaps)?;
        let enclave =
            crate::security::enclave_from_env(args.enclave.as_deref(), &resolver.fully_qualified_node_name())?;
        Self::create(resolver, args, domain_id, enclave)
    }

    /// [`Node::new`] secured with the enclave in `enclave_dir` whatever the
    /// environment says (tests, tools that hold several identities).
    pub fn new_secured(default_name: &str, args: &RosArgs, domain_id: Option<u16>, enclave_dir: &Path) -> Result<Self> {
        crate::security::check_enclave(enclave_dir)?;
        let name = args.node_name.as_deref().unwrap_or(default_name);
        let namespace = args.namespace.as_deref().unwrap_or(names::NAMESPACE);
        let resolver = Resolver::new(namespace, name, &args.remaps)?;
        Self::create(resolver, args, domain_id, Some(enclave_dir.to_path_buf()))
    }

    fn create(resolver: Resolver, args: &RosArgs, domain_id: Option<u16>, enclave: Option<PathBuf>) -> Result<Self> {
        let params = args.params_for(&resolver.fully_qualified_node_name())?;
        let mapping = service_mapping(&params)?;
        let domain_id = check_domain_id(match domain_id {
            Some(d) => d,
            None => env_domain_id()?,
        })?;
        let range = env_discovery_range()?;
        let make = || -> Result<Context> {
            #[allow(unused_mut)]
            let mut builder = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain_id);
            if range == DiscoveryRange::Localhost {
                builder = builder.with_only_networks([std::net::Ipv4Addr::LOCALHOST]);
            }
            if let Some(dir) = &enclave {
                #[cfg(feature = "security")]
                {
                    // The private key is not password-protected (SROS2's keystores are not).
                    builder = builder.builtin_security(
                        ros2_client::dds::rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                            dir,
                            String::new(),
                        ),
                    );
                }
                #[cfg(not(feature = "security"))]
                let _ = dir; // refused before the first attempt, below
            }
            let participant =
                builder.build().map_err(|e| Error::Create { what: "DDS participant".into(), reason: e.to_string() })?;
            Context::from_domain_participant(participant).map_err(create_err("DDS context"))
        };
        if let (Some(dir), false) = (&enclave, cfg!(feature = "security")) {
            return Err(Error::Create {
                what: "DDS security".into(),
                reason: format!("enclave {}: this build has no security (feature `security`)", dir.display()),
            });
        }
        // RustDDS gives its discovery thread 10 s to start; on a machine busy
        // with a whole graph starting at once that can pass (seen in CI: a
        // recorder of a second graph). Two more tries before the node gives up.
        let mut attempt = 1;
        let context = loop {
            match make() {
                Ok(c) => break c,
                Err(e) if attempt < CREATE_ATTEMPTS => {
                    tracing::warn!(error = %e, attempt, "DDS participant did not start; trying again");
                    std::thread::sleep(Duration::from_millis(500));
                    attempt += 1;
                }
                Err(e) => return Err(e),
            }
        };
        let node_name = NodeName::new(resolver.namespace(), resolver.node_name())
            .map_err(|e| Error::Name { name: resolver.fully_qualified_node_name(), reason: format!("{e:?}") })?;
        let mut inner = context
            // This crate serves the parameter services, on the node's mapping.
            .new_node(node_name, NodeOptions::new().enable_rosout(true).start_parameter_services(false))
            .map_err(|e| Error::Create { what: "node".into(), reason: e.to_string() })?;
        let spinner = inner.spinner().map_err(create_err("node spinner"))?;
        let fqn = resolver.fully_qualified_node_name();
        let spin_thread = std::thread::Builder::new()
            .name(format!("spin {fqn}"))
            .spawn(move || {
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    tracing::warn!(node = %fqn, error = %e, "ros2-client spinner stopped");
                }
            })
            .map_err(|e| Error::Create { what: "spinner thread".into(), reason: e.to_string() })?;
        let secured = enclave.as_ref().map(|d| d.display().to_string());
        tracing::info!(node = %resolver.fully_qualified_node_name(), domain_id, ?mapping, ?range, ?secured, "node started");
        let use_sim_time = params.bool(USE_SIM_TIME_PARAM, false)?;
        let _teardown = Teardown {
            spinner: Some(spin_thread),
            clock_listener: None,
            param_services: None,
            _context: Arc::new(context),
        };
        let param_store = Arc::new(Mutex::new(param_services::Store::new(params.clone())));
        let mut node = Self { inner, resolver, params, param_store, mapping, range, clock: Clock::wall(), _teardown };
        if use_sim_time {
            node.listen_to_clock()?;
        }
        node.serve_parameters()?;
        Ok(node)
    }

    /// The rcl_interfaces parameter services, on a thread of their own.
    fn serve_parameters(&mut self) -> Result<()> {
        let services = param_services::ParamServices {
            list: self.server("~/list_parameters")?,
            get: self.server("~/get_parameters")?,
            types: self.server("~/get_parameter_types")?,
            set: self.server("~/set_parameters")?,
            atomic: self.server("~/set_parameters_atomically")?,
            describe: self.server("~/describe_parameters")?,
            events: self.publisher(param_services::PARAMETER_EVENTS, param_services::events_qos())?,
            store: self.param_store.clone(),
            node: self.fully_qualified_name(),
            clock: self.clock.clone(),
        };
        let stop = Arc::new(AtomicBool::new(false));
        let stop2 = stop.clone();
        let h = std::thread::Builder::new()
            .name(format!("params {}", self.fully_qualified_name()))
            .spawn(move || services.run(&stop2))
            .map_err(|e| Error::Create { what: "parameter services thread".into(), reason: e.to_string() })?;
        self._teardown.param_services = Some((stop, h));
        Ok(())
    }

    /// Makes parameter `name` settable at run time (`ros2 param set`): `setter`
    /// gets each new value of the parameter's type and takes it (`Ok`) or
    /// refuses it with a reason. The node must read the parameter (declare
    /// it) through [`Node::params`] first.
    pub fn settable(
        &self,
        name: &str,
        setter: impl FnMut(&ParamValue) -> std::result::Result<(), String> + Send + 'static,
    ) {
        self.param_store.lock().unwrap_or_else(|e| e.into_inner()).make_settable(name, Box::new(setter));
    }

    /// Keeps the node's participant up for [`LINGER`] before it is dropped,
    /// so reliable writers still repair the last samples a reader lost (a
    /// node that publishes and exits at once takes those samples with it: seen
    /// over a lossy link, a recorder missing the coordinator's last result).
    /// ros2-client's publishers have no `wait_for_acknowledgments`, so this is
    /// a fixed time, like Cyclone DDS's `WriterLingerDuration` (1 s).
    pub fn linger(&self) {
        std::thread::sleep(LINGER);
    }

    /// Names resolved for this node.
    pub fn resolver(&self) -> &Resolver {
        &self.resolver
    }

    /// `/namespace/name`.
    pub fn fully_qualified_name(&self) -> String {
        self.resolver.fully_qualified_node_name()
    }

    /// The node's parameters (files and `-p` overrides).
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The service mapping [`SERVICE_MAPPING_PARAM`] chose.
    pub fn service_mapping(&self) -> ServiceMapping {
        self.mapping
    }

    /// The peers this node's participant reaches (from the environment).
    pub fn discovery_range(&self) -> DiscoveryRange {
        self.range
    }

    /// The node's clock ([`crate::clock`]): wall time, or with
    /// `use_sim_time:=true` the latest `/clock`. Clones share the time.
    pub fn clock(&self) -> Clock {
        self.clock.clone()
    }

    /// `use_sim_time`: a thread takes every `/clock` sample into the node's clock.
    fn listen_to_clock(&mut self) -> Result<()> {
        self.clock = Clock::sim();
        let sub = self.subscription::<ClockMsg>(names::CLOCK, qos::clock())?;
        let (clock, stop) = (self.clock.clone(), Arc::new(AtomicBool::new(false)));
        let stop2 = stop.clone();
        let h = std::thread::Builder::new()
            .name(format!("clock {}", self.fully_qualified_name()))
            .spawn(move || {
                while !stop2.load(Ordering::Acquire) {
                    let got =
                        futures::executor::block_on(crate::timer::with_timeout(Duration::from_millis(200), sub.recv()));
                    if let Some(Ok((m, _))) = got {
                        clock.advance_to(&m.clock);
                    }
                }
            })
            .map_err(|e| Error::Create { what: "clock thread".into(), reason: e.to_string() })?;
        self._teardown.clock_listener = Some((stop, h));
        Ok(())
    }

    /// The DDS domain.
    pub fn domain_id(&self) -> u16 {
        self.inner.domain_id()
    }

    /// The underlying ros2-client node, for what this wrapper does not cover.
    pub fn ros2(&mut self) -> &mut ros2_client::Node {
        &mut self.inner
    }

    /// `name` resolved for this node (namespace, remaps), as text and as a ros2-client name.
    pub(crate) fn ros_name(&self, name: &str) -> Result<(String, Name)> {
        let resolved = self.resolver.resolve(name)?;
        let ros =
            Name::parse(&resolved).map_err(|e| Error::Name { name: resolved.clone(), reason: format!("{e:?}") })?;
        Ok((resolved, ros))
    }

    fn topic<T: RosMessage>(
        &mut self,
        name: &str,
        qos: &QosProfile,
    ) -> Result<(String, ros2_client::dds::rustdds::Topic)> {
        let (resolved, ros) = self.ros_name(name)?;
        let topic = self
            .inner
            .create_topic(&ros, message_type::<T>()?, qos)
            .map_err(create_err(format!("topic {resolved}")))?;
        Ok((format!("rt{resolved}"), topic))
    }

    /// A publisher of `T` on `name` (resolved against namespace and remaps).
    pub fn publisher<T: RosMessage>(&mut self, name: &str, qos: QosProfile) -> Result<Publisher<T>> {
        let (topic_name, topic) = self.topic::<T>(name, &qos)?;
        let inner =
            self.inner.create_publisher(&topic, Some(qos)).map_err(create_err(format!("publisher {topic_name}")))?;
        Ok(Publisher { inner, topic: topic_name })
    }

    /// A subscription to `T` on `name`.
    pub fn subscription<T: RosMessage + 'static>(&mut self, name: &str, qos: QosProfile) -> Result<Subscription<T>> {
        let (topic_name, topic) = self.topic::<T>(name, &qos)?;
        let inner = self
            .inner
            .create_subscription(&topic, Some(qos))
            .map_err(create_err(format!("subscription {topic_name}")))?;
        Ok(Subscription { inner, topic: topic_name, malformed: Malformed::default() })
    }

    /// A service server for `Req`/`Resp` on `name`, with the node's service mapping.
    pub fn server<Req, Resp>(&mut self, name: &str) -> Result<Server<Req, Resp>>
    where
        Req: RosMessage + Clone + 'static,
        Resp: RosMessage + 'static,
    {
        let (resolved, ros) = self.ros_name(name)?;
        let inner = self
            .inner
            .create_server(
                self.mapping,
                &ros,
                &service_type::<Req, Resp>()?,
                crate::qos::services(),
                crate::qos::services(),
            )
            .map_err(create_err(format!("service server {resolved}")))?;
        Ok(Server { inner, service: resolved, malformed: Malformed::default() })
    }

    /// A service client for `Req`/`Resp` on `name`, with the node's service mapping.
    pub fn client<Req, Resp>(&mut self, name: &str) -> Result<Client<Req, Resp>>
    where
        Req: RosMessage + Clone + 'static,
        Resp: RosMessage + 'static,
    {
        let (resolved, ros) = self.ros_name(name)?;
        let inner = self
            .inner
            .create_client(
                self.mapping,
                &ros,
                &service_type::<Req, Resp>()?,
                crate::qos::services(),
                crate::qos::services(),
            )
            .map_err(create_err(format!("service client {resolved}")))?;
        Ok(Client { inner, service: resolved })
    }
}

/// The largest DDS domain id whose RTPS ports (7400 + 250 x domain + offsets,
/// DDSI-RTPS 9.6.1.1) fit in 16 bits; rcl and the ROS 2 docs name the same bound.
pub const MAX_DOMAIN_ID: u16 = 232;

/// `domain` if its ports exist, else a clear error (RustDDS would fail to bind, or wrap).
fn check_domain_id(domain: u16) -> Result<u16> {
    if domain > MAX_DOMAIN_ID {
        return Err(Error::Param {
            name: "ROS_DOMAIN_ID".into(),
            reason: format!("{domain} is above {MAX_DOMAIN_ID}: its RTPS ports would not fit in 16 bits"),
        });
    }
    Ok(domain)
}

fn env_domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => s
            .trim()
            .parse()
            .map_err(|_| Error::Param { name: "ROS_DOMAIN_ID".into(), reason: format!("`{s}` is not a domain id") }),
    }
}

/// A typed publisher.
pub struct Publisher<T: RosMessage> {
    inner: ros2_client::Publisher<T>,
    topic: String,
}

impl<T: RosMessage> std::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Publisher").field("topic", &self.topic).finish()
    }
}

impl<T: RosMessage> Publisher<T> {
    /// Publishes; a reliable writer with a full window waits up to the profile's limit.
    pub fn publish(&self, msg: T) -> Result<()> {
        self.inner.publish(msg).map_err(|e| Error::Write { topic: self.topic.clone(), reason: e.to_string() })
    }

    /// Publishes without blocking the executor while the window is full.
    pub async fn publish_async(&self, msg: T) -> Result<()> {
        self.inner
            .async_publish(msg)
            .await
            .map_err(|e| Error::Write { topic: self.topic.clone(), reason: e.to_string() })
    }

    /// The DDS topic name (`rt/...`).
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Matched subscriptions.
    pub fn subscription_count(&self, node: &Node) -> usize {
        self.inner.get_subscription_count(&node.inner)
    }

    /// A count of the readers on this topic, for code that does not hold the node.
    pub fn reader_count(&self, node: &Node) -> ReaderCount {
        ReaderCount { context: Arc::downgrade(&node._teardown._context), topic: self.topic.clone() }
    }

    /// Waits until at least one subscription has matched.
    pub async fn wait_for_subscription(&self, node: &Node) {
        self.inner.wait_for_subscription(&node.inner).await
    }
}

/// The readers other participants have on one topic, as discovery knows them
/// (so a reader of any vendor, a recorder or `ros2 topic echo` included),
/// counted on demand without holding the node up.
#[derive(Clone)]
pub struct ReaderCount {
    context: std::sync::Weak<Context>,
    /// DDS name (`rt/...`).
    topic: String,
}

impl std::fmt::Debug for ReaderCount {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReaderCount").field("topic", &self.topic).finish()
    }
}

impl ReaderCount {
    /// The readers discovered on the topic now; `None` once the node is gone.
    pub fn get(&self) -> Option<usize> {
        let context = self.context.upgrade()?;
        let readers = context.domain_participant().discovered_readers();
        Some(readers.iter().filter(|r| r.subscription_topic_data.topic_name == self.topic).count())
    }
}

/// A typed subscription that counts and skips malformed samples.
pub struct Subscription<T> {
    inner: ros2_client::Subscription<T>,
    topic: String,
    malformed: Malformed,
}

impl<T> std::fmt::Debug for Subscription<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Subscription").field("topic", &self.topic).field("malformed", &self.malformed.get()).finish()
    }
}

impl<T: RosMessage + 'static> Subscription<T> {
    /// The next well-formed sample.
    pub async fn recv(&self) -> Result<(T, MessageInfo)> {
        loop {
            match self.inner.async_take().await {
                Ok(v) => return Ok(v),
                Err(e) => {
                    if let Some(e) = self.malformed.filter(&self.topic, e) {
                        return Err(e);
                    }
                }
            }
        }
    }

    /// The next well-formed sample if one is waiting.
    pub fn try_recv(&self) -> Result<Option<(T, MessageInfo)>> {
        loop {
            match self.inner.take() {
                Ok(v) => return Ok(v),
                Err(e) => {
                    if let Some(e) = self.malformed.filter(&self.topic, e) {
                        return Err(e);
                    }
                }
            }
        }
    }

    /// Samples dropped because they did not decode.
    pub fn malformed(&self) -> u64 {
        self.malformed.get()
    }

    /// The DDS topic name (`rt/...`).
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// Matched publishers.
    pub fn publisher_count(&self, node: &Node) -> usize {
        self.inner.get_publisher_count(&node.inner)
    }

    /// Waits until at least one publisher has matched.
    pub async fn wait_for_publisher(&self, node: &Node) {
        self.inner.wait_for_publisher(&node.inner).await
    }
}

/// A typed service server that counts and skips malformed requests.
pub struct Server<Req: RosMessage + Clone + 'static, Resp: RosMessage + 'static> {
    inner: ros2_client::Server<Ros<Req>, Ros<Resp>>,
    service: String,
    malformed: Malformed,
}

impl<Req: RosMessage + Clone + 'static, Resp: RosMessage + 'static> std::fmt::Debug for Server<Req, Resp> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Server").field("service", &self.service).field("malformed", &self.malformed.get()).finish()
    }
}

impl<Req: RosMessage + Clone + 'static, Resp: RosMessage + 'static> Server<Req, Resp> {
    /// The next well-formed request.
    pub async fn recv(&self) -> Result<(RmwRequestId, Req)> {
        loop {
            match self.inner.async_receive_request().await {
                Ok((id, Ros(req))) => return Ok((id, req)),
                Err(e) => {
                    if let Some(e) = self.malformed.filter(&self.service, e) {
                        return Err(e);
                    }
                }
            }
        }
    }

    /// Answers request `id`.
    pub async fn respond(&self, id: RmwRequestId, resp: Resp) -> Result<()> {
        self.inner
            .async_send_response(id, Ros(resp))
            .await
            .map_err(|e| Error::Write { topic: self.service.clone(), reason: e.to_string() })
    }

    /// Answers every request with `handler`, until an error that is not a malformed request.
    pub async fn serve(&self, mut handler: impl FnMut(Req) -> Resp) -> Result<()> {
        loop {
            let (id, req) = self.recv().await?;
            self.respond(id, handler(req)).await?;
        }
    }

    /// Requests dropped because they did not decode.
    pub fn malformed(&self) -> u64 {
        self.malformed.get()
    }
}

/// A typed service client.
pub struct Client<Req: RosMessage + Clone + 'static, Resp: RosMessage + 'static> {
    inner: ros2_client::Client<Ros<Req>, Ros<Resp>>,
    service: String,
}

impl<Req: RosMessage + Clone + 'static, Resp: RosMessage + 'static> std::fmt::Debug for Client<Req, Resp> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client").field("service", &self.service).finish()
    }
}

impl<Req: RosMessage + Clone + 'static, Resp: RosMessage + 'static> Client<Req, Resp> {
    /// Calls the service and waits up to `timeout` for the response.
    pub async fn call(&self, req: Req, timeout: Duration) -> Result<Resp> {
        match with_timeout(timeout, self.inner.async_call_service(Ros(req))).await {
            Some(Ok(Ros(resp))) => Ok(resp),
            Some(Err(e)) => Err(Error::Read { topic: self.service.clone(), reason: e.to_string() }),
            None => Err(Error::Timeout { service: self.service.clone(), timeout_ms: timeout.as_millis() }),
        }
    }

    /// Waits up to `timeout` until a server has matched both request and reply topics.
    pub async fn wait_for_service(&self, node: &Node, timeout: Duration) -> Result<()> {
        with_timeout(timeout, self.inner.wait_for_service(&node.inner))
            .await
            .ok_or_else(|| Error::Timeout { service: self.service.clone(), timeout_ms: timeout.as_millis() })
    }

    /// Blocking [`Client::wait_for_service`] for up to `total`, in 2 s rounds
    /// (so a caller's log shows progress and a late server is still found).
    pub fn wait_ready(&self, node: &Node, total: Duration) -> Result<()> {
        let t0 = std::time::Instant::now();
        loop {
            let round = total.saturating_sub(t0.elapsed()).min(Duration::from_secs(2));
            if futures::executor::block_on(self.wait_for_service(node, round)).is_ok() {
                return Ok(());
            }
            if t0.elapsed() >= total {
                return Err(Error::Timeout { service: self.service.clone(), timeout_ms: total.as_millis() });
            }
        }
    }

    /// Blocking call of an idempotent service, sent up to `attempts` times
    /// with `timeout` each: a request written before discovery matched the
    /// server on both topics is lost, and repeating it is harmless. Only for
    /// services whose repeat is harmless (reset, engage, switch, act).
    pub fn call_idempotent(&self, req: Req, timeout: Duration, attempts: usize) -> Result<Resp> {
        let mut last = None;
        for _ in 0..attempts.max(1) {
            match futures::executor::block_on(self.call(req.clone(), timeout)) {
                Ok(r) => return Ok(r),
                Err(e) => last = Some(e),
            }
        }
        Err(last.unwrap_or(Error::Timeout { service: self.service.clone(), timeout_ms: 0 }))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;
    use crl_msgs::crl_msgs::{msg, srv};

    #[test]
    fn type_names_map_to_ros2_client_names() {
        assert_eq!(message_type::<msg::Observation>().unwrap().dds_msg_type(), "crl_msgs::msg::dds_::Observation_");
        let s = service_type::<srv::SwitchTask_Request, srv::SwitchTask_Response>().unwrap();
        assert_eq!((s.package_name(), s.type_name()), ("crl_msgs", "SwitchTask"));
        assert!(service_type::<srv::SwitchTask_Request, srv::Act_Response>().is_err());
        assert!(message_type::<srv::Act_Request>().is_err());
    }

    #[test]
    fn domain_ids_past_the_port_space_are_refused() {
        assert_eq!(check_domain_id(0).unwrap(), 0);
        assert_eq!(check_domain_id(MAX_DOMAIN_ID).unwrap(), 232);
        let e = check_domain_id(233).unwrap_err().to_string();
        assert!(e.contains("ROS_DOMAIN_ID") && e.contains("233") && e.contains("232"), "{e}");
        let e = Node::new("domain_check", &RosArgs::default(), Some(240)).unwrap_err().to_string();
        assert!(e.contains("240"), "{e}");
    }

    #[test]
    fn discovery_range_from_the_ros2_variables() {
        use DiscoveryRange::{Localhost, Subnet};
        assert_eq!(discovery_range(None, None).unwrap(), Subnet);
        assert_eq!(discovery_range(Some("SYSTEM_DEFAULT"), Some("0")).unwrap(), Subnet);
        assert_eq!(discovery_range(Some("SUBNET"), Some("")).unwrap(), Subnet);
        assert_eq!(discovery_range(Some("LOCALHOST"), None).unwrap(), Localhost);
        assert_eq!(discovery_range(None, Some("1")).unwrap(), Localhost);
        assert_eq!(discovery_range(Some("SUBNET"), Some("1")).unwrap(), Localhost, "either asks for localhost");
        let e = discovery_range(Some("OFF"), None).unwrap_err().to_string();
        assert!(e.contains("ROS_AUTOMATIC_DISCOVERY_RANGE") && e.contains("OFF"), "{e}");
        assert!(discovery_range(None, Some("yes")).is_err());
    }

    #[test]
    fn service_mapping_parameter() {
        let p = |s: &str| RosArgs::parse(s.split_whitespace()).unwrap().params_for("/crl/n").unwrap();
        assert_eq!(service_mapping(&p("")).unwrap(), ServiceMapping::Cyclone);
        assert_eq!(service_mapping(&p("--ros-args -p service_mapping:=enhanced")).unwrap(), ServiceMapping::Enhanced);
        let e = service_mapping(&p("--ros-args -p service_mapping:=zenoh")).unwrap_err().to_string();
        assert!(e.contains("`service_mapping`") && e.contains("zenoh"), "{e}");
    }
}

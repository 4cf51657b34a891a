//! A node's parameters as ROS 2 tools reach them: rcl_interfaces'
//! `~/list_parameters`, `get_parameters`, `get_parameter_types`,
//! `set_parameters`, `set_parameters_atomically` and `describe_parameters`,
//! on the node's own service mapping (so `ros2 param list/get/set/describe`
//! works over rmw_cyclonedds as well as Fast DDS; ros2-client's own
//! parameter services, which it puts on the Fast DDS mapping only and which
//! know nothing of these parameters, are switched off), and
//! `/parameter_events` when a value changes.
//!
//! What a node reads through [`crate::Params`] is what it declares (with the
//! value it got, its default where unset). Parameters are read-only, set at
//! start, unless the node makes one settable ([`crate::Node::settable`]) with
//! a callback that takes the new value or refuses it. As rclcpp: a name the
//! node did not declare is refused on `set` and makes `get`, `get_types`
//! and `describe` answer nothing; a value of another type is refused;
//! `set_parameters_atomically` sets all or none.

use std::collections::BTreeMap;
use std::future::Future;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crl_msgs::rcl_interfaces::msg::{
    ListParametersResult, Parameter, ParameterDescriptor, ParameterEvent, ParameterType, ParameterValue,
    SetParametersResult,
};
use crl_msgs::rcl_interfaces::srv::{
    DescribeParameters_Request, DescribeParameters_Response, GetParameterTypes_Request, GetParameterTypes_Response,
    GetParameters_Request, GetParameters_Response, ListParameters_Request, ListParameters_Response,
    SetParametersAtomically_Request, SetParametersAtomically_Response, SetParameters_Request, SetParameters_Response,
};

use crate::node::{Publisher, RmwRequestId, Server};
use crate::ros_args::{ParamValue, Params};
use crate::{qos, Clock, Result};

/// A settable parameter's callback: takes the new value (already of the
/// parameter's type) or refuses it with a reason.
pub type Setter = Box<dyn FnMut(&ParamValue) -> std::result::Result<(), String> + Send>;

/// The node's parameters and which of them may be set.
pub(crate) struct Store {
    params: Params,
    settable: BTreeMap<String, Setter>,
}

impl Store {
    pub(crate) fn new(params: Params) -> Self {
        Self { params, settable: BTreeMap::new() }
    }

    pub(crate) fn make_settable(&mut self, name: &str, setter: Setter) {
        self.settable.insert(name.to_string(), setter);
    }
}

/// rcl_interfaces' type number of a value.
fn type_of(v: &ParamValue) -> u8 {
    match v {
        ParamValue::Bool(_) => ParameterType::PARAMETER_BOOL,
        ParamValue::Integer(_) => ParameterType::PARAMETER_INTEGER,
        ParamValue::Double(_) => ParameterType::PARAMETER_DOUBLE,
        ParamValue::String(_) => ParameterType::PARAMETER_STRING,
        ParamValue::BoolArray(_) => ParameterType::PARAMETER_BOOL_ARRAY,
        ParamValue::IntegerArray(_) => ParameterType::PARAMETER_INTEGER_ARRAY,
        ParamValue::DoubleArray(_) => ParameterType::PARAMETER_DOUBLE_ARRAY,
        ParamValue::StringArray(_) => ParameterType::PARAMETER_STRING_ARRAY,
    }
}

/// A value as rcl_interfaces carries it.
pub fn to_msg(v: &ParamValue) -> ParameterValue {
    let mut m = ParameterValue { r#type: type_of(v), ..Default::default() };
    match v {
        ParamValue::Bool(b) => m.bool_value = *b,
        ParamValue::Integer(i) => m.integer_value = *i,
        ParamValue::Double(d) => m.double_value = *d,
        ParamValue::String(s) => m.string_value = s.clone(),
        ParamValue::BoolArray(a) => m.bool_array_value = a.clone(),
        ParamValue::IntegerArray(a) => m.integer_array_value = a.clone(),
        ParamValue::DoubleArray(a) => m.double_array_value = a.clone(),
        ParamValue::StringArray(a) => m.string_array_value = a.clone(),
    }
    m
}

/// A value from rcl_interfaces (`None`: not set).
pub fn from_msg(m: &ParameterValue) -> std::result::Result<Option<ParamValue>, String> {
    Ok(Some(match m.r#type {
        ParameterType::PARAMETER_NOT_SET => return Ok(None),
        ParameterType::PARAMETER_BOOL => ParamValue::Bool(m.bool_value),
        ParameterType::PARAMETER_INTEGER => ParamValue::Integer(m.integer_value),
        ParameterType::PARAMETER_DOUBLE => ParamValue::Double(m.double_value),
        ParameterType::PARAMETER_STRING => ParamValue::String(m.string_value.clone()),
        ParameterType::PARAMETER_BOOL_ARRAY => ParamValue::BoolArray(m.bool_array_value.clone()),
        ParameterType::PARAMETER_INTEGER_ARRAY => ParamValue::IntegerArray(m.integer_array_value.clone()),
        ParameterType::PARAMETER_DOUBLE_ARRAY => ParamValue::DoubleArray(m.double_array_value.clone()),
        ParameterType::PARAMETER_STRING_ARRAY => ParamValue::StringArray(m.string_array_value.clone()),
        ParameterType::PARAMETER_BYTE_ARRAY => return Err("byte array parameters are not supported".into()),
        t => return Err(format!("unknown parameter type {t}")),
    }))
}

/// `list_parameters`: the names under `prefixes` (all without any), at most
/// `depth` levels below them (`.` separates levels; 0: any depth), and the
/// prefixes of the names listed.
fn list(declared: &BTreeMap<String, ParamValue>, req: &ListParameters_Request) -> ListParametersResult {
    let deep_enough = |rest: &str| {
        req.depth == ListParameters_Request::DEPTH_RECURSIVE || (rest.matches('.').count() as u64) < req.depth
    };
    let mut names = Vec::new();
    let mut prefixes = std::collections::BTreeSet::new();
    for name in declared.keys() {
        let listed = if req.prefixes.is_empty() {
            deep_enough(name)
        } else {
            req.prefixes.iter().any(|p| {
                name == p || name.strip_prefix(p.as_str()).and_then(|r| r.strip_prefix('.')).is_some_and(deep_enough)
            })
        };
        if listed {
            if let Some((prefix, _)) = name.rsplit_once('.') {
                prefixes.insert(prefix.to_string());
            }
            names.push(name.clone());
        }
    }
    ListParametersResult { names, prefixes: prefixes.into_iter().collect() }
}

/// Checks one `set` against the store without applying it: the value to set.
fn check(store: &Store, p: &Parameter) -> std::result::Result<ParamValue, String> {
    let declared = store.params.declared();
    let Some(current) = declared.get(&p.name) else {
        return Err(format!("parameter '{}' cannot be set because it was not declared", p.name));
    };
    if !store.settable.contains_key(&p.name) {
        return Err(format!("parameter '{}' is read-only: it is set when the node starts", p.name));
    }
    let Some(v) = from_msg(&p.value)? else {
        return Err(format!("parameter '{}' cannot be unset", p.name));
    };
    if type_of(&v) != type_of(current) {
        return Err(format!(
            "Wrong parameter type, parameter {{{}}} is of type {{{}}}, setting it to {{{}}} is not allowed.",
            p.name,
            current.type_name(),
            v.type_name()
        ));
    }
    Ok(v)
}

fn result(r: std::result::Result<(), String>) -> SetParametersResult {
    match r {
        Ok(()) => SetParametersResult { successful: true, reason: String::new() },
        Err(reason) => SetParametersResult { successful: false, reason },
    }
}

enum Request {
    List(RmwRequestId, ListParameters_Request),
    Get(RmwRequestId, GetParameters_Request),
    Types(RmwRequestId, GetParameterTypes_Request),
    Set(RmwRequestId, SetParameters_Request),
    Atomic(RmwRequestId, SetParametersAtomically_Request),
    Describe(RmwRequestId, DescribeParameters_Request),
}

/// The six services and the event publisher of one node.
pub(crate) struct ParamServices {
    pub(crate) list: Server<ListParameters_Request, ListParameters_Response>,
    pub(crate) get: Server<GetParameters_Request, GetParameters_Response>,
    pub(crate) types: Server<GetParameterTypes_Request, GetParameterTypes_Response>,
    pub(crate) set: Server<SetParameters_Request, SetParameters_Response>,
    pub(crate) atomic: Server<SetParametersAtomically_Request, SetParametersAtomically_Response>,
    pub(crate) describe: Server<DescribeParameters_Request, DescribeParameters_Response>,
    pub(crate) events: Publisher<ParameterEvent>,
    pub(crate) store: Arc<Mutex<Store>>,
    pub(crate) node: String,
    pub(crate) clock: Clock,
}

type Next<'a> = Pin<Box<dyn Future<Output = Result<Request>> + 'a>>;

/// The name of the topic parameter changes go to.
pub(crate) const PARAMETER_EVENTS: &str = "/parameter_events";

/// `/parameter_events`' profile: reliable, volatile (rmw_qos_profile_parameter_events keeps 1000).
pub(crate) fn events_qos() -> crate::QosProfile {
    qos::control()
}

impl ParamServices {
    /// Serves until `stop` (one thread for all six).
    pub(crate) fn run(self, stop: &AtomicBool) {
        while !stop.load(Ordering::Acquire) {
            let next: Vec<Next<'_>> = vec![
                Box::pin(async { self.list.recv().await.map(|(i, r)| Request::List(i, r)) }),
                Box::pin(async { self.get.recv().await.map(|(i, r)| Request::Get(i, r)) }),
                Box::pin(async { self.types.recv().await.map(|(i, r)| Request::Types(i, r)) }),
                Box::pin(async { self.set.recv().await.map(|(i, r)| Request::Set(i, r)) }),
                Box::pin(async { self.atomic.recv().await.map(|(i, r)| Request::Atomic(i, r)) }),
                Box::pin(async { self.describe.recv().await.map(|(i, r)| Request::Describe(i, r)) }),
            ];
            let got = futures::executor::block_on(crate::timer::with_timeout(
                Duration::from_millis(200),
                futures::future::select_all(next),
            ));
            match got {
                None => {}
                Some((Ok(req), _, _)) => {
                    if let Err(e) = self.answer(req) {
                        tracing::warn!(node = %self.node, error = %e, "parameter service response failed");
                    }
                }
                Some((Err(e), _, _)) => tracing::warn!(node = %self.node, error = %e, "parameter service request"),
            }
        }
    }

    fn answer(&self, req: Request) -> Result<()> {
        use futures::executor::block_on as block;
        let mut store = self.store.lock().unwrap_or_else(|e| e.into_inner());
        let declared = store.params.declared();
        // rclcpp answers nothing when one of the names was not declared.
        let all_known = |names: &[String]| names.iter().all(|n| declared.contains_key(n));
        match req {
            Request::List(id, r) => {
                block(self.list.respond(id, ListParameters_Response { result: list(&declared, &r) }))
            }
            Request::Get(id, r) => {
                let values = if all_known(&r.names) {
                    r.names.iter().map(|n| to_msg(&declared[n])).collect()
                } else {
                    Vec::new()
                };
                block(self.get.respond(id, GetParameters_Response { values }))
            }
            Request::Types(id, r) => {
                let types = if all_known(&r.names) {
                    r.names.iter().map(|n| type_of(&declared[n])).collect()
                } else {
                    Vec::new()
                };
                block(self.types.respond(id, GetParameterTypes_Response { types }))
            }
            Request::Describe(id, r) => {
                let descriptors = if all_known(&r.names) {
                    r.names
                        .iter()
                        .map(|n| ParameterDescriptor {
                            name: n.clone(),
                            r#type: type_of(&declared[n]),
                            read_only: !store.settable.contains_key(n),
                            ..Default::default()
                        })
                        .collect()
                } else {
                    Vec::new()
                };
                block(self.describe.respond(id, DescribeParameters_Response { descriptors }))
            }
            Request::Set(id, r) => {
                let mut results = Vec::with_capacity(r.parameters.len());
                let mut changed = Vec::new();
                for p in &r.parameters {
                    let outcome = check(&store, p).and_then(|v| apply(&mut store, &p.name, v));
                    if outcome.is_ok() {
                        changed.push(p.clone());
                    }
                    results.push(result(outcome));
                }
                drop(store);
                self.publish_changes(changed);
                block(self.set.respond(id, SetParameters_Response { results }))
            }
            Request::Atomic(id, r) => {
                let checked: std::result::Result<Vec<ParamValue>, String> =
                    r.parameters.iter().map(|p| check(&store, p)).collect();
                let outcome = checked.and_then(|values| {
                    // Every callback first (each may refuse), then every value.
                    let before: Vec<ParamValue> = r.parameters.iter().map(|p| declared[&p.name].clone()).collect();
                    for (k, (p, v)) in r.parameters.iter().zip(&values).enumerate() {
                        if let Err(e) = apply(&mut store, &p.name, v.clone()) {
                            // Put back the ones already taken.
                            for (q, old) in r.parameters.iter().zip(&before).take(k) {
                                let _ = apply(&mut store, &q.name, old.clone());
                            }
                            return Err(e);
                        }
                    }
                    Ok(())
                });
                let ok = outcome.is_ok();
                drop(store);
                if ok {
                    self.publish_changes(r.parameters.clone());
                }
                block(self.atomic.respond(id, SetParametersAtomically_Response { result: result(outcome) }))
            }
        }
    }

    fn publish_changes(&self, changed: Vec<Parameter>) {
        if changed.is_empty() {
            return;
        }
        let ev = ParameterEvent {
            stamp: self.clock.now(),
            node: self.node.clone(),
            new_parameters: Vec::new(),
            changed_parameters: changed,
            deleted_parameters: Vec::new(),
        };
        if let Err(e) = self.events.publish(ev) {
            tracing::warn!(node = %self.node, error = %e, "/parameter_events publish failed");
        }
    }
}

/// Runs the parameter's callback, then records the value.
fn apply(store: &mut Store, name: &str, v: ParamValue) -> std::result::Result<(), String> {
    let setter = store.settable.get_mut(name).ok_or_else(|| format!("parameter '{name}' is read-only"))?;
    setter(&v)?;
    tracing::info!(parameter = name, value = ?v, "parameter set");
    store.params.update(name, v);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn declared(names: &[&str]) -> BTreeMap<String, ParamValue> {
        names.iter().map(|n| (n.to_string(), ParamValue::Bool(true))).collect()
    }

    #[test]
    fn listing_follows_prefixes_and_depth() {
        let d = declared(&["a", "b.c", "b.d.e", "f"]);
        let req = |prefixes: &[&str], depth: u64| ListParameters_Request {
            prefixes: prefixes.iter().map(|s| s.to_string()).collect(),
            depth,
        };
        let r = list(&d, &req(&[], 0));
        assert_eq!(r.names, ["a", "b.c", "b.d.e", "f"]);
        assert_eq!(r.prefixes, ["b", "b.d"]);
        assert_eq!(list(&d, &req(&[], 1)).names, ["a", "f"]);
        assert_eq!(list(&d, &req(&["b"], 1)).names, ["b.c"]);
        assert_eq!(list(&d, &req(&["b"], 0)).names, ["b.c", "b.d.e"]);
        assert!(list(&d, &req(&["x"], 0)).names.is_empty());
    }

    #[test]
    fn values_go_to_rcl_interfaces_and_back() {
        for v in [
            ParamValue::Bool(true),
            ParamValue::Integer(-3),
            ParamValue::Double(0.25),
            ParamValue::String("reach".into()),
            ParamValue::BoolArray(vec![true, false]),
            ParamValue::IntegerArray(vec![1, 2]),
            ParamValue::DoubleArray(vec![0.5]),
            ParamValue::StringArray(vec!["a".into()]),
        ] {
            assert_eq!(from_msg(&to_msg(&v)).unwrap(), Some(v));
        }
        assert_eq!(from_msg(&ParameterValue::default()).unwrap(), None);
        let bytes = ParameterValue { r#type: ParameterType::PARAMETER_BYTE_ARRAY, ..Default::default() };
        assert!(from_msg(&bytes).is_err());
    }
}

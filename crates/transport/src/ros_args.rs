//! `--ros-args` parsing, as `rcl` does it, in two stages: [`RosArgs::parse`]
//! reads the command line (raw), [`RosArgs::params_for`] loads the parameter
//! files and overrides that apply to one node into typed [`Params`]
//! (resolved).
//!
//! Supported inside `--ros-args ... [--]` (several sections are allowed):
//! `-p/--param [node:]name:=value` (value parsed as YAML), `--params-file FILE`
//! (ROS 2 format `node: {ros__parameters: {...}}`, `/**` and `*` wildcards,
//! namespaced keys, nested maps flattened with `.`), `-r/--remap
//! [node:]from:=to`, `-r __ns:=/x`, `-r __node:=name` (or `__name`), and
//! `--log-level LEVEL`. Anything else is an error naming the argument.
//! Arguments outside the sections are returned untouched for the node's own
//! command-line parser.

use crate::error::{Error, Result};
use crate::names::Remap;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A ROS 2 parameter value (the types `rcl_interfaces/ParameterValue` carries,
/// except byte arrays).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS 2 type name of the value, for error messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::Bool(_) => "bool",
            Self::Integer(_) => "integer",
            Self::Double(_) => "double",
            Self::String(_) => "string",
            Self::BoolArray(_) => "bool array",
            Self::IntegerArray(_) => "integer array",
            Self::DoubleArray(_) => "double array",
            Self::StringArray(_) => "string array",
        }
    }

    /// Parses a command-line value as YAML, as `rcl` does (`1` is an integer,
    /// `1.0` a double, `true` a bool, `[a, b]` a string array, `'1'` a string).
    pub fn parse(text: &str) -> std::result::Result<Self, String> {
        let v: serde_yaml_ng::Value = serde_yaml_ng::from_str(text).map_err(|e| format!("not YAML: {e}"))?;
        Self::from_yaml(&v)
    }

    /// Converts a YAML scalar or homogeneous sequence.
    pub fn from_yaml(v: &serde_yaml_ng::Value) -> std::result::Result<Self, String> {
        use serde_yaml_ng::Value as Y;
        Ok(match v {
            Y::Bool(b) => Self::Bool(*b),
            Y::Number(n) => match n.as_i64() {
                Some(i) => Self::Integer(i),
                None => Self::Double(n.as_f64().ok_or_else(|| format!("number {n} out of range"))?),
            },
            Y::String(s) => Self::String(s.clone()),
            Y::Sequence(items) => {
                let scalars = items.iter().map(Self::from_yaml).collect::<std::result::Result<Vec<_>, _>>()?;
                Self::array(scalars)?
            }
            Y::Null => return Err("null is not a parameter value".into()),
            Y::Mapping(_) => return Err("a mapping is not a parameter value".into()),
            Y::Tagged(t) => return Err(format!("tagged YAML value {} is not supported", t.tag)),
        })
    }

    fn array(items: Vec<Self>) -> std::result::Result<Self, String> {
        let Some(first) = items.first() else {
            // Untyped; the typed getters accept an empty array of any type.
            return Ok(Self::StringArray(Vec::new()));
        };
        let mismatch =
            |i: &Self| format!("arrays must have one element type: {} and {}", first.type_name(), i.type_name());
        macro_rules! collect {
            ($variant:ident, $array:ident) => {
                items
                    .iter()
                    .map(|i| match i {
                        Self::$variant(x) => Ok(x.clone()),
                        other => Err(mismatch(other)),
                    })
                    .collect::<std::result::Result<Vec<_>, _>>()
                    .map(Self::$array)
            };
        }
        match first {
            Self::Bool(_) => collect!(Bool, BoolArray),
            Self::Integer(_) => collect!(Integer, IntegerArray),
            Self::Double(_) => collect!(Double, DoubleArray),
            Self::String(_) => collect!(String, StringArray),
            _ => Err("nested arrays are not parameter values".into()),
        }
    }

    fn is_empty_array(&self) -> bool {
        match self {
            Self::BoolArray(v) => v.is_empty(),
            Self::IntegerArray(v) => v.is_empty(),
            Self::DoubleArray(v) => v.is_empty(),
            Self::StringArray(v) => v.is_empty(),
            _ => false,
        }
    }
}

/// One `-p [node:]name:=value`.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamOverride {
    /// Applies only to this node name (`-p node:name:=value`); `None`: every node.
    pub node: Option<String>,
    pub name: String,
    pub value: ParamValue,
}

/// The ROS arguments of a command line, before they are applied to a node.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// Arguments outside `--ros-args` sections (for the node's own parser), in order.
    pub user_args: Vec<String>,
    /// `-p` overrides in order; they win over parameter files.
    pub params: Vec<ParamOverride>,
    /// `--params-file` paths in order; a later file wins over an earlier one.
    pub params_files: Vec<PathBuf>,
    /// `-r from:=to` rules in order.
    pub remaps: Vec<Remap>,
    /// `-r __ns:=/x`.
    pub namespace: Option<String>,
    /// `-r __node:=name`.
    pub node_name: Option<String>,
    /// `--log-level LEVEL`.
    pub log_level: Option<String>,
    /// `-e/--enclave NAME`: the node's security enclave (SROS2), used when
    /// `ROS_SECURITY_ENABLE=true` ([`crate::security`]).
    pub enclave: Option<String>,
}

fn err(msg: impl Into<String>) -> Error {
    Error::RosArgs(msg.into())
}

/// Splits `[node:]key:=value` at the first `:=`, then the key at its `:`.
fn split_assignment<'a>(flag: &str, arg: &'a str) -> Result<(Option<&'a str>, &'a str, &'a str)> {
    let (key, value) = arg.split_once(":=").ok_or_else(|| err(format!("{flag} `{arg}`: expected name:=value")))?;
    let (node, key) = match key.split_once(':') {
        Some((n, k)) => (Some(n), k),
        None => (None, key),
    };
    if key.is_empty() || node.is_some_and(str::is_empty) {
        return Err(err(format!("{flag} `{arg}`: empty name")));
    }
    Ok((node, key, value))
}

impl RosArgs {
    /// Parses a command line without the program name.
    pub fn parse<I, S>(args: I) -> Result<Self>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = Self::default();
        let mut it = args.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            if !in_ros {
                if arg == "--ros-args" {
                    in_ros = true;
                } else {
                    out.user_args.push(arg);
                }
                continue;
            }
            let mut value_of = |flag: &str| it.next().ok_or_else(|| err(format!("{flag} needs a value")));
            match arg.as_str() {
                "--" => in_ros = false,
                "--ros-args" => {}
                "-p" | "--param" => {
                    let a = value_of(&arg)?;
                    let (node, name, value) = split_assignment(&arg, &a)?;
                    let value =
                        ParamValue::parse(value).map_err(|e| Error::Param { name: name.to_string(), reason: e })?;
                    out.params.push(ParamOverride { node: node.map(str::to_string), name: name.to_string(), value });
                }
                "--params-file" => out.params_files.push(PathBuf::from(value_of(&arg)?)),
                "-r" | "--remap" => {
                    let a = value_of(&arg)?;
                    let (node, from, to) = split_assignment(&arg, &a)?;
                    if to.is_empty() {
                        return Err(err(format!("{arg} `{a}`: empty replacement")));
                    }
                    match from {
                        "__ns" | "__node" | "__name" if node.is_some() => {
                            return Err(err(format!("{arg} `{a}`: node-specific {from} is not supported")))
                        }
                        "__ns" => out.namespace = Some(to.to_string()),
                        "__node" | "__name" => out.node_name = Some(to.to_string()),
                        f if f.starts_with("__") => return Err(err(format!("{arg} `{a}`: unknown special name {f}"))),
                        _ => out.remaps.push(Remap {
                            node: node.map(str::to_string),
                            from: from.to_string(),
                            to: to.to_string(),
                        }),
                    }
                }
                "--log-level" => out.log_level = Some(value_of(&arg)?),
                "-e" | "--enclave" => out.enclave = Some(value_of(&arg)?),
                other => {
                    return Err(err(format!(
                        "unknown ROS argument `{other}` (supported: -p/--param, --params-file, -r/--remap, -e/--enclave, --log-level, --)"
                    )))
                }
            }
        }
        Ok(out)
    }

    /// Parses this process's command line.
    pub fn from_env() -> Result<Self> {
        Self::parse(std::env::args().skip(1))
    }

    /// The parameters of the node `/namespace/name`: every matching entry of
    /// every parameter file (in order), then the `-p` overrides.
    pub fn params_for(&self, node_fqn: &str) -> Result<Params> {
        let mut params = Params::default();
        for path in &self.params_files {
            params.load_file(path, node_fqn)?;
        }
        let base = node_fqn.rsplit('/').next().unwrap_or(node_fqn);
        for p in &self.params {
            if p.node.as_deref().is_none_or(|n| n == base || n == node_fqn) {
                params.values.insert(p.name.clone(), p.value.clone());
            }
        }
        Ok(params)
    }
}

/// Typed parameter values of one node. The getters take a default (a parameter
/// that is not set) and fail, naming the parameter, on a value of the wrong type.
///
/// What a getter reads is the node's declaration of that parameter (as
/// rclcpp's `declare_parameter(name, default)`): [`Params::declared`] lists
/// each name read with the value the node got, shared by every clone, which
/// is what the node's parameter services report.
#[derive(Debug, Clone, Default)]
pub struct Params {
    values: BTreeMap<String, ParamValue>,
    declared: Arc<Mutex<BTreeMap<String, ParamValue>>>,
}

impl PartialEq for Params {
    /// The values given; what was read of them is not compared.
    fn eq(&self, other: &Self) -> bool {
        self.values == other.values
    }
}

macro_rules! getter {
    ($(#[$doc:meta])* $fn:ident, $ty:ty, $want:literal, |$v:ident| $conv:expr, $to:expr) => {
        $(#[$doc])*
        pub fn $fn(&self, name: &str, default: $ty) -> Result<$ty> {
            let got = match self.values.get(name) {
                None => default,
                Some($v) => ($conv).ok_or_else(|| self.wrong(name, $want, $v))?,
            };
            self.note(name, $to(got.clone()));
            Ok(got)
        }
    };
}

impl Params {
    /// Sets (or replaces) a value.
    pub fn set(&mut self, name: &str, value: ParamValue) {
        self.values.insert(name.to_string(), value);
    }

    /// A value, if set.
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name)
    }

    /// Every parameter the node read, with the value it got (the default
    /// where unset), and every parameter given but not read, sorted by name.
    pub fn declared(&self) -> BTreeMap<String, ParamValue> {
        let mut out = self.values.clone();
        out.extend(self.declared.lock().unwrap_or_else(|e| e.into_inner()).iter().map(|(k, v)| (k.clone(), v.clone())));
        out
    }

    /// Records what the node read of `name`.
    fn note(&self, name: &str, value: ParamValue) {
        self.declared.lock().unwrap_or_else(|e| e.into_inner()).insert(name.to_string(), value);
    }

    /// Replaces a value at run time (a parameter service's `set`): the value
    /// given and the one declared.
    pub fn update(&mut self, name: &str, value: ParamValue) {
        self.note(name, value.clone());
        self.values.insert(name.to_string(), value);
    }

    /// Every (name, value), sorted by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &ParamValue)> {
        self.values.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Fails if a parameter is set that is not in `known`, so a typo is not silently ignored.
    pub fn check_known(&self, known: &[&str]) -> Result<()> {
        match self.values.keys().find(|k| !known.contains(&k.as_str())) {
            Some(k) => Err(Error::Param {
                name: k.clone(),
                reason: format!("unknown parameter (known: {})", known.join(", ")),
            }),
            None => Ok(()),
        }
    }

    fn wrong(&self, name: &str, want: &str, got: &ParamValue) -> Error {
        Error::Param { name: name.to_string(), reason: format!("expected {want}, got {} {got:?}", got.type_name()) }
    }

    getter!(
        /// A bool.
        bool, bool, "bool", |v| match v { ParamValue::Bool(b) => Some(*b), _ => None }, ParamValue::Bool);
    getter!(
        /// An integer.
        i64, i64, "integer", |v| match v { ParamValue::Integer(i) => Some(*i), _ => None }, ParamValue::Integer);
    getter!(
    /// A double; an integer value is accepted (`lr:=1` means 1.0).
    f64, f64, "double", |v| match v {
        ParamValue::Double(d) => Some(*d),
        ParamValue::Integer(i) => Some(*i as f64),
        _ => None
    }, ParamValue::Double);
    getter!(
    /// A double array; integers are accepted.
    f64_array, Vec<f64>, "double array", |v| match v {
        ParamValue::DoubleArray(d) => Some(d.clone()),
        ParamValue::IntegerArray(i) => Some(i.iter().map(|x| *x as f64).collect()),
        e if e.is_empty_array() => Some(Vec::new()),
        _ => None
    }, ParamValue::DoubleArray);
    getter!(
    /// An integer array.
    i64_array, Vec<i64>, "integer array", |v| match v {
        ParamValue::IntegerArray(i) => Some(i.clone()),
        e if e.is_empty_array() => Some(Vec::new()),
        _ => None
    }, ParamValue::IntegerArray);
    getter!(
    /// A string array.
    string_array, Vec<String>, "string array", |v| match v {
        ParamValue::StringArray(s) => Some(s.clone()),
        e if e.is_empty_array() => Some(Vec::new()),
        _ => None
    }, ParamValue::StringArray);

    /// A non-negative integer that fits `u64`.
    pub fn u64(&self, name: &str, default: u64) -> Result<u64> {
        let got = match self.values.get(name) {
            None => default,
            Some(ParamValue::Integer(i)) => u64::try_from(*i)
                .map_err(|_| Error::Param { name: name.to_string(), reason: format!("must be >= 0, got {i}") })?,
            Some(v) => return Err(self.wrong(name, "non-negative integer", v)),
        };
        self.note(name, ParamValue::Integer(got.min(i64::MAX as u64) as i64));
        Ok(got)
    }

    /// A path that may be left out: `None` when the parameter is unset or
    /// empty (a node's optional `state_dir`, ...).
    pub fn optional_path(&self, name: &str) -> Result<Option<std::path::PathBuf>> {
        Ok(Some(self.string(name, "")?).filter(|s| !s.is_empty()).map(std::path::PathBuf::from))
    }

    /// A string.
    pub fn string(&self, name: &str, default: &str) -> Result<String> {
        let got = match self.values.get(name) {
            None => default.to_string(),
            Some(ParamValue::String(s)) => s.clone(),
            Some(v) => return Err(self.wrong(name, "string", v)),
        };
        self.note(name, ParamValue::String(got.clone()));
        Ok(got)
    }

    /// A string that must be set.
    pub fn require_string(&self, name: &str) -> Result<String> {
        match self.values.get(name) {
            None => Err(Error::Param { name: name.to_string(), reason: "is required but not set".into() }),
            Some(_) => self.string(name, ""),
        }
    }

    /// Applies the entries of a ROS 2 parameter file that match `node_fqn`.
    fn load_file(&mut self, path: &Path, node_fqn: &str) -> Result<()> {
        let file_err = |reason: String| Error::ParamsFile { path: path.to_path_buf(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| file_err(e.to_string()))?;
        let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).map_err(|e| file_err(e.to_string()))?;
        let serde_yaml_ng::Value::Mapping(top) = doc else {
            return Err(file_err("top level must map node names to {ros__parameters: ...}".into()));
        };
        let mut entries = Vec::new();
        collect_nodes(&top, "", &mut entries).map_err(file_err)?;
        for (pattern, params) in entries {
            if node_matches(&pattern, node_fqn) {
                let mut flat = Vec::new();
                flatten(params, "", &mut flat).map_err(file_err)?;
                for (name, value) in flat {
                    self.values.insert(name, value);
                }
            }
        }
        Ok(())
    }
}

/// Walks `ns: {node: {ros__parameters: ...}}` (any depth), collecting
/// (absolute node pattern, parameter map) in file order.
fn collect_nodes<'a>(
    map: &'a serde_yaml_ng::Mapping,
    prefix: &str,
    out: &mut Vec<(String, &'a serde_yaml_ng::Mapping)>,
) -> std::result::Result<(), String> {
    for (k, v) in map {
        let key = k.as_str().ok_or_else(|| format!("node key {k:?} is not a string"))?;
        let serde_yaml_ng::Value::Mapping(inner) = v else {
            return Err(format!("`{key}` must map to {{ros__parameters: ...}} or to nested node names"));
        };
        let path = if prefix.is_empty() {
            format!("/{}", key.trim_start_matches('/'))
        } else {
            format!("{prefix}/{}", key.trim_start_matches('/'))
        };
        match inner.get("ros__parameters") {
            Some(serde_yaml_ng::Value::Mapping(params)) => out.push((path, params)),
            Some(_) => return Err(format!("`{key}`: ros__parameters must be a mapping")),
            None => collect_nodes(inner, &path, out)?,
        }
    }
    Ok(())
}

/// Flattens nested parameter maps into `a.b.c` names.
fn flatten(
    map: &serde_yaml_ng::Mapping,
    prefix: &str,
    out: &mut Vec<(String, ParamValue)>,
) -> std::result::Result<(), String> {
    for (k, v) in map {
        let key = match k {
            serde_yaml_ng::Value::String(s) => s.clone(),
            other => serde_yaml_ng::to_string(other).map_err(|e| e.to_string())?.trim().to_string(),
        };
        let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
        match v {
            serde_yaml_ng::Value::Mapping(inner) => flatten(inner, &name, out)?,
            other => {
                let value = ParamValue::from_yaml(other).map_err(|e| format!("parameter `{name}`: {e}"))?;
                out.push((name, value));
            }
        }
    }
    Ok(())
}

/// Matches a node key of a parameter file against `/ns/node`: `**` stands for
/// any number of tokens, `*` inside a token for any characters.
pub fn node_matches(pattern: &str, node_fqn: &str) -> bool {
    let p: Vec<&str> = pattern.trim_start_matches('/').split('/').collect();
    let n: Vec<&str> = node_fqn.trim_start_matches('/').split('/').collect();
    tokens_match(&p, &n)
}

fn tokens_match(p: &[&str], n: &[&str]) -> bool {
    match p.split_first() {
        None => n.is_empty(),
        Some((&"**", rest)) => (0..=n.len()).any(|skip| tokens_match(rest, &n[skip..])),
        Some((tok, rest)) => n.split_first().is_some_and(|(first, tail)| glob(tok, first) && tokens_match(rest, tail)),
    }
}

fn glob(pattern: &str, text: &str) -> bool {
    match pattern.split_once('*') {
        None => pattern == text,
        Some((head, tail)) => {
            text.starts_with(head)
                && (0..=text.len() - head.len())
                    .any(|i| text.is_char_boundary(head.len() + i) && glob(tail, &text[head.len() + i..]))
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<RosArgs> {
        RosArgs::parse(s.split_whitespace())
    }

    #[test]
    fn parses_params_remaps_and_names() {
        let a = parse(
            "--seed 3 --ros-args -p lr:=0.0003 -p steps:=1000 -p on:=true -p name:=push -p tasks:=[push,reach] -p s:='1' \
             -p policy_node:depth:=2 -r sim/action:=/arm/cmd -r policy_node:a:=b \
             -r __ns:=/exp1 -r __node:=sim2 --log-level debug -- --user-flag",
        )
        .unwrap();
        assert_eq!(a.user_args, ["--seed", "3", "--user-flag"]);
        assert_eq!(a.namespace.as_deref(), Some("/exp1"));
        assert_eq!(a.node_name.as_deref(), Some("sim2"));
        assert_eq!(a.log_level.as_deref(), Some("debug"));
        assert_eq!(a.remaps.len(), 2);
        assert_eq!(a.remaps[1].node.as_deref(), Some("policy_node"));
        let p = a.params_for("/exp1/sim2").unwrap();
        assert_eq!(p.f64("lr", 0.0).unwrap(), 0.0003);
        assert_eq!(p.i64("steps", 0).unwrap(), 1000);
        assert_eq!(p.u64("steps", 0).unwrap(), 1000);
        assert!(p.bool("on", false).unwrap());
        assert_eq!(p.string("name", "").unwrap(), "push");
        assert_eq!(p.string_array("tasks", vec![]).unwrap(), ["push", "reach"]);
        assert_eq!(p.string("s", "").unwrap(), "1", "a quoted YAML value stays a string");
        assert_eq!(p.get("depth"), None, "node-specific override for another node");
        assert_eq!(a.params_for("/exp1/policy_node").unwrap().i64("depth", 0).unwrap(), 2);
        assert_eq!(p.f64("missing", 7.5).unwrap(), 7.5);
        assert_eq!(p.optional_path("name").unwrap(), Some(std::path::PathBuf::from("push")));
        assert_eq!(p.optional_path("missing").unwrap(), None);
        assert!(p.optional_path("steps").is_err(), "an integer is not a path");
        let empty = parse("--ros-args -p state_dir:=''").unwrap();
        assert_eq!(empty.params_for("/n").unwrap().optional_path("state_dir").unwrap(), None);
    }

    #[test]
    fn yaml_typing_of_values() {
        assert_eq!(ParamValue::parse("1").unwrap(), ParamValue::Integer(1));
        assert_eq!(ParamValue::parse("1.0").unwrap(), ParamValue::Double(1.0));
        assert_eq!(ParamValue::parse("'1'").unwrap(), ParamValue::String("1".into()));
        assert_eq!(ParamValue::parse("[1.5, 2.0]").unwrap(), ParamValue::DoubleArray(vec![1.5, 2.0]));
        assert_eq!(ParamValue::parse("[true, false]").unwrap(), ParamValue::BoolArray(vec![true, false]));
        assert!(ParamValue::parse("[1, a]").unwrap_err().contains("one element type"));
        assert!(ParamValue::parse("~").is_err());
        assert!(ParamValue::parse("{a: 1}").is_err());
        assert!(ParamValue::parse("[[1]]").is_err());
    }

    #[test]
    fn invalid_command_lines_are_clear_errors() {
        for (line, needle) in [
            ("--ros-args --bogus", "unknown ROS argument `--bogus`"),
            ("--ros-args -p", "-p needs a value"),
            ("--ros-args -p lr=3", "expected name:=value"),
            ("--ros-args -p :=3", "empty name"),
            ("--ros-args -r a:=", "empty replacement"),
            ("--ros-args -r __foo:=x", "unknown special name"),
            ("--ros-args -r n:__ns:=/x", "node-specific"),
            ("--ros-args --params-file", "--params-file needs a value"),
            ("--ros-args -p x:=[1,", "parameter `x`"),
        ] {
            let e = parse(line).expect_err(line).to_string();
            assert!(e.contains(needle), "{line}: {e}");
        }
        // Outside a section a flag belongs to the node's own parser.
        assert_eq!(parse("--bogus").unwrap().user_args, ["--bogus"]);
    }

    #[test]
    fn typed_getters_name_the_parameter() {
        let a = parse("--ros-args -p lr:=fast -p n:=-1 -p xs:=[] -p i:=2").unwrap();
        let p = a.params_for("/crl/learner_node").unwrap();
        let e = p.f64("lr", 0.0).unwrap_err().to_string();
        assert!(e.contains("parameter `lr`") && e.contains("expected double"), "{e}");
        assert!(p.u64("n", 0).unwrap_err().to_string().contains("parameter `n`: must be >= 0"));
        assert!(p.i64_array("xs", vec![9]).unwrap().is_empty());
        assert_eq!(p.f64("i", 0.0).unwrap(), 2.0);
        assert!(p.bool("i", false).is_err());
        assert!(p.require_string("task").unwrap_err().to_string().contains("`task`: is required"));
        assert!(p.check_known(&["lr", "n", "xs"]).unwrap_err().to_string().contains("`i`"));
        assert!(p.check_known(&["lr", "n", "xs", "i"]).is_ok());
    }

    #[test]
    fn params_files_in_ros2_format() {
        let dir = tempfile::tempdir().unwrap();
        let f1 = dir.path().join("a.yaml");
        std::fs::write(
            &f1,
            "/**:\n  ros__parameters:\n    seed: 1\n    service_mapping: enhanced\n\
             /crl/learner_node:\n  ros__parameters:\n    sac: {lr: 0.001, batch: 256}\n    tasks: [push, reach]\n\
             crl:\n  sim_node:\n    ros__parameters:\n      seed: 2\n\
             /crl/*_node:\n  ros__parameters:\n    star: true\n\
             learner_node:\n  ros__parameters:\n    root_only: 1\n",
        )
        .unwrap();
        let f2 = dir.path().join("b.yaml");
        std::fs::write(&f2, "/**:\n  ros__parameters:\n    seed: 5\n").unwrap();
        let a = RosArgs::parse([
            "--ros-args".to_string(),
            "--params-file".into(),
            f1.display().to_string(),
            "--params-file".into(),
            f2.display().to_string(),
            "-p".into(),
            "sac.batch:=64".into(),
        ])
        .unwrap();
        let l = a.params_for("/crl/learner_node").unwrap();
        assert_eq!(l.f64("sac.lr", 0.0).unwrap(), 0.001);
        assert_eq!(l.i64("sac.batch", 0).unwrap(), 64, "-p wins over files");
        assert_eq!(l.i64("seed", 0).unwrap(), 5, "the later file wins");
        assert_eq!(l.string("service_mapping", "").unwrap(), "enhanced");
        assert!(l.bool("star", false).unwrap());
        assert_eq!(l.get("root_only"), None, "`learner_node` means /learner_node");
        assert_eq!(a.params_for("/learner_node").unwrap().i64("root_only", 0).unwrap(), 1);
        let s = a.params_for("/crl/sim_node").unwrap();
        assert_eq!(s.i64("seed", 0).unwrap(), 5);
        assert_eq!(s.get("sac.lr"), None);
        // Without the second file the nested-namespace entry applies after `/**`.
        let only1 = RosArgs { params_files: vec![f1.clone()], ..Default::default() };
        assert_eq!(only1.params_for("/crl/sim_node").unwrap().i64("seed", 0).unwrap(), 2);
    }

    #[test]
    fn invalid_params_files_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        for (i, (text, needle)) in [
            ("- a\n- b\n", "top level"),
            ("/**:\n  ros__parameters: 3\n", "must be a mapping"),
            ("/**:\n  ros__parameters:\n    x: ~\n", "parameter `x`: null"),
            ("/**:\n  ros__parameters:\n    x: [1, b]\n", "parameter `x`"),
            ("/**: [\n", "did not find expected"),
            ("n: 3\n", "must map to"),
        ]
        .into_iter()
        .enumerate()
        {
            let f = dir.path().join(format!("{i}.yaml"));
            std::fs::write(&f, text).unwrap();
            let a = RosArgs { params_files: vec![f.clone()], ..Default::default() };
            let e = a.params_for("/crl/n").unwrap_err().to_string();
            assert!(e.contains(&f.display().to_string()) && e.contains(needle), "{text:?}: {e}");
        }
        let missing = RosArgs { params_files: vec![dir.path().join("nope.yaml")], ..Default::default() };
        assert!(missing.params_for("/n").unwrap_err().to_string().contains("nope.yaml"));
    }

    #[test]
    fn node_patterns() {
        assert!(node_matches("/**", "/crl/sim_node"));
        assert!(node_matches("/**", "/n"));
        assert!(node_matches("/**/sim_node", "/crl/sim_node"));
        assert!(node_matches("/**/sim_node", "/sim_node"));
        assert!(node_matches("/crl/*", "/crl/sim_node"));
        assert!(!node_matches("/crl/*", "/crl/a/sim_node"));
        assert!(node_matches("/crl/*_node", "/crl/policy_node"));
        assert!(!node_matches("/crl/*_node", "/crl/policy"));
        assert!(!node_matches("/crl/sim_node", "/crl/sim_node2"));
    }
}

//! The Foxglove layout shipped with the live view (`layouts/crl_live.json`,
//! Foxglove: Layouts -> Import from file) names only what the graph serves:
//! every panel in its tree is configured, every topic is a graph topic the
//! node serves by default, and every message path's fields exist in that
//! topic's `.msg` definition (the schema Foxglove decodes with).

use crl_msgs::RosMessage;
use std::collections::BTreeMap;
use transport::names;

fn layout() -> serde_json::Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/layouts/crl_live.json");
    serde_json::from_str(&std::fs::read_to_string(path).expect("layout file")).expect("layout JSON")
}

/// Panel ids at the leaves of the layout tree.
fn leaves(node: &serde_json::Value, out: &mut Vec<String>) {
    match node {
        serde_json::Value::String(id) => out.push(id.clone()),
        serde_json::Value::Object(m) => {
            for k in ["first", "second"] {
                leaves(m.get(k).expect("a split has first and second"), out);
            }
        }
        other => panic!("layout node {other}"),
    }
}

/// The graph topics the node serves by default (bulk topics left out), resolved under /crl.
fn served() -> BTreeMap<String, &'static str> {
    let r = names::Resolver::new(names::NAMESPACE, foxglove_node::NODE_NAME, &[]).expect("resolver");
    names::ALL
        .iter()
        .filter(|(_, kind, _)| *kind == names::Kind::Topic)
        .map(|(n, _, t)| (r.resolve(n).expect("name"), *t))
        .collect()
}

/// The fields of a ROS type's first (own) definition, with their types.
fn fields(type_name: &str) -> BTreeMap<String, String> {
    let def = crl_msgs::definition(type_name).expect("definition");
    let own = def.split("\n================").next().unwrap_or("");
    own.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .filter_map(|l| l.split_once(' ').map(|(t, n)| (n.trim().to_string(), t.to_string())))
        .collect()
}

/// Checks a message path `a.b.c` against the nested definitions.
fn check_path(type_name: &str, path: &[&str]) {
    let Some((first, rest)) = path.split_first() else { return };
    let f = fields(type_name);
    let t = f.get(*first).unwrap_or_else(|| panic!("{type_name} has no field {first}: {f:?}"));
    if rest.is_empty() {
        return;
    }
    // A nested type: `pkg/Type` in a definition is `pkg/msg/Type` as a type
    // name; a bare `Type` is of the same package.
    let nested = match t.split_once('/') {
        Some((pkg, ty)) => format!("{pkg}/msg/{ty}"),
        None if t.starts_with(|c: char| c.is_ascii_uppercase()) => {
            format!("{}/msg/{t}", type_name.split('/').next().unwrap_or(""))
        }
        None => panic!("{type_name}.{first}: {t} has no fields"),
    };
    check_path(&nested, rest);
}

#[test]
fn the_layout_names_only_served_topics_and_existing_fields() {
    let l = layout();
    let configs = l["configById"].as_object().expect("configById");
    let mut ids = Vec::new();
    leaves(&l["layout"], &mut ids);
    assert_eq!(ids.len(), configs.len(), "every configured panel is placed, once");
    for id in &ids {
        assert!(configs.contains_key(id), "{id} is placed but not configured");
    }
    let served = served();
    let mut topics_seen = 0;
    for (id, c) in configs {
        let mut paths: Vec<String> =
            c["paths"].as_array().into_iter().flatten().filter_map(|p| p["value"].as_str().map(String::from)).collect();
        paths.extend(c["topicPath"].as_str().map(String::from));
        paths.extend(c["imageMode"]["imageTopic"].as_str().map(String::from));
        paths.extend(c["topics"].as_object().into_iter().flat_map(|m| m.keys().cloned()));
        for p in paths {
            let (topic, fields) = match p.split_once('.') {
                Some((t, f)) => (t.to_string(), f.split('.').collect::<Vec<_>>()),
                None => (p.clone(), Vec::new()),
            };
            let type_name = served.get(&topic).unwrap_or_else(|| panic!("{id}: {topic} is not a served graph topic"));
            check_path(type_name, &fields);
            topics_seen += 1;
        }
    }
    assert!(topics_seen >= 8, "{topics_seen}");
    // The progress plot reads what the learner publishes.
    assert_eq!(served["/crl/learner/progress"], crl_msgs::crl_msgs::msg::Progress::TYPE_NAME);
}

//! Topic selection: include/exclude patterns with `*` wildcards.

use crate::{Error, Result};
use serde::{Deserialize, Serialize};

/// Which topics to take. A topic is taken when it matches an `include`
/// pattern (an empty list includes everything) and no `exclude` pattern.
/// Patterns are topic names where `*` matches any run of characters
/// (including `/`), e.g. `/crl/sim/*` or `*/progress`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TopicFilter {
    pub include: Vec<String>,
    pub exclude: Vec<String>,
}

impl TopicFilter {
    /// Checks every pattern (non-empty, no characters a ROS name cannot hold).
    pub fn validate(&self) -> Result<()> {
        for p in self.include.iter().chain(&self.exclude) {
            let ok = !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || "_/*~".contains(c));
            if !ok {
                return Err(Error::BadPattern(p.clone()));
            }
        }
        Ok(())
    }

    /// From a node's `topics` and `exclude` parameters: a relative pattern
    /// (neither `/...` nor `*...`) is taken under `namespace` (`sim/*` with
    /// namespace `/crl` is `/crl/sim/*`).
    pub fn under_namespace(include: Vec<String>, exclude: Vec<String>, namespace: &str) -> Self {
        let expand = |pat: String| {
            if pat.starts_with('/') || pat.starts_with('*') {
                pat
            } else if namespace == "/" {
                format!("/{pat}")
            } else {
                format!("{namespace}/{pat}")
            }
        };
        TopicFilter {
            include: include.into_iter().map(expand).collect(),
            exclude: exclude.into_iter().map(expand).collect(),
        }
    }

    /// The topics of `graph` (name, type) the filter takes, in `graph`'s
    /// order; fails on a bad pattern and on an include pattern that matches
    /// none of them (a typo would otherwise take nothing, silently).
    pub fn select(&self, graph: &[(String, String)]) -> Result<Vec<(String, String)>> {
        self.validate()?;
        if let Some(pat) = self.include.iter().find(|p| !graph.iter().any(|(t, _)| glob(p, t))) {
            let known: Vec<&str> = graph.iter().map(|(t, _)| t.as_str()).collect();
            return Err(Error::NoMatch { pattern: pat.clone(), known: known.join(", ") });
        }
        Ok(graph.iter().filter(|(t, _)| self.accepts(t)).cloned().collect())
    }

    /// Whether `topic` passes the filter.
    pub fn accepts(&self, topic: &str) -> bool {
        (self.include.is_empty() || self.include.iter().any(|p| glob(p, topic)))
            && !self.exclude.iter().any(|p| glob(p, topic))
    }
}

/// `*`-only glob matching (iterative, with backtracking to the last star).
pub fn glob(pattern: &str, text: &str) -> bool {
    let (p, t) = (pattern.as_bytes(), text.as_bytes());
    let (mut pi, mut ti) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while ti < t.len() {
        if pi < p.len() && p[pi] == b'*' {
            star = Some((pi, ti));
            pi += 1;
        } else if pi < p.len() && p[pi] == t[ti] {
            pi += 1;
            ti += 1;
        } else if let Some((sp, st)) = star {
            pi = sp + 1;
            ti = st + 1;
            star = Some((sp, st + 1));
        } else {
            return false;
        }
    }
    p[pi..].iter().all(|&c| c == b'*')
}

#[cfg(test)]
mod tests {
    use super::*;

    fn graph() -> Vec<(String, String)> {
        ["/crl/sim/observation", "/crl/sim/action", "/crl/learner/progress", "/clock"]
            .iter()
            .map(|t| (t.to_string(), "x/msg/T".to_string()))
            .collect()
    }

    #[test]
    fn relative_patterns_go_under_the_namespace_and_select_keeps_the_graph_order() {
        let f = TopicFilter::under_namespace(vec!["sim/*".into(), "/clock".into()], vec!["*/action".into()], "/crl");
        assert_eq!(f.include, ["/crl/sim/*", "/clock"]);
        assert_eq!(f.exclude, ["*/action"]);
        let got: Vec<String> = f.select(&graph()).map(|v| v.into_iter().map(|(t, _)| t).collect()).unwrap_or_default();
        assert_eq!(got, ["/crl/sim/observation", "/clock"]);
        let root = TopicFilter::under_namespace(vec!["clock".into()], vec![], "/");
        assert_eq!(root.include, ["/clock"]);
    }

    #[test]
    fn a_pattern_matching_nothing_or_malformed_is_an_error() {
        let typo = TopicFilter::under_namespace(vec!["sim/obs".into()], vec![], "/crl");
        let e = typo.select(&graph()).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("/crl/sim/obs") && e.contains("/crl/sim/observation"), "{e}");
        let bad = TopicFilter { include: vec!["/crl/sim/a b".into()], exclude: vec![] };
        assert!(matches!(bad.select(&graph()), Err(Error::BadPattern(_))));
        assert_eq!(TopicFilter::default().select(&graph()).map(|v| v.len()).unwrap_or(0), 4);
    }
}

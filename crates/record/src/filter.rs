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

//! Helpers shared by the `crl` integration tests (`mod common;` in each).
#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `crl` binary under test.
pub fn crl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_crl"))
}

/// An experiment spec of `tests/experiments/`.
pub fn spec(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/experiments").join(name)
}

/// stdout then stderr.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// `crl experiment SPEC --runs-dir RUNS --results-dir RESULTS EXTRA...`.
pub fn experiment(spec: &Path, runs: &Path, results: &Path, extra: &[&str]) -> Output {
    crl()
        .arg("experiment")
        .arg(spec)
        .arg("--runs-dir")
        .arg(runs)
        .arg("--results-dir")
        .arg(results)
        .args(extra)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run crl")
}

pub fn json(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))).unwrap()
}

/// `text` without ANSI colour sequences (the nodes' log lines are coloured).
pub fn plain(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for d in chars.by_ref() {
                if d.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

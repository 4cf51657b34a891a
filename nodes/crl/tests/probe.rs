//! `crl env probe`: what a trained policy does on a task (on a run's fixed
//! goal): one JSON object with its episodes' success and return, log std and
//! how often its actions sit at the bounds; repeatable bit for bit, its noise
//! from its own seed; bad input refused with the reason.

mod common;
use common::{crl, text};

fn probe(weights: &std::path::Path, extra: &[&str]) -> std::process::Output {
    crl().args(["env", "probe", "--weights"]).arg(weights).args(extra).output().expect("crl")
}

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", text(o));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(o)))
}

#[test]
fn probe_reports_a_trained_policys_episodes_and_action_bounds() {
    let dir = tempfile::tempdir().expect("tmp");
    let run = dir.path().join("run");
    let o = crl()
        .args(["train", "--task", "reach", "--algo", "ppo", "--steps", "1000", "--eval-every", "1000"])
        .args(["--eval-episodes", "1", "--out"])
        .arg(&run)
        .output()
        .expect("crl");
    assert!(o.status.success(), "{}", text(&o));
    let w = run.join("policy.safetensors");
    let a = json(&probe(&w, &["--task", "reach", "--seed", "2", "--episodes", "2"]));
    assert_eq!(
        (a["task"].as_str(), a["seed"].as_u64(), a["states"].as_u64()),
        (Some("reach"), Some(2), Some(1000)),
        "{a}"
    );
    for k in ["log_std", "mean_abs_action", "mean_at_bound", "sampled_at_bound", "mean_abs_pre_squash"] {
        assert_eq!(a[k].as_array().map(|v| v.len()), Some(4), "{k}: {a}");
    }
    for k in ["mean_at_bound", "sampled_at_bound"] {
        assert!(a[k].as_array().unwrap().iter().all(|v| (0.0..=1.0).contains(&v.as_f64().unwrap())), "{k}: {a}");
    }
    // PPO clips its mean: |clip(m)| <= |m| in every state, so on average too.
    let pre: Vec<f64> = a["mean_abs_pre_squash"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let post: Vec<f64> = a["mean_abs_action"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(pre.iter().zip(&post).all(|(p, q)| p + 1e-9 >= *q), "{a}");
    // PPO's log std is one learned vector: the same at every state, near its
    // initial 0 after 1000 steps.
    assert!(a["log_std"].as_array().unwrap().iter().all(|v| v.as_f64().unwrap().abs() < 0.5), "{a}");
    assert!(a["deterministic_return"].as_f64().is_some_and(f64::is_finite), "{a}");
    // Sampled actions of a std near 1 leave [-1, 1] often; the means of a
    // barely trained policy seldom do.
    let sampled: f64 = a["sampled_at_bound"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
    let means: f64 = a["mean_at_bound"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
    assert!(sampled > means && sampled > 0.4, "{a}");
    // The same call gives the same bits; another noise seed other episodes, the same deterministic one.
    let again = json(&probe(&w, &["--task", "reach", "--seed", "2", "--episodes", "2"]));
    assert_eq!(a, again);
    let other = json(&probe(&w, &["--task", "reach", "--seed", "2", "--episodes", "2", "--noise-seed", "9"]));
    assert_ne!(a["sampled_return"], other["sampled_return"], "{other}");
    assert_eq!(a["deterministic_return"], other["deterministic_return"], "{other}");
    for (args, want) in [
        (vec!["--task", "spoon"], "spoon"),
        (vec!["--task", "reach", "--head", "3"], "--head 3: the policy has 1 heads"),
        (vec!["--task", "reach", "--episodes", "0"], "--episodes must be > 0"),
    ] {
        let o = probe(&w, &args);
        assert!(!o.status.success() && text(&o).contains(want), "{args:?}: {}", text(&o));
    }
    let o = probe(&dir.path().join("none.safetensors"), &["--task", "reach"]);
    assert!(!o.status.success() && text(&o).contains("none.safetensors"), "{}", text(&o));
}

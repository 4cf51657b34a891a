//! Bad command lines and bad files given to `crl`: each ends with a clear
//! one-line `error: ...` (or clap's usage error) and a non-zero status, never
//! a panic or a backtrace, even with `RUST_BACKTRACE=1` set.
mod common;

use std::path::Path;
use std::sync::Arc;

use common::crl;

#[test]
fn bad_arguments_and_files_give_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = |f: &str| Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/configs").join(f).display().to_string();
    let out = dir.path().join("out").display().to_string();
    // A valid one-message recording, for the play-rate case.
    let mcap = dir.path().join("one.mcap");
    let mut rec = record::Recorder::create(&mcap, Default::default(), Arc::new(record::ManualClock::new(1))).unwrap();
    let obs = crl_msgs::to_cdr(&crl_msgs::crl_msgs::msg::Observation::default()).unwrap();
    rec.write("/crl/sim/observation", "crl_msgs/msg/Observation", &obs, 1).unwrap();
    rec.finish().unwrap();
    let mcap = mcap.display().to_string();
    let (unknown_task, zero_budget, unknown_field, minimal) = (
        cfg("invalid-unknown-task.yaml"),
        cfg("invalid-zero-budget.yaml"),
        cfg("invalid-unknown-field.yaml"),
        cfg("valid-minimal.yaml"),
    );
    let cases: Vec<(Vec<&str>, i32, &str)> = vec![
        (vec!["frobnicate"], 2, "unrecognized subcommand 'frobnicate'"),
        (vec!["train", "--task", "reach", "--steps", "abc", "--out", &out], 2, "invalid value 'abc' for '--steps"),
        (vec!["train", "--task", "nope", "--steps", "10", "--out", &out], 1, "unknown task \"nope\"; known tasks: "),
        (vec!["sequence", "/nonexistent/x.yaml"], 1, "reading /nonexistent/x.yaml: No such file"),
        (vec!["sequence", &unknown_task], 1, "unknown task \"push-the-moon\""),
        (vec!["check-config", &zero_budget], 1, "steps_per_task: must be positive"),
        (vec!["check-config", &unknown_field], 1, "unknown field `step_per_task`"),
        (vec!["experiment", "/nonexistent/x.yaml", "--status"], 1, "reading /nonexistent/x.yaml"),
        (vec!["bag", "play", "/nonexistent/x.mcap", "--dry-run"], 1, "/nonexistent/x.mcap: No such file"),
        (vec!["bag", "info", &minimal], 1, "not an MCAP file"),
        (vec!["bag", "play", &mcap, "--rate", "0", "--dry-run"], 1, "play rate must be a positive number"),
        (vec!["bag", "repair", "/nonexistent/x.mcap"], 1, "No such file"),
        (vec!["node", "planner"], 1, "unknown node \"planner\""),
        (vec!["node", "foxglove", "--ros-args", "-p", "port:=70000"], 1, "parameter `port`: must be 0..=65535"),
        (
            vec![
                "train",
                "--task",
                "reach",
                "--steps",
                "10",
                "--out",
                &out,
                "--capture-video",
                "--video-size",
                "640by480",
            ],
            1,
            "size 640by480: expected WIDTHxHEIGHT",
        ),
        (vec!["env", "render", "--task", "reach", "--camera", "nope", "--size", "64x48", "--out", &out], 1, "\"nope\""),
        (vec!["bench", "graph", "--repeats", "0"], 1, "--repeats: must be positive"),
        (vec!["plot", "--runs", "/nonexistent/run", "--out", &out], 1, "reading /nonexistent/run/metrics.jsonl"),
    ];
    for (args, code, want) in cases {
        let o = crl().args(&args).env("RUST_BACKTRACE", "1").env_remove("RUST_LIB_BACKTRACE").output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let what = format!("crl {}:\n{err}", args.join(" "));
        assert_eq!(o.status.code(), Some(code), "{what}");
        assert!(err.contains(want), "wants {want:?}; {what}");
        assert!(
            !err.contains("panicked") && !err.contains("stack backtrace") && !err.contains("Stack backtrace"),
            "{what}"
        );
        if code == 1 {
            let line =
                err.lines().find(|l| l.starts_with("error: ")).unwrap_or_else(|| panic!("no error line; {what}"));
            // Each cause once (errors that print their source themselves).
            assert!(line.matches("No such file").count() <= 1, "said twice; {what}");
        }
    }
}

//! Shared helpers of the workspace integration tests: running the Python
//! reference oracles (in the venv `scripts/setup.sh all` creates) and reading
//! their JSON.

use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use std::process::{Child, Command};
use transport::runtime::Shutdown;

/// Kills the child when dropped, so a failing test leaves no peer behind.
#[derive(Debug)]
pub struct Reap(pub Child);

impl Drop for Reap {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Stops node threads when dropped (also when an assertion fails first).
#[derive(Debug)]
pub struct Stop(pub Shutdown);

impl Drop for Stop {
    fn drop(&mut self) {
        self.0.trigger();
    }
}

/// The reference venv, where `scripts/setup.sh` puts it: `$CRL_REF_VENV`, else
/// `$XDG_CACHE_HOME/crl/ref-venv`, else `~/.cache/crl/ref-venv`.
pub fn ref_venv() -> PathBuf {
    std::env::var_os("CRL_REF_VENV").map(PathBuf::from).unwrap_or_else(|| {
        let cache = std::env::var_os("XDG_CACHE_HOME").map(PathBuf::from).unwrap_or_else(|| {
            std::env::var_os("HOME").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(".")).join(".cache")
        });
        cache.join("crl/ref-venv")
    })
}

/// The repository's root folder.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs `tests/python/<script>` with the reference venv's Python and returns stdout.
/// A missing venv is an error (the tests need the oracle; they never skip).
pub fn run_python(script: &str, args: &[&str]) -> Result<String> {
    let python = ref_venv().join("bin/python");
    if !python.exists() {
        bail!("{} not found: run `scripts/setup.sh all` to create the reference venv", python.display());
    }
    let out = Command::new(&python)
        .arg(repo_root().join("tests/python").join(script))
        .args(args)
        .output()
        .with_context(|| format!("running {}", python.display()))?;
    if !out.status.success() {
        bail!("{script} {args:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(String::from_utf8(out.stdout)?)
}

/// Parses JSON lines.
pub fn json_lines(text: &str) -> Result<Vec<serde_json::Value>> {
    text.lines().filter(|l| !l.trim().is_empty()).map(|l| Ok(serde_json::from_str(l)?)).collect()
}

/// A JSON array of numbers as a Vec.
pub fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().map(|a| a.iter().filter_map(|x| x.as_f64()).collect()).unwrap_or_default()
}

/// Largest absolute element-wise difference, and where it is.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> (f64, usize) {
    assert_eq!(a.len(), b.len(), "lengths differ");
    a.iter()
        .zip(b)
        .enumerate()
        .map(|(i, (x, y))| ((x - y).abs(), i))
        .fold((0.0, 0), |m, d| if d.0 > m.0 { d } else { m })
}

/// Calls `$m! { test_name => "task", ... }` with every registered task, so a
/// new task is one line here and every per-task test file picks it up.
#[macro_export]
macro_rules! for_each_task {
    ($m:ident) => {
        $m! {
            assembly => "assembly",
            basketball => "basketball",
            bin_picking => "bin-picking",
            box_close => "box-close",
            button_press => "button-press",
            button_press_topdown => "button-press-topdown",
            button_press_topdown_wall => "button-press-topdown-wall",
            button_press_wall => "button-press-wall",
            coffee_button => "coffee-button",
            coffee_pull => "coffee-pull",
            coffee_push => "coffee-push",
            dial_turn => "dial-turn",
            disassemble => "disassemble",
            door_close => "door-close",
            door_lock => "door-lock",
            door_open => "door-open",
            door_unlock => "door-unlock",
            drawer_close => "drawer-close",
            drawer_open => "drawer-open",
            faucet_close => "faucet-close",
            faucet_open => "faucet-open",
            hammer => "hammer",
            hand_insert => "hand-insert",
            handle_press => "handle-press",
            handle_press_side => "handle-press-side",
            handle_pull => "handle-pull",
            handle_pull_side => "handle-pull-side",
            lever_pull => "lever-pull",
            peg_insert_side => "peg-insert-side",
            peg_unplug_side => "peg-unplug-side",
            pick_out_of_hole => "pick-out-of-hole",
            pick_place => "pick-place",
            pick_place_wall => "pick-place-wall",
            plate_slide => "plate-slide",
            plate_slide_back => "plate-slide-back",
            plate_slide_back_side => "plate-slide-back-side",
            plate_slide_side => "plate-slide-side",
            push => "push",
            push_back => "push-back",
            push_wall => "push-wall",
            reach => "reach",
            reach_wall => "reach-wall",
            shelf_place => "shelf-place",
            soccer => "soccer",
            stick_pull => "stick-pull",
            stick_push => "stick-push",
            sweep => "sweep",
            sweep_into => "sweep-into",
            window_close => "window-close",
            window_open => "window-open",
        }
    };
}

/// Engages the policy node (`policy/engage` on `client`) as the driver of
/// whatever driver is up, retrying: the policy's own `sim/engage` client may
/// not have matched a just-started driver yet (then it answers ok=false).
pub fn engage_policy(
    node: &transport::Node,
    client: &transport::Client<crl_msgs::crl_msgs::srv::Engage_Request, crl_msgs::crl_msgs::srv::Engage_Response>,
) -> Result<()> {
    use crl_msgs::crl_msgs::srv::Engage_Request;
    let call = std::time::Duration::from_secs(10);
    futures::executor::block_on(client.wait_for_service(node, call))?;
    let mut last = String::new();
    for _ in 0..10 {
        match futures::executor::block_on(client.call(Engage_Request { driver: String::new(), engage: true }, call)) {
            Ok(r) if r.ok => {
                anyhow::ensure!(r.driver == "/crl/policy", "engaged driver {:?}", r.driver);
                return Ok(());
            }
            Ok(r) => last = r.message,
            Err(e) => last = e.to_string(),
        }
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
    bail!("policy/engage: {last}")
}

/// Starts the Python peer `tests/python/<script>` with `args` (stdin and
/// stdout piped: closing stdin asks it to stop), waits for its first line,
/// which must be a JSON object with `"ready": true`, and returns the child,
/// the rest of its stdout and that line.
pub fn spawn_peer(
    script: &str,
    args: &[&str],
) -> Result<(Reap, std::io::BufReader<std::process::ChildStdout>, serde_json::Value)> {
    use std::io::BufRead;
    let python = ref_venv().join("bin/python");
    if !python.exists() {
        bail!("{} not found: run `scripts/setup.sh ref` to create the reference venv", python.display());
    }
    let mut child = Reap(
        Command::new(&python)
            .arg(repo_root().join("tests/python").join(script))
            .args(args)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting {script}"))?,
    );
    let mut out = std::io::BufReader::new(child.0.stdout.take().context("stdout")?);
    let mut line = String::new();
    out.read_line(&mut line)?;
    let ready: serde_json::Value = serde_json::from_str(line.trim()).with_context(|| format!("{script}: {line:?}"))?;
    anyhow::ensure!(ready["ready"] == true, "{script}: {line}");
    Ok((child, out, ready))
}

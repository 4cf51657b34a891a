//! `rl-bench`: SAC update and PPO epoch throughput of this crate against the
//! equivalent PyTorch CPU script (`crates/rl/bench/sac_torch.py`), measured
//! in the same run with the same thread count, printed with ratios.
//!
//! The PyTorch side runs in its own venv (default `~/.cache/crl/torch-venv`),
//! created with `pip install torch` on first use. CI does not run this.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context};
use candle_core::Device;
use clap::Parser;
use rand::{Rng, SeedableRng};
use rl::{Agent, MlpConfig, Ppo, PpoConfig, Sac, SacConfig};

/// Benchmark SAC/PPO updates against PyTorch on CPU.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Args {
    /// Batch sizes for the SAC update.
    #[arg(long, value_delimiter = ',', default_value = "64,128,256")]
    batches: Vec<usize>,
    /// Hidden widths (both actor and critics).
    #[arg(long, value_delimiter = ',', default_value = "256,256")]
    hidden: Vec<usize>,
    /// Seconds per measurement.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Threads (this crate's kernels are single-threaded; PyTorch is pinned to the same).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Skip the PyTorch side.
    #[arg(long)]
    no_torch: bool,
    /// Only the SAC update (for profiling).
    #[arg(long)]
    sac_only: bool,
    /// Compare the pinned (reproducible, default) kernel with the opt-in `gemm`
    /// dispatching kernel in the same run instead of comparing with PyTorch:
    /// SAC updates/s per batch and the PPO epoch, interleaved, with ratios.
    #[arg(long)]
    compare_kernels: bool,
    /// Compare the fused CPU kernels with the candle updates on this device
    /// (`cpu`, or `cuda` / `cuda:N` with the `cuda` feature) in the same run:
    /// a parity check of SAC's two paths first, then SAC updates/s per batch
    /// and the PPO epoch, interleaved, with ratios.
    #[arg(long, value_name = "DEVICE")]
    compare_device: Option<String>,
    /// Python interpreter with torch; default: the managed venv (created if missing).
    #[arg(long)]
    python: Option<PathBuf>,
}

const OBS: usize = 39;
const ACT: usize = 4;

/// A SAC learner (paper defaults, `hidden` for actor and critics) with
/// 10 000 random transitions in its buffer; its updates on `device` (candle)
/// or on the fused kernels (`None`).
fn bench_sac(batch: usize, hidden: &[usize], device: Option<&Device>) -> anyhow::Result<Sac> {
    let cfg = SacConfig {
        actor: MlpConfig::relu(hidden),
        critic: MlpConfig::relu(hidden),
        batch_size: batch,
        ..SacConfig::default()
    };
    let mut sac = Sac::new(cfg, OBS, ACT, 0)?;
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    for _ in 0..10_000 {
        let o: Vec<f32> = (0..OBS).map(|_| r.random_range(-1.0..1.0)).collect();
        let n: Vec<f32> = (0..OBS).map(|_| r.random_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..ACT).map(|_| r.random_range(-1.0..1.0)).collect();
        sac.buffer.push(&o, &a, r.random_range(-1.0..1.0), &n, false);
    }
    sac.set_device(device.cloned())?;
    Ok(sac)
}

fn sac_updates_per_sec(batch: usize, hidden: &[usize], seconds: f64) -> anyhow::Result<f64> {
    sac_updates_per_sec_on(batch, hidden, seconds, None)
}

fn sac_updates_per_sec_on(
    batch: usize,
    hidden: &[usize],
    seconds: f64,
    device: Option<&Device>,
) -> anyhow::Result<f64> {
    let mut sac = bench_sac(batch, hidden, device)?;
    for _ in 0..20 {
        sac.update()?;
    }
    // Best 1-second window: robust to other load on a shared machine (the
    // PyTorch script measures the same way).
    let t0 = Instant::now();
    let mut best = 0.0f64;
    while t0.elapsed().as_secs_f64() < seconds {
        let w = Instant::now();
        let mut n = 0u64;
        while w.elapsed().as_secs_f64() < 1.0 {
            sac.update()?;
            n += 1;
        }
        best = best.max(n as f64 / w.elapsed().as_secs_f64());
    }
    Ok(best)
}

fn actor_b1_us(hidden: &[usize]) -> anyhow::Result<f64> {
    let cfg = SacConfig { actor: MlpConfig::relu(hidden), critic: MlpConfig::relu(hidden), ..SacConfig::default() };
    let mut sac = Sac::new(cfg, OBS, ACT, 0)?;
    let obs = vec![0.1f32; OBS];
    let mut a = [0.0f32; ACT];
    for _ in 0..1000 {
        sac.act_deterministic(&obs, &mut a);
    }
    let iters = 100_000;
    let t0 = Instant::now();
    for _ in 0..iters {
        sac.act_deterministic(std::hint::black_box(&obs), &mut a);
    }
    Ok(t0.elapsed().as_secs_f64() / iters as f64 * 1e6)
}

fn ppo_epoch_secs() -> anyhow::Result<f64> {
    ppo_epoch_secs_on(None)
}

/// Seconds of one PPO epoch (policy and value, 15k steps, minibatch 128, the
/// paper's networks) with its updates on `device` (candle) or the fused kernels.
fn ppo_epoch_secs_on(device: Option<&Device>) -> anyhow::Result<f64> {
    let n = 15_000;
    let cfg = PpoConfig { epochs: 1, steps_per_iteration: n, ..PpoConfig::default() };
    let mut ppo = Ppo::new(cfg, OBS, ACT, 0)?;
    ppo.set_device(device.cloned())?;
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let mut fill = |ppo: &mut Ppo| {
        let ro = &mut ppo.rollout;
        ro.clear();
        for _ in 0..n {
            ro.obs.extend((0..OBS).map(|_| r.random_range(-1.0f32..1.0)));
            ro.action.extend((0..ACT).map(|_| r.random_range(-1.0f32..1.0)));
            ro.logp.push(-5.0 + r.random_range(-1.0f32..1.0));
            ro.value.push(r.random_range(-1.0f32..1.0));
            ro.reward.push(r.random_range(-1.0f32..1.0));
            ro.next_value.push(r.random_range(-1.0f32..1.0));
            ro.episode_end.push(if r.random_range(0..500) == 0 { 1.0 } else { 0.0 });
        }
    };
    fill(&mut ppo);
    ppo.update()?;
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        fill(&mut ppo);
        let t0 = Instant::now();
        ppo.update()?;
        best = best.min(t0.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// Pinned vs gemm kernel in one run; each measurement alternates kernels
/// twice (pinned, gemm, pinned, gemm) and keeps each kernel's best.
fn compare_kernels(args: &Args) -> anyhow::Result<()> {
    use rl::linalg::{set_kernel, Kernel};
    let kernels = [Kernel::Pinned, Kernel::GemmDispatch];
    println!("{:<28} {:>12} {:>12} {:>14}", "measurement", "pinned", "gemm", "pinned/gemm");
    for &b in &args.batches {
        let mut best = [0.0f64; 2];
        for _ in 0..2 {
            for (i, k) in kernels.iter().enumerate() {
                set_kernel(*k);
                best[i] = best[i].max(sac_updates_per_sec(b, &args.hidden, args.seconds)?);
            }
        }
        println!(
            "{:<28} {:>12.1} {:>12.1} {:>14.3}",
            format!("SAC updates/s, batch {b}"),
            best[0],
            best[1],
            best[0] / best[1]
        );
    }
    let mut best = [f64::INFINITY; 2];
    for _ in 0..2 {
        for (i, k) in kernels.iter().enumerate() {
            set_kernel(*k);
            best[i] = best[i].min(ppo_epoch_secs()?);
        }
    }
    println!("{:<28} {:>12.3} {:>12.3} {:>14.3}", "PPO epoch (15k, mb 128), s", best[0], best[1], best[1] / best[0]);
    set_kernel(Kernel::Pinned);
    println!("(ratios > 1: the pinned kernel is faster; pinned SIMD path: {})", rl::linalg::pinned_uses_simd());
    Ok(())
}

fn torch_python(explicit: Option<PathBuf>) -> anyhow::Result<PathBuf> {
    if let Some(p) = explicit {
        return Ok(p);
    }
    let home = std::env::var_os("HOME").context("HOME not set")?;
    let venv = Path::new(&home).join(".cache/crl/torch-venv");
    let py = venv.join("bin/python");
    let has_torch =
        py.is_file() && Command::new(&py).args(["-c", "import torch"]).status().map(|s| s.success()).unwrap_or(false);
    if !has_torch {
        eprintln!("creating {} and installing torch from PyPI (large download, first run only)", venv.display());
        let st =
            Command::new("python3").arg("-m").arg("venv").arg(&venv).status().context("running python3 -m venv")?;
        if !st.success() {
            bail!("python3 -m venv {} failed", venv.display());
        }
        let st =
            Command::new(venv.join("bin/pip")).args(["install", "torch", "numpy"]).status().context("running pip")?;
        if !st.success() {
            bail!("pip install torch failed");
        }
    }
    Ok(py)
}

/// `--compare-device`: parity of SAC's candle update with the fused kernels
/// (from one seed: the largest parameter differences after 1, 10, 50 and 200
/// updates; the first must agree to float rounding, later ones grow as
/// rounding flips ReLU and min() choices and Adam amplifies them), then SAC
/// updates/s and the PPO epoch on both, interleaved, best of 2.
fn compare_device(args: &Args, name: &str) -> anyhow::Result<()> {
    let device = rl::candle_ref::device(name)?;
    println!("candle device: {name} ({device:?})");
    for &b in &args.batches {
        let mut fused = bench_sac(b, &args.hidden, None)?;
        let mut candle = bench_sac(b, &args.hidden, Some(&device))?;
        let diff = |p: &[f32], q: &[f32]| p.iter().zip(q).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
        let mut line = format!("parity, batch {b}: max |actor diff| / |qf1 diff| after");
        let mut done = 0;
        for n in [1, 10, 50, 200] {
            let (mut x, mut y) = (rl::SacStats::default(), rl::SacStats::default());
            for _ in done..n {
                x = fused.update()?;
                y = candle.update()?;
            }
            done = n;
            let (d, dq) = (diff(&fused.actor.params, &candle.actor.params), diff(&fused.q1, &candle.q1));
            line += &format!(" {n}: {d:.1e}/{dq:.1e}");
            if n == 1 && !(d < 1e-5 && dq < 1e-5 && (x.qf1_loss - y.qf1_loss).abs() <= 1e-4 * x.qf1_loss.abs()) {
                bail!(
                    "the candle update on {name} does not compute what the fused kernels compute (batch {b}): {line}"
                );
            }
        }
        println!("{line}");
    }
    println!("{:<28} {:>12} {:>12} {:>8}", "SAC updates/s", "fused CPU", name, "ratio");
    for &b in &args.batches {
        let (mut f, mut c) = (0.0f64, 0.0f64);
        for _ in 0..2 {
            f = f.max(sac_updates_per_sec_on(b, &args.hidden, args.seconds, None)?);
            c = c.max(sac_updates_per_sec_on(b, &args.hidden, args.seconds, Some(&device))?);
        }
        println!("{:<28} {:>12.1} {:>12.1} {:>7.2}x", format!("batch {b}"), f, c, c / f);
    }
    let (mut f, mut c) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..2 {
        f = f.min(ppo_epoch_secs_on(None)?);
        c = c.min(ppo_epoch_secs_on(Some(&device))?);
    }
    println!("{:<28} {:>12.3} {:>12.3} {:>7.2}x", "PPO epoch (15k, mb 128), s", f, c, f / c);
    println!("(ratios > 1: the candle device is faster)");
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    if args.threads != 1 {
        bail!("this crate's kernels are single-threaded; compare at --threads 1");
    }
    println!("rl-bench: obs {OBS}, act {ACT}, hidden {:?}, {} thread", args.hidden, args.threads);
    if let Some(name) = &args.compare_device {
        return compare_device(&args, name);
    }
    if args.compare_kernels {
        return compare_kernels(&args);
    }
    let mut ours = Vec::new();
    for &b in &args.batches {
        let u = sac_updates_per_sec(b, &args.hidden, args.seconds)?;
        eprintln!("  ours: SAC batch {b}: {u:.1} updates/s");
        ours.push(u);
    }
    if args.sac_only {
        return Ok(());
    }
    let b1 = actor_b1_us(&args.hidden)?;
    let ppo = ppo_epoch_secs()?;
    let torch = if args.no_torch {
        None
    } else {
        let py = torch_python(args.python.clone())?;
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/sac_torch.py");
        let batches = args.batches.iter().map(|b| b.to_string()).collect::<Vec<_>>().join(",");
        let hidden = args.hidden.iter().map(|b| b.to_string()).collect::<Vec<_>>().join(",");
        let out = Command::new(&py)
            .arg(&script)
            .args(["--threads", &args.threads.to_string(), "--batches", &batches, "--hidden", &hidden])
            .args(["--seconds", &args.seconds.to_string()])
            .env("OMP_NUM_THREADS", args.threads.to_string())
            .env("MKL_NUM_THREADS", args.threads.to_string())
            .output()
            .with_context(|| format!("running {}", script.display()))?;
        if !out.status.success() {
            bail!("torch script failed: {}", String::from_utf8_lossy(&out.stderr));
        }
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).context("torch script output")?;
        Some(v)
    };
    println!("{:<28} {:>12} {:>12} {:>8}", "measurement", "rl (ours)", "pytorch", "ratio");
    for (i, &b) in args.batches.iter().enumerate() {
        let t = torch.as_ref().and_then(|v| v["sac_updates_per_sec"][b.to_string()].as_f64());
        let ratio = t.map(|t| format!("{:.2}x", ours[i] / t)).unwrap_or_else(|| "-".into());
        let ts = t.map(|t| format!("{t:.1}")).unwrap_or_else(|| "-".into());
        println!("{:<28} {:>12.1} {:>12} {:>8}", format!("SAC updates/s, batch {b}"), ours[i], ts, ratio);
    }
    let t_b1 = torch.as_ref().and_then(|v| v["actor_b1_us"].as_f64());
    println!(
        "{:<28} {:>12.2} {:>12} {:>8}",
        "actor batch-1 forward, us",
        b1,
        t_b1.map(|t| format!("{t:.2}")).unwrap_or_else(|| "-".into()),
        t_b1.map(|t| format!("{:.2}x", t / b1)).unwrap_or_else(|| "-".into())
    );
    let t_ppo = torch.as_ref().and_then(|v| v["ppo_epoch_secs"].as_f64());
    println!(
        "{:<28} {:>12.3} {:>12} {:>8}",
        "PPO epoch (15k, mb 128), s",
        ppo,
        t_ppo.map(|t| format!("{t:.3}")).unwrap_or_else(|| "-".into()),
        t_ppo.map(|t| format!("{:.2}x", t / ppo)).unwrap_or_else(|| "-".into())
    );
    if let Some(v) = &torch {
        println!("pytorch {} with {} thread(s)", v["torch"], v["threads"]);
    }
    Ok(())
}

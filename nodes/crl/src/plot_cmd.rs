//! `crl plot`: PNG plots from results directories.

use anyhow::{bail, Context, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Run directories holding metrics.jsonl (one curve each, named after the directory).
    #[arg(long, value_delimiter = ',', required = true)]
    runs: Vec<PathBuf>,
    /// Metric to plot against global_step.
    #[arg(long, default_value = "eval/success_rate")]
    metric: String,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value = "")]
    title: String,
}

/// The (global_step, value) points of one metric in a metrics.jsonl file.
pub fn read_metric(path: &std::path::Path, metric: &str) -> Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut points = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let v: serde_json::Value =
            serde_json::from_str(line).with_context(|| format!("{}:{}: not JSON", path.display(), i + 1))?;
        if let (Some(step), Some(value)) = (v["global_step"].as_f64(), v[metric].as_f64()) {
            points.push((step, value));
        }
    }
    Ok(points)
}

pub fn run(a: PlotArgs) -> Result<()> {
    let mut series = Vec::new();
    for dir in &a.runs {
        let points = read_metric(&dir.join("metrics.jsonl"), &a.metric)?;
        if points.is_empty() {
            bail!("{} has no {} values", dir.display(), a.metric);
        }
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        series.push(report::Series { name, points });
    }
    let y_range = a.metric.contains("success").then_some((-0.02, 1.02));
    let title = if a.title.is_empty() { a.metric.clone() } else { a.title.clone() };
    report::line_chart(&a.out, &title, "env steps", &a.metric, &series, y_range)?;
    println!("wrote {}", a.out.display());
    Ok(())
}

//! The reference a DDS benchmark of ours is measured against, in the same
//! run: Cyclone DDS's own `ddsperf` (Debian `cyclonedds-tools`, installed by
//! `scripts/setup.sh`) ping/pong between two processes on this machine,
//! 12-byte samples, reliable. A DDS stack in C independent of ours
//! (`ros2-client`/RustDDS): the floor a DDS round trip costs here. Used by
//! `crl bench act` and `examples/bench.rs`.

use serde::Serialize;

/// What one `ddsperf` ping/pong measured.
#[derive(Debug, Clone, Serialize)]
pub struct Reference {
    /// Median over ddsperf's one-second reports of their round-trip p50, us.
    pub p50_us: f64,
    /// Median over the reports of their p99, us.
    pub p99_us: f64,
    /// Round trips in the reports used.
    pub roundtrips: u64,
    /// Domain it ran on.
    pub domain: u16,
    /// `ddsperf` command lines run (pong, then ping).
    pub commands: [String; 2],
}

/// One ddsperf ping report line (`... size 12 mean 21.3us min 12.0us 50%
/// 12.9us 90% 14.6us 99% 83.5us max 2483.0us cnt 23347`): (p50, p99, count).
pub fn parse_line(line: &str) -> Option<(f64, f64, u64)> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let after = |key: &str| words.iter().position(|w| *w == key).and_then(|i| words.get(i + 1));
    let us = |key: &str| after(key).and_then(|v| v.strip_suffix("us")).and_then(|v| v.parse::<f64>().ok());
    Some((us("50%")?, us("99%")?, after("cnt")?.parse().ok()?))
}

/// Runs ddsperf pong and ping for `secs` seconds on `domain`. `Err` says
/// why there is no reference (not installed, no reports): the caller
/// prints that instead of a ratio.
pub fn reference(domain: u16, secs: u32) -> std::result::Result<Reference, String> {
    use std::process::{Command, Stdio};
    let d = domain.to_string();
    let pong_args = ["-i".to_string(), d.clone(), "-D".into(), (secs + 2).to_string(), "pong".into()];
    let ping_args = ["-i".to_string(), d, "-D".into(), secs.to_string(), "ping".into()];
    let mut pong = Command::new("ddsperf")
        .args(&pong_args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("ddsperf not runnable ({e}); install cyclonedds-tools (scripts/setup.sh)"))?;
    let ping = Command::new("ddsperf").args(&ping_args).stderr(Stdio::null()).output();
    // pong ends by itself after its -D; stop it now that ping is done.
    let _ = pong.kill();
    let _ = pong.wait();
    let ping = ping.map_err(|e| format!("ddsperf ping: {e}"))?;
    let text = String::from_utf8_lossy(&ping.stdout);
    // The first report includes discovery and warm-up: skip it when there are more.
    let mut reports: Vec<(f64, f64, u64)> = text.lines().filter_map(parse_line).collect();
    if reports.len() > 1 {
        reports.remove(0);
    }
    if reports.is_empty() {
        return Err(format!("ddsperf ping printed no round-trip report (exit {:?})", ping.status.code()));
    }
    let col = |f: fn(&(f64, f64, u64)) -> f64| median(reports.iter().map(f).collect());
    Ok(Reference {
        p50_us: col(|r| r.0),
        p99_us: col(|r| r.1),
        roundtrips: reports.iter().map(|r| r.2).sum(),
        domain,
        commands: [format!("ddsperf {}", pong_args.join(" ")), format!("ddsperf {}", ping_args.join(" "))],
    })
}

/// Median (mean of the middle two for an even count); `v` is not empty.
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ddsperf's report lines give (p50, p99, count); its other lines give nothing.
    #[test]
    fn ddsperf_report_lines_parse() {
        let line = "[5467] 3.000  vm:5465 size 12 mean 20.971us min 12.032us 50% 12.944us 90% 14.592us 99% 61.875us max 2444.273us cnt 23766";
        assert_eq!(parse_line(line), Some((12.944, 61.875, 23766)));
        assert_eq!(parse_line("[5467] 3.000  rss:7.6MB vcsw:11471 ivcsw:12391 recvUC:14%+18%"), None);
        assert_eq!(parse_line("[5467] participant vm:5465: new"), None);
    }
}

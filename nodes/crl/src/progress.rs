//! Progress bars for the long commands (`crl train`, `crl sequence`, `crl
//! experiment`, `crl study`, `crl bag play`, `crl bag repair`, `crl bag
//! bench`, `crl bench graph`),
//! drawn with indicatif on stderr only when stderr is a terminal (piped into
//! a file, a CI log or a Slurm output nothing of them is written). Log lines
//! go through [`LogWriter`], which lifts the bars, writes the line and draws
//! them again, so a bar is never torn by a log line.

use std::io::Write;
use std::sync::OnceLock;

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

fn multi() -> &'static MultiProgress {
    static MULTI: OnceLock<MultiProgress> = OnceLock::new();
    MULTI.get_or_init(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr_with_hz(4)))
}

/// A bar of `total` env steps, `what` before it.
pub fn steps(total: u64, what: &str) -> ProgressBar {
    counted(total, "env steps", what)
}

/// A bar of `total` messages (`crl bag play`), `what` before it.
pub fn messages(total: u64, what: &str) -> ProgressBar {
    counted(total, "messages", what)
}

/// A bar of `total` bytes (`crl bag repair`), `what` before it.
pub fn bytes(total: u64, what: &str) -> ProgressBar {
    bar(total, "{bytes}/{total_bytes}, {bytes_per_sec}", what)
}

/// A bar of `total` things counted in `unit` (e.g. "graphs"), `what` before it.
pub fn counted(total: u64, unit: &str, what: &str) -> ProgressBar {
    bar(total, &format!("{{human_pos}}/{{human_len}} {unit}, {{per_sec:0}}"), what)
}

/// Every bar's one style: `what`, the bar, `count` (an indicatif template
/// fragment: position, total, rate), the ETA and the message.
fn bar(total: u64, count: &str, what: &str) -> ProgressBar {
    let bar = multi().add(ProgressBar::new(total));
    let style =
        ProgressStyle::with_template(&format!("{{prefix}} [{{bar:32.cyan/blue}}] {count}, eta {{eta}} {{msg}}"))
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
    bar.set_style(style);
    bar.set_prefix(what.to_string());
    bar
}

/// Runs `f` (which prints) with the bars lifted.
pub fn suspend<R>(f: impl FnOnce() -> R) -> R {
    multi().suspend(f)
}

/// A line on stderr above the bars (`eprintln!` would tear them).
pub fn line(text: &str) {
    suspend(|| eprintln!("{text}"));
}

/// The `tracing` writer of the `crl` binary: stderr, around the bars.
#[derive(Debug, Clone, Copy, Default)]
pub struct LogWriter;

impl Write for LogWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        multi().suspend(|| std::io::stderr().write_all(buf))?;
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        std::io::stderr().flush()
    }
}

impl<'a> tracing_subscriber::fmt::MakeWriter<'a> for LogWriter {
    type Writer = LogWriter;
    fn make_writer(&'a self) -> Self::Writer {
        LogWriter
    }
}

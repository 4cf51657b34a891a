//! `crl bag ...`: inspect, repair, replay and benchmark MCAP recordings
//! (the `record` crate), and write a synthetic demo recording.
//!
//! `play` publishes over DDS through `transport::replay::DdsSink` (one
//! typed publisher per topic, the graph's QoS for the type), or prints with
//! `--dry-run`; `bench --dds` measures the recorder node through DDS.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use record::bench::BenchKind;
use record::synth::Stream;
use record::{
    BulkMode, ManualClock, PlayOptions, Played, Recorder, RecorderConfig, SinkError, SystemClock, Timing, TopicFilter,
};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Debug, Args)]
pub struct BagArgs {
    #[command(subcommand)]
    command: BagCommand,
}

#[derive(Debug, Subcommand)]
enum BagCommand {
    /// Topics, types, message counts and duration of a recording (from its summary, else by scanning).
    Info {
        /// MCAP file, or rosbag2 directory holding one.
        file: PathBuf,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Rebuild the summary and indexes of a file without them (e.g. its recorder was killed);
    /// keeps every complete chunk and reports what was lost. For a rosbag2 directory, also
    /// rewrites metadata.yaml.
    Repair {
        /// MCAP file or rosbag2 directory.
        input: PathBuf,
        /// Output file (default: repair in place through a temporary file and a rename).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Replay a recording over DDS in log-time order with its original timing (or --fast).
    ///
    /// Each message is published on its recorded topic (resolved through
    /// `--ros-args` remaps after `--`) on $ROS_DOMAIN_ID (or --domain). --dry-run
    /// prints each message's time, topic, type and size instead.
    Play(PlayArgs),
    /// Recording throughput (messages/s, MB/s) for Observation-sized and 1 MB BulkChunk messages;
    /// with --dds, through DDS into the recorder node, against a plain subscriber.
    Bench(BenchArgs),
    /// Write a deterministic synthetic recording of every crl_msgs type (for demos and crash tests).
    RecordDemo(DemoArgs),
}

#[derive(Debug, Args)]
struct PlayArgs {
    /// MCAP file, or rosbag2 directory (every file of a split bag, in order).
    file: PathBuf,
    /// Play the recording again and again until interrupted (`ros2 bag play --loop`).
    #[arg(long = "loop")]
    repeat: bool,
    /// Play only topics matching these patterns (`*` wildcards; repeatable).
    #[arg(long = "topic")]
    topics: Vec<String>,
    /// Skip topics matching these patterns (repeatable).
    #[arg(long)]
    exclude: Vec<String>,
    /// Playback speed factor for the original timing (2 = twice as fast).
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Do not wait between messages.
    #[arg(long)]
    fast: bool,
    /// Publish the playback time on /clock (rosgraph_msgs/Clock) at this rate
    /// in Hz of recorded time (40 if no rate is given), as `ros2 bag play
    /// --clock`; nodes with `use_sim_time:=true` then stamp with the
    /// recording's time. A recorded /clock is not played then.
    #[arg(long, num_args = 0..=1, default_missing_value = "40", value_name = "HZ")]
    clock: Option<f64>,
    /// Print the messages instead of publishing them.
    #[arg(long)]
    dry_run: bool,
    /// DDS domain (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain: Option<u16>,
    /// Wait up to this many seconds for every topic to have a subscriber before playing.
    #[arg(long, default_value_t = 0.0)]
    wait_subscribers_secs: f64,
    /// Keep the node up this long after the last message, so reliable readers get the tail.
    #[arg(long, default_value_t = transport::node::LINGER.as_millis() as u64)]
    linger_ms: u64,
    /// History depth of the publishers (a fast replay queues this many unacknowledged samples).
    #[arg(long, default_value_t = transport::replay::DEFAULT_DEPTH)]
    depth: usize,
    /// ROS arguments for the player node, after `--` (e.g. `-- --ros-args -r /crl/sim/observation:=/obs`).
    #[arg(last = true)]
    ros_args: Vec<String>,
}

#[derive(Debug, Args)]
struct BenchArgs {
    /// Observation messages to record.
    #[arg(long, default_value_t = 200_000)]
    small: u64,
    /// 1 MB BulkChunk messages to record.
    #[arg(long, default_value_t = 200)]
    large: u64,
    /// Directory for the scratch files (default: the system temp dir).
    #[arg(long)]
    dir: Option<PathBuf>,
    /// Chunk size in bytes.
    #[arg(long, default_value_t = RecorderConfig::default().chunk_size_bytes)]
    chunk_size: u64,
    /// Measure the recorder node through DDS instead of the writer alone
    /// (--small observations and --large 1 MB chunks, each also into a counting subscriber).
    #[arg(long)]
    dds: bool,
    /// DDS domain of --dds.
    #[arg(long, default_value_t = 97)]
    domain: u16,
}

#[derive(Debug, Args)]
struct DemoArgs {
    /// Output MCAP file (or rosbag2 directory with --rosbag2).
    #[arg(long)]
    out: PathBuf,
    /// Write a rosbag2 directory (metadata.yaml + <dir>_0.mcap).
    #[arg(long)]
    rosbag2: bool,
    /// Seed of the synthetic values.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Messages to write (0: until killed).
    #[arg(long, default_value_t = 1000)]
    count: u64,
    /// Messages per second of (wall-clock) pacing; 0 writes as fast as possible.
    #[arg(long, default_value_t = 0.0)]
    rate: f64,
    /// Chunk size in bytes.
    #[arg(long, default_value_t = RecorderConfig::default().chunk_size_bytes)]
    chunk_size: u64,
    /// Longest sequence in a synthetic message.
    #[arg(long, default_value_t = 8)]
    max_seq_len: usize,
    /// Record BulkChunk topics summarised (one data-less chunk per transfer).
    #[arg(long)]
    summarize_bulk: bool,
}

/// Runs a `crl bag` subcommand.
pub fn run(args: BagArgs) -> Result<()> {
    match args.command {
        BagCommand::Info { file, json } => info_all(&bag_files(&file)?, json),
        BagCommand::Repair { input, output, json } => repair(&input, output.as_deref(), json),
        BagCommand::Play(a) => play(a),
        BagCommand::Bench(a) => bench(a),
        BagCommand::RecordDemo(a) => demo(a),
    }
}

/// The MCAP files of `path`: itself; a rosbag2 directory's files in order
/// (several when the recorder split it); else a directory's single `.mcap`.
fn bag_files(path: &Path) -> Result<Vec<PathBuf>> {
    if path.is_dir() {
        let files = record::rosbag2::files_of(path).with_context(|| format!("reading {}", path.display()))?;
        if !files.is_empty() {
            return Ok(files);
        }
    }
    Ok(vec![mcap_in(path)?])
}

/// [`info`] of every file of a bag (one JSON array for several).
fn info_all(files: &[PathBuf], json: bool) -> Result<()> {
    if let [one] = files {
        return info(one, json);
    }
    if json {
        let all = files
            .iter()
            .map(|f| record::info(f).with_context(|| format!("reading {}", f.display())))
            .collect::<Result<Vec<_>>>()?;
        println!("{}", serde_json::to_string_pretty(&all)?);
        return Ok(());
    }
    for (k, f) in files.iter().enumerate() {
        println!("== file {} of {} ==", k + 1, files.len());
        info(f, false)?;
    }
    Ok(())
}

/// The MCAP file of `path`: itself, or the single `.mcap` of a rosbag2 directory.
fn mcap_in(path: &Path) -> Result<PathBuf> {
    if !path.is_dir() {
        return Ok(path.into());
    }
    let mut found: Vec<PathBuf> = std::fs::read_dir(path)
        .with_context(|| format!("reading {}", path.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    found.sort();
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => bail!("{}: no .mcap file in this directory", path.display()),
        n => bail!("{}: {n} .mcap files; name one", path.display()),
    }
}

fn secs(nanos: u64) -> f64 {
    nanos as f64 / 1e9
}

fn info(file: &Path, json: bool) -> Result<()> {
    let i = record::info(file).with_context(|| format!("reading {}", file.display()))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&i)?);
        return Ok(());
    }
    println!("file:      {} ({} bytes)", i.path.display(), i.file_bytes);
    println!("profile:   {}   library: {}", i.profile, i.library);
    println!("summary:   {}", if i.has_summary { "yes" } else { "no (counts from a scan; run `crl bag repair`)" });
    if let Some(t) = i.truncated_at {
        println!("truncated: at byte {t} (the data after it is an incomplete record)");
    }
    println!("messages:  {}   chunks: {}   damaged chunks: {}", i.message_count, i.chunk_count, i.damaged_chunks);
    match (i.start_nanos, i.end_nanos) {
        (Some(s), Some(e)) => println!("duration:  {:.3} s   (start {:.3}, end {:.3})", secs(e - s), secs(s), secs(e)),
        _ => println!("duration:  0 s (no messages)"),
    }
    let w = i.topics.iter().map(|t| t.topic.len()).max().unwrap_or(5).max(5);
    let tw = i.topics.iter().map(|t| t.type_name.len()).max().unwrap_or(4).max(4);
    println!("{:<w$}  {:<tw$}  {:>9}", "topic", "type", "messages");
    for t in &i.topics {
        println!("{:<w$}  {:<tw$}  {:>9}", t.topic, t.type_name, t.message_count);
    }
    Ok(())
}

/// One file repaired, with a bar of its bytes read.
fn repair_one(file: &Path, output: Option<&Path>) -> Result<record::RepairReport> {
    let name = file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let bar = crate::progress::bytes(0, &format!("repair {name}"));
    let r = record::repair_reporting(file, output, &|read, total| {
        // Redrawn at most every 1 MiB read (the bar itself draws at 4 Hz).
        if read >= bar.position() + (1 << 20) || read == total {
            bar.set_length(total);
            bar.set_position(read);
        }
    });
    bar.finish_and_clear();
    r.with_context(|| format!("repairing {}", file.display()))
}

fn repair(input: &Path, output: Option<&Path>, json: bool) -> Result<()> {
    let files = bag_files(input)?;
    // A split bag: the files that lack their summary (a killed recorder
    // leaves only its last one so), each in place.
    let file = match files.as_slice() {
        [one] => one.clone(),
        many => {
            if output.is_some() {
                bail!("{}: a bag of {} files is repaired in place (no --output)", input.display(), many.len());
            }
            let cut: Vec<&PathBuf> =
                many.iter().filter(|f| record::info(f).map(|i| !i.has_summary).unwrap_or(true)).collect();
            // All but the last cut file here; the last (or, none cut, the bag's last) below.
            let (last, rest) = cut.split_last().map_or((&many[many.len() - 1], &[][..]), |(l, r)| (*l, r));
            for f in rest {
                repair_one(f, None)?;
            }
            last.clone()
        }
    };
    let rep = repair_one(&file, output)?;
    if input.is_dir() && output.is_none() {
        let i = record::info(&file)?;
        record::rosbag2::write_metadata(input, &i).context("writing metadata.yaml")?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rep)?);
        return Ok(());
    }
    println!("repaired {} -> {}", rep.input.display(), rep.output.display());
    println!(
        "recovered: {} messages ({} loose) from {} chunks; {} of {} bytes salvaged",
        rep.messages_recovered, rep.loose_messages, rep.chunks_recovered, rep.salvaged_through, rep.input_bytes
    );
    println!(
        "lost:      {} bytes at the end (an incomplete record){}",
        rep.lost_tail_bytes,
        if rep.chunks_damaged > 0 { format!(", {} damaged chunks", rep.chunks_damaged) } else { String::new() }
    );
    for (topic, n) in &rep.per_topic {
        println!("  {topic}: {n}");
    }
    Ok(())
}

fn play(a: PlayArgs) -> Result<()> {
    let files = bag_files(&a.file)?;
    let options = PlayOptions {
        topics: TopicFilter { include: a.topics.clone(), exclude: a.exclude.clone() },
        timing: if a.fast { Timing::AsFastAsPossible } else { Timing::Original { rate: a.rate } },
        clock_hz: a.clock,
    };
    let rep = if a.dry_run {
        let out = std::io::stdout();
        let mut out = out.lock();
        let mut sink = |m: &Played<'_>| -> std::result::Result<(), SinkError> {
            writeln!(
                out,
                "{:>12.6}  {}  {}  {} bytes  seq {}",
                secs(m.offset_nanos),
                m.topic,
                m.type_name,
                m.cdr.len(),
                m.sequence
            )?;
            Ok(())
        };
        play_files(&files, a.repeat, &mut |f| record::play(f, &options, &SystemClock, &mut sink))?
    } else {
        play_dds(&a, &files, &options)?
    };
    eprintln!(
        "played {} messages ({} skipped by filter) spanning {:.3} s in {:.3} s",
        rep.played,
        rep.skipped_by_filter,
        secs(rep.span_nanos),
        secs(rep.elapsed_nanos)
    );
    Ok(())
}

/// Plays `files` one after the other with `play_one` (again from the first
/// with `repeat`, until interrupted), adding up their reports.
fn play_files(
    files: &[PathBuf],
    repeat: bool,
    play_one: &mut dyn FnMut(&Path) -> record::Result<record::PlayReport>,
) -> Result<record::PlayReport> {
    let mut total = record::PlayReport::default();
    loop {
        for f in files {
            let r = play_one(f).with_context(|| format!("playing {}", f.display()))?;
            total.played += r.played;
            total.skipped_by_filter += r.skipped_by_filter;
            total.span_nanos += r.span_nanos;
            total.elapsed_nanos += r.elapsed_nanos;
            total.clock_ticks += r.clock_ticks;
            for (t, n) in r.per_topic {
                *total.per_topic.entry(t).or_default() += n;
            }
        }
        if !repeat {
            return Ok(total);
        }
    }
}

fn play_dds(a: &PlayArgs, files: &[PathBuf], options: &PlayOptions) -> Result<record::PlayReport> {
    let ros = transport::RosArgs::parse(a.ros_args.iter().cloned()).context("player --ros-args")?;
    if !ros.user_args.is_empty() {
        bail!("unexpected arguments after `--`: {:?} (only --ros-args ... belongs there)", ros.user_args);
    }
    let mut node = transport::Node::new("player", &ros, a.domain).context("starting the player node")?;
    let mut sink = transport::replay::DdsSink::new(&mut node, a.depth);
    if a.wait_subscribers_secs > 0.0 {
        let mut topics = Vec::new();
        for f in files {
            let info = record::info(f).with_context(|| format!("reading {}", f.display()))?;
            for t in info.topics.into_iter().filter(|t| options.topics.accepts(&t.topic)) {
                if !topics.iter().any(|(n, _): &(String, String)| *n == t.topic) {
                    topics.push((t.topic, t.type_name));
                }
            }
        }
        sink.prepare(topics.iter().map(|(n, t)| (n.as_str(), t.as_str())))?;
        let missing = sink.wait_for_subscribers(std::time::Duration::from_secs_f64(a.wait_subscribers_secs));
        if !missing.is_empty() {
            tracing::warn!(?missing, "no subscriber yet; playing anyway");
        }
    }
    // A bar of the messages one pass plays (on a terminal only); each pass of
    // --loop adds as many again.
    let mut pass = 0u64;
    for f in files {
        // A file info cannot summarise (cut by a killed recorder) plays all the
        // same (record::play reads what is there); its messages go uncounted.
        if let Ok(info) = record::info(f) {
            pass +=
                info.topics.iter().filter(|t| options.topics.accepts(&t.topic)).map(|t| t.message_count).sum::<u64>();
        }
    }
    let bar = crate::progress::messages(0, "play");
    let mut counted = Counted { inner: &mut sink, bar: &bar };
    let first = files.first().cloned();
    let rep = play_files(files, a.repeat, &mut |f| {
        if Some(f) == first.as_deref() {
            counted.bar.inc_length(pass);
        }
        counted.bar.set_message(f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        record::play(f, options, &SystemClock, &mut counted)
    })?;
    // Left drawn (what was played), as `ros2 bag play` leaves its last line.
    bar.finish();
    // The publishers stay up while lingering (dropped, their writers could
    // repair nothing).
    std::thread::sleep(std::time::Duration::from_millis(a.linger_ms));
    let stats = sink.stats().clone();
    drop(sink);
    for (topic, n) in &stats.unsupported {
        eprintln!("skipped {n} messages on {topic}: not a topic type");
    }
    Ok(rep)
}

/// A sink that counts what it forwards on a progress bar.
struct Counted<'s, S: record::Sink> {
    inner: &'s mut S,
    bar: &'s indicatif::ProgressBar,
}

impl<S: record::Sink> record::Sink for Counted<'_, S> {
    fn send(&mut self, msg: &Played<'_>) -> std::result::Result<(), SinkError> {
        let r = self.inner.send(msg);
        self.bar.inc(1);
        r
    }

    fn clock(&mut self, log_time: u64) -> std::result::Result<(), SinkError> {
        self.inner.clock(log_time)
    }
}

fn bench(a: BenchArgs) -> Result<()> {
    let dir = a.dir.clone().unwrap_or_else(std::env::temp_dir);
    if a.dds {
        return bench_dds(&a, &dir);
    }
    let config = RecorderConfig { chunk_size_bytes: a.chunk_size, ..Default::default() };
    println!("{:<12} {:>9} {:>12} {:>10} {:>8} {:>12}", "messages", "count", "msgs/s", "MB/s", "secs", "file/payload");
    for (kind, n) in [(BenchKind::Observation, a.small), (BenchKind::Bulk1Mb, a.large)] {
        if n == 0 {
            continue;
        }
        let bar = crate::progress::messages(n, &format!("bench {kind:?}"));
        let r = record::bench::run_with(&dir, kind, n, &config, &mut |done| bar.set_position(done));
        bar.finish_and_clear();
        let r = r?;
        println!(
            "{:<12} {:>9} {:>12.0} {:>10.1} {:>8.3} {:>12.3}",
            match kind {
                BenchKind::Observation => "observation",
                BenchKind::Bulk1Mb => "bulk_1mb",
            },
            r.messages,
            r.messages_per_sec,
            r.mb_per_sec,
            r.seconds,
            r.file_bytes as f64 / r.payload_bytes.max(1) as f64
        );
    }
    Ok(())
}

fn bench_dds(a: &BenchArgs, dir: &Path) -> Result<()> {
    use recorder_node::bench::DdsBenchKind;
    println!(
        "{:<12} {:>7} {:>9} {:>13} {:>13} {:>10} {:>7} {:>9}",
        "messages", "count", "bytes", "plain msg/s", "recorded/s", "MB/s", "ratio", "in file"
    );
    for (kind, n) in [(DdsBenchKind::Observation, a.small), (DdsBenchKind::Bulk1Mb, a.large)] {
        if n == 0 {
            continue;
        }
        // Both phases on one bar: the counting subscriber's messages, then the recorder's.
        let bar = crate::progress::messages(2 * n, &format!("bench --dds {kind:?}"));
        let r = recorder_node::bench::run_reporting(dir, kind, n, a.domain, &|done| bar.set_position(done));
        bar.finish_and_clear();
        let r = r?;
        println!(
            "{:<12} {:>7} {:>9} {:>13.0} {:>13.0} {:>10.1} {:>7.2} {:>9}",
            match kind {
                DdsBenchKind::Observation => "observation",
                DdsBenchKind::Bulk1Mb => "bulk_1mb",
            },
            r.messages,
            r.message_bytes,
            r.plain_messages_per_sec,
            r.recorded_messages_per_sec,
            r.recorded_mb_per_sec,
            r.ratio,
            r.recorded_messages
        );
    }
    Ok(())
}

fn demo(a: DemoArgs) -> Result<()> {
    let config = RecorderConfig {
        chunk_size_bytes: a.chunk_size,
        bulk: if a.summarize_bulk { BulkMode::Summarize } else { BulkMode::Record },
        ..Default::default()
    };
    // Log times come from a manual clock (1 ms per message) so the file depends only on the seed.
    let clock = Arc::new(ManualClock::new(1_700_000_000_000_000_000));
    let mut rec = if a.rosbag2 {
        Recorder::create_rosbag2(&a.out, config, clock.clone())?
    } else {
        Recorder::create(&a.out, config, clock.clone())?
    };
    let mut stream = Stream::new(a.seed, a.max_seq_len);
    let started = std::time::Instant::now();
    let mut chunks = 0;
    let stdout = std::io::stdout();
    let mut i = 0u64;
    while a.count == 0 || i < a.count {
        let item = stream.next_item()?;
        rec.write_now(&item.topic, item.sample.type_name, &item.sample.cdr)?;
        clock.advance(1_000_000);
        i += 1;
        if rec.stats().chunks > chunks {
            chunks = rec.stats().chunks;
            // Tells a watcher (the crash test) what is safely on disk.
            let mut o = stdout.lock();
            writeln!(o, "chunk {chunks} messages {}", rec.stats().messages_in_written_chunks)?;
            o.flush()?;
        }
        if a.rate > 0.0 {
            let due = std::time::Duration::from_secs_f64(i as f64 / a.rate);
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
    }
    let stats = rec.finish()?;
    eprintln!("wrote {} messages in {} chunks to {}", stats.messages, stats.chunks, a.out.display());
    Ok(())
}

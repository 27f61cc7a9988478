//! `affgrasp_bag record | play | info`: rosbag2 bags (MCAP) for the cell. See README.md.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::{Args, Parser, Subcommand};

use affgrasp_bag::bag::Bag;
use affgrasp_bag::play::{play, PlayConfig};
use affgrasp_bag::record::{record, RecordConfig};
use affgrasp_bag::schema::SearchPath;
use affgrasp_bag::split::SplitPolicy;
use affgrasp_bag::timing::Remaps;
use affgrasp_bag::writer::WriterOptions;
use affgrasp_cell::ros_args::RosArgs;

#[derive(Parser, Debug)]
#[command(
    name = "affgrasp_bag",
    version,
    about = "Record, play and inspect rosbag2 bags (MCAP storage, CDR)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Record topics of the ROS graph into a new bag directory.
    Record(RecordArgs),
    /// Publish a bag's messages with their recorded timing and QoS.
    Play(PlayArgs),
    /// Print what a bag holds: topics, types, counts, duration, size, problems.
    Info(InfoArgs),
    /// Copy every readable message of a damaged or cut-short bag into a new, whole bag.
    Repair(RepairArgs),
}

#[derive(Args, Debug)]
struct RepairArgs {
    /// The damaged bag.
    bag: PathBuf,
    /// The new bag directory.
    #[arg(short, long)]
    output: PathBuf,
    /// zstd-compress the new bag's chunks.
    #[arg(long)]
    zstd: bool,
}

#[derive(Args, Debug)]
struct RecordArgs {
    /// Topics to record (ROS names, e.g. /camera/color/image_raw).
    topics: Vec<String>,
    /// Bag directory to create (must not exist, or be empty).
    #[arg(short, long)]
    output: PathBuf,
    /// Record every topic (except /rosout and /parameter_events unless named).
    #[arg(short, long)]
    all: bool,
    /// Topic never recorded (repeatable).
    #[arg(long = "exclude", value_name = "TOPIC")]
    exclude: Vec<String>,
    /// zstd-compress MCAP chunks.
    #[arg(long)]
    zstd: bool,
    /// zstd level (1-19; 0 is zstd's default).
    #[arg(long, default_value_t = 0)]
    zstd_level: u32,
    /// Start a new file after this many bytes (0: no limit).
    #[arg(long, default_value_t = 0, value_name = "BYTES")]
    max_bag_size: u64,
    /// Start a new file after this many seconds (0: no limit).
    #[arg(long, default_value_t = 0.0, value_name = "SECONDS")]
    max_bag_duration: f64,
    /// Uncompressed chunk size in bytes.
    #[arg(long, default_value_t = 1 << 20)]
    chunk_size: u64,
    /// Seconds between flushes to disk (what a kill can lose at most).
    #[arg(long, default_value_t = 0.5)]
    flush_interval: f64,
    /// Stop this many seconds after the first message (default: at Ctrl-C or SIGTERM).
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
    /// Node name in the ROS graph.
    #[arg(long, default_value = "affgrasp_bag_recorder")]
    node_name: String,
}

#[derive(Args, Debug)]
struct PlayArgs {
    /// Bag directory (or one .mcap file).
    bag: PathBuf,
    /// Speed factor (2.0: twice as fast).
    #[arg(short, long, default_value_t = 1.0)]
    rate: f64,
    /// Seconds into the bag to start from.
    #[arg(long, default_value_t = 0.0)]
    start_offset: f64,
    /// Play again from the start when the bag ends (until Ctrl-C).
    #[arg(short, long = "loop")]
    loop_: bool,
    /// Topics to play (default: all).
    #[arg(long, num_args = 1.., value_name = "TOPIC")]
    topics: Vec<String>,
    /// Topic not played (repeatable).
    #[arg(long = "exclude", value_name = "TOPIC")]
    exclude: Vec<String>,
    /// Publish a topic under another name, FROM:=TO (repeatable).
    #[arg(long = "remap", value_name = "FROM:=TO")]
    remap: Vec<String>,
    /// Publish /clock with the bag's time at HZ (default 40); the bag's own /clock is then not played.
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40")]
    clock: Option<f64>,
    /// Seconds to wait after creating the publishers, before the first message (discovery).
    #[arg(short, long, default_value_t = 0.0)]
    delay: f64,
    /// Seconds to wait at the end for reliable subscribers to acknowledge.
    #[arg(long, default_value_t = 2.0)]
    ack_timeout: f64,
    /// Node name in the ROS graph.
    #[arg(long, default_value = "affgrasp_bag_player")]
    node_name: String,
}

#[derive(Args, Debug)]
struct InfoArgs {
    /// Bag directory (or one .mcap file).
    bag: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Read every message (checks every chunk) instead of trusting the files' summaries.
    #[arg(long)]
    verify: bool,
}

/// Exit codes: 0 fine, 1 nothing could be done (bad arguments, unreadable bag), 2 the bag has
/// problems (every message that could be read was read).
const EXIT_DAMAGED: u8 = 2;

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(if s.is_finite() && s > 0.0 { s } else { 0.0 })
}

fn main() -> ExitCode {
    affgrasp_core::logging::init("affgrasp_bag");
    let ros = match RosArgs::from_env() {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("bad command line: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut argv = vec!["affgrasp_bag".to_string()];
    argv.extend(ros.program_args.iter().cloned());
    let cli = match Cli::try_parse_from(argv) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    match cli.command {
        Command::Info(a) => info(a),
        Command::Repair(a) => {
            let opts = WriterOptions {
                zstd: a.zstd,
                ..WriterOptions::default()
            };
            match affgrasp_bag::bag::repair(&a.bag, &a.output, opts) {
                Ok(r) => {
                    for p in &r.problems {
                        tracing::warn!("{p}");
                    }
                    tracing::info!(messages = r.messages, bag = %a.output.display(), "repaired");
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    tracing::error!("{e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Record(a) => run_async(|| async move {
            let name = ros.node_name.clone().unwrap_or(a.node_name.clone());
            let cfg = RecordConfig {
                output: a.output,
                topics: a.topics,
                all: a.all,
                exclude: a.exclude,
                writer: WriterOptions {
                    zstd: a.zstd,
                    zstd_level: a.zstd_level,
                    chunk_size: a.chunk_size.max(1024),
                    split: SplitPolicy {
                        max_bytes: (a.max_bag_size > 0).then_some(a.max_bag_size),
                        max_duration_ns: (a.max_bag_duration > 0.0)
                            .then_some((a.max_bag_duration * 1e9) as u64),
                    },
                    ..WriterOptions::default()
                },
                flush_interval: secs(a.flush_interval),
                duration: a.duration.map(secs),
                discovery_interval: Duration::from_millis(100),
                search: SearchPath::from_env(),
            };
            if cfg.topics.is_empty() && !cfg.all {
                anyhow::bail!("name the topics to record, or --all");
            }
            let n = record(cfg, &name).await?;
            tracing::info!(messages = n, "recorded");
            Ok(ExitCode::SUCCESS)
        }),
        Command::Play(a) => run_async(|| async move {
            let name = ros.node_name.clone().unwrap_or(a.node_name.clone());
            let remaps = Remaps::parse(&a.remap).map_err(anyhow::Error::msg)?;
            let cfg = PlayConfig {
                bag: a.bag,
                rate: a.rate,
                start_offset_s: a.start_offset,
                loop_: a.loop_,
                topics: a.topics,
                exclude: a.exclude,
                remaps,
                clock_hz: a.clock,
                delay: secs(a.delay),
                ack_timeout: secs(a.ack_timeout),
            };
            let report = play(cfg, &name).await?;
            let total: u64 = report.published.values().sum();
            for (t, n) in &report.published {
                tracing::info!(topic = %t, messages = n, "played");
            }
            tracing::info!(messages = total, skipped = report.skipped, "done");
            Ok(if report.damaged {
                ExitCode::from(EXIT_DAMAGED)
            } else {
                ExitCode::SUCCESS
            })
        }),
    }
}

fn info(a: InfoArgs) -> ExitCode {
    let bag = match Bag::open(&a.bag) {
        Ok(b) => b,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let s = bag.summarize(a.verify);
    if a.json {
        match serde_json::to_string_pretty(&s) {
            Ok(j) => println!("{j}"),
            Err(e) => {
                tracing::error!("cannot print JSON: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        print!("{}", affgrasp_bag::info::render(&s));
    }
    if s.problems.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_DAMAGED)
    }
}

fn run_async<F, Fut>(f: F) -> ExitCode
where
    F: FnOnce() -> Fut,
    Fut: std::future::Future<Output = anyhow::Result<ExitCode>>,
{
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match rt.block_on(f()) {
        Ok(code) => code,
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}

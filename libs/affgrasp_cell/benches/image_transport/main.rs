//! Image transport benchmark of the cell: `cargo bench -p affgrasp_cell --bench image_transport`
//! (run through `scripts/bench.sh`, which builds, sets the environment up and runs it inside a
//! loopback-only network namespace).
//!
//! 1. 640x480 rgb8 + 32FC1 image pairs at each rate, on four paths (rclpy -> Rust, Rust -> Rust,
//!    Rust -> rclpy, rclpy -> rclpy), camera QoS (BEST_EFFORT, KEEP_LAST 1); publisher and
//!    subscriber are separate processes. Latency = receive wall time - header.stamp (send wall time).
//! 2. The real sim bridge at each camera rate, a Rust subscriber counting colour and depth frames;
//!    the bridge's own `real-time factor` log lines.
//! 3. Peak memory (VmHWM) of every node of a running cell (cell_sim.yaml + perception.yaml).
//!
//! Results: a markdown table on stdout, `out/bench/image_transport.{json,md}`.
//!
//! Settings (environment, or the same as `--rates 15,30` ... after `--`):
//! `BENCH_RATES` (15,30), `BENCH_DURATION_S` (10), `BENCH_PATHS` (all: rclpy-rust,rust-rust,
//! rust-rclpy,rclpy-rclpy), `BENCH_SIM_RATES` (15,30), `BENCH_SIM_DURATION_S` (15),
//! `BENCH_MEM_DURATION_S` (15), `BENCH_MEM_RATE` (15.0), `BENCH_PARTS` (transport,sim,memory),
//! `BENCH_LINKS` (loopback; `loopback,veth` adds each transport row with the subscriber on a
//! second host, a network namespace joined by a veth pair: [`link`]),
//! `BENCH_SCENE` (launch_configs/scenes/pick_block.yaml), `BENCH_RCLPY_TRANSPORTS`
//! (`DEFAULT?sockets_size=4MB`, FASTDDS_BUILTIN_TRANSPORTS of every rclpy process; `-` = unset),
//! `BENCH_KEEP_TMP=1` keeps the logs of every process. Needs `AFFGRASP_PYTHON` (rclpy venv) and
//! `AFFGRASP_BIN_DIR` (the cell's binaries; default target/debug).
//!
//! Internally the same binary is also each Rust side: `image_transport --role rust-pub|rust-sub ...`.

mod link;
mod procs;
mod roles;
mod stats;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use serde_json::{json, Value};

use procs::{vm_hwm_rss, Proc};
use stats::{fmt_opt, max_gap, percentile, records, recv_rate, TopicStats};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Side {
    Rust,
    Rclpy,
}

struct PathSpec {
    key: &'static str,
    label: &'static str,
    publisher: Side,
    subscriber: Side,
}

const PATHS: [PathSpec; 4] = [
    PathSpec {
        key: "rclpy-rust",
        label: "rclpy -> Rust",
        publisher: Side::Rclpy,
        subscriber: Side::Rust,
    },
    PathSpec {
        key: "rust-rust",
        label: "Rust -> Rust",
        publisher: Side::Rust,
        subscriber: Side::Rust,
    },
    PathSpec {
        key: "rust-rclpy",
        label: "Rust -> rclpy",
        publisher: Side::Rust,
        subscriber: Side::Rclpy,
    },
    PathSpec {
        key: "rclpy-rclpy",
        label: "rclpy -> rclpy",
        publisher: Side::Rclpy,
        subscriber: Side::Rclpy,
    },
];
const BASELINE: &str = "rclpy-rclpy";
const WIDTH: u32 = 640;
const HEIGHT: u32 = 480;

struct Config {
    rates: Vec<f64>,
    duration: f64,
    paths: Vec<String>,
    sim_rates: Vec<f64>,
    sim_duration: f64,
    mem_duration: f64,
    mem_rate: f64,
    parts: Vec<String>,
    links: Vec<String>,
    scene: PathBuf,
    rclpy_transports: Option<String>,
    keep_tmp: bool,
}

fn list(s: &str) -> Vec<String> {
    s.split(',')
        .map(|x| x.trim().to_string())
        .filter(|x| !x.is_empty())
        .collect()
}

fn rates(s: &str, what: &str) -> anyhow::Result<Vec<f64>> {
    list(s)
        .iter()
        .map(|x| match x.parse::<f64>() {
            Ok(r) if r > 0.0 && r <= 120.0 => Ok(r),
            _ => bail!("{what}: {x:?} is not a rate in (0, 120] Hz"),
        })
        .collect()
}

fn num(s: &str, what: &str) -> anyhow::Result<f64> {
    match s.trim().parse::<f64>() {
        Ok(v) if v > 0.0 => Ok(v),
        _ => bail!("{what}: {s:?} is not a positive number"),
    }
}

impl Config {
    fn load(repo: &Path, args: &[String]) -> anyhow::Result<Config> {
        let mut kv: Vec<(String, String)> = [
            "BENCH_RATES",
            "BENCH_DURATION_S",
            "BENCH_PATHS",
            "BENCH_SIM_RATES",
            "BENCH_SIM_DURATION_S",
            "BENCH_MEM_DURATION_S",
            "BENCH_MEM_RATE",
            "BENCH_PARTS",
            "BENCH_LINKS",
            "BENCH_SCENE",
            "BENCH_RCLPY_TRANSPORTS",
            "BENCH_KEEP_TMP",
        ]
        .iter()
        .filter_map(|k| std::env::var(k).ok().map(|v| (k.to_string(), v)))
        .collect();
        // `--sim-rates 15` is BENCH_SIM_RATES=15; a later one wins.
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let Some(name) = a.strip_prefix("--") else {
                bail!("unexpected argument {a:?} (options: --rates, --duration, --paths, ...)");
            };
            let v = it.next().with_context(|| format!("{a} needs a value"))?;
            let key = match name {
                "duration" | "sim-duration" | "mem-duration" => {
                    format!("BENCH_{}_S", name.to_uppercase().replace('-', "_"))
                }
                _ => format!("BENCH_{}", name.to_uppercase().replace('-', "_")),
            };
            kv.push((key, v.clone()));
        }
        let get = |k: &str, d: &str| -> String {
            kv.iter()
                .rev()
                .find(|(x, _)| x == k)
                .map(|(_, v)| v.clone())
                .unwrap_or_else(|| d.to_string())
        };
        let known_keys = [
            "BENCH_RATES",
            "BENCH_DURATION_S",
            "BENCH_PATHS",
            "BENCH_SIM_RATES",
            "BENCH_SIM_DURATION_S",
            "BENCH_MEM_DURATION_S",
            "BENCH_MEM_RATE",
            "BENCH_PARTS",
            "BENCH_LINKS",
            "BENCH_SCENE",
            "BENCH_RCLPY_TRANSPORTS",
            "BENCH_KEEP_TMP",
        ];
        if let Some((k, _)) = kv.iter().find(|(k, _)| !known_keys.contains(&k.as_str())) {
            bail!("unknown option {k}");
        }
        let paths = list(&get(
            "BENCH_PATHS",
            "rclpy-rust,rust-rust,rust-rclpy,rclpy-rclpy",
        ));
        if let Some(p) = paths
            .iter()
            .find(|p| !PATHS.iter().any(|s| s.key == p.as_str()))
        {
            bail!("BENCH_PATHS: unknown path {p} (rclpy-rust, rust-rust, rust-rclpy, rclpy-rclpy)");
        }
        let parts = list(&get("BENCH_PARTS", "transport,sim,memory"));
        if let Some(p) = parts
            .iter()
            .find(|p| !["transport", "sim", "memory"].contains(&p.as_str()))
        {
            bail!("BENCH_PARTS: unknown part {p} (transport, sim, memory)");
        }
        let links = list(&get("BENCH_LINKS", "loopback"));
        if let Some(l) = links
            .iter()
            .find(|l| !["loopback", "veth"].contains(&l.as_str()))
        {
            bail!("BENCH_LINKS: unknown link {l} (loopback, veth)");
        }
        let scene = PathBuf::from(get("BENCH_SCENE", "launch_configs/scenes/pick_block.yaml"));
        let scene = if scene.is_absolute() {
            scene
        } else {
            repo.join(scene)
        };
        if !scene.exists() {
            bail!("scene {} does not exist", scene.display());
        }
        let transports = get("BENCH_RCLPY_TRANSPORTS", "DEFAULT?sockets_size=4MB");
        Ok(Config {
            rates: rates(&get("BENCH_RATES", "15,30"), "BENCH_RATES")?,
            duration: num(&get("BENCH_DURATION_S", "10"), "BENCH_DURATION_S")?,
            paths,
            sim_rates: rates(&get("BENCH_SIM_RATES", "15,30"), "BENCH_SIM_RATES")?,
            sim_duration: num(&get("BENCH_SIM_DURATION_S", "15"), "BENCH_SIM_DURATION_S")?,
            mem_duration: num(&get("BENCH_MEM_DURATION_S", "15"), "BENCH_MEM_DURATION_S")?,
            mem_rate: num(&get("BENCH_MEM_RATE", "15.0"), "BENCH_MEM_RATE")?,
            parts,
            links,
            scene,
            rclpy_transports: (transports != "-").then_some(transports),
            keep_tmp: get("BENCH_KEEP_TMP", "0") == "1",
        })
    }
}

/// Where everything is, and a fresh ROS domain per measurement.
struct Ctx {
    cfg: Config,
    repo: PathBuf,
    python: PathBuf,
    bin_dir: PathBuf,
    exe: PathBuf,
    tmp: PathBuf,
    domain: u32,
    n: usize,
}

impl Ctx {
    fn next_domain(&mut self) -> u32 {
        self.domain = self.domain % 200 + 1;
        self.domain
    }

    fn dir(&mut self, name: &str) -> anyhow::Result<PathBuf> {
        self.n += 1;
        let d = self.tmp.join(format!("{:02}-{name}", self.n));
        std::fs::create_dir_all(&d).with_context(|| format!("cannot create {}", d.display()))?;
        Ok(d)
    }

    fn env(&self, cmd: &mut Command, domain: u32) {
        cmd.current_dir(&self.repo)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_DISTRO", "kilted")
            .env("PYTHONUNBUFFERED", "1");
    }

    fn rclpy_env(&self, cmd: &mut Command) {
        match &self.cfg.rclpy_transports {
            Some(t) => cmd.env("FASTDDS_BUILTIN_TRANSPORTS", t),
            None => cmd.env_remove("FASTDDS_BUILTIN_TRANSPORTS"),
        };
    }

    /// A side of a transport measurement: `mode` is `pub` or `sub`.
    fn side(&self, side: Side, mode: &str, domain: u32, opts: &[(&str, String)]) -> Command {
        let mut cmd = match side {
            Side::Rust => {
                let mut c = Command::new(&self.exe);
                c.arg("--role").arg(format!("rust-{mode}"));
                c
            }
            Side::Rclpy => {
                let mut c = Command::new(&self.python);
                c.arg(self.repo.join("tests/bench/image_bench.py"))
                    .arg(mode);
                self.rclpy_env(&mut c);
                c
            }
        };
        for (k, v) in opts {
            cmd.arg(k).arg(v);
        }
        self.env(&mut cmd, domain);
        cmd
    }
}

fn read_json(p: &Path) -> anyhow::Result<Value> {
    let text =
        std::fs::read_to_string(p).with_context(|| format!("no result file {}", p.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not JSON", p.display()))
}

// ------------------------------------------------------------------------------ 1. transport

fn transport_one(ctx: &mut Ctx, path: &PathSpec, rate: f64, link: &str) -> anyhow::Result<Value> {
    let domain = ctx.next_domain();
    let dir = ctx.dir(&format!("{}-{rate}-{link}", path.key))?;
    let (ready, stop) = (dir.join("ready"), dir.join("stop"));
    let (pub_out, sub_out) = (dir.join("pub.json"), dir.join("sub.json"));
    let duration = ctx.cfg.duration;
    let common = |out: &Path| -> Vec<(&'static str, String)> {
        vec![
            ("--out", out.display().to_string()),
            ("--ready-file", ready.display().to_string()),
            ("--rate", rate.to_string()),
            ("--duration", duration.to_string()),
            ("--width", WIDTH.to_string()),
            ("--height", HEIGHT.to_string()),
            ("--timeout", "30".into()),
        ]
    };
    let mut sub_opts = common(&sub_out);
    sub_opts.push(("--stop-file", stop.display().to_string()));
    let mut sub_cmd = ctx.side(path.subscriber, "sub", domain, &sub_opts);
    if link == "veth" {
        sub_cmd = link::on_other_host(&sub_cmd);
    }
    let pub_cmd = ctx.side(path.publisher, "pub", domain, &common(&pub_out));
    let mut sub = Proc::spawn("subscriber", sub_cmd, &dir.join("sub.log"))?;
    if link == "veth" {
        link::connect(sub.pid())?;
    }
    let mut publ = Proc::spawn("publisher", pub_cmd, &dir.join("pub.log"))?;
    let t0 = Instant::now();
    let status = publ.wait_timeout(Duration::from_secs_f64(duration + 90.0))?;
    let pub_result = match status {
        Some(s) if s.success() => read_json(&pub_out)?,
        Some(s) => bail!(
            "the publisher failed ({s}):\n{}\nsubscriber:\n{}",
            publ.tail(15),
            sub.tail(15)
        ),
        None => bail!(
            "the publisher did not finish in {:.0} s:\n{}",
            t0.elapsed().as_secs_f64(),
            publ.tail(15)
        ),
    };
    std::thread::sleep(Duration::from_secs(1)); // frames still in flight
    std::fs::write(&stop, "stop\n")?;
    match sub.wait_timeout(Duration::from_secs(20))? {
        Some(s) if s.success() => {}
        Some(s) => bail!("the subscriber failed ({s}):\n{}", sub.tail(15)),
        None => {
            sub.stop(Duration::from_secs(5));
            bail!("the subscriber did not stop:\n{}", sub.tail(15));
        }
    }
    let sub_result = read_json(&sub_out)?;
    let color = TopicStats::from(&records(&sub_result, "color"));
    let depth = TopicStats::from(&records(&sub_result, "depth"));
    let sent = pub_result["sent"].as_u64().unwrap_or(0);
    let pairs = color.seqs.intersection(&depth.seqs).count();
    let loss_pct = if sent > 0 {
        100.0 * (1.0 - (color.received + depth.received) as f64 / (2 * sent) as f64)
    } else {
        100.0
    };
    let mut pooled: Vec<f64> = color
        .lat_ms
        .iter()
        .chain(depth.lat_ms.iter())
        .copied()
        .collect();
    pooled.sort_by(f64::total_cmp);
    let recv_hz = match (color.rate_hz, depth.rate_hz) {
        (Some(a), Some(b)) => Some(a.min(b)),
        _ => None,
    };
    Ok(json!({
        "path": path.key, "label": label(path, link), "link": link, "rate_hz": rate, "domain": domain,
        "sent": sent, "send_rate_hz": pub_result["send_rate_hz"], "frames_late": pub_result["frames_late"],
        "pairs_received": pairs, "loss_pct": loss_pct, "recv_rate_hz": recv_hz,
        "latency_ms": {"p50": percentile(&pooled, 50.0), "p99": percentile(&pooled, 99.0)},
        "color": color.to_json(), "depth": depth.to_json(),
        "publisher_match_s": pub_result["match_s"], "subscriber_match_s": sub_result["match_s"],
        "publisher_vm_hwm_mib": pub_result["vm_hwm_kib"].as_f64().map(|k| k / 1024.0),
        "subscriber_vm_hwm_mib": sub_result["vm_hwm_kib"].as_f64().map(|k| k / 1024.0),
        "rclpy_qos": pub_result.get("qos").or(sub_result.get("qos")),
        "rclpy_fastdds_builtin_transports": pub_result.get("fastdds_builtin_transports")
            .or(sub_result.get("fastdds_builtin_transports")),
    }))
}

/// The row's name: the path, and the link when it is not the loopback.
fn label(path: &PathSpec, link: &str) -> String {
    match link {
        "veth" => format!("{}, two hosts (veth, MTU {})", path.label, link::MTU),
        _ => path.label.to_string(),
    }
}

fn transport(ctx: &mut Ctx) -> Vec<Value> {
    let mut rows = Vec::new();
    let rates = ctx.cfg.rates.clone();
    let paths: Vec<&PathSpec> = PATHS
        .iter()
        .filter(|p| ctx.cfg.paths.iter().any(|k| k == p.key))
        .collect();
    let links = ctx.cfg.links.clone();
    for rate in rates {
        for (link, path) in links.iter().flat_map(|l| paths.iter().map(move |p| (l, p))) {
            let name = label(path, link);
            println!(
                "[bench] transport {name} at {rate} Hz for {} s: start",
                ctx.cfg.duration
            );
            let t0 = Instant::now();
            let result = transport_one(ctx, path, rate, link);
            if link == "veth" {
                link::disconnect();
            }
            match result {
                Ok(row) => {
                    println!(
                        "[bench] transport {name} at {rate} Hz: done in {:.1} s: sent {}, received {}/{}, \
                         loss {:.1} %, p50 {} ms",
                        t0.elapsed().as_secs_f64(), row["sent"],
                        row["color"]["received"], row["depth"]["received"],
                        row["loss_pct"].as_f64().unwrap_or(f64::NAN),
                        fmt_opt(row["latency_ms"]["p50"].as_f64(), 1)
                    );
                    rows.push(row);
                }
                Err(e) => {
                    println!("[bench] transport {name} at {rate} Hz: FAILED: {e:#}");
                    rows.push(
                        json!({"path": path.key, "label": name, "link": link, "rate_hz": rate,
                                     "error": format!("{e:#}")}),
                    );
                }
            }
        }
    }
    rows
}

// ------------------------------------------------------------------------------ 2. sim bridge

fn parse_rtf(line: &str) -> Option<f64> {
    let rest = &line[line.find("real-time factor ")? + "real-time factor ".len()..];
    rest.split_whitespace().next()?.parse().ok()
}

/// Per topic of the sim bridge: frames told apart by their (sim time) stamp.
fn sim_topic(recs: &[stats::Rec], rate: f64, window_s: f64) -> (Value, BTreeSet<u64>) {
    let stamps: BTreeSet<u64> = recs
        .iter()
        .map(|r| (r.stamp * 1e6).round() as u64)
        .collect();
    let n = stamps.len();
    let span = match (stamps.first(), stamps.last()) {
        (Some(a), Some(b)) => (b - a) as f64 * 1e-6,
        _ => 0.0,
    };
    let expected_wall = rate * window_s;
    let expected_sim = (span * rate).round() + 1.0;
    let v = json!({
        "received": n, "corrupt": recs.iter().filter(|r| !r.ok).count(),
        "recv_rate_hz": recv_rate(recs),
        "loss_vs_configured_pct": if n > 0 { (100.0 * (1.0 - n as f64 / expected_wall)).max(0.0) } else { 100.0 },
        "sim_span_s": span,
        "loss_vs_sim_schedule_pct": if n > 0 { (100.0 * (1.0 - n as f64 / expected_sim)).max(0.0) } else { 100.0 },
        "max_gap_s": max_gap(recs),
    });
    (v, stamps)
}

fn sim_one(ctx: &mut Ctx, rate: f64) -> anyhow::Result<Value> {
    let domain = ctx.next_domain();
    let dir = ctx.dir(&format!("sim-{rate}"))?;
    let params = dir.join("sim_bridge.yaml");
    let urdf = ctx.repo.join("urdf/affgrasp_arm.urdf");
    std::fs::write(
        &params,
        format!(
            "sim_bridge:\n  ros__parameters:\n    urdf_path: \"{}\"\n    scene: \"{}\"\n    camera_rate_hz: {:?}\n",
            urdf.display(), ctx.cfg.scene.display(), rate
        ),
    )?;
    let sub_out = dir.join("sub.json");
    let window = ctx.cfg.sim_duration;
    let sub_cmd = ctx.side(
        Side::Rust,
        "sub",
        domain,
        &[
            ("--out", sub_out.display().to_string()),
            ("--color-topic", "/camera/color/image_raw".into()),
            ("--depth-topic", "/camera/depth/image_raw".into()),
            ("--timeout", "120".into()),
            ("--window", window.to_string()),
        ],
    );
    let mut bridge_cmd = Command::new(&ctx.python);
    bridge_cmd
        .args([
            "-m",
            "sim_bridge",
            "--ros-args",
            "-r",
            "__node:=sim_bridge",
            "--params-file",
        ])
        .arg(&params);
    ctx.env(&mut bridge_cmd, domain);
    ctx.rclpy_env(&mut bridge_cmd);
    let pp = ctx.repo.join("nodes/sim_bridge");
    let pythonpath = match std::env::var("PYTHONPATH") {
        Ok(p) if !p.is_empty() => format!("{}:{p}", pp.display()),
        _ => pp.display().to_string(),
    };
    bridge_cmd.env("PYTHONPATH", pythonpath);
    if std::env::var_os("MUJOCO_GL").is_none() {
        bridge_cmd.env("MUJOCO_GL", "osmesa");
    }
    let mut sub = Proc::spawn("subscriber", sub_cmd, &dir.join("sub.log"))?;
    let mut bridge = Proc::spawn_lines("sim_bridge", bridge_cmd, &dir.join("sim_bridge.log"))?;
    let status = sub.wait_timeout(Duration::from_secs_f64(120.0 + window + 30.0))?;
    let bridge_alive = bridge.child.try_wait()?.is_none();
    let bridge_status = bridge.stop(Duration::from_secs(15));
    match status {
        Some(s) if s.success() => {}
        Some(s) => bail!(
            "the subscriber failed ({s}):\n{}\nsim_bridge:\n{}",
            sub.tail(15),
            bridge.tail(15)
        ),
        None => bail!(
            "the subscriber did not finish:\n{}\nsim_bridge:\n{}",
            sub.tail(15),
            bridge.tail(15)
        ),
    }
    if !bridge_alive {
        bail!(
            "the sim bridge exited early ({bridge_status:?}):\n{}",
            bridge.tail(20)
        );
    }
    let r = read_json(&sub_out)?;
    let (first, end) = match (r["first_frame_wall"].as_f64(), r["end"].as_f64()) {
        (Some(a), Some(b)) => (a, b),
        _ => bail!(
            "no camera frame arrived in 120 s:\nsim_bridge:\n{}",
            bridge.tail(20)
        ),
    };
    let window_s = end - first;
    let (color, cs) = sim_topic(&records(&r, "color"), rate, window_s);
    let (depth, ds) = sim_topic(&records(&r, "depth"), rate, window_s);
    let unpaired = cs.symmetric_difference(&ds).count();
    let lines = bridge.lines.lock().map(|l| l.clone()).unwrap_or_default();
    let rtf_all: Vec<(f64, f64)> = lines
        .iter()
        .filter_map(|(t, l)| Some((*t, parse_rtf(l)?)))
        .collect();
    // The bridge logs the factor of the last 5 s: keep the lines whose period lies in the window.
    let rtf: Vec<f64> = rtf_all
        .iter()
        .filter(|(t, _)| *t >= first + 4.0 && *t <= end + 1.0)
        .map(|x| x.1)
        .collect();
    let mean = (!rtf.is_empty()).then(|| rtf.iter().sum::<f64>() / rtf.len() as f64);
    Ok(json!({
        "camera_rate_hz": rate, "domain": domain, "scene": ctx.cfg.scene.display().to_string(),
        "window_s": window_s, "color": color, "depth": depth, "unpaired_frames": unpaired,
        "real_time_factor": {"mean": mean, "min": rtf.iter().copied().reduce(f64::min), "samples": rtf,
                             "all_log_lines": rtf_all.iter().map(|x| x.1).collect::<Vec<_>>()},
        "subscriber_match_s": r["match_s"],
        "subscriber_vm_hwm_mib": r["vm_hwm_kib"].as_f64().map(|k| k / 1024.0),
    }))
}

fn sim(ctx: &mut Ctx) -> Vec<Value> {
    let mut rows = Vec::new();
    for rate in ctx.cfg.sim_rates.clone() {
        println!(
            "[bench] sim bridge, camera_rate_hz {rate}, {} s of frames: start",
            ctx.cfg.sim_duration
        );
        let t0 = Instant::now();
        match sim_one(ctx, rate) {
            Ok(row) => {
                println!(
                    "[bench] sim bridge, camera_rate_hz {rate}: done in {:.1} s: {} colour / {} depth \
                     frames, {} / {} Hz, real-time factor {}",
                    t0.elapsed().as_secs_f64(), row["color"]["received"], row["depth"]["received"],
                    fmt_opt(row["color"]["recv_rate_hz"].as_f64(), 1),
                    fmt_opt(row["depth"]["recv_rate_hz"].as_f64(), 1),
                    fmt_opt(row["real_time_factor"]["mean"].as_f64(), 2)
                );
                rows.push(row);
            }
            Err(e) => {
                println!("[bench] sim bridge, camera_rate_hz {rate}: FAILED: {e:#}");
                rows.push(json!({"camera_rate_hz": rate, "error": format!("{e:#}")}));
            }
        }
    }
    rows
}

// ------------------------------------------------------------------------------ 3. memory

/// `started NAME (pid N)` from the launcher's log line.
fn parse_started(line: &str) -> Option<(String, u32)> {
    let rest = &line[line.find("started ")? + "started ".len()..];
    let (name, rest) = rest.split_once(" (pid ")?;
    let pid = rest.split(')').next()?.parse().ok()?;
    Some((name.to_string(), pid))
}

fn memory(ctx: &mut Ctx) -> anyhow::Result<Value> {
    let domain = ctx.next_domain();
    let dir = ctx.dir("memory")?;
    let launch = dir.join("cell_bench.yaml");
    let lc = ctx.repo.join("launch_configs");
    std::fs::write(
        &launch,
        format!(
            "description: The simulated cell with perception, for the memory benchmark.\n\
             include:\n  - file: \"{}\"\n    arguments: {{rate: \"{:?}\", scene: \"{}\"}}\n  - file: \"{}\"\n",
            lc.join("cell_sim.yaml").display(), ctx.cfg.mem_rate, ctx.cfg.scene.display(),
            lc.join("perception.yaml").display()
        ),
    )?;
    let launcher = ctx.bin_dir.join("affgrasp_launch");
    if !launcher.exists() {
        bail!(
            "{} is missing: cargo build --workspace --bins",
            launcher.display()
        );
    }
    let mut cmd = Command::new(&launcher);
    cmd.arg(&launch)
        .env("AFFGRASP_PYTHON", &ctx.python)
        .env("AFFGRASP_BIN_DIR", &ctx.bin_dir)
        // Each node's own default filter: RUST_LOG=info would pass RustDDS's per-datagram noise.
        .env_remove("RUST_LOG");
    ctx.env(&mut cmd, domain);
    let mut proc_ = Proc::spawn_lines("affgrasp_launch", cmd, &dir.join("launch.log"))?;
    let t0 = Instant::now();
    let up = loop {
        let lines = proc_.lines.lock().map(|l| l.clone()).unwrap_or_default();
        if lines
            .iter()
            .any(|(_, l)| l.contains("[launch] all ") && l.contains(" nodes up"))
        {
            break true;
        }
        if let Some(s) = proc_.child.try_wait()? {
            bail!(
                "the launcher exited ({s}) before all nodes were up:\n{}",
                proc_.tail(25)
            );
        }
        if t0.elapsed() > Duration::from_secs(120) {
            break false;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let up_s = t0.elapsed().as_secs_f64();
    if !up {
        println!("[bench] memory: not every node joined the graph in 120 s; measuring anyway");
    }
    let lines = proc_.lines.lock().map(|l| l.clone()).unwrap_or_default();
    let mut nodes: Vec<(String, u32)> = vec![("affgrasp_launch (launcher)".into(), proc_.pid())];
    nodes.extend(
        lines
            .iter()
            .filter(|(_, l)| l.starts_with("[launch]"))
            .filter_map(|(_, l)| parse_started(l)),
    );
    // VmRSS once a second through the window, to tell a steady footprint from a growing one.
    let mib = |kib: u64| kib as f64 / 1024.0;
    let mut samples: Vec<Vec<(f64, f64)>> = vec![Vec::new(); nodes.len()];
    let w0 = Instant::now();
    loop {
        let t = w0.elapsed().as_secs_f64();
        for (i, (_, pid)) in nodes.iter().enumerate() {
            if let Some((_, rss)) = vm_hwm_rss(*pid) {
                samples[i].push((t, mib(rss)));
            }
        }
        if t >= ctx.cfg.mem_duration {
            break;
        }
        std::thread::sleep(Duration::from_secs_f64((ctx.cfg.mem_duration - t).min(1.0)));
    }
    let rows: Vec<Value> = nodes
        .iter()
        .zip(&samples)
        .map(|((name, pid), smp)| {
            let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
            let growth = match (smp.first(), smp.last()) {
                (Some(a), Some(b)) if b.0 > a.0 => Some((b.1 - a.1) / (b.0 - a.0)),
                _ => None,
            };
            match vm_hwm_rss(*pid) {
                Some((hwm, rss)) => json!({"node": name, "pid": pid, "program": comm.trim(),
                                           "vm_hwm_mib": mib(hwm), "vm_rss_mib": mib(rss),
                                           "vm_rss_at_window_start_mib": smp.first().map(|x| x.1),
                                           "vm_rss_growth_mib_per_s": growth}),
                None => json!({"node": name, "pid": pid, "error": "not running at the end"}),
            }
        })
        .collect();
    let rtf: Vec<f64> = lines.iter().filter_map(|(_, l)| parse_rtf(l)).collect();
    let status = proc_.stop(Duration::from_secs(25));
    Ok(json!({
        "launch": ["launch_configs/cell_sim.yaml", "launch_configs/perception.yaml"],
        "camera_rate_hz": ctx.cfg.mem_rate, "all_up_after_s": up_s, "run_s": ctx.cfg.mem_duration,
        "domain": domain, "nodes": rows, "sim_real_time_factor": rtf,
        "launcher_exit": status.map(|s| s.to_string()),
    }))
}

// ------------------------------------------------------------------------------ report

fn machine(repo: &Path) -> Value {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    let run = |prog: &str, args: &[&str]| -> Option<String> {
        let out = Command::new(prog)
            .args(args)
            .current_dir(repo)
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    };
    let read = |p: &str| {
        std::fs::read_to_string(p)
            .map(|s| s.trim().to_string())
            .ok()
    };
    json!({
        "nproc": run("nproc", &[]).and_then(|s| s.parse::<u64>().ok()),
        "cpu_model": model,
        "mem_total": cpuinfo_mem(),
        "kernel": read("/proc/sys/kernel/osrelease"),
        "net_core_rmem_max": read("/proc/sys/net/core/rmem_max").and_then(|s| s.parse::<u64>().ok()),
        "date": run("date", &["-u", "+%Y-%m-%dT%H:%M:%SZ"]),
        "git_commit": run("git", &["rev-parse", "--short", "HEAD"]),
        "bench_build": if cfg!(debug_assertions) { "debug" } else { "release (cargo bench profile)" },
    })
}

fn cpuinfo_mem() -> Option<String> {
    let m = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib: f64 = m
        .lines()
        .find(|l| l.starts_with("MemTotal:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(format!("{:.1} GiB", kib / 1024.0 / 1024.0))
}

fn f(v: &Value, digits: usize) -> String {
    fmt_opt(v.as_f64(), digits)
}

fn markdown(res: &Value) -> String {
    let mut s = String::new();
    let m = &res["machine"];
    s += "# Image transport benchmark\n\n";
    s += &format!(
        "{} · {} CPUs · {} · {} RAM · kernel {} · commit {} · bench binary {}\n\n",
        m["date"].as_str().unwrap_or("?"),
        m["nproc"],
        m["cpu_model"].as_str().unwrap_or("?"),
        m["mem_total"].as_str().unwrap_or("?"),
        m["kernel"].as_str().unwrap_or("?"),
        m["git_commit"].as_str().unwrap_or("?"),
        m["bench_build"].as_str().unwrap_or("?")
    );
    let st = &res["settings"];
    if let Some(rows) = res["transport"].as_array().filter(|r| !r.is_empty()) {
        s += &format!(
            "## Image transport: 640x480 rgb8 (921,600 B) + 32FC1 (1,228,800 B) per frame, {} s per row\n\n\
             Camera QoS (BEST_EFFORT, KEEP_LAST 1) on both sides; rclpy processes with \
             FASTDDS_BUILTIN_TRANSPORTS={}. Latency: receive wall time - send wall time (header.stamp). \
             Loss over both images. Receive rate: the slower image, first to last frame. \
             Ratio: latency p50 (both images) / that of rclpy -> rclpy at the same rate on the same link. \
             VmHWM: peak resident memory of the publisher and the subscriber process.\n\n",
            st["duration_s"], st["rclpy_fastdds_builtin_transports"].as_str().unwrap_or("(unset)")
        );
        s += "| path | rate Hz | sent | received rgb / depth | loss % | recv Hz | p50 ms rgb / depth | p99 ms rgb / depth | p50 vs rclpy -> rclpy | VmHWM MiB pub / sub |\n";
        s += "|---|---|---|---|---|---|---|---|---|---|\n";
        for r in rows {
            if let Some(e) = r["error"].as_str() {
                s += &format!(
                    "| {} | {} | failed: {} ||||||||\n",
                    r["label"].as_str().unwrap_or("?"),
                    r["rate_hz"],
                    e.lines().next().unwrap_or("")
                );
                continue;
            }
            let base = rows.iter().find(|b| {
                b["path"] == BASELINE
                    && b["rate_hz"] == r["rate_hz"]
                    && b["link"] == r["link"]
                    && b["error"].is_null()
            });
            let ratio = match (
                base.and_then(|b| b["latency_ms"]["p50"].as_f64()),
                r["latency_ms"]["p50"].as_f64(),
            ) {
                (Some(b), Some(x)) if b > 0.0 => format!("{:.2}x", x / b),
                _ => "-".into(),
            };
            let corrupt = r["color"]["corrupt"].as_u64().unwrap_or(0)
                + r["depth"]["corrupt"].as_u64().unwrap_or(0);
            s += &format!(
                "| {} | {} | {} | {} / {}{} | {:.1} | {} | {} / {} | {} / {} | {} | {} / {} |\n",
                r["label"].as_str().unwrap_or("?"),
                r["rate_hz"],
                r["sent"],
                r["color"]["received"],
                r["depth"]["received"],
                if corrupt > 0 {
                    format!(" ({corrupt} corrupt)")
                } else {
                    String::new()
                },
                r["loss_pct"].as_f64().unwrap_or(f64::NAN),
                f(&r["recv_rate_hz"], 1),
                f(&r["color"]["latency_ms"]["p50"], 1),
                f(&r["depth"]["latency_ms"]["p50"], 1),
                f(&r["color"]["latency_ms"]["p99"], 1),
                f(&r["depth"]["latency_ms"]["p99"], 1),
                ratio,
                f(&r["publisher_vm_hwm_mib"], 0),
                f(&r["subscriber_vm_hwm_mib"], 0)
            );
        }
        s += "\n";
    }
    if let Some(rows) = res["sim_bridge"].as_array().filter(|r| !r.is_empty()) {
        s += &format!(
            "## Sim bridge camera ({}), Rust subscriber, {} s from the first frame\n\n\
             Loss vs configured: frames received / (camera_rate_hz x wall time). Loss vs sim schedule: \
             / (camera_rate_hz x sim time spanned by the stamps), i.e. what the transport lost. \
             Real-time factor: the bridge's own 5 s log lines within the window (mean, min).\n\n",
            st["scene"].as_str().unwrap_or("?"), st["sim_duration_s"]
        );
        s += "| camera_rate_hz | received rgb / depth | recv Hz rgb / depth | loss vs configured % rgb / depth | loss vs sim schedule % rgb / depth | max gap s | real-time factor mean (min) | Rust sub VmHWM MiB |\n";
        s += "|---|---|---|---|---|---|---|---|\n";
        for r in rows {
            if let Some(e) = r["error"].as_str() {
                s += &format!(
                    "| {} | failed: {} |||||||\n",
                    r["camera_rate_hz"],
                    e.lines().next().unwrap_or("")
                );
                continue;
            }
            let (c, d) = (&r["color"], &r["depth"]);
            let gap = c["max_gap_s"]
                .as_f64()
                .unwrap_or(0.0)
                .max(d["max_gap_s"].as_f64().unwrap_or(0.0));
            s += &format!(
                "| {} | {} / {} | {} / {} | {} / {} | {} / {} | {:.2} | {} ({}) | {} |\n",
                r["camera_rate_hz"],
                c["received"],
                d["received"],
                f(&c["recv_rate_hz"], 1),
                f(&d["recv_rate_hz"], 1),
                f(&c["loss_vs_configured_pct"], 1),
                f(&d["loss_vs_configured_pct"], 1),
                f(&c["loss_vs_sim_schedule_pct"], 1),
                f(&d["loss_vs_sim_schedule_pct"], 1),
                gap,
                f(&r["real_time_factor"]["mean"], 2),
                f(&r["real_time_factor"]["min"], 2),
                f(&r["subscriber_vm_hwm_mib"], 0)
            );
        }
        s += "\n";
    }
    let mem = &res["memory"];
    if let Some(e) = mem["error"].as_str() {
        s += &format!(
            "## Peak memory\n\nfailed: {}\n",
            e.lines().next().unwrap_or("")
        );
    } else if let Some(rows) = mem["nodes"].as_array() {
        s += &format!(
            "## Peak memory of a running cell (cell_sim.yaml + perception.yaml, camera {} Hz, {} s after all nodes were up)\n\n",
            mem["camera_rate_hz"], mem["run_s"]
        );
        s += "| node | program | VmHWM MiB | VmRSS MiB at window start / end | VmRSS growth MiB/s |\n|---|---|---|---|---|\n";
        for r in rows {
            s += &format!(
                "| {} | {} | {} | {} / {} | {} |\n",
                r["node"].as_str().unwrap_or("?"),
                r["program"].as_str().unwrap_or("-"),
                f(&r["vm_hwm_mib"], 0),
                f(&r["vm_rss_at_window_start_mib"], 0),
                f(&r["vm_rss_mib"], 0),
                f(&r["vm_rss_growth_mib_per_s"], 1),
            );
        }
        s += "\n";
    }
    s
}

// ------------------------------------------------------------------------------ main

fn loopback_only() -> Result<(), String> {
    let ifaces: Vec<String> = std::fs::read_to_string("/proc/self/net/dev")
        .map(|t| {
            t.lines()
                .skip(2)
                .filter_map(|l| l.split(':').next())
                .map(|n| n.trim().to_string())
                .collect()
        })
        .unwrap_or_default();
    if ifaces == ["lo"] {
        Ok(())
    } else {
        Err(format!(
            "network interfaces {ifaces:?}: this benchmark speaks DDS and must run inside a network \
             namespace with only lo: use scripts/bench.sh (or scripts/netns.sh cargo bench ...)"
        ))
    }
}

fn run(args: &[String]) -> anyhow::Result<()> {
    loopback_only().map_err(anyhow::Error::msg)?;
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()?;
    let cfg = Config::load(&repo, args)?;
    let python = PathBuf::from(std::env::var("AFFGRASP_PYTHON").map_err(|_| {
        anyhow::anyhow!(
            "AFFGRASP_PYTHON is not set (the venv's python with rclpy): run scripts/bench.sh"
        )
    })?);
    let bin_dir = std::env::var("AFFGRASP_BIN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| repo.join("target/debug"));
    let tmp = std::env::temp_dir().join(format!("affgrasp-bench-{}", std::process::id()));
    std::fs::create_dir_all(&tmp)?;
    let mut ctx = Ctx {
        repo: repo.clone(),
        python,
        bin_dir,
        exe: std::env::current_exe()?,
        tmp: tmp.clone(),
        domain: (std::process::id() * 7) % 150 + 20,
        n: 0,
        cfg,
    };
    let t0 = Instant::now();
    let mut res = json!({
        "machine": machine(&repo),
        "settings": {
            "rates_hz": ctx.cfg.rates, "duration_s": ctx.cfg.duration, "paths": ctx.cfg.paths, "links": ctx.cfg.links,
            "image": {"width": WIDTH, "height": HEIGHT, "color": "rgb8", "depth": "32FC1"},
            "qos": "BEST_EFFORT, KEEP_LAST 1 (affgrasp_cell::qos::sensor_data; sim_bridge.node.QOS_SENSOR)",
            "rclpy_fastdds_builtin_transports": ctx.cfg.rclpy_transports,
            "sim_rates_hz": ctx.cfg.sim_rates, "sim_duration_s": ctx.cfg.sim_duration,
            "scene": ctx.cfg.scene.strip_prefix(&repo).unwrap_or(&ctx.cfg.scene).display().to_string(),
            "mem_duration_s": ctx.cfg.mem_duration, "mem_camera_rate_hz": ctx.cfg.mem_rate,
            "python": ctx.python.display().to_string(), "bin_dir": ctx.bin_dir.display().to_string(),
        },
        "transport": [], "sim_bridge": [], "memory": null,
    });
    println!("[bench] machine: {}", res["machine"]);
    let parts = ctx.cfg.parts.clone();
    if parts.iter().any(|p| p == "transport") {
        res["transport"] = Value::Array(transport(&mut ctx));
    }
    if parts.iter().any(|p| p == "sim") {
        res["sim_bridge"] = Value::Array(sim(&mut ctx));
    }
    if parts.iter().any(|p| p == "memory") {
        println!(
            "[bench] memory of a running cell, {} s: start",
            ctx.cfg.mem_duration
        );
        let t = Instant::now();
        res["memory"] = match memory(&mut ctx) {
            Ok(v) => {
                println!(
                    "[bench] memory: done in {:.1} s, {} processes",
                    t.elapsed().as_secs_f64(),
                    v["nodes"].as_array().map_or(0, |a| a.len())
                );
                v
            }
            Err(e) => {
                println!("[bench] memory: FAILED: {e:#}");
                json!({"error": format!("{e:#}")})
            }
        };
    }
    res["total_s"] = json!(t0.elapsed().as_secs_f64());
    let md = markdown(&res);
    let out = repo.join("out/bench");
    std::fs::create_dir_all(&out)?;
    std::fs::write(
        out.join("image_transport.json"),
        serde_json::to_string_pretty(&res)?,
    )?;
    std::fs::write(out.join("image_transport.md"), &md)?;
    println!("\n{md}");
    println!(
        "[bench] written {} and image_transport.md ({:.0} s in all)",
        out.join("image_transport.json").display(),
        t0.elapsed().as_secs_f64()
    );
    let failed = res["transport"]
        .as_array()
        .into_iter()
        .chain(res["sim_bridge"].as_array())
        .flatten()
        .any(|r| !r["error"].is_null())
        || !res["memory"]["error"].is_null();
    if ctx.cfg.keep_tmp || failed {
        println!("[bench] logs of every process kept in {}", tmp.display());
    } else {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    if failed {
        bail!(
            "some measurements failed (see above and the logs in {})",
            tmp.display()
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    // cargo bench passes --bench (and filters); this binary has no harness, so drop it.
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let result = if args.first().map(String::as_str) == Some("--role") {
        match args.get(1) {
            Some(role) => roles::run_role(role, &args[2..]),
            None => Err(anyhow::anyhow!("--role needs rust-pub or rust-sub")),
        }
    } else {
        run(&args)
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("[bench] error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

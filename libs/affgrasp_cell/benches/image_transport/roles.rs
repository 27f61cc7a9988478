//! The Rust sides of a measurement, each run as its own process (`image_transport --role ...`):
//! an image publisher and an image subscriber on the cell's own node start-up (`CellNode`) and
//! camera QoS (`qos::sensor_data`).

use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use affgrasp_cell::cell_node::CellNode;
use affgrasp_cell::qos;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_wire::standard::{Header, Image, Time};
use anyhow::{bail, Context as _};
use futures::StreamExt;
use serde_json::json;

/// Options of a role, from `--NAME VALUE` pairs.
#[derive(Debug, Clone)]
pub struct RoleOpts {
    pub out: PathBuf,
    pub ready_file: Option<PathBuf>,
    pub stop_file: Option<PathBuf>,
    pub rate: f64,
    pub duration: f64,
    pub width: u32,
    pub height: u32,
    pub color_topic: String,
    pub depth_topic: String,
    /// s to wait for the other side to match
    pub timeout: f64,
    /// subscriber: stop this many s after the first frame (0: only on the stop file)
    pub window: f64,
    pub settle: f64,
}

impl RoleOpts {
    pub fn parse(args: &[String]) -> anyhow::Result<Self> {
        let mut o = RoleOpts {
            out: PathBuf::new(),
            ready_file: None,
            stop_file: None,
            rate: 15.0,
            duration: 10.0,
            width: 640,
            height: 480,
            color_topic: "/bench/color/image_raw".into(),
            depth_topic: "/bench/depth/image_raw".into(),
            timeout: 30.0,
            window: 0.0,
            settle: 0.2,
        };
        let mut it = args.iter();
        while let Some(k) = it.next() {
            let v = it
                .next()
                .with_context(|| format!("role option {k} needs a value"))?;
            let num = || -> anyhow::Result<f64> {
                v.parse::<f64>()
                    .with_context(|| format!("{k} {v}: not a number"))
            };
            match k.as_str() {
                "--out" => o.out = PathBuf::from(v),
                "--ready-file" => o.ready_file = Some(PathBuf::from(v)),
                "--stop-file" => o.stop_file = Some(PathBuf::from(v)),
                "--rate" => o.rate = num()?,
                "--duration" => o.duration = num()?,
                "--width" => o.width = num()? as u32,
                "--height" => o.height = num()? as u32,
                "--color-topic" => o.color_topic = v.clone(),
                "--depth-topic" => o.depth_topic = v.clone(),
                "--timeout" => o.timeout = num()?,
                "--window" => o.window = num()?,
                "--settle" => o.settle = num()?,
                _ => bail!("unknown role option {k}"),
            }
        }
        if o.out.as_os_str().is_empty() {
            bail!("a role needs --out FILE");
        }
        Ok(o)
    }
}

pub fn wall_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// Runs `role` (`rust-pub` or `rust-sub`) to completion and writes its JSON to `--out`.
pub fn run_role(role: &str, args: &[String]) -> anyhow::Result<()> {
    affgrasp_core::logging::init(role);
    let opts = RoleOpts::parse(args)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the async runtime")?;
    let result = runtime.block_on(async {
        match role {
            "rust-pub" => publisher(&opts).await,
            "rust-sub" => subscriber(&opts).await,
            _ => bail!("unknown role {role} (rust-pub, rust-sub)"),
        }
    })?;
    std::fs::write(&opts.out, serde_json::to_vec(&result)?)
        .with_context(|| format!("cannot write {}", opts.out.display()))?;
    // Dropping the runtime ends the DDS participant; give RustDDS no chance to hang on exit.
    runtime.shutdown_timeout(Duration::from_secs(2));
    Ok(())
}

async fn wait_until(
    what: &str,
    timeout: f64,
    mut done: impl FnMut() -> bool,
) -> anyhow::Result<f64> {
    let t0 = Instant::now();
    while !done() {
        if t0.elapsed().as_secs_f64() > timeout {
            bail!("{what}: not after {timeout:.0} s");
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    Ok(t0.elapsed().as_secs_f64())
}

fn image(w: u32, h: u32, encoding: &str, bytes_per_px: u32, fill: impl Fn(usize) -> u8) -> Image {
    let n = (w * h * bytes_per_px) as usize;
    Image {
        header: Header::default(),
        height: h,
        width: w,
        encoding: encoding.into(),
        is_bigendian: 0,
        step: w * bytes_per_px,
        data: (0..n).map(fill).collect(),
    }
}

async fn publisher(o: &RoleOpts) -> anyhow::Result<serde_json::Value> {
    let mut node = CellNode::start("image_bench_pub", &RosArgs::default(), false)?;
    let p_rgb = node.publisher::<Image>(&o.color_topic, qos::sensor_data())?;
    let p_depth = node.publisher::<Image>(&o.depth_topic, qos::sensor_data())?;
    let rgb0 = image(o.width, o.height, "rgb8", 3, |i| (i % 256) as u8);
    let depth_px = 1.25f32.to_le_bytes();
    let depth0 = image(o.width, o.height, "32FC1", 4, |i| depth_px[i % 4]);
    let t_match = Instant::now();
    let both = futures::future::join(
        p_rgb.wait_for_subscription(&node.node),
        p_depth.wait_for_subscription(&node.node),
    );
    tokio::time::timeout(Duration::from_secs_f64(o.timeout), both)
        .await
        .map_err(|_| anyhow::anyhow!("no subscriber on both topics after {:.0} s", o.timeout))?;
    let match_s = t_match.elapsed().as_secs_f64();
    if let Some(ready) = &o.ready_file {
        wait_until("the subscriber's ready file", o.timeout, || ready.exists()).await?;
    }
    tokio::time::sleep(Duration::from_secs_f64(o.settle)).await;
    let n = (o.rate * o.duration).round() as u64;
    let period = Duration::from_secs_f64(1.0 / o.rate);
    let t0 = tokio::time::Instant::now();
    let start = wall_now();
    let mut late = 0u64;
    let mut sent = 0u64;
    for i in 0..n {
        let due = t0 + period * i as u32;
        let now = tokio::time::Instant::now();
        if due > now {
            tokio::time::sleep_until(due).await;
        } else if now - due > period {
            late += 1;
        }
        let mut rgb = rgb0.clone();
        let mut depth = depth0.clone();
        rgb.data[0] = (i % 256) as u8;
        depth.data[0] = (i % 256) as u8;
        rgb.header.frame_id = i.to_string();
        depth.header.frame_id = i.to_string();
        rgb.header.stamp = Time::from_secs_f64(wall_now());
        p_rgb
            .publish(rgb)
            .map_err(|e| anyhow::anyhow!("publishing colour frame {i}: {e:?}"))?;
        depth.header.stamp = Time::from_secs_f64(wall_now());
        p_depth
            .publish(depth)
            .map_err(|e| anyhow::anyhow!("publishing depth frame {i}: {e:?}"))?;
        sent += 1;
    }
    let end = wall_now();
    // Let the last fragments leave before the participant goes.
    tokio::time::sleep(Duration::from_millis(500)).await;
    Ok(json!({
        "role": "pub", "sent": sent, "vm_hwm_kib": own_vm_hwm_kib(), "start": start, "end": end, "match_s": match_s,
        "frames_late": late,
        "send_rate_hz": if sent > 1 { (sent - 1) as f64 / (end - start) } else { 0.0 },
    }))
}

/// This process's peak resident memory (VmHWM), KiB.
fn own_vm_hwm_kib() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    text.lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// One received image: frame number (-1 when frame_id is not a number), header stamp (s),
/// receive wall time (s), whether size and first byte are as sent.
type Record = (i64, f64, f64, bool);

fn record(img: &Image) -> Record {
    let now = wall_now();
    let seq = img.header.frame_id.parse::<i64>().unwrap_or(-1);
    let size_ok =
        img.data.len() == (img.step as usize) * (img.height as usize) && !img.data.is_empty();
    let ok = size_ok && (seq < 0 || img.data[0] == (seq % 256) as u8);
    (seq, img.header.stamp.as_secs_f64(), now, ok)
}

async fn subscriber(o: &RoleOpts) -> anyhow::Result<serde_json::Value> {
    let mut node = CellNode::start("image_bench_sub", &RosArgs::default(), false)?;
    let s_rgb = node.subscription::<Image>(&o.color_topic, qos::sensor_data())?;
    let s_depth = node.subscription::<Image>(&o.depth_topic, qos::sensor_data())?;
    let t_match = Instant::now();
    let both = futures::future::join(
        s_rgb.wait_for_publisher(&node.node),
        s_depth.wait_for_publisher(&node.node),
    );
    tokio::time::timeout(Duration::from_secs_f64(o.timeout), both)
        .await
        .map_err(|_| anyhow::anyhow!("no publisher on both topics after {:.0} s", o.timeout))?;
    let match_s = t_match.elapsed().as_secs_f64();
    if let Some(ready) = &o.ready_file {
        std::fs::write(ready, "ready\n")
            .with_context(|| format!("cannot write {}", ready.display()))?;
    }
    let mut color: Vec<Record> = Vec::new();
    let mut depth: Vec<Record> = Vec::new();
    let mut errors = 0u64;
    let rgb_stream = s_rgb.async_stream();
    let depth_stream = s_depth.async_stream();
    tokio::pin!(rgb_stream);
    tokio::pin!(depth_stream);
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    let started = Instant::now();
    let mut first_frame: Option<Instant> = None;
    let mut first_frame_wall: Option<f64> = None;
    loop {
        tokio::select! {
            m = rgb_stream.next() => match m {
                Some(Ok((img, _))) => color.push(record(&img)),
                Some(Err(e)) => { errors += 1; tracing::warn!("colour frame dropped: {e:?}"); }
                None => break,
            },
            m = depth_stream.next() => match m {
                Some(Ok((img, _))) => depth.push(record(&img)),
                Some(Err(e)) => { errors += 1; tracing::warn!("depth frame dropped: {e:?}"); }
                None => break,
            },
            _ = tick.tick() => {
                if o.stop_file.as_ref().is_some_and(|f| f.exists()) {
                    break;
                }
                if first_frame.is_none() && !(color.is_empty() && depth.is_empty()) {
                    first_frame = Some(Instant::now());
                    first_frame_wall = color.iter().chain(depth.iter()).map(|r| r.2).reduce(f64::min);
                }
                match first_frame {
                    Some(f) if o.window > 0.0 && f.elapsed().as_secs_f64() >= o.window => break,
                    None if started.elapsed().as_secs_f64() > o.timeout + o.duration.max(o.window) => {
                        tracing::warn!("no frame at all; giving up");
                        break;
                    }
                    _ => {}
                }
            }
        }
    }
    let end = wall_now();
    let as_json = |v: &[Record]| -> Vec<serde_json::Value> {
        v.iter().map(|r| json!([r.0, r.1, r.2, r.3])).collect()
    };
    Ok(json!({
        "role": "sub", "match_s": match_s, "errors": errors, "vm_hwm_kib": own_vm_hwm_kib(),
        "first_frame_wall": first_frame_wall, "end": end,
        "records": {"color": as_json(&color), "depth": as_json(&depth)},
    }))
}

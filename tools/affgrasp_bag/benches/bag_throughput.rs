//! Record and play throughput of the bag storage for camera streams (640x480 rgb8 and 32FC1
//! depth, as sensor_msgs/Image CDR), against rosbags' writer and reader in the same run on the
//! same data: `cargo bench -p affgrasp_bag`. "Record" is the writer path the recorder runs
//! after DDS, "play" the reader path the player runs before DDS.
//!
//! Writes a table to stdout and `out/bench/bag.md` and `out/bench/bag.json`. The rosbags side is
//! `tests/bags/bench_rosbags.py`, run with `$AFFGRASP_PYTHON` (default: the project venv's
//! python, else `python3`); without rosbags the table has our columns only.
//! `BAG_BENCH_FRAMES` (default 30) sets the number of frame pairs.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use affgrasp_bag::bag::Bag;
use affgrasp_bag::writer::{BagWriter, TopicSpec, WriterOptions};

const W: u32 = 640;
const H: u32 = 480;

struct Msg {
    topic: &'static str,
    log_ns: u64,
    data: Vec<u8>,
}

fn cdr_string(out: &mut Vec<u8>, s: &str) {
    while !out.len().is_multiple_of(4) {
        out.push(0);
    }
    out.extend_from_slice(&(s.len() as u32 + 1).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
    out.push(0);
}

fn align4(out: &mut Vec<u8>) {
    // Alignment counts from after the 4-byte encapsulation header.
    while !(out.len() - 4).is_multiple_of(4) {
        out.push(0);
    }
}

/// A sensor_msgs/Image in CDR, with an encapsulation header.
fn image(frame: u32, depth: bool) -> Vec<u8> {
    let (encoding, bpp) = if depth { ("32FC1", 4) } else { ("rgb8", 3) };
    let mut d = vec![0u8, 1, 0, 0];
    d.extend_from_slice(&(frame as i32 / 15).to_le_bytes());
    d.extend_from_slice(&((frame % 15) * 66_666_666).to_le_bytes());
    cdr_string(
        &mut d,
        if depth {
            "camera_depth"
        } else {
            "camera_color"
        },
    );
    align4(&mut d);
    d.extend_from_slice(&H.to_le_bytes());
    d.extend_from_slice(&W.to_le_bytes());
    cdr_string(&mut d, encoding);
    d.push(0); // is_bigendian
    align4(&mut d);
    d.extend_from_slice(&(W * bpp).to_le_bytes());
    let n = (W * H * bpp) as usize;
    d.extend_from_slice(&(n as u32).to_le_bytes());
    // A rendered-looking picture: smooth shading, an object edge, a little sensor noise.
    let mut x: u32 = 0x9e37_79b9 ^ frame;
    let mut noise = || {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        x
    };
    d.reserve(n);
    for row in 0..H {
        for col in 0..W {
            let inside =
                (col as i32 - 320 - frame as i32).abs() < 80 && (row as i32 - 260).abs() < 60;
            if depth {
                let z = if inside {
                    0.8f32
                } else {
                    1.2 + row as f32 * 0.001
                };
                let z = z + (noise() % 8) as f32 * 1e-4;
                d.extend_from_slice(&z.to_le_bytes());
            } else {
                let base = if inside {
                    [200u8, 40, 40]
                } else {
                    [(row / 3) as u8, (col / 4) as u8, 120]
                };
                let nz = (noise() % 4) as u8;
                d.extend_from_slice(&[base[0].wrapping_add(nz), base[1], base[2].wrapping_add(nz)]);
            }
        }
    }
    d
}

fn stream(frames: u32) -> Vec<Msg> {
    let t0 = 1_700_000_000_000_000_000u64;
    let mut v = Vec::new();
    for f in 0..frames {
        let t = t0 + f as u64 * 66_666_666;
        v.push(Msg {
            topic: "/camera/color/image_raw",
            log_ns: t,
            data: image(f, false),
        });
        v.push(Msg {
            topic: "/camera/depth/image_raw",
            log_ns: t + 1000,
            data: image(f, true),
        });
    }
    v
}

fn write_ours(dir: &Path, msgs: &[Msg], zstd: bool) -> anyhow::Result<f64> {
    if dir.exists() {
        std::fs::remove_dir_all(dir)?;
    }
    let t = Instant::now();
    let mut w = BagWriter::create(
        dir,
        WriterOptions {
            zstd,
            ..WriterOptions::default()
        },
    )?;
    let mut ids = std::collections::HashMap::new();
    for m in msgs {
        let id = match ids.get(m.topic) {
            Some(id) => *id,
            None => {
                let id = w.add_topic(TopicSpec {
                    name: m.topic.into(),
                    type_name: "sensor_msgs/msg/Image".into(),
                    offered_qos: vec![],
                    type_hash: String::new(),
                    definition: String::new(),
                })?;
                ids.insert(m.topic, id);
                id
            }
        };
        w.write(id, m.log_ns, m.log_ns, &m.data)?;
    }
    w.close()?;
    Ok(t.elapsed().as_secs_f64())
}

fn read_ours(dir: &Path) -> anyhow::Result<(f64, u64)> {
    let t = Instant::now();
    let bag = Bag::open(dir)?;
    let mut n = 0u64;
    let mut bytes = 0u64;
    for m in bag.messages(|_| true) {
        n += 1;
        bytes += m.data.len() as u64;
    }
    std::hint::black_box(bytes);
    Ok((t.elapsed().as_secs_f64(), n))
}

fn best<T>(
    runs: usize,
    mut f: impl FnMut() -> anyhow::Result<T>,
    key: impl Fn(&T) -> f64,
) -> anyhow::Result<T> {
    let mut out: Option<T> = None;
    for _ in 0..runs {
        let r = f()?;
        if out.as_ref().is_none_or(|o| key(&r) < key(o)) {
            out = Some(r);
        }
    }
    out.ok_or_else(|| anyhow::anyhow!("no run"))
}

fn python() -> String {
    if let Ok(p) = std::env::var("AFFGRASP_PYTHON") {
        return p;
    }
    if let Ok(v) = std::env::var("AFFGRASP_VENV") {
        return format!("{v}/bin/python");
    }
    let probe = "/root/.cache/affgrasp-venv-probe/bin/python";
    if Path::new(probe).exists() {
        return probe.into();
    }
    "python3".into()
}

fn main() -> anyhow::Result<()> {
    let frames: u32 = std::env::var("BAG_BENCH_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let work = tempfile::tempdir()?;
    let msgs = stream(frames);
    let total_bytes: u64 = msgs.iter().map(|m| m.data.len() as u64).sum();
    let n = msgs.len() as f64;
    let mb = total_bytes as f64 / 1e6;

    let mut ours = serde_json::Map::new();
    for (key, zstd) in [("plain", false), ("zstd", true)] {
        let dir = work.path().join(format!("ours_{key}"));
        let w = best(3, || write_ours(&dir, &msgs, zstd), |t| *t)?;
        let (r, count) = best(3, || read_ours(&dir), |r| r.0)?;
        assert_eq!(count as usize, msgs.len());
        let size = Bag::open(&dir)?.size();
        ours.insert(format!("write_{key}_s"), w.into());
        ours.insert(format!("read_{key}_s"), r.into());
        ours.insert(format!("size_{key}"), size.into());
    }

    // The same stream for rosbags.
    let stream_file = work.path().join("stream.bin");
    {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&stream_file)?);
        for m in &msgs {
            let ty = "sensor_msgs/msg/Image";
            f.write_all(&(m.topic.len() as u32).to_le_bytes())?;
            f.write_all(m.topic.as_bytes())?;
            f.write_all(&(ty.len() as u32).to_le_bytes())?;
            f.write_all(ty.as_bytes())?;
            f.write_all(&m.log_ns.to_le_bytes())?;
            f.write_all(&(m.data.len() as u64).to_le_bytes())?;
            f.write_all(&m.data)?;
        }
    }
    let script = repo.join("tests/bags/bench_rosbags.py");
    let theirs: Option<serde_json::Value> = Command::new(python())
        .arg(&script)
        .arg(&stream_file)
        .arg(work.path())
        .arg(work.path().join("ours_plain"))
        .arg(work.path().join("ours_zstd"))
        .output()
        .ok()
        .and_then(|o| {
            if !o.status.success() {
                eprintln!(
                    "rosbags side failed: {}",
                    String::from_utf8_lossy(&o.stderr)
                );
                return None;
            }
            serde_json::from_slice(&o.stdout).ok()
        });
    // Our reader on rosbags' bags.
    if let Some(t) = &theirs {
        for key in ["plain", "zstd"] {
            if let Some(p) = t.get(format!("bag_{key}")).and_then(|v| v.as_str()) {
                let (r, count) = best(3, || read_ours(Path::new(p)), |r| r.0)?;
                assert_eq!(count as usize, msgs.len());
                ours.insert(format!("read_rosbags_{key}_s"), r.into());
            }
        }
    }

    let get =
        |m: &serde_json::Map<String, serde_json::Value>, k: &str| m.get(k).and_then(|v| v.as_f64());
    let theirs_map = theirs
        .as_ref()
        .and_then(|t| t.as_object().cloned())
        .unwrap_or_default();
    let rows = [
        (
            "record (write), plain chunks",
            "write_plain_s",
            "write_plain_s",
        ),
        (
            "record (write), zstd chunks",
            "write_zstd_s",
            "write_zstd_s",
        ),
        (
            "play (read its own bag), plain",
            "read_plain_s",
            "read_plain_s",
        ),
        (
            "play (read its own bag), zstd",
            "read_zstd_s",
            "read_zstd_s",
        ),
        (
            "read the other's bag, plain",
            "read_rosbags_plain_s",
            "read_ours_ours_plain_s",
        ),
        (
            "read the other's bag, zstd",
            "read_rosbags_zstd_s",
            "read_ours_ours_zstd_s",
        ),
    ];
    let machine = format!(
        "{} CPUs, {}",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(0),
        std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(
                |c| c.lines().find(|l| l.starts_with("model name")).map(|l| l
                    .split(':')
                    .nth(1)
                    .unwrap_or("")
                    .trim()
                    .to_string())
            )
            .unwrap_or_default()
    );
    let mut md = String::new();
    md.push_str(&format!(
        "# Bag throughput: affgrasp_bag vs rosbags {}\n\n{} messages ({} frame pairs 640x480 rgb8 + 32FC1), {:.1} MB of CDR; best of 3 (rosbags: 2); {machine}.\n\n",
        theirs_map.get("rosbags_version").and_then(|v| v.as_str()).unwrap_or("0.11.9"),
        msgs.len(),
        frames,
        mb
    ));
    md.push_str("| path | affgrasp_bag MB/s | msg/s | rosbags MB/s | msg/s | ratio (ours / rosbags) |\n|---|---|---|---|---|---|\n");
    let mut json_rows = Vec::new();
    for (name, ok, tk) in rows {
        let o = get(&ours, ok);
        let t = get(&theirs_map, tk);
        let fmt = |s: Option<f64>| s.map(|s| (format!("{:.0}", mb / s), format!("{:.0}", n / s)));
        let (om, on) = fmt(o).unwrap_or(("-".into(), "-".into()));
        let (tm, tn) = fmt(t).unwrap_or(("-".into(), "-".into()));
        let ratio = match (o, t) {
            (Some(o), Some(t)) => format!("{:.2}", t / o),
            _ => "-".into(),
        };
        md.push_str(&format!(
            "| {name} | {om} | {on} | {tm} | {tn} | {ratio} |\n"
        ));
        json_rows.push(serde_json::json!({
            "path": name,
            "ours_s": o, "rosbags_s": t,
            "ours_mb_s": o.map(|s| mb / s), "rosbags_mb_s": t.map(|s| mb / s),
            "ours_msg_s": o.map(|s| n / s), "rosbags_msg_s": t.map(|s| n / s),
            "ratio": match (o, t) { (Some(o), Some(t)) => Some(t / o), _ => None },
        }));
    }
    md.push_str(&format!(
        "\nBag sizes: ours {:.1} MB plain, {:.1} MB zstd; rosbags {} plain, {} zstd.\n",
        get(&ours, "size_plain").unwrap_or(0.0) / 1e6,
        get(&ours, "size_zstd").unwrap_or(0.0) / 1e6,
        get(&theirs_map, "size_plain")
            .map(|s| format!("{:.1} MB", s / 1e6))
            .unwrap_or("-".into()),
        get(&theirs_map, "size_zstd")
            .map(|s| format!("{:.1} MB", s / 1e6))
            .unwrap_or("-".into()),
    ));
    if theirs.is_none() {
        md.push_str("\nrosbags was not available: its columns are empty.\n");
    }
    print!("{md}");
    let out = repo.join("out/bench");
    std::fs::create_dir_all(&out)?;
    std::fs::write(out.join("bag.md"), &md)?;
    let json = serde_json::json!({
        "messages": msgs.len(), "bytes": total_bytes, "frames": frames, "machine": machine,
        "rows": json_rows, "ours": ours, "rosbags": theirs,
    });
    std::fs::write(out.join("bag.json"), serde_json::to_string_pretty(&json)?)?;
    Ok(())
}

//! A second host for the transport measurement: the subscriber runs in a network namespace of
//! its own, joined to the benchmark's by a veth pair (as `tests/integration/test_two_hosts.py`
//! does for the cell), so that its images cross a link instead of the loopback. The link runs
//! at MTU 65535: RustDDS 0.15.1 loses large messages on smaller ones (docs/limitations.md).

use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};

pub const MTU: u32 = 65535;
const HERE: (&str, &str) = ("bench0", "10.78.0.1/24");
const THERE: (&str, &str) = ("bench1", "10.78.0.2/24");

/// Runs in the new namespace: the loopback as scripts/netns.sh makes it, the link once the
/// benchmark has moved it in, then the command.
const SETUP: &str = r#"set -e
ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo
until ip link show "$LINK" >/dev/null 2>&1; do sleep 0.05; done
ip link set "$LINK" mtu "$MTU"; ip addr add "$ADDR" dev "$LINK"; ip link set "$LINK" up
exec "$@"
"#;

/// `cmd` to run on the other host: wrapped in `unshare -n`, with its environment and directory,
/// and its Rust participant announcing the link's address only.
pub fn on_other_host(cmd: &Command) -> Command {
    let mut c = Command::new("unshare");
    c.arg("-n")
        .arg("bash")
        .arg("-c")
        .arg(SETUP)
        .arg("other_host")
        .arg(cmd.get_program())
        .args(cmd.get_args());
    for (k, v) in cmd.get_envs() {
        match v {
            Some(v) => c.env(k, v),
            None => c.env_remove(k),
        };
    }
    if let Some(d) = cmd.get_current_dir() {
        c.current_dir(d);
    }
    c.env("LINK", THERE.0)
        .env("ADDR", THERE.1)
        .env("MTU", MTU.to_string())
        .env(
            "AFFGRASP_DDS_INTERFACES",
            THERE.1.split('/').next().unwrap_or_default(),
        );
    c
}

fn netns(pid: &str) -> anyhow::Result<std::path::PathBuf> {
    std::fs::read_link(format!("/proc/{pid}/ns/net")).with_context(|| format!("no process {pid}"))
}

fn ip(args: &[&str]) -> anyhow::Result<()> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .context("cannot run ip")?;
    if !out.status.success() {
        bail!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(())
}

/// Joins the namespace of `pid` (started with [`on_other_host`]) to this one; the pair ends
/// with that namespace.
pub fn connect(pid: u32) -> anyhow::Result<()> {
    let here = netns("self")?;
    let t0 = Instant::now();
    while netns(&pid.to_string())? == here {
        if t0.elapsed() > Duration::from_secs(10) {
            bail!("process {pid} did not enter a namespace of its own");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = ip(&["link", "del", HERE.0]); // a pair left by a killed run
    ip(&[
        "link", "add", HERE.0, "type", "veth", "peer", "name", THERE.0,
    ])?;
    ip(&["link", "set", THERE.0, "netns", &pid.to_string()])?;
    ip(&["link", "set", HERE.0, "mtu", &MTU.to_string()])?;
    ip(&["addr", "add", HERE.1, "dev", HERE.0])?;
    ip(&["link", "set", HERE.0, "up"])
}

/// Removes this end (and with it the pair), if it is still there.
pub fn disconnect() {
    let _ = ip(&["link", "del", HERE.0]);
}

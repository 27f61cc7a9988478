//! The launcher binary on small launch files with real nodes: the Rust `detector` and a tiny
//! rclpy node.
//!
//! These tests speak DDS, so they must run inside a private network namespace with only `lo`
//! (they refuse to run elsewhere), and they need the detector binary built:
//!
//! ```sh
//! cargo build -p detector   (and AFFGRASP_VENV set: the detector loads its ONNX model)
//! unshare -n bash -c 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec "$0" "$@"' \
//!     cargo test -p affgrasp_launch
//! ```
//! `AFFGRASP_PYTHON` (default: the project venv `/root/.cache/affgrasp-venv-probe/bin/python`)
//! is the interpreter with rclpy. Every test uses its own ROS domain and kills what it started
//! after a hard timeout.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// Everything a test does must be over by then.
const HARD_TIMEOUT: Duration = Duration::from_secs(60);

const TINY_NODE: &str = r#"
import sys
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

rclpy.init(args=sys.argv)
node = Node("tiny")
print(f"tiny node up as {node.get_fully_qualified_name()}", flush=True)
print("to stderr too", file=sys.stderr, flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print("tiny node stopping", flush=True)
"#;

/// A node that joins the graph only after 12 s: longer than the launcher's watch stays quiet.
const LATE_NODE: &str =
    "import time\ntime.sleep(12)\nexec(open(__file__.replace('late_node', 'tiny_node')).read())\n";

/// A node that never joins the graph.
const NEVER_JOINS: &str = "import time\nprint('not joining', flush=True)\ntime.sleep(50)\n";

/// A client that does its job and exits cleanly.
const FINISHES: &str = "import time\ntime.sleep(1.0)\nprint('done', flush=True)\n";

fn python() -> String {
    std::env::var("AFFGRASP_PYTHON")
        .unwrap_or_else(|_| "/root/.cache/affgrasp-venv-probe/bin/python".to_string())
}

fn launcher() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_affgrasp_launch"))
}

/// The detector binary next to the launcher (cargo puts workspace binaries together).
fn require_detector() {
    let d = launcher().with_file_name("detector");
    assert!(
        d.exists(),
        "{} is missing: run `cargo build -p detector` before these tests",
        d.display()
    );
}

/// DDS may only run on loopback: refuse to run outside a namespace with only `lo`.
fn require_loopback_only() {
    // /proc/self/net follows the reading process's network namespace (/sys/class/net need not).
    let ifaces: Vec<String> = std::fs::read_to_string("/proc/self/net/dev")
        .map(|t| {
            t.lines()
                .skip(2)
                .filter_map(|l| l.split(':').next())
                .map(|n| n.trim().to_string())
                .collect()
        })
        .unwrap_or_default();
    assert!(
        ifaces == ["lo"],
        "network interfaces {ifaces:?}: these tests speak DDS and must run inside a network \
         namespace with only lo (see the command at the top of tests/launch.rs)"
    );
}

/// A domain of its own for each test of this process.
fn domain_id() -> u32 {
    static N: AtomicU32 = AtomicU32::new(0);
    (std::process::id() * 7 + N.fetch_add(1, Ordering::SeqCst)) % 200 + 20
}

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static N: AtomicU32 = AtomicU32::new(0);
        let p = std::env::temp_dir().join(format!(
            "affgrasp_launch_test_{tag}_{}_{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        std::fs::create_dir_all(&p).unwrap();
        std::fs::write(p.join("tiny_node.py"), TINY_NODE).unwrap();
        std::fs::write(p.join("never_joins.py"), NEVER_JOINS).unwrap();
        std::fs::write(p.join("late_node.py"), LATE_NODE).unwrap();
        std::fs::write(p.join("finishes.py"), FINISHES).unwrap();
        TempDir(p)
    }

    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A running launcher, its output collected line by line.
struct Launch {
    child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
    deadline: Instant,
}

impl Launch {
    fn start(file: &Path, args: &[&str]) -> Launch {
        Launch::start_logging(file, args, None)
    }

    /// Starts the launcher with `RUST_LOG` set to `log` (unset if None).
    fn start_logging(file: &Path, args: &[&str], log: Option<&str>) -> Launch {
        let mut cmd = Command::new(launcher());
        match log {
            Some(l) => cmd.env("RUST_LOG", l),
            None => cmd.env_remove("RUST_LOG"),
        };
        let mut child = cmd
            .arg(file)
            .args(args)
            .env("ROS_DOMAIN_ID", domain_id().to_string())
            .env("AFFGRASP_PYTHON", python())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, rx) = channel();
        for stream in [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>),
        ]
        .into_iter()
        .flatten()
        {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    if tx.send(line).is_err() {
                        return;
                    }
                }
            });
        }
        Launch {
            child,
            lines: rx,
            seen: Vec::new(),
            deadline: Instant::now() + HARD_TIMEOUT,
        }
    }

    fn left(&self) -> Duration {
        self.deadline.saturating_duration_since(Instant::now())
    }

    /// Reads output until a line (seen before or new) contains `needle`; panics with everything
    /// seen on timeout.
    fn wait_for(&mut self, needle: &str, within: Duration) -> String {
        if let Some(l) = self.seen.iter().find(|l| l.contains(needle)) {
            return l.clone();
        }
        let until = Instant::now() + within.min(self.left());
        loop {
            let wait = until.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(wait) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if l.contains(needle) {
                        return l;
                    }
                }
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                    panic!("no line with {needle:?}; output:\n{}", self.seen.join("\n"))
                }
            }
        }
    }

    /// Waits for the launcher to exit and for its output to end.
    fn wait_exit(&mut self, within: Duration) -> ExitStatus {
        let until = Instant::now() + within.min(self.left());
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                while let Ok(l) = self.lines.recv_timeout(Duration::from_millis(500)) {
                    self.seen.push(l);
                }
                return st;
            }
            while let Ok(l) = self.lines.try_recv() {
                self.seen.push(l);
            }
            if Instant::now() > until {
                panic!(
                    "the launcher did not exit; output:\n{}",
                    self.seen.join("\n")
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn output(&self) -> String {
        self.seen.join("\n")
    }

    /// The pid the launcher logged for `node` (`[launch] started NODE (pid N): ...`).
    fn pid_of(&self, node: &str) -> i32 {
        let prefix = format!("[launch] started {node} (pid ");
        self.seen
            .iter()
            .find_map(|l| l.strip_prefix(&prefix))
            .and_then(|rest| rest.split(')').next())
            .and_then(|p| p.parse().ok())
            .unwrap_or_else(|| panic!("no pid logged for {node}:\n{}", self.output()))
    }

    fn all_pids(&self) -> Vec<i32> {
        self.seen
            .iter()
            .filter_map(|l| l.strip_prefix("[launch] started "))
            .filter_map(|rest| rest.split("(pid ").nth(1))
            .filter_map(|rest| rest.split(')').next())
            .filter_map(|p| p.parse().ok())
            .collect()
    }

    fn signal(&self, sig: i32) {
        signal(self.child.id() as i32, sig);
    }
}

impl Drop for Launch {
    /// Whatever happened, nothing of this test keeps running.
    fn drop(&mut self) {
        while let Ok(l) = self.lines.try_recv() {
            self.seen.push(l);
        }
        for pid in self.all_pids() {
            signal(pid, libc::SIGKILL);
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2) only sends a signal.
    unsafe {
        libc::kill(pid, sig);
    }
}

/// A process of that pid still exists (and is not a zombie).
fn alive(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit(')')
            .next()
            .is_some_and(|rest| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

fn two_nodes(dir: &TempDir, extra: &str) -> PathBuf {
    let text = format!(
        r#"
description: test graph
startup_timeout_s: 40
environment:
  PYTHONPATH: "$(dirname)"
nodes:
  - name: detector
    executable: detector
    parameters: {{use_sim_time: false, urdf_path: "{repo}/urdf/affgrasp_arm.urdf", model_dir: "{repo}/nodes/detector/models/target_classifier"}}
  - name: tiny_{pid}
    python_module: tiny_node
{extra}"#,
        pid = std::process::id(),
        repo = concat!(env!("CARGO_MANIFEST_DIR"), "/../..")
    );
    dir.write("graph.yaml", &text)
}

#[test]
fn nodes_join_lines_are_prefixed_and_sigint_stops_everything() {
    require_loopback_only();
    require_detector();
    let dir = TempDir::new("up");
    let file = two_nodes(&dir, "");
    let tiny = format!("tiny_{}", std::process::id());
    let mut l = Launch::start(&file, &[]);
    l.wait_for("[launch] all 2 nodes up after", Duration::from_secs(45));
    l.wait_for(
        &format!("[{tiny}] tiny node up as /{tiny}"),
        Duration::from_secs(10),
    );
    // the detector says ready after its model's warm-up, which can end after it joined the graph
    l.wait_for("ready: /detector/detect_objects", Duration::from_secs(30));
    let out = l.output();
    assert!(
        out.contains("[launch] detector joined the graph after"),
        "{out}"
    );
    assert!(
        out.contains(&format!("[launch] {tiny} joined the graph after")),
        "{out}"
    );
    assert!(
        out.contains("[detector] ") && out.contains("ready: /detector/detect_objects"),
        "{out}"
    );
    assert!(out.contains(&format!("[{tiny}] to stderr too")), "{out}");
    let pids = l.all_pids();
    assert_eq!(pids.len(), 2, "{out}");
    // Start-up tracking done, the launcher has left the graph: no DDS participant thread is left
    // in it to receive the cell's traffic.
    let dds_threads = |pid: u32| -> Vec<String> {
        std::fs::read_dir(format!("/proc/{pid}/task"))
            .map(|d| {
                d.filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("comm")).ok())
                    .map(|c| c.trim().to_string())
                    .filter(|c| c.starts_with("RustDDS"))
                    .collect()
            })
            .unwrap_or_default()
    };
    let launcher_pid = l.child.id();
    let gone_by = Instant::now() + Duration::from_secs(5);
    while !dds_threads(launcher_pid).is_empty() && Instant::now() < gone_by {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(dds_threads(launcher_pid), Vec::<String>::new(), "{out}");

    l.signal(libc::SIGINT);
    let st = l.wait_exit(Duration::from_secs(20));
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    assert!(
        out.contains(&format!("[{tiny}] tiny node stopping")),
        "{out}"
    );
    for pid in pids {
        assert!(
            !alive(pid),
            "pid {pid} still runs after the launcher exited:\n{out}"
        );
    }
}

#[test]
fn killing_a_required_node_stops_the_launch_with_3() {
    require_loopback_only();
    require_detector();
    let dir = TempDir::new("kill");
    let file = two_nodes(&dir, "");
    let mut l = Launch::start(&file, &[]);
    l.wait_for("[launch] all 2 nodes up after", Duration::from_secs(45));
    // the ready line comes after the model's warm-up, which can end after the node joined
    l.wait_for("ready: /detector/detect_objects", Duration::from_secs(45));
    let det = l.pid_of("detector");
    let pids = l.all_pids();
    signal(det, libc::SIGKILL);
    let st = l.wait_exit(Duration::from_secs(20));
    let out = l.output();
    assert_eq!(st.code(), Some(3), "{out}");
    assert!(
        out.contains("[launch] error: required node detector exited with signal 9 (SIGKILL); its last lines:"),
        "{out}"
    );
    // The detector's last lines, repeated in the report.
    assert!(
        out.contains("[launch] error:   | ") && out.contains("ready: /detector/detect_objects"),
        "{out}"
    );
    for pid in pids {
        assert!(!alive(pid), "pid {pid} still runs:\n{out}");
    }
}

/// A node with `respawn`, SIGKILLed, is started again after its delay and serves again; the
/// launch goes on, and Ctrl-C still stops everything, the new process included.
#[test]
fn a_killed_node_with_respawn_is_started_again_after_its_delay() {
    require_loopback_only();
    require_detector();
    let dir = TempDir::new("respawn");
    let file = two_nodes(&dir, "");
    let text = std::fs::read_to_string(&file).unwrap().replace(
        "    executable: detector\n",
        "    executable: detector\n    respawn: true\n    respawn_delay_s: 0.5\n",
    );
    std::fs::write(&file, text).unwrap();
    let mut l = Launch::start(&file, &[]);
    l.wait_for("[launch] all 2 nodes up after", Duration::from_secs(45));
    l.wait_for("ready: /detector/detect_objects", Duration::from_secs(45));
    let first = l.pid_of("detector");
    signal(first, libc::SIGKILL);
    l.wait_for(
        "node detector exited with signal 9 (SIGKILL) after",
        Duration::from_secs(20),
    );
    let line = l.wait_for("respawn 1 in 0.5 s", Duration::from_secs(5));
    assert!(line.contains("[launch] warning:"), "{line}");
    let restarted = l.wait_for(", respawn 1: ", Duration::from_secs(10));
    let second: i32 = restarted
        .split("(pid ")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("no pid in {restarted:?}"));
    assert_ne!(first, second);
    assert!(!alive(first) && alive(second));
    // The new detector comes up and serves: its ready line is printed a second time.
    let until = Instant::now() + Duration::from_secs(60);
    while l
        .seen
        .iter()
        .filter(|x| x.contains("ready: /detector/detect_objects"))
        .count()
        < 2
    {
        assert!(
            Instant::now() < until,
            "no second ready line:\n{}",
            l.output()
        );
        if let Ok(x) = l.lines.recv_timeout(Duration::from_millis(200)) {
            l.seen.push(x);
        }
    }
    let out = l.output();
    assert!(!out.contains("stopping"), "the launch went on:\n{out}");
    let pids = l.all_pids();
    l.signal(libc::SIGINT);
    let st = l.wait_exit(Duration::from_secs(30));
    assert_eq!(st.code(), Some(0), "{}", l.output());
    for pid in pids {
        assert!(!alive(pid), "pid {pid} still runs:\n{}", l.output());
    }
}

#[test]
fn a_node_that_never_joins_ends_the_launch_with_2() {
    require_loopback_only();
    let dir = TempDir::new("timeout");
    let file = dir.write(
        "t.yaml",
        "startup_timeout_s: 3\nenvironment: {PYTHONPATH: \"$(dirname)\"}\n\
         nodes: [{name: never_joins, python_module: never_joins}]\n",
    );
    let mut l = Launch::start(&file, &[]);
    let st = l.wait_exit(Duration::from_secs(30));
    let out = l.output();
    assert_eq!(st.code(), Some(2), "{out}");
    assert!(out.contains("[never_joins] not joining"), "{out}");
    assert!(
        out.contains("not in the ROS graph after 3.0 s (startup_timeout_s): never_joins"),
        "{out}"
    );
}

#[test]
fn a_node_joining_after_the_watch_went_quiet_is_still_seen() {
    require_loopback_only();
    let dir = TempDir::new("late");
    let file = dir.write(
        "t.yaml",
        "startup_timeout_s: 40\nenvironment: {PYTHONPATH: \"$(dirname)\"}\n\
         nodes: [{name: tiny, python_module: late_node}]\n",
    );
    let mut l = Launch::start_logging(
        &file,
        &[],
        Some("info,affgrasp_launch::graph=debug,rustdds=off,ros2_client=error"),
    );
    l.wait_for("all 1 nodes up", Duration::from_secs(45));
    let out = l.output();
    let renewed = out
        .lines()
        .filter(|x| {
            x.contains("no node announcement for 5 s: reading ros_discovery_info with a new reader")
        })
        .count();
    assert!(
        renewed >= 2,
        "the watch was not renewed while the node was missing:\n{out}"
    );
    l.signal(libc::SIGINT);
    assert_eq!(
        l.wait_exit(Duration::from_secs(30)).code(),
        Some(0),
        "{}",
        l.output()
    );
}

#[test]
fn a_shutdown_on_exit_node_finishing_ends_the_launch_with_0() {
    require_loopback_only();
    require_detector();
    let dir = TempDir::new("finish");
    let file = two_nodes(
        &dir,
        "  - name: client\n    python_module: finishes\n    shutdown_on_exit: true\n    wait_for_graph: false\n",
    );
    let mut l = Launch::start(&file, &[]);
    let st = l.wait_exit(Duration::from_secs(45));
    let out = l.output();
    assert_eq!(st.code(), Some(0), "{out}");
    assert!(
        out.contains("[client] done") && out.contains("client finished (status 0)"),
        "{out}"
    );
    for pid in l.all_pids() {
        assert!(!alive(pid), "pid {pid} still runs:\n{out}");
    }
}

#[test]
fn a_typo_exits_1_with_line_and_column_and_starts_nothing() {
    let dir = TempDir::new("typo");
    let file = dir.write(
        "typo.yaml",
        "nodes:\n  - name: detector\n    executable: detector\n    remapings: {a: b}\n",
    );
    let mut l = Launch::start(&file, &[]);
    let st = l.wait_exit(Duration::from_secs(20));
    let out = l.output();
    assert_eq!(st.code(), Some(1), "{out}");
    assert!(
        out.contains("typo.yaml") && out.contains("unknown field `remapings`"),
        "{out}"
    );
    assert!(out.contains("line 4 column 5"), "{out}");
    assert!(!out.contains("started"), "{out}");

    // --check says the same, and ok for a good file.
    let check = Command::new(launcher())
        .arg("--check")
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(check.status.code(), Some(1));
    let good = dir.write(
        "good.yaml",
        "nodes: [{name: detector, executable: detector}]\n",
    );
    let check = Command::new(launcher())
        .arg("--check")
        .arg(&good)
        .env("AFFGRASP_BIN_DIR", "/bin")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&check.stdout);
    assert_eq!(check.status.code(), Some(1), "{text}");
    assert!(
        text.contains("node `detector`") && text.contains("/bin/detector"),
        "{text}"
    );
}

#[test]
fn the_project_launch_files_check() {
    // Stand-ins for the Rust binaries; Python modules are only checked at start.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../launch_configs");
    let bins = TempDir::new("bins");
    for exe in [
        "primitive_executor",
        "detector",
        "gat_segmenter",
        "grasp_proposer",
        "pick_client",
        "state_publisher",
        "debug_overlay",
    ] {
        std::os::unix::fs::symlink("/bin/true", bins.0.join(exe)).unwrap();
    }
    for f in ["cell_sim.yaml", "pick_demo.yaml", "perception.yaml"] {
        let out = Command::new(launcher())
            .arg("--check")
            .arg(root.join(f))
            .arg("seed:=3")
            .env("AFFGRASP_BIN_DIR", &bins.0)
            .env("AFFGRASP_PYTHON", python())
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        // perception.yaml declares no seed argument.
        if f == "perception.yaml" {
            assert_eq!(out.status.code(), Some(1), "{text}");
            assert!(
                text.contains("`seed`") && text.contains("not declared"),
                "{text}"
            );
        } else {
            assert_eq!(out.status.code(), Some(0), "{text}");
            assert!(text.contains(": ok, "), "{text}");
        }
    }
}

//! The launcher's decisions, free of processes and DDS: what a child's exit means for the launch,
//! who has joined the graph, and the prefixed output with each node's last lines.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use crate::exit_code;

/// How a child ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChildExit {
    Code(i32),
    Signal(i32),
}

impl ChildExit {
    pub fn from_status(s: std::process::ExitStatus) -> ChildExit {
        use std::os::unix::process::ExitStatusExt;
        match (s.code(), s.signal()) {
            (Some(c), _) => ChildExit::Code(c),
            (None, Some(sig)) => ChildExit::Signal(sig),
            (None, None) => ChildExit::Code(-1),
        }
    }

    pub fn success(self) -> bool {
        self == ChildExit::Code(0)
    }
}

impl std::fmt::Display for ChildExit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ChildExit::Code(c) => write!(f, "status {c}"),
            ChildExit::Signal(s) => {
                let name = match *s {
                    libc::SIGINT => " (SIGINT)",
                    libc::SIGKILL => " (SIGKILL)",
                    libc::SIGTERM => " (SIGTERM)",
                    libc::SIGSEGV => " (SIGSEGV)",
                    libc::SIGABRT => " (SIGABRT)",
                    _ => "",
                };
                write!(f, "signal {s}{name}")
            }
        }
    }
}

/// What a node's exit, while the launch runs, does to the launch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// A non-required node ended: warn, keep going.
    Continue,
    /// Start the node again after `after`; its `count`-th restart in a row.
    Respawn { after: Duration, count: u32 },
    /// Stop every other node and exit with `code`; `failed` shows the node's last lines.
    Stop { code: u8, failed: bool },
}

/// A node exited after running for `ran`. A node with `respawn` is started again (see
/// [`Respawner`]) until it has failed too often in a row; then, and for every other node, a
/// required one stops the launch, as does one with `shutdown_on_exit`.
pub fn on_exit(
    required: bool,
    shutdown_on_exit: bool,
    respawn: Option<&mut Respawner>,
    ran: Duration,
    exit: ChildExit,
) -> Verdict {
    if let Some(r) = respawn {
        if let Some(after) = r.after_exit(ran) {
            return Verdict::Respawn {
                after,
                count: r.restarts,
            };
        }
    }
    match (shutdown_on_exit, required, exit.success()) {
        (true, _, true) => Verdict::Stop {
            code: exit_code::OK,
            failed: false,
        },
        (true, _, false) | (false, true, _) => Verdict::Stop {
            code: exit_code::NODE_FAILED,
            failed: true,
        },
        (false, false, _) => Verdict::Continue,
    }
}

/// A run at least this long counts as healthy: the next restart waits the first delay again.
pub const RESPAWN_STABLE: Duration = Duration::from_secs(30);
/// The longest wait before a restart.
pub const RESPAWN_MAX_DELAY: Duration = Duration::from_secs(30);
/// Restarts in a row, each after a run shorter than [`RESPAWN_STABLE`], before the node is given
/// up on (a node that cannot start would otherwise be restarted for ever).
pub const RESPAWN_MAX_QUICK: u32 = 5;

/// The restart back-off of one node: the first restart after `first`, each next one after twice
/// the last (at most [`RESPAWN_MAX_DELAY`]) while the node keeps failing quickly.
#[derive(Debug, Clone)]
pub struct Respawner {
    first: Duration,
    /// quick failures in a row
    quick: u32,
    /// restarts so far
    pub restarts: u32,
}

impl Respawner {
    pub fn new(first: Duration) -> Respawner {
        Respawner {
            first,
            quick: 0,
            restarts: 0,
        }
    }

    /// The node exited after running for `ran`: how long to wait before starting it again, or
    /// None when it has failed [`RESPAWN_MAX_QUICK`] times in a row.
    pub fn after_exit(&mut self, ran: Duration) -> Option<Duration> {
        if ran >= RESPAWN_STABLE {
            self.quick = 0;
        }
        if self.quick >= RESPAWN_MAX_QUICK {
            return None;
        }
        let delay = self
            .first
            .saturating_mul(1 << self.quick)
            .min(RESPAWN_MAX_DELAY);
        self.quick += 1;
        self.restarts += 1;
        Some(delay)
    }
}

/// The nodes the launch waits for, by fully qualified name.
#[derive(Debug, Clone, Default)]
pub struct StartupTracker {
    pending: BTreeMap<String, String>,
    total: usize,
}

impl StartupTracker {
    /// `(fully_qualified_name, name)` of each node to wait for.
    pub fn new<I: IntoIterator<Item = (String, String)>>(nodes: I) -> StartupTracker {
        let pending: BTreeMap<String, String> = nodes.into_iter().collect();
        let total = pending.len();
        StartupTracker { pending, total }
    }

    /// A node seen in the graph; returns its launch name the first time.
    pub fn joined(&mut self, fully_qualified_name: &str) -> Option<String> {
        self.pending.remove(fully_qualified_name)
    }

    /// A node that ended before it joined is no longer waited for.
    pub fn forget(&mut self, name: &str) {
        self.pending.retain(|_, n| n != name);
    }

    pub fn is_done(&self) -> bool {
        self.pending.is_empty()
    }

    /// How many nodes are waited for in all.
    pub fn total(&self) -> usize {
        self.total
    }

    pub fn missing(&self) -> Vec<String> {
        self.pending.values().cloned().collect()
    }
}

/// How many lines of each node the launcher keeps for its failure report.
pub const LAST_LINES: usize = 20;

/// The newest `capacity` lines.
#[derive(Debug, Clone)]
pub struct LastLines {
    capacity: usize,
    lines: VecDeque<String>,
}

impl LastLines {
    pub fn new(capacity: usize) -> LastLines {
        LastLines {
            capacity,
            lines: VecDeque::with_capacity(capacity),
        }
    }

    pub fn push(&mut self, line: String) {
        if self.capacity == 0 {
            return;
        }
        if self.lines.len() == self.capacity {
            self.lines.pop_front();
        }
        self.lines.push_back(line);
    }

    pub fn lines(&self) -> impl Iterator<Item = &str> {
        self.lines.iter().map(String::as_str)
    }
}

/// One line as a child wrote it (without its newline, any encoding) as the text kept for it.
pub fn clean_line(raw: &[u8]) -> String {
    let raw = raw.strip_suffix(b"\n").unwrap_or(raw);
    let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
    String::from_utf8_lossy(raw).into_owned()
}

/// `[<name>] <line>`
pub fn prefixed(name: &str, line: &str) -> String {
    format!("[{name}] {line}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_decisions() {
        let stop3 = Verdict::Stop {
            code: 3,
            failed: true,
        };
        let t = Duration::from_secs(1);
        let plain = |required, shutdown, exit| on_exit(required, shutdown, None, t, exit);
        assert_eq!(plain(true, false, ChildExit::Code(0)), stop3);
        assert_eq!(plain(true, false, ChildExit::Signal(9)), stop3);
        assert_eq!(plain(false, false, ChildExit::Code(1)), Verdict::Continue);
        assert_eq!(plain(false, false, ChildExit::Code(0)), Verdict::Continue);
        let stop0 = Verdict::Stop {
            code: 0,
            failed: false,
        };
        assert_eq!(plain(true, true, ChildExit::Code(0)), stop0);
        assert_eq!(plain(false, true, ChildExit::Code(0)), stop0);
        assert_eq!(plain(false, true, ChildExit::Code(2)), stop3);
        assert_eq!(plain(true, true, ChildExit::Signal(11)), stop3);
        // A required node with respawn is restarted, until it has failed too often in a row.
        let mut r = Respawner::new(Duration::from_millis(500));
        let killed = ChildExit::Signal(9);
        assert_eq!(
            on_exit(true, false, Some(&mut r), t, killed),
            Verdict::Respawn {
                after: Duration::from_millis(500),
                count: 1
            }
        );
        for _ in 1..RESPAWN_MAX_QUICK {
            assert!(matches!(
                on_exit(true, false, Some(&mut r), t, killed),
                Verdict::Respawn { .. }
            ));
        }
        assert_eq!(on_exit(true, false, Some(&mut r), t, killed), stop3);
    }

    #[test]
    fn respawn_backs_off_and_forgives_a_long_run() {
        let mut r = Respawner::new(Duration::from_secs(1));
        let quick = Duration::from_secs(2);
        let delays: Vec<u64> = (0..RESPAWN_MAX_QUICK)
            .map(|_| r.after_exit(quick).unwrap().as_secs())
            .collect();
        assert_eq!(delays, [1, 2, 4, 8, 16]);
        assert_eq!(
            r.after_exit(quick),
            None,
            "given up after five quick failures"
        );
        // A healthy run resets the back-off.
        assert_eq!(r.after_exit(RESPAWN_STABLE), Some(Duration::from_secs(1)));
        assert_eq!(r.restarts, 6);
        let mut slow = Respawner::new(Duration::from_secs(20));
        slow.after_exit(quick);
        assert_eq!(slow.after_exit(quick), Some(RESPAWN_MAX_DELAY), "capped");
    }

    #[test]
    fn exit_statuses_read_well() {
        assert_eq!(ChildExit::Code(3).to_string(), "status 3");
        assert_eq!(ChildExit::Signal(9).to_string(), "signal 9 (SIGKILL)");
        assert!(ChildExit::Code(0).success() && !ChildExit::Signal(2).success());
        let st = std::process::Command::new("sh")
            .args(["-c", "exit 4"])
            .status()
            .unwrap();
        assert_eq!(ChildExit::from_status(st), ChildExit::Code(4));
        let st = std::process::Command::new("sh")
            .args(["-c", "kill -9 $$"])
            .status()
            .unwrap();
        assert_eq!(ChildExit::from_status(st), ChildExit::Signal(9));
    }

    #[test]
    fn startup_tracking() {
        let mut t = StartupTracker::new([
            ("/a".to_string(), "a".to_string()),
            ("/cell/b".to_string(), "b".to_string()),
            ("/c".to_string(), "c".to_string()),
        ]);
        assert_eq!(t.total(), 3);
        assert_eq!(t.joined("/x"), None);
        assert_eq!(t.joined("/a"), Some("a".into()));
        assert_eq!(t.joined("/a"), None, "reported once");
        assert_eq!(t.joined("/b"), None, "namespaces count");
        t.forget("c");
        assert_eq!(t.missing(), vec!["b".to_string()]);
        assert!(!t.is_done());
        assert_eq!(t.joined("/cell/b"), Some("b".into()));
        assert!(t.is_done());
    }

    #[test]
    fn keeps_the_last_lines() {
        let mut l = LastLines::new(3);
        for i in 0..5 {
            l.push(format!("line {i}"));
        }
        assert_eq!(
            l.lines().collect::<Vec<_>>(),
            ["line 2", "line 3", "line 4"]
        );
        let mut none = LastLines::new(0);
        none.push("x".into());
        assert_eq!(none.lines().count(), 0);
    }

    #[test]
    fn lines_are_cleaned_and_prefixed() {
        assert_eq!(clean_line(b"hello\r\n"), "hello");
        assert_eq!(clean_line(b"no newline"), "no newline");
        assert_eq!(clean_line(b"bad \xff byte\n"), "bad \u{fffd} byte");
        assert_eq!(prefixed("detector", "up"), "[detector] up");
    }
}

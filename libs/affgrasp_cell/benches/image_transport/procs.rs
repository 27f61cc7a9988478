//! Child processes of the benchmark: started with their output in a log file (or read line by
//! line), waited for with a deadline, stopped with SIGINT and, when that is not enough, SIGKILL.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::Context as _;

use crate::roles::wall_now;

pub struct Proc {
    pub name: String,
    pub child: Child,
    pub log: PathBuf,
    /// Lines of stdout + stderr with their wall time, when started with [`Proc::spawn_lines`].
    pub lines: Arc<Mutex<Vec<(f64, String)>>>,
}

impl Proc {
    /// Starts `cmd` with stdout and stderr into `log`.
    pub fn spawn(name: &str, mut cmd: Command, log: &Path) -> anyhow::Result<Proc> {
        let f = File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
        let f2 = f.try_clone()?;
        let child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::from(f))
            .stderr(Stdio::from(f2))
            .spawn()
            .with_context(|| format!("cannot start {name} ({:?})", cmd.get_program()))?;
        Ok(Proc {
            name: name.into(),
            child,
            log: log.into(),
            lines: Arc::new(Mutex::new(Vec::new())),
        })
    }

    /// Starts `cmd` and keeps every output line (also copied into `log`) with its arrival time.
    pub fn spawn_lines(name: &str, mut cmd: Command, log: &Path) -> anyhow::Result<Proc> {
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot start {name} ({:?})", cmd.get_program()))?;
        let lines: Arc<Mutex<Vec<(f64, String)>>> = Arc::new(Mutex::new(Vec::new()));
        let log_file = Arc::new(Mutex::new(
            File::create(log).with_context(|| format!("cannot create {}", log.display()))?,
        ));
        let out = child
            .stdout
            .take()
            .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>);
        let err = child
            .stderr
            .take()
            .map(|s| Box::new(s) as Box<dyn std::io::Read + Send>);
        for stream in [out, err].into_iter().flatten() {
            let lines = lines.clone();
            let log_file = log_file.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    if let Ok(mut f) = log_file.lock() {
                        use std::io::Write;
                        let _ = writeln!(f, "{line}");
                    }
                    if let Ok(mut l) = lines.lock() {
                        l.push((wall_now(), line));
                    }
                }
            });
        }
        Ok(Proc {
            name: name.into(),
            child,
            log: log.into(),
            lines,
        })
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits for the exit, at most `timeout`; `None` when it still runs.
    pub fn wait_timeout(&mut self, timeout: Duration) -> anyhow::Result<Option<ExitStatus>> {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait()? {
                return Ok(Some(s));
            }
            if t0.elapsed() >= timeout {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Sends `sig` (a name: INT, KILL) to the child, with kill(1): no libc binding needed.
    pub fn signal(&self, sig: &str) {
        let ok = Command::new("kill")
            .arg(format!("-{sig}"))
            .arg(self.pid().to_string())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok {
            eprintln!("[bench] kill -{sig} {} ({}) failed", self.pid(), self.name);
        }
    }

    /// SIGINT, then SIGKILL after `grace`. Returns the exit status (None if it had to be killed).
    pub fn stop(&mut self, grace: Duration) -> Option<ExitStatus> {
        if let Ok(Some(s)) = self.child.try_wait() {
            return Some(s);
        }
        self.signal("INT");
        match self.wait_timeout(grace) {
            Ok(Some(s)) => Some(s),
            _ => {
                eprintln!(
                    "[bench] {} did not stop on SIGINT within {grace:?}; killing it",
                    self.name
                );
                let _ = self.child.kill();
                let _ = self.child.wait();
                None
            }
        }
    }

    /// The last `n` lines of its log, for error messages.
    pub fn tail(&self, n: usize) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(n)..].join("\n")
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// `VmHWM` and `VmRSS` of a process, in KiB.
pub fn vm_hwm_rss(pid: u32) -> Option<(u64, u64)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| -> Option<u64> {
        text.lines()
            .find(|l| l.starts_with(name))?
            .split_whitespace()
            .nth(1)?
            .parse()
            .ok()
    };
    Some((field("VmHWM:")?, field("VmRSS:")?))
}

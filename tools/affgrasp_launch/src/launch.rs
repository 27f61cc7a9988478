//! Running a launch: the processes, their output, the graph and signals. The decisions are in
//! [`crate::supervise`]; this module only wires them to tokio.

use std::io::Write;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

use crate::launch_file::LaunchPlan;
use tokio::io::{AsyncBufReadExt, AsyncRead, BufReader};
use tokio::process::Command;
use tokio::signal::unix::{signal, SignalKind};
use tokio::sync::mpsc::{unbounded_channel, UnboundedSender};

use crate::commands::{command_lines, shell_quote, CommandLine, ProgramEnv};
use crate::exit_code;
use crate::supervise::{
    clean_line, on_exit, prefixed, ChildExit, LastLines, Respawner, StartupTracker, Verdict,
    LAST_LINES,
};

/// How long nodes get to stop after SIGINT before they are killed.
pub const STOP_GRACE: Duration = Duration::from_secs(10);
/// How long the Python module check may take (it imports the module's parent packages).
const MODULE_CHECK_TIMEOUT: Duration = Duration::from_secs(30);

enum Event {
    Line { node: usize, text: String },
    Exited { node: usize, exit: ChildExit },
    Joined(String),
}

/// The parameter files of one launch, removed when the launch ends.
struct ParamsDir(PathBuf);

impl ParamsDir {
    fn create() -> Result<ParamsDir, String> {
        use std::os::unix::fs::DirBuilderExt;
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let dir =
            std::env::temp_dir().join(format!("affgrasp_launch_{}_{nanos}", std::process::id()));
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        Ok(ParamsDir(dir))
    }
}

impl Drop for ParamsDir {
    fn drop(&mut self) {
        if let Err(e) = std::fs::remove_dir_all(&self.0) {
            tracing::warn!("cannot remove {}: {e}", self.0.display());
        }
    }
}

struct Child {
    name: String,
    pid: Option<u32>,
    running: bool,
    required: bool,
    shutdown_on_exit: bool,
    last: LastLines,
    /// when the running process was started
    started: Instant,
    respawner: Option<Respawner>,
    /// when an exited node with `respawn` starts again
    respawn_at: Option<tokio::time::Instant>,
}

impl Child {
    /// Running, or waiting to be started again.
    fn alive(&self) -> bool {
        self.running || self.respawn_at.is_some()
    }
}

/// The child that is due to start again first, and when.
fn next_respawn(children: &[Child]) -> Option<(usize, tokio::time::Instant)> {
    children
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.respawn_at.map(|at| (i, at)))
        .min_by_key(|(_, at)| *at)
}

/// Starts node `i` and logs its pid and command line (`[launch] started NAME (pid N): ...`).
fn start_child(
    i: usize,
    c: &CommandLine,
    tx: &UnboundedSender<Event>,
    what: &str,
) -> Result<Option<u32>, String> {
    let pid = spawn_child(i, c, tx)?;
    let cmd: Vec<String> = std::iter::once(c.program.to_string_lossy().into_owned())
        .chain(c.args.iter().cloned())
        .map(|a| shell_quote(&a))
        .collect();
    tracing::info!(
        "started {} (pid {}){what}: {}",
        c.node,
        pid.map(|p| p.to_string()).unwrap_or_else(|| "?".into()),
        cmd.join(" ")
    );
    Ok(pid)
}

fn send_signal(pid: u32, sig: libc::c_int) {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return;
    };
    // SAFETY: kill(2) has no memory effects; the pid is our own child's, not yet reaped.
    unsafe {
        libc::kill(pid, sig);
    }
}

fn out_line(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
}

async fn check_python_module(c: &CommandLine) -> Result<(), String> {
    let Some(module) = &c.python_module else {
        return Ok(());
    };
    const SNIPPET: &str =
        "import importlib.util, sys; sys.exit(0 if importlib.util.find_spec(sys.argv[1]) else 1)";
    let run = Command::new(&c.program)
        .args(["-c", SNIPPET, module])
        .envs(&c.env)
        .stdin(Stdio::null())
        .output();
    let out = tokio::time::timeout(MODULE_CHECK_TIMEOUT, run)
        .await
        .map_err(|_| {
            format!(
                "node `{}`: checking python module `{module}` timed out",
                c.node
            )
        })?
        .map_err(|e| format!("node `{}`: cannot run {}: {e}", c.node, c.program.display()))?;
    if out.status.success() {
        return Ok(());
    }
    let stderr = String::from_utf8_lossy(&out.stderr);
    let why = stderr.lines().last().unwrap_or("not found");
    Err(format!(
        "node `{}`: {} cannot find python module `{module}`: {why}",
        c.node,
        c.program.display()
    ))
}

async fn forward_lines<R: AsyncRead + Unpin>(node: usize, stream: R, tx: UnboundedSender<Event>) {
    let mut reader = BufReader::new(stream);
    let mut buf = Vec::new();
    loop {
        buf.clear();
        match reader.read_until(b'\n', &mut buf).await {
            Ok(0) | Err(_) => return,
            Ok(_) => {
                let text = clean_line(&buf);
                if tx.send(Event::Line { node, text }).is_err() {
                    return;
                }
            }
        }
    }
}

fn spawn_child(
    node: usize,
    c: &CommandLine,
    tx: &UnboundedSender<Event>,
) -> Result<Option<u32>, String> {
    let mut child = Command::new(&c.program)
        .args(&c.args)
        .envs(&c.env)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .map_err(|e| {
            format!(
                "cannot start node `{}` ({}): {e}",
                c.node,
                c.program.display()
            )
        })?;
    let pid = child.id();
    let readers: Vec<_> = [
        child
            .stdout
            .take()
            .map(|s| tokio::spawn(forward_lines(node, s, tx.clone()))),
        child
            .stderr
            .take()
            .map(|s| tokio::spawn(forward_lines(node, s, tx.clone()))),
    ]
    .into_iter()
    .flatten()
    .collect();
    let tx = tx.clone();
    tokio::spawn(async move {
        let exit = match child.wait().await {
            Ok(s) => ChildExit::from_status(s),
            Err(e) => {
                tracing::error!("cannot wait for a child: {e}");
                ChildExit::Code(-1)
            }
        };
        // Its last lines first; a grandchild may keep the pipes open, so not for ever.
        let _ = tokio::time::timeout(Duration::from_secs(1), async {
            for r in readers {
                let _ = r.await;
            }
        })
        .await;
        let _ = tx.send(Event::Exited { node, exit });
    });
    Ok(pid)
}

/// Runs the launch to its end and returns the exit code.
pub async fn run(plan: LaunchPlan, env: ProgramEnv) -> u8 {
    let start = Instant::now();
    let secs = |i: Instant| i.duration_since(start).as_secs_f64();
    let params_dir = match ParamsDir::create() {
        Ok(d) => d,
        Err(e) => {
            tracing::error!("{e}");
            return exit_code::CONFIG;
        }
    };
    let commands = command_lines(&plan, &env, &params_dir.0);
    for c in &commands {
        if let Err(e) = check_python_module(c).await {
            tracing::error!("{e}");
            return exit_code::CONFIG;
        }
        if let Some((path, text)) = &c.params_file {
            if let Err(e) = std::fs::write(path, text) {
                tracing::error!("cannot write {}: {e}", path.display());
                return exit_code::CONFIG;
            }
        }
    }
    let (mut sigint, mut sigterm) = match (
        signal(SignalKind::interrupt()),
        signal(SignalKind::terminate()),
    ) {
        (Ok(i), Ok(t)) => (i, t),
        (Err(e), _) | (_, Err(e)) => {
            tracing::error!("cannot handle signals: {e}");
            return exit_code::CONFIG;
        }
    };
    let (tx, mut rx) = unbounded_channel();
    let mut tracker = StartupTracker::new(
        plan.nodes
            .iter()
            .filter(|n| n.wait_for_graph)
            .map(|n| (n.fully_qualified_name(), n.name.clone())),
    );
    let mut graph = if tracker.total() > 0 {
        let gtx = tx.clone();
        match crate::graph::watch(move |fqn| gtx.send(Event::Joined(fqn)).is_ok()) {
            Ok(g) => Some(g),
            Err(e) => {
                tracing::error!("{e}");
                return exit_code::CONFIG;
            }
        }
    } else {
        None
    };

    tracing::info!(
        "{}: starting {} nodes (domain {})",
        plan.file.display(),
        plan.nodes.len(),
        std::env::var("ROS_DOMAIN_ID").unwrap_or_else(|_| "0".into())
    );
    let mut children: Vec<Child> = Vec::new();
    // Set once the launch is ending: the exit code it ends with.
    let mut outcome: Option<u8> = None;
    for (i, (spec, c)) in plan.nodes.iter().zip(&commands).enumerate() {
        let mut child = Child {
            name: spec.name.clone(),
            pid: None,
            running: false,
            required: spec.required,
            shutdown_on_exit: spec.shutdown_on_exit,
            last: LastLines::new(LAST_LINES),
            started: Instant::now(),
            respawner: spec
                .respawn_delay_s
                .map(|s| Respawner::new(Duration::from_secs_f64(s))),
            respawn_at: None,
        };
        if outcome.is_none() {
            match start_child(i, c, &tx, "") {
                Ok(pid) => {
                    child.pid = pid;
                    child.running = true;
                }
                Err(e) => {
                    tracing::error!("{e}");
                    outcome = Some(exit_code::CONFIG);
                }
            }
        }
        children.push(child);
    }
    let mut kill_at: Option<tokio::time::Instant> = None;
    let mut killed = false;
    if outcome.is_some() {
        kill_at = Some(begin_stop(&children));
    }
    let startup_deadline =
        tokio::time::Instant::from_std(start + Duration::from_secs_f64(plan.startup_timeout_s));
    let mut joined = 0usize;
    let mut announced = tracker.total() == 0;
    if announced {
        tracing::info!("started {} nodes; none waits for the graph", children.len());
    }

    while children.iter().any(Child::alive) {
        let respawn_due = next_respawn(&children);
        tokio::select! {
            ev = rx.recv() => match ev {
                Some(Event::Line { node, text }) => {
                    if let Some(c) = children.get_mut(node) {
                        out_line(&prefixed(&c.name, &text));
                        c.last.push(text);
                    }
                }
                Some(Event::Exited { node, exit }) => {
                    let Some(c) = children.get_mut(node) else { continue };
                    c.running = false;
                    if outcome.is_some() {
                        tracing::info!("{} exited with {exit}", c.name);
                        continue;
                    }
                    let ran = c.started.elapsed();
                    match on_exit(c.required, c.shutdown_on_exit, c.respawner.as_mut(), ran, exit) {
                        Verdict::Respawn { after, count } => {
                            tracing::warn!(
                                "node {} exited with {exit} after {:.1} s; respawn {count} in {:.1} s",
                                c.name,
                                ran.as_secs_f64(),
                                after.as_secs_f64()
                            );
                            c.respawn_at = Some(tokio::time::Instant::now() + after);
                        }
                        Verdict::Continue => {
                            tracing::warn!("node {} (not required) exited with {exit}; the launch goes on", c.name);
                            tracker.forget(&c.name);
                        }
                        Verdict::Stop { code, failed: true } => {
                            let what = if c.required { "required node" } else { "node" };
                            let again = match &c.respawner {
                                Some(r) => format!(" (given up on after {} respawns)", r.restarts),
                                None => String::new(),
                            };
                            tracing::error!("{what} {} exited with {exit}{again}; its last lines:", c.name);
                            for l in c.last.lines() {
                                tracing::error!("  | {l}");
                            }
                            outcome = Some(code);
                        }
                        Verdict::Stop { code, failed: false } => {
                            tracing::info!("{} finished ({exit}); shutting the launch down", c.name);
                            outcome = Some(code);
                        }
                    }
                    if outcome.is_some() {
                        kill_at = Some(begin_stop(&children));
                    }
                }
                Some(Event::Joined(fqn)) => {
                    if let Some(name) = tracker.joined(&fqn) {
                        joined += 1;
                        tracing::info!("{name} joined the graph after {:.2} s", secs(Instant::now()));
                    }
                }
                None => break,
            },
            _ = sleep_until_opt(respawn_due.map(|(_, at)| at)), if respawn_due.is_some() && outcome.is_none() => {
                if let Some((i, _)) = respawn_due {
                    let c = &mut children[i];
                    c.respawn_at = None;
                    let count = c.respawner.as_ref().map_or(0, |r| r.restarts);
                    match start_child(i, &commands[i], &tx, &format!(", respawn {count}")) {
                        Ok(pid) => {
                            c.pid = pid;
                            c.running = true;
                            c.started = Instant::now();
                        }
                        Err(e) => {
                            tracing::error!("{e}");
                            outcome = Some(exit_code::NODE_FAILED);
                            kill_at = Some(begin_stop(&children));
                        }
                    }
                }
            }
            _ = sigint.recv() => on_signal("SIGINT", &children, &mut outcome, &mut kill_at, &mut killed),
            _ = sigterm.recv() => on_signal("SIGTERM", &children, &mut outcome, &mut kill_at, &mut killed),
            _ = tokio::time::sleep_until(startup_deadline), if outcome.is_none() && !tracker.is_done() => {
                tracing::error!(
                    "not in the ROS graph after {:.1} s (startup_timeout_s): {}",
                    plan.startup_timeout_s,
                    tracker.missing().join(", ")
                );
                outcome = Some(exit_code::STARTUP_TIMEOUT);
                kill_at = Some(begin_stop(&children));
            }
            _ = sleep_until_opt(kill_at), if kill_at.is_some() && !killed => {
                let left: Vec<&Child> = children.iter().filter(|c| c.running).collect();
                let names: Vec<&str> = left.iter().map(|c| c.name.as_str()).collect();
                tracing::warn!("still running {} s after SIGINT, killing: {}", STOP_GRACE.as_secs(), names.join(", "));
                kill_all(&children);
                killed = true;
            }
        }
        if outcome.is_some() {
            for c in &mut children {
                c.respawn_at = None;
            }
        }
        if !announced && tracker.is_done() {
            announced = true;
            tracing::info!("all {joined} nodes up after {:.2} s", secs(Instant::now()));
            // The watch was for start-up only: its participant would otherwise receive every
            // multicast sample of the cell (the camera's too) for the launch's whole life.
            graph = None;
        }
    }
    drop(graph);
    let code = outcome.unwrap_or(exit_code::OK);
    tracing::info!("all nodes stopped; exit code {code}");
    code
}

async fn sleep_until_opt(at: Option<tokio::time::Instant>) {
    match at {
        Some(at) => tokio::time::sleep_until(at).await,
        None => std::future::pending().await,
    }
}

/// Sends SIGINT to every running child; returns when the survivors get killed.
fn begin_stop(children: &[Child]) -> tokio::time::Instant {
    let running: Vec<&Child> = children.iter().filter(|c| c.running).collect();
    if !running.is_empty() {
        tracing::info!("stopping {} nodes", running.len());
    }
    for c in running {
        if let Some(pid) = c.pid {
            send_signal(pid, libc::SIGINT);
        }
    }
    tokio::time::Instant::now() + STOP_GRACE
}

fn kill_all(children: &[Child]) {
    for c in children.iter().filter(|c| c.running) {
        if let Some(pid) = c.pid {
            send_signal(pid, libc::SIGKILL);
        }
    }
}

fn on_signal(
    name: &str,
    children: &[Child],
    outcome: &mut Option<u8>,
    kill_at: &mut Option<tokio::time::Instant>,
    killed: &mut bool,
) {
    if outcome.is_none() {
        tracing::info!("{name}: stopping the launch");
        *outcome = Some(exit_code::OK);
        *kill_at = Some(begin_stop(children));
    } else if !*killed {
        tracing::warn!("{name} again: killing the nodes that are still running");
        kill_all(children);
        *killed = true;
    }
}

//! `play`: publishes a bag's serialized messages with the recorded timing (scaled by a rate),
//! from a start offset, once or in a loop, with topic filter and remapping, each topic with the
//! QoS it was recorded with, and optionally a /clock of the bag's time for nodes on sim time.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use rustdds::{QosPolicies, TopicKind};

use affgrasp_wire::standard::{Clock, Time};

use crate::bag::{is_damage, Bag};
use crate::dds::{self, RawAdapter, RawCdr};
use crate::metadata::PlaybackQos;
use crate::schema::TypeName;
use crate::timing::{ClockTicks, PlayClock, PlayWindow, Remaps};

#[derive(Debug, Clone)]
pub struct PlayConfig {
    pub bag: PathBuf,
    pub rate: f64,
    pub start_offset_s: f64,
    pub loop_: bool,
    /// Topics to play (empty: all).
    pub topics: Vec<String>,
    pub exclude: Vec<String>,
    pub remaps: Remaps,
    /// Publish /clock at this rate (Hz) with the bag's time.
    pub clock_hz: Option<f64>,
    /// Wait this long after creating the writers before the first message (discovery).
    pub delay: Duration,
    /// Wait up to this long at the end for reliable readers to acknowledge everything.
    pub ack_timeout: Duration,
}

/// What a play run did.
#[derive(Debug, Default, Clone)]
pub struct PlayReport {
    pub published: BTreeMap<String, u64>,
    pub skipped: u64,
    pub problems: Vec<String>,
    pub damaged: bool,
}

type RawWriter = rustdds::no_key::DataWriter<RawCdr, RawAdapter>;

/// Plays the bag until it ends (or forever with `loop_`), or until Ctrl-C / SIGTERM.
pub async fn play(cfg: PlayConfig, node_name: &str) -> anyhow::Result<PlayReport> {
    let bag = Bag::open(&cfg.bag).with_context(|| format!("cannot open {}", cfg.bag.display()))?;
    for p in &bag.problems {
        tracing::warn!("{p}");
    }
    let args = affgrasp_cell::ros_args::RosArgs {
        node_name: Some(node_name.to_string()),
        ..Default::default()
    };
    let mut cell = affgrasp_cell::cell_node::CellNode::start(node_name, &args, false)
        .context("cannot start the player node")?;
    let participant = cell.context.domain_participant();
    let publisher = participant
        .create_publisher(&QosPolicies::qos_none())
        .map_err(|e| anyhow::anyhow!("cannot create a DDS publisher: {e:?}"))?;

    let filter = Filter {
        topics: cfg.topics.clone(),
        exclude: cfg.exclude.clone(),
        own_clock: cfg.clock_hz.is_some(),
    };
    if cfg.clock_hz.is_some() && bag.topic("/clock").is_some() {
        tracing::warn!("--clock: the bag's own /clock is not played, the player publishes /clock");
    }
    for t in &cfg.topics {
        if bag.topic(t).is_none() {
            tracing::warn!(topic = %t, "not in the bag");
        }
    }
    let mut writers: HashMap<String, Arc<RawWriter>> = HashMap::new();
    for t in bag.topics.iter().filter(|t| filter.accepts(&t.name)) {
        let Ok(type_name) = TypeName::parse(&t.type_name) else {
            tracing::error!(topic = %t.name, type_name = %t.type_name, "not a ROS 2 type name: not played");
            continue;
        };
        let out = cfg.remaps.apply(&t.name).to_string();
        let pq = PlaybackQos::from_profiles(&t.offered_qos);
        let qos: QosPolicies = (&dds::playback_qos(&pq)).into();
        let topic = participant
            .create_topic(
                dds::dds_topic(&out),
                type_name.to_dds(),
                &qos,
                TopicKind::NoKey,
            )
            .map_err(|e| anyhow::anyhow!("cannot create the DDS topic {out}: {e:?}"))?;
        let w = publisher
            .create_datawriter_no_key::<RawCdr, RawAdapter>(&topic, Some(qos))
            .map_err(|e| anyhow::anyhow!("cannot publish {out}: {e:?}"))?;
        tracing::info!(
            topic = %out,
            from = %t.name,
            type_name = %t.type_name,
            reliable = pq.reliable,
            transient_local = pq.transient_local,
            "playing"
        );
        writers.insert(t.name.clone(), Arc::new(w));
    }
    let clock_pub = match cfg.clock_hz {
        // rclcpp's /clock subscribers are best effort; a reliable writer serves them and
        // reliable ones too.
        Some(_) => Some(
            cell.publisher::<Clock>("/clock", affgrasp_cell::qos::reliable(1))
                .context("cannot publish /clock")?,
        ),
        None => None,
    };

    let stop = Arc::new(AtomicBool::new(false));
    let stop_w = stop.clone();
    let watcher = tokio::spawn(async move {
        affgrasp_cell::cell_node::shutdown_signal().await;
        stop_w.store(true, Ordering::Relaxed);
    });

    let report = tokio::task::spawn_blocking(move || -> PlayReport {
        let mut report = PlayReport::default();
        sleep_unless(&stop, cfg.delay);
        let window = PlayWindow {
            start_offset_s: cfg.start_offset_s,
        };
        loop {
            let f = filter.clone();
            let mut messages = bag.messages(move |t| f.accepts(t));
            let mut clock: Option<PlayClock> = None;
            let mut first_played = None;
            let mut ticks = cfg
                .clock_hz
                .and_then(|hz| ClockTicks::new(hz, Instant::now()));
            let mut ended_early = false;
            for m in &mut messages {
                if stop.load(Ordering::Relaxed) {
                    ended_early = true;
                    break;
                }
                let first = *first_played.get_or_insert_with(|| window.first_played_ns(m.log_time));
                if m.log_time < first {
                    continue;
                }
                let c =
                    *clock.get_or_insert_with(|| PlayClock::new(first, Instant::now(), cfg.rate));
                let due = c.wall_at(m.log_time);
                // Wait, publishing /clock ticks meanwhile.
                loop {
                    let now = Instant::now();
                    if let (Some(k), Some(p)) = (ticks.as_mut(), clock_pub.as_ref()) {
                        if k.due(now) {
                            let t = c.bag_at(now);
                            let _ = p.publish(Clock {
                                clock: ns_to_time(t),
                            });
                        }
                    }
                    if now >= due || stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let next_tick = ticks.map(|k| k.next).unwrap_or(due);
                    let until = due.min(next_tick);
                    std::thread::sleep(
                        until
                            .saturating_duration_since(now)
                            .min(Duration::from_millis(50)),
                    );
                }
                let Some(w) = writers.get(&m.topic.name) else {
                    continue;
                };
                if !dds::playable(&m.data) {
                    report.skipped += 1;
                    tracing::error!(topic = %m.topic.name, "not little-endian CDR: skipped");
                    continue;
                }
                match w.write(RawCdr(m.data.into()), None) {
                    Ok(()) => {
                        *report.published.entry(m.topic.name.clone()).or_default() += 1;
                        tracing::debug!(topic = %m.topic.name, log_time = m.log_time, "published");
                    }
                    Err(e) => {
                        report.skipped += 1;
                        tracing::error!(topic = %m.topic.name, "publish failed: {e:?}");
                    }
                }
            }
            for p in &messages.problems {
                if is_damage(p, bag.interrupted) {
                    tracing::error!("{p}");
                    report.damaged = true;
                } else {
                    tracing::warn!("{p}");
                }
                report.problems.push(p.to_string());
            }
            if ended_early || !cfg.loop_ || stop.load(Ordering::Relaxed) {
                break;
            }
            if report.published.is_empty() {
                tracing::warn!("nothing to play: not looping");
                break;
            }
            tracing::info!("looping");
        }
        // Let reliable readers have everything before the writers go.
        let deadline = Instant::now() + cfg.ack_timeout;
        for w in writers.values() {
            let left = deadline.saturating_duration_since(Instant::now());
            if !left.is_zero() {
                let _ = w.wait_for_acknowledgments(left);
            }
        }
        report
    })
    .await
    .context("the play loop")?;
    watcher.abort();
    drop(cell);
    Ok(report)
}

/// Which topics of the bag are played.
#[derive(Debug, Clone)]
struct Filter {
    topics: Vec<String>,
    exclude: Vec<String>,
    /// The player publishes /clock itself: the bag's /clock is not played.
    own_clock: bool,
}

impl Filter {
    fn accepts(&self, t: &str) -> bool {
        (self.topics.is_empty() || self.topics.iter().any(|x| x == t))
            && !self.exclude.iter().any(|x| x == t)
            && !(self.own_clock && t == "/clock")
    }
}

fn sleep_unless(stop: &AtomicBool, d: Duration) {
    let end = Instant::now() + d;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if now >= end {
            break;
        }
        std::thread::sleep((end - now).min(Duration::from_millis(50)));
    }
}

fn ns_to_time(ns: u64) -> Time {
    Time {
        sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

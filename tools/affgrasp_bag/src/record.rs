//! `record`: subscribes to the chosen topics (or all) as their publishers appear in discovery,
//! with QoS that matches them, and writes every serialized message to a bag. The bag is written
//! on its own thread; a timer flushes it so that a kill loses at most the last interval.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context as _;
use futures::StreamExt;
use rustdds::{QosPolicies, RTPSEntity, TopicKind};
use tokio::sync::mpsc;

use crate::dds::{self, RawAdapter, RawCdr};
use crate::metadata::QosProfile;
use crate::schema::{SearchPath, TypeName};
use crate::writer::{BagWriter, TopicSpec, WriterOptions};

#[derive(Debug, Clone)]
pub struct RecordConfig {
    pub output: PathBuf,
    /// Topics to record (ROS names); empty with `all` for every topic.
    pub topics: Vec<String>,
    pub all: bool,
    /// Topics never recorded.
    pub exclude: Vec<String>,
    pub writer: WriterOptions,
    pub flush_interval: Duration,
    /// Stop this long after the first message (None: until Ctrl-C / SIGTERM).
    pub duration: Option<Duration>,
    pub discovery_interval: Duration,
    pub search: SearchPath,
}

enum Event {
    Topic(TopicSpec),
    Message {
        topic: usize,
        log_ns: u64,
        publish_ns: u64,
        data: RawCdr,
    },
    Flush,
}

/// Topics the recorder takes without being asked, even with `--all`, unless named.
const SKIPPED_BY_ALL: &[&str] = &["/rosout", "/parameter_events"];

impl RecordConfig {
    fn wants(&self, topic: &str) -> bool {
        if self.exclude.iter().any(|e| e == topic) {
            return false;
        }
        if self.topics.iter().any(|t| t == topic) {
            return true;
        }
        self.all && !SKIPPED_BY_ALL.contains(&topic)
    }
}

/// Records until stopped. Returns the number of messages written.
pub async fn record(cfg: RecordConfig, node_name: &str) -> anyhow::Result<u64> {
    let mut writer = BagWriter::create(&cfg.output, cfg.writer.clone())
        .with_context(|| format!("cannot start the bag {}", cfg.output.display()))?;
    let args = affgrasp_cell::ros_args::RosArgs {
        node_name: Some(node_name.to_string()),
        ..Default::default()
    };
    let cell = affgrasp_cell::cell_node::CellNode::start(node_name, &args, false)
        .context("cannot start the recorder node")?;
    let participant = cell.context.domain_participant();
    let own_prefix = participant.guid().prefix;
    let subscriber = participant
        .create_subscriber(&QosPolicies::qos_none())
        .map_err(|e| anyhow::anyhow!("cannot create a DDS subscriber: {e:?}"))?;

    let (tx, mut rx) = mpsc::channel::<Event>(1024);
    let written = Arc::new(AtomicU64::new(0));
    let written_w = written.clone();
    let flush_every = cfg.flush_interval;
    let writer_thread = std::thread::Builder::new()
        .name("bag_writer".into())
        .spawn(move || -> anyhow::Result<()> {
            while let Some(ev) = rx.blocking_recv() {
                match ev {
                    Event::Topic(spec) => {
                        tracing::info!(
                            topic = %spec.name,
                            type_name = %spec.type_name,
                            "recording"
                        );
                        writer.add_topic(spec)?;
                    }
                    Event::Message {
                        topic,
                        log_ns,
                        publish_ns,
                        data,
                    } => {
                        writer.write(topic, log_ns, publish_ns, &data.0)?;
                        written_w.fetch_add(1, Ordering::Relaxed);
                    }
                    Event::Flush => writer.flush()?,
                }
            }
            let m = writer.close()?;
            tracing::info!(
                messages = m.message_count,
                files = m.files.len(),
                "bag closed"
            );
            Ok(())
        })
        .context("cannot start the writer thread")?;

    // Flush timer.
    let tx_flush = tx.clone();
    let flusher = tokio::spawn(async move {
        let mut tick = tokio::time::interval(flush_every.max(Duration::from_millis(10)));
        tick.tick().await;
        loop {
            tick.tick().await;
            if tx_flush.send(Event::Flush).await.is_err() {
                break;
            }
        }
    });

    let mut recorded: HashMap<String, usize> = HashMap::new();
    let mut warned: HashSet<String> = HashSet::new();
    let mut readers = Vec::new();
    let stop = affgrasp_cell::cell_node::shutdown_signal();
    tokio::pin!(stop);
    // `duration` counts from the first message recorded.
    let mut deadline: Option<tokio::time::Instant> = None;
    let mut poll = tokio::time::interval(cfg.discovery_interval);
    tracing::info!(bag = %cfg.output.display(), "waiting for publishers");
    loop {
        tokio::select! {
            _ = &mut stop => { tracing::info!("stop requested"); break; }
            _ = async {
                match deadline {
                    Some(d) => tokio::time::sleep_until(d).await,
                    None => futures::future::pending::<()>().await,
                }
            } => { tracing::info!("duration reached"); break; }
            _ = poll.tick() => {}
        }
        if deadline.is_none() && written.load(Ordering::Relaxed) > 0 {
            deadline = cfg.duration.map(|d| tokio::time::Instant::now() + d);
        }
        // Publishers by topic (other participants only).
        let mut by_topic: BTreeMap<String, Vec<rustdds::discovery::DiscoveredWriterData>> =
            BTreeMap::new();
        for w in participant.discovered_writers() {
            if w.writer_proxy.remote_writer_guid.prefix == own_prefix {
                continue;
            }
            let Some(ros) = dds::ros_topic(&w.publication_topic_data.topic_name) else {
                continue;
            };
            by_topic.entry(ros).or_default().push(w);
        }
        for (ros, writers) in by_topic {
            if recorded.contains_key(&ros) || !cfg.wants(&ros) {
                continue;
            }
            let dds_type = writers[0].publication_topic_data.type_name.clone();
            let Some(type_name) = TypeName::from_dds(&dds_type) else {
                if warned.insert(ros.clone()) {
                    tracing::warn!(topic = %ros, dds_type = %dds_type, "not a ROS message type: not recorded");
                }
                continue;
            };
            let full = type_name.full();
            let offered: Vec<QosProfile> = writers.iter().map(dds::offered_profile).collect();
            let definition = match cfg.search.definition(&full) {
                Ok(d) => d,
                Err(e) => {
                    tracing::warn!(topic = %ros, "{e}: the schema will have no definition");
                    String::new()
                }
            };
            let type_hash = writers
                .iter()
                .find_map(|w| dds::type_hash_from_user_data(&w.user_data))
                .or_else(|| cfg.search.type_hash(&full))
                .unwrap_or_default();
            // To drop Fast DDS's wire padding: the message's own length, from its definition.
            let layout = if definition.is_empty() {
                None
            } else {
                match crate::cdr::Layout::from_definition(&full, &definition) {
                    Ok(l) => Some(l),
                    Err(e) => {
                        tracing::warn!(topic = %ros, "{e}: messages are stored as received, with any wire padding");
                        None
                    }
                }
            };
            let qos = dds::recording_qos(&offered);
            let dds_qos: QosPolicies = (&qos).into();
            let topic = participant
                .create_topic(
                    dds::dds_topic(&ros),
                    dds_type.clone(),
                    &dds_qos,
                    TopicKind::NoKey,
                )
                .map_err(|e| anyhow::anyhow!("cannot create the DDS topic for {ros}: {e:?}"))?;
            let reader = subscriber
                .create_datareader_no_key::<RawCdr, RawAdapter>(&topic, Some(dds_qos))
                .map_err(|e| anyhow::anyhow!("cannot subscribe to {ros}: {e:?}"))?;
            let id = recorded.len();
            recorded.insert(ros.clone(), id);
            tx.send(Event::Topic(TopicSpec {
                name: ros.clone(),
                type_name: full,
                offered_qos: offered,
                type_hash,
                definition,
            }))
            .await
            .map_err(|_| anyhow::anyhow!("the bag writer stopped"))?;
            let tx = tx.clone();
            let name = ros.clone();
            readers.push(tokio::spawn(async move {
                let mut stream = reader.async_sample_stream();
                while let Some(s) = stream.next().await {
                    match s {
                        Ok(sample) => {
                            let log_ns = dds::now_ns();
                            let publish_ns = sample
                                .sample_info()
                                .source_timestamp()
                                .map(dds::timestamp_ns)
                                .unwrap_or(log_ns);
                            let raw = sample.into_value();
                            let len = crate::cdr::trim_padding(layout.as_ref(), &raw.0).len();
                            let data = RawCdr(raw.0.slice(..len));
                            tracing::debug!(topic = %name, bytes = data.0.len(), "message");
                            if tx
                                .send(Event::Message {
                                    topic: id,
                                    log_ns,
                                    publish_ns,
                                    data,
                                })
                                .await
                                .is_err()
                            {
                                break;
                            }
                        }
                        Err(e) => tracing::error!(topic = %name, "dropped a sample: {e:?}"),
                    }
                }
            }));
        }
    }
    for r in &readers {
        r.abort();
    }
    flusher.abort();
    for r in readers {
        let _ = r.await;
    }
    let _ = flusher.await;
    drop(tx);
    let result = tokio::task::spawn_blocking(move || writer_thread.join())
        .await
        .context("the writer thread")?;
    match result {
        Ok(r) => r?,
        Err(_) => anyhow::bail!("the bag writer thread panicked"),
    }
    drop(cell);
    Ok(written.load(Ordering::Relaxed))
}

//! Node start-up shared by every Rust node: the DDS context on `ROS_DOMAIN_ID`, the node with its
//! name, namespace and sim time from `--ros-args`, the spinner, and endpoints created with the
//! node's remapping rules applied.

use ros2_client::{
    Client, Context, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher,
    QosProfile, Server, ServiceMapping, ServiceTypeName, Subscription,
};
use rustdds::DomainParticipantBuilder;
use std::net::IpAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use futures::StreamExt;
use serde::{de::DeserializeOwned, Serialize};
use thiserror::Error;

use crate::ros_args::{qualify, RosArgs};
use affgrasp_wire::standard::Clock;
use affgrasp_wire::{RosMessage, RosService};

#[derive(Debug, Error)]
pub enum StartError {
    #[error("ROS_DOMAIN_ID={0:?} is not a domain id (a whole number 0..=232)")]
    DomainId(String),
    #[error("invalid node name or namespace: {0}")]
    Name(String),
    #[error("cannot create DDS endpoint for {what}: {source}")]
    Dds {
        what: String,
        source: ros2_client::ros2::CreateError,
    },
    #[error("cannot start the DDS participant: {0}")]
    Context(String),
    #[error("{INTERFACES_VAR}={value:?}: {what:?} is not an IP address (a comma-separated list of this host's addresses, such as 10.0.0.2)")]
    Interfaces { value: String, what: String },
}

/// The environment variable naming the addresses (of this host's interfaces) a Rust node's DDS
/// participant uses and announces, the loopback only if listed; unset, every interface. On a
/// host with a LAN interface beside the loopback, a participant otherwise also announces
/// 127.0.0.1, and a Fast DDS peer on another host sends to that address: to whichever
/// participant of its own host has the port.
pub const INTERFACES_VAR: &str = "AFFGRASP_DDS_INTERFACES";

/// The addresses of [`INTERFACES_VAR`] (None when it is unset or empty).
pub fn interfaces_from_env() -> Result<Option<Vec<IpAddr>>, StartError> {
    let Ok(value) = std::env::var(INTERFACES_VAR) else {
        return Ok(None);
    };
    parse_interfaces(&value)
}

fn parse_interfaces(value: &str) -> Result<Option<Vec<IpAddr>>, StartError> {
    if value.trim().is_empty() {
        return Ok(None);
    }
    value
        .split(',')
        .map(|a| {
            a.trim()
                .parse::<IpAddr>()
                .map_err(|_| StartError::Interfaces {
                    value: value.to_string(),
                    what: a.trim().to_string(),
                })
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// `ROS_DOMAIN_ID`, read here because ros2-client does not read it. Unset or empty means 0.
pub fn domain_id_from_env() -> Result<u16, StartError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(StartError::DomainId(s)),
        },
    }
}

/// Creates the DDS participant for this process on the configured domain.
pub fn new_context() -> Result<Context, StartError> {
    if std::env::var_os("ROS_DISTRO").is_none() {
        // ros2-client warns when it cannot tell the distro; the wheels are Kilted.
        std::env::set_var("ROS_DISTRO", "kilted");
    }
    let domain = domain_id_from_env()?;
    let mut participant = DomainParticipantBuilder::new(domain);
    if let Some(addrs) = interfaces_from_env()? {
        // RustDDS's same-host loopback would still announce 127.0.0.1 and send SPDP there
        let loopback = addrs.iter().any(IpAddr::is_loopback);
        participant = participant
            .with_only_networks(addrs)
            .same_host_loopback(loopback);
    }
    let participant = participant
        .build()
        .map_err(|e| StartError::Context(format!("{e:?}")))?;
    Context::from_domain_participant(participant).map_err(|e| StartError::Context(format!("{e:?}")))
}

/// A running node of the cell.
pub struct CellNode {
    pub node: Node,
    /// Kept alive for as long as the node: dropping it ends the participant.
    pub context: Context,
    name: String,
    namespace: String,
    remaps: Vec<(String, String)>,
    /// On sim time, the last `/clock` reading (f64 bits, s; 0 before the first).
    sim_clock: Option<Arc<AtomicU64>>,
}

impl CellNode {
    /// Starts the node named `default_name` (or as `-r __node:=` says) and spawns its spinner on
    /// the current tokio runtime.
    pub fn start(
        default_name: &str,
        args: &RosArgs,
        use_sim_time: bool,
    ) -> Result<Self, StartError> {
        let name = args
            .node_name
            .clone()
            .unwrap_or_else(|| default_name.to_string());
        let namespace = args.namespace.clone().unwrap_or_else(|| "/".to_string());
        let node_name =
            NodeName::new(&namespace, &name).map_err(|e| StartError::Name(format!("{e}")))?;
        let context = new_context()?;
        let options = NodeOptions::new()
            .enable_rosout(true)
            .declare_parameter("use_sim_time", ParameterValue::Boolean(use_sim_time));
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| StartError::Context(format!("{e:?}")))?;
        let spinner = node.spinner().map_err(|source| StartError::Dds {
            what: "the node spinner".into(),
            source,
        })?;
        tokio::spawn(spinner.spin());
        let remaps = args
            .remaps
            .iter()
            .map(|(from, to)| {
                (
                    qualify(from, &namespace, &name),
                    qualify(to, &namespace, &name),
                )
            })
            .collect();
        let mut cell = CellNode {
            node,
            context,
            name,
            namespace,
            remaps,
            sim_clock: None,
        };
        if use_sim_time {
            cell.follow_clock()?;
        }
        Ok(cell)
    }

    /// Reads `/clock` (rosgraph_msgs/Clock) into the node's clock. ros2-client's own sim time
    /// subscribes to `/clock` as builtin_interfaces/Time, which no ROS 2 simulator publishes, and
    /// stays at 0.
    fn follow_clock(&mut self) -> Result<(), StartError> {
        let sub = self.subscription::<Clock>("/clock", crate::qos::sensor_data())?;
        let reading = Arc::new(AtomicU64::new(0f64.to_bits()));
        self.sim_clock = Some(reading.clone());
        tokio::spawn(async move {
            let clocks = sub.async_stream();
            futures::pin_mut!(clocks);
            while let Some(c) = clocks.next().await {
                if let Ok((c, _)) = c {
                    reading.store(c.clock.as_secs_f64().to_bits(), Ordering::Relaxed);
                }
            }
        });
        Ok(())
    }

    /// The node's clock, s: on sim time the time of the last `/clock` message (0 before the
    /// first), else the system clock.
    pub fn clock_now(&self) -> f64 {
        match &self.sim_clock {
            Some(t) => f64::from_bits(t.load(Ordering::Relaxed)),
            None => self.node.time_now_not_simulated().to_nanos() as f64 * 1e-9,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// `/namespace/name`
    pub fn fully_qualified_name(&self) -> String {
        qualify(&self.name, &self.namespace, &self.name)
    }

    /// The fully qualified name a topic or service resolves to after remapping.
    pub fn resolve(&self, name: &str) -> String {
        let full = qualify(name, &self.namespace, &self.name);
        self.remaps
            .iter()
            .find(|(from, _)| *from == full)
            .map(|(_, to)| to.clone())
            .unwrap_or(full)
    }

    fn ros_name(&self, name: &str) -> Result<Name, StartError> {
        let full = self.resolve(name);
        Name::parse(&full).map_err(|e| StartError::Name(format!("{full}: {e}")))
    }

    /// The DDS topic for `name`, with the QoS of `qos` and resource limits that match its history.
    /// RustDDS keeps up to 64 samples per topic unless the topic's QoS limits it, whatever the
    /// history depth says: for 2 MB camera frames that was 250 MB per image topic. Endpoints are
    /// then created with no QoS of their own, so they take the topic's.
    fn topic(
        &self,
        name: &str,
        ty: MessageTypeName,
        qos: &QosProfile,
    ) -> Result<rustdds::Topic, StartError> {
        let n = self.ros_name(name)?;
        let node_name = NodeName::new(&self.namespace, &self.name)
            .map_err(|e| StartError::Name(format!("{e}")))?;
        let depth = match qos.history {
            ros2_client::qos::History::KeepLast { depth } => depth.max(1),
            ros2_client::qos::History::KeepAll => 64,
        };
        let limit = i32::try_from(depth * 2).unwrap_or(i32::MAX);
        let limits = rustdds::QosPolicyBuilder::new()
            .resource_limits(rustdds::policy::ResourceLimits {
                max_samples: limit,
                max_instances: 1,
                max_samples_per_instance: limit,
            })
            .build();
        let policies = rustdds::QosPolicies::from(qos).modify_by(&limits);
        self.context
            .domain_participant()
            .create_topic(
                n.to_dds_name("rt", &node_name, ""),
                ty.dds_msg_type(),
                &policies,
                rustdds::TopicKind::NoKey,
            )
            .map_err(|e| StartError::Context(format!("topic {n}: {e:?}")))
    }

    pub fn publisher<M: RosMessage + Serialize>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>, StartError> {
        let topic = self.topic(name, MessageTypeName::new(M::PACKAGE, M::NAME), &qos)?;
        self.node
            .create_publisher(&topic, None)
            .map_err(|source| StartError::Dds {
                what: format!("publisher on {}", self.resolve(name)),
                source,
            })
    }

    pub fn subscription<M: RosMessage + DeserializeOwned + 'static>(
        &mut self,
        name: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, StartError> {
        let topic = self.topic(name, MessageTypeName::new(M::PACKAGE, M::NAME), &qos)?;
        self.node
            .create_subscription(&topic, None)
            .map_err(|source| StartError::Dds {
                what: format!("subscription on {}", self.resolve(name)),
                source,
            })
    }

    /// A service server. The Enhanced mapping is the one that interoperates with rmw_fastrtps.
    pub fn server<S: RosService>(
        &mut self,
        name: &str,
    ) -> Result<Server<S::Request, S::Response>, StartError> {
        let n = self.ros_name(name)?;
        self.node
            .create_server::<S::Request, S::Response>(
                ServiceMapping::Enhanced,
                &n,
                &ServiceTypeName::new(S::PACKAGE, S::NAME),
                crate::qos::services(),
                crate::qos::services(),
            )
            .map_err(|source| StartError::Dds {
                what: format!("service server {n}"),
                source,
            })
    }

    pub fn client<S: RosService>(
        &mut self,
        name: &str,
    ) -> Result<Client<S::Request, S::Response>, StartError> {
        let n = self.ros_name(name)?;
        self.node
            .create_client::<S::Request, S::Response>(
                ServiceMapping::Enhanced,
                &n,
                &ServiceTypeName::new(S::PACKAGE, S::NAME),
                crate::qos::services(),
                crate::qos::services(),
            )
            .map_err(|source| StartError::Dds {
                what: format!("service client {n}"),
                source,
            })
    }
}

/// Resolves on Ctrl-C or SIGTERM, so that nodes leave the graph cleanly (RustDDS then tells its
/// peers it is gone instead of vanishing).
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = match signal(SignalKind::terminate()) {
            Ok(s) => s,
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
                return;
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {},
            _ = term.recv() => {},
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// The whole `main` of a node: logging, `--ros-args`, a tokio runtime, and one clear error line
/// (and exit code 1) when start-up or the node fails.
pub fn run_main<F, Fut>(node_name: &str, run: F) -> std::process::ExitCode
where
    F: FnOnce(RosArgs) -> Fut,
    Fut: std::future::Future<Output = anyhow::Result<()>>,
{
    affgrasp_core::logging::init(node_name);
    let args = match RosArgs::from_env() {
        Ok(a) => a,
        Err(e) => {
            tracing::error!("bad command line: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("cannot start the async runtime: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(args)) {
        Ok(()) => {
            tracing::info!("stopped");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            tracing::error!("{e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_id_comes_from_the_environment() {
        // One test touches the variable, so there is no race with other tests.
        std::env::set_var("ROS_DOMAIN_ID", "17");
        assert_eq!(domain_id_from_env().unwrap(), 17);
        std::env::set_var("ROS_DOMAIN_ID", "seventeen");
        assert!(matches!(domain_id_from_env(), Err(StartError::DomainId(_))));
        std::env::set_var("ROS_DOMAIN_ID", "400");
        assert!(domain_id_from_env().is_err());
        std::env::remove_var("ROS_DOMAIN_ID");
        assert_eq!(domain_id_from_env().unwrap(), 0);
    }

    #[test]
    fn interfaces_are_a_list_of_addresses_or_unset() {
        assert_eq!(parse_interfaces("").unwrap(), None);
        assert_eq!(parse_interfaces("  ").unwrap(), None);
        let a = parse_interfaces("10.77.0.2, 127.0.0.1").unwrap().unwrap();
        assert_eq!(
            a,
            vec![
                "10.77.0.2".parse::<IpAddr>().unwrap(),
                "127.0.0.1".parse().unwrap()
            ]
        );
        let e = parse_interfaces("10.77.0.2,eth0").unwrap_err().to_string();
        assert!(
            e.contains("AFFGRASP_DDS_INTERFACES=\"10.77.0.2,eth0\": \"eth0\" is not an IP address"),
            "{e}"
        );
    }
}

//! The one skeleton of the cell's camera-fed services (the detector, the segmenter, the grasp
//! proposer): it owns the camera subscriptions, one [`FrameStore`], the first-frame gate, timing,
//! the published answer and the reply. A node implements [`CameraHandler`]: one request answered
//! from one frame, with its own typed error, in plain code with no DDS.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/color/image_raw` (colour nodes) | sensor_msgs/Image | sensor data |
//! | in | `/camera/depth/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/color/camera_info` (colour nodes), `/camera/depth/camera_info` (depth only) | sensor_msgs/CameraInfo | sensor data |
//! | in (with `camera.pose: calibrated`) | `/camera_calibrator/camera_pose` | geometry_msgs/TransformStamped | reliable, transient local, depth 1 |
//! | out | the node's answer topic | the handler's `Published` | reliable, transient local, depth 1 (a late reader gets the last) |
//! | service | the node's service | the handler's `Service` | services |
//!
//! Every name is a ROS name, remappable with `--ros-args -r` or a launch file's `remappings`.

use std::time::{Duration, Instant};

use futures::StreamExt;
use nalgebra::Isometry3;
use serde::Serialize;

use crate::camera_frames::{Frame, FrameError, FramePolicy, FrameStore, Streams};
use crate::camera_pose::{CameraPoseError, CameraPoseSource, CameraPoses};
use crate::cell_node::{shutdown_signal, CellNode};
use crate::qos;
use crate::startup::FirstFrameGate;
use affgrasp_core::robot::RobotModel;
use affgrasp_wire::affgrasp::Outcome;
use affgrasp_wire::standard::{CameraInfo, Image, Time};
use affgrasp_wire::{RosMessage, RosService};

pub const COLOR_TOPIC: &str = "/camera/color/image_raw";
pub const DEPTH_TOPIC: &str = "/camera/depth/image_raw";
pub const COLOR_INFO_TOPIC: &str = "/camera/color/camera_info";
pub const DEPTH_INFO_TOPIC: &str = "/camera/depth/camera_info";

/// The request and response of a handler's service.
pub type Request<H> = <<H as CameraHandler>::Service as RosService>::Request;
pub type Response<H> = <<H as CameraHandler>::Service as RosService>::Response;

/// One frame to answer from, with the camera's pose in the base frame (the URDF's or the
/// calibrated one, by `camera.pose`).
pub struct CameraFrame<'a> {
    pub frame: Frame<'a>,
    pub camera_in_base: Isometry3<f64>,
}

/// Why a camera service has no answer to a request: no frame fits it, the frame's camera is not
/// in the URDF or not yet calibrated, or the handler failed. Its text goes into the reply's `message` unchanged, and
/// from there onto `/affgrasp/status`.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError<E: std::fmt::Display> {
    #[error(transparent)]
    Frame(#[from] FrameError),
    #[error(transparent)]
    CameraPose(#[from] CameraPoseError),
    #[error("{0}")]
    Handler(E),
}

/// A node's answer to one request from one frame.
pub trait CameraHandler {
    type Service: RosService<Response: Outcome>;
    /// What each answer publishes on the node's answer topic.
    type Published: RosMessage + Serialize + std::fmt::Debug + 'static;
    type Answer;
    /// Why the handler has no answer to a request.
    type Error: std::fmt::Display;

    /// Runs once after the camera is subscribed (the first frames come meanwhile): model warm-up.
    fn warm_up(&mut self) -> anyhow::Result<()>;
    /// What the node serves with, for its "ready" log line.
    fn describe(&self) -> String;
    /// The stamp of the frame a request is about (the frame its detections or masks came
    /// from); `None`: the newest frame.
    fn frame_stamp(&self, req: &Request<Self>) -> Option<Time>;
    fn handle(
        &mut self,
        req: &Request<Self>,
        frame: &CameraFrame<'_>,
    ) -> Result<Self::Answer, Self::Error>;
    fn published(answer: &Self::Answer) -> Self::Published;
    /// The reply to an answered request (a failed one gets [`Outcome::failed`] with the error's
    /// text).
    fn answered(answer: Self::Answer) -> Response<Self>;
    /// Logs an answer that took `ms` milliseconds.
    fn log_answer(req: &Request<Self>, answer: &Self::Answer, ms: f64);
    /// Words for a failed request's error line, e.g. "detection for `cake` failed".
    fn failure(req: &Request<Self>) -> String;
}

fn d_base_frame() -> String {
    "base_link".into()
}
fn d_max_frame_age() -> f64 {
    1.0
}
fn d_first_frame_wait() -> f64 {
    10.0
}

/// The settings every camera service shares: the `camera` section of its parameters, nested
/// (`camera: {max_frame_age_s: 2.0}` in a parameter file, `-p camera.max_frame_age_s:=2.0`), so
/// that a misspelt key fails start-up naming it.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraServiceConfig {
    /// The frame the camera's pose is looked up in (the URDF's), and answers are given in.
    #[serde(default = "d_base_frame")]
    pub base_frame: String,
    /// A newest depth image older than this (node clock) means a silent camera, s.
    #[serde(default = "d_max_frame_age")]
    pub max_frame_age_s: f64,
    /// A request before the camera's first frames waits this long after start-up for them, s
    /// (wall).
    #[serde(default = "d_first_frame_wait")]
    pub first_frame_wait_s: f64,
    /// Whose camera pose: `urdf` (the URDF's mount), or `calibrated` (camera_calibrator's, on
    /// `/camera_calibrator/camera_pose`; requests wait for it as for the first frames).
    #[serde(default)]
    pub pose: CameraPoseSource,
}

impl Default for CameraServiceConfig {
    fn default() -> Self {
        CameraServiceConfig {
            base_frame: d_base_frame(),
            max_frame_age_s: d_max_frame_age(),
            first_frame_wait_s: d_first_frame_wait(),
            pose: CameraPoseSource::Urdf,
        }
    }
}

impl CameraServiceConfig {
    /// Why the settings cannot be used, naming the parameter.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.max_frame_age_s > 0.0 && self.max_frame_age_s.is_finite()) {
            return Err("`camera.max_frame_age_s` must be a positive number of seconds".into());
        }
        if !(self.first_frame_wait_s >= 0.0 && self.first_frame_wait_s.is_finite()) {
            return Err("`camera.first_frame_wait_s` must be zero or positive".into());
        }
        if self.base_frame.is_empty() {
            return Err("`camera.base_frame` must name a link of the URDF".into());
        }
        Ok(())
    }

    /// The service `service` publishing its answers on `answers`, reading `streams`, with no
    /// frame further than `stamp_tolerance_s` from the one a request asks for.
    pub fn spec(
        &self,
        service: &str,
        answers: &str,
        streams: Streams,
        stamp_tolerance_s: f64,
    ) -> CameraServiceSpec {
        CameraServiceSpec {
            service: service.to_string(),
            answers: answers.to_string(),
            streams,
            policy: FramePolicy {
                max_age_s: self.max_frame_age_s,
                stamp_tolerance_s,
            },
            first_frame_wait: Duration::from_secs_f64(self.first_frame_wait_s),
            base_frame: self.base_frame.clone(),
            pose: self.pose,
        }
    }
}

/// Where a camera service listens and how it picks frames.
#[derive(Debug, Clone)]
pub struct CameraServiceSpec {
    /// The service name, e.g. `~/detect_objects`.
    pub service: String,
    /// The topic every answer is published on, e.g. `~/detections`.
    pub answers: String,
    pub streams: Streams,
    pub policy: FramePolicy,
    /// A request before the camera's first frames waits this long after start-up for them.
    pub first_frame_wait: Duration,
    /// The frame the camera's pose is looked up in.
    pub base_frame: String,
    pub pose: CameraPoseSource,
}

/// Answers one request from the store: the frame by the policy, the camera's pose, the handler.
fn answer<H: CameraHandler>(
    handler: &mut H,
    req: &Request<H>,
    frames: &FrameStore,
    now: f64,
    poses: &CameraPoses,
    spec: &CameraServiceSpec,
) -> Result<H::Answer, ServiceError<H::Error>> {
    let stamp = handler.frame_stamp(req);
    let frame = frames.frame(stamp.as_ref(), now, &spec.policy)?;
    if frame.offset_s > 0.0 {
        let s = stamp.unwrap_or_default();
        tracing::warn!(
            "no complete frame at the request's stamp {}.{:09}; using the one {:.3} s away",
            s.sec,
            s.nanosec,
            frame.offset_s
        );
    }
    let camera_in_base = poses.camera_in_base(&frame.depth.header.frame_id)?;
    let frame = CameraFrame {
        frame,
        camera_in_base,
    };
    handler.handle(req, &frame).map_err(ServiceError::Handler)
}

/// Next item of an optional stream; never, without one.
pub async fn next_of<S: futures::Stream + Unpin>(s: &mut Option<S>) -> Option<S::Item> {
    match s {
        Some(s) => s.next().await,
        None => std::future::pending().await,
    }
}

/// Serves `handler` on `node` until Ctrl-C or SIGTERM.
pub async fn serve<H: CameraHandler>(
    mut node: CellNode,
    robot: &RobotModel,
    spec: CameraServiceSpec,
    mut handler: H,
) -> anyhow::Result<()> {
    let color_sub = match spec.streams {
        Streams::ColorAndDepth => {
            Some(node.subscription::<Image>(COLOR_TOPIC, qos::sensor_data())?)
        }
        Streams::DepthOnly => None,
    };
    let depth_sub = node.subscription::<Image>(DEPTH_TOPIC, qos::sensor_data())?;
    let info_topic = match spec.streams {
        Streams::ColorAndDepth => COLOR_INFO_TOPIC,
        Streams::DepthOnly => DEPTH_INFO_TOPIC,
    };
    let info_sub = node.subscription::<CameraInfo>(info_topic, qos::sensor_data())?;
    let mut poses = CameraPoses::new(robot.clone(), &spec.base_frame, spec.pose);
    let calibration_sub = CameraPoses::subscribe(&mut node, spec.pose)?;
    let answers = node.publisher::<H::Published>(&spec.answers, qos::latched())?;
    let server = node.server::<H::Service>(&spec.service)?;
    // after subscribing: the camera's first frames arrive while the model warms up
    handler.warm_up()?;
    tracing::info!(
        "ready: {} on {} with {}",
        node.resolve(&spec.service),
        node.resolve(DEPTH_TOPIC),
        handler.describe()
    );

    let mut frames = FrameStore::new(spec.streams);
    let mut colors = color_sub.as_ref().map(|s| Box::pin(s.async_stream()));
    let mut calibrations = calibration_sub.as_ref().map(|s| Box::pin(s.async_stream()));
    let depths = depth_sub.async_stream();
    let infos = info_sub.async_stream();
    let requests = server.receive_request_stream();
    tokio::pin!(depths, infos, requests);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    // Requests that came before the camera's first frames, answered when they are there (or when
    // the first-frame wait after start-up is over: then with the store's own reason).
    let mut gate = FirstFrameGate::new(spec.first_frame_wait);
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    loop {
        let request = tokio::select! {
            _ = &mut stop => return Ok(()),
            c = next_of(&mut colors) => match c {
                Some(Ok((img, _))) => { frames.push_color(img); None }
                Some(Err(e)) => { tracing::warn!("colour frame dropped: {e:?}"); None }
                None => return Ok(()),
            },
            d = depths.next() => match d {
                Some(Ok((img, _))) => { frames.push_depth(img, node.clock_now()); None }
                Some(Err(e)) => { tracing::warn!("depth frame dropped: {e:?}"); None }
                None => return Ok(()),
            },
            i = infos.next() => match i {
                Some(Ok((info, _))) => { frames.push_info(info); None }
                Some(Err(e)) => { tracing::warn!("camera info dropped: {e:?}"); None }
                None => return Ok(()),
            },
            c = next_of(&mut calibrations) => match c {
                Some(Ok((msg, _))) => { poses.apply_logged(&msg); None }
                Some(Err(e)) => { tracing::warn!("calibration dropped: {e:?}"); None }
                None => return Ok(()),
            },
            _ = tick.tick() => None,
            r = requests.next() => match r {
                Some(Ok(request)) => Some(request),
                Some(Err(e)) => { tracing::warn!("request dropped: {e:?}"); None }
                None => return Ok(()),
            },
        };
        for (id, req) in gate.admit(request, frames.ready() && poses.ready()) {
            let started = Instant::now();
            let result = answer(&mut handler, &req, &frames, node.clock_now(), &poses, &spec);
            match &result {
                Ok(a) => {
                    H::log_answer(&req, a, started.elapsed().as_secs_f64() * 1e3);
                    if let Err(e) = answers.publish(H::published(a)) {
                        tracing::warn!("answer not published: {e:?}");
                    }
                }
                Err(e) => tracing::error!("{}: {e}", H::failure(&req)),
            }
            let reply = match result {
                Ok(a) => H::answered(a),
                Err(e) => Response::<H>::failed(e.to_string()),
            };
            if let Err(e) = server.async_send_response(id, reply).await {
                tracing::warn!("response not sent: {e:?}");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_camera_section_is_nested_with_defaults_and_refuses_unknown_or_bad_keys() {
        let c: CameraServiceConfig = serde_yaml::from_str("max_frame_age_s: 2.5").unwrap();
        assert_eq!(c.max_frame_age_s, 2.5);
        assert_eq!(c.base_frame, "base_link");
        assert_eq!(c.first_frame_wait_s, 10.0);
        assert_eq!(
            serde_yaml::from_str::<CameraServiceConfig>("{}").unwrap(),
            c.clone().with_age(1.0)
        );
        let e = serde_yaml::from_str::<CameraServiceConfig>("max_frame_age: 2").unwrap_err();
        assert!(
            e.to_string().contains("unknown field `max_frame_age`"),
            "{e}"
        );
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = c.clone().with_age(bad).validate().unwrap_err();
            assert!(e.contains("camera.max_frame_age_s"), "{bad}: {e}");
        }
        let spec = c.spec("~/s", "~/a", Streams::DepthOnly, 0.05);
        assert_eq!(spec.policy.max_age_s, 2.5);
        assert_eq!(spec.first_frame_wait, Duration::from_secs(10));
    }

    impl CameraServiceConfig {
        fn with_age(self, max_frame_age_s: f64) -> Self {
            CameraServiceConfig {
                max_frame_age_s,
                ..self
            }
        }
    }
}

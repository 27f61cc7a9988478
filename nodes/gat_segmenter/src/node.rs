//! The segmenter's ROS wiring.
//!
//! | direction | name | type | QoS |
//! |---|---|---|---|
//! | in | `/camera/color/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/depth/image_raw` | sensor_msgs/Image | sensor data |
//! | in | `/camera/color/camera_info` | sensor_msgs/CameraInfo | sensor data |
//! | out | `~/affordance_masks` | affgrasp_msgs/AffordanceSegmentation | reliable, depth 5 |
//! | service | `~/segment_affordances` | affgrasp_msgs/SegmentAffordances | services |

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use affgrasp_cell::cell_node::{shutdown_signal, CellNode};
use affgrasp_cell::msgs::affgrasp::{
    AffordanceSegmentation, SegmentAffordances, SegmentAffordancesRequest,
    SegmentAffordancesResponse,
};
use affgrasp_cell::msgs::standard::{CameraInfo, Image};
use affgrasp_cell::params::load_config;
use affgrasp_cell::qos;
use affgrasp_cell::robot::RobotModel;
use affgrasp_cell::ros_args::RosArgs;
use affgrasp_cell::startup::{self, FirstFrameGate};
use anyhow::Context as _;
use futures::StreamExt;

use crate::config::Config;
use crate::model::{DepthMode, GatModel, GatOptions};
use crate::segment::segment;

pub const NODE_NAME: &str = "gat_segmenter";

/// The last few RGB-D frames, to answer a request from the frame its detections came from.
#[derive(Default)]
struct Frames {
    color: VecDeque<Image>,
    /// each with the node's clock when it came (sim time on sim time: a simulator that stalls
    /// stops its clock too, and its frames do not age meanwhile)
    depth: VecDeque<(Image, f64)>,
    info: Option<CameraInfo>,
}

impl Frames {
    /// A colour and depth image of the same stamp and the camera info have arrived.
    fn ready(&self) -> bool {
        self.info.is_some()
            && (self.depth.iter()).any(|(d, _)| complete_pair(&self.color, d).is_some())
    }

    fn for_request(
        &self,
        req: &SegmentAffordancesRequest,
        now: f64,
        max_age: f64,
    ) -> Result<(&Image, &Image, &CameraInfo), String> {
        let (_, at) = self.depth.back().ok_or("no depth image received yet")?;
        let age = now - at;
        if age > max_age {
            return Err(format!("the camera has been silent for {age:.1} s"));
        }
        // the frame the detections came from; else (its depth or colour image was lost: they are
        // best-effort samples) the newest frame whose depth and colour images both arrived
        let stamp = req.detections.header.stamp;
        let (color, depth) = self
            .depth
            .iter()
            .rev()
            .find(|(d, _)| d.header.stamp == stamp)
            .and_then(|(d, _)| complete_pair(&self.color, d))
            .or_else(|| {
                let newest = (self.depth.iter().rev())
                    .find_map(|(d, _)| complete_pair(&self.color, d));
                if let Some((_, d)) = newest {
                    tracing::warn!(
                        "no complete frame at the detections' stamp {}.{:09}; using the one at {}.{:09}",
                        stamp.sec,
                        stamp.nanosec,
                        d.header.stamp.sec,
                        d.header.stamp.nanosec
                    );
                }
                newest
            })
            .ok_or("no colour and depth images with the same stamp")?;
        Ok((
            color,
            depth,
            self.info.as_ref().ok_or("no camera info received yet")?,
        ))
    }
}

/// `depth` with the colour image of the same stamp, if it arrived.
fn complete_pair<'a>(
    color: &'a VecDeque<Image>,
    depth: &'a Image,
) -> Option<(&'a Image, &'a Image)> {
    color
        .iter()
        .rev()
        .find(|c| c.header.stamp == depth.header.stamp)
        .map(|c| (c, depth))
}

fn keep<T>(q: &mut VecDeque<T>, item: T) {
    q.push_back(item);
    if q.len() > 8 {
        q.pop_front();
    }
}

pub async fn run(args: RosArgs) -> anyhow::Result<()> {
    let (cfg, sim_time) = load_config::<Config>(&args, &args.node_fqn(NODE_NAME))?;
    let robot = RobotModel::from_file(&cfg.urdf_path).context("loading the robot description")?;
    let opts = GatOptions {
        threads: cfg.threads,
        spinning: cfg.spin_wait,
        depth: if cfg.use_depth {
            DepthMode::WithDepth
        } else {
            DepthMode::NoDepth
        },
        runtime_library: None,
    };
    let mut model = GatModel::load(&cfg.model_dir, &opts)
        .with_context(|| format!("loading the GAT model from {}", cfg.model_dir.display()))?;
    let mut node = CellNode::start(NODE_NAME, &args, sim_time)?;
    let color_sub = node.subscription::<Image>("/camera/color/image_raw", qos::sensor_data())?;
    let depth_sub = node.subscription::<Image>("/camera/depth/image_raw", qos::sensor_data())?;
    let info_sub =
        node.subscription::<CameraInfo>("/camera/color/camera_info", qos::sensor_data())?;
    let masks_pub =
        node.publisher::<AffordanceSegmentation>("~/affordance_masks", qos::reliable(5))?;
    let server = node.server::<SegmentAffordances>("~/segment_affordances")?;
    // after subscribing: the camera's first frames arrive while the model warms up
    startup::warm_up(cfg.warmup_crops, |n| model.warm_up(n)).context("warming the GAT model up")?;
    tracing::info!(
        "ready: {} with {} ({}, classes {})",
        node.resolve("~/segment_affordances"),
        model.metadata().name,
        if cfg.use_depth {
            "depth injector on"
        } else {
            "RGB only"
        },
        model.metadata().classes.join(", ")
    );

    let mut frames = Frames::default();
    let colors = color_sub.async_stream();
    let depths = depth_sub.async_stream();
    let infos = info_sub.async_stream();
    let requests = server.receive_request_stream();
    tokio::pin!(colors, depths, infos, requests);
    let stop = shutdown_signal();
    tokio::pin!(stop);
    // requests that come before the camera's first frames wait for them (`first_frame_wait_s`)
    let mut gate = FirstFrameGate::new(Duration::from_secs_f64(cfg.first_frame_wait_s));
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    loop {
        let request = tokio::select! {
            _ = &mut stop => return Ok(()),
            c = colors.next() => { if let Some(Ok((img, _))) = c { keep(&mut frames.color, img) } None },
            d = depths.next() => { if let Some(Ok((img, _))) = d { keep(&mut frames.depth, (img, node.clock_now())) } None },
            i = infos.next() => { if let Some(Ok((info, _))) = i { frames.info = Some(info) } None },
            _ = tick.tick() => None,
            r = requests.next() => match r {
                Some(Ok(request)) => Some(request),
                Some(Err(e)) => {
                    tracing::warn!("request dropped: {e:?}");
                    None
                }
                None => return Ok(()),
            },
        };
        for (id, req) in gate.admit(request, frames.ready()) {
            let started = Instant::now();
            let result = frames
                .for_request(&req, node.clock_now(), cfg.max_frame_age_s)
                .and_then(|(color, depth, info)| {
                    let camera_in_base = robot
                        .fixed_transform(&cfg.base_frame, &depth.header.frame_id)
                        .map_err(|e| format!("camera frame `{}`: {e}", depth.header.frame_id))?;
                    segment(
                        &req,
                        color,
                        depth,
                        info,
                        &camera_in_base,
                        &mut model,
                        cfg.crop_margin,
                        cfg.min_area_px,
                        cfg.min_score,
                    )
                });
            let resp = match result {
                Ok(s) => {
                    tracing::info!(
                        affordance = %req.affordance,
                        chosen = %s.chosen.object_id,
                        score = s.chosen.score,
                        scores = ?s.scores,
                        ms = started.elapsed().as_secs_f64() * 1e3,
                        "segmented"
                    );
                    if let Err(e) = masks_pub.publish(s.chosen.clone()) {
                        tracing::warn!("masks not published: {e:?}");
                    }
                    SegmentAffordancesResponse {
                        chosen: s.chosen,
                        scores: s.scores,
                        success: true,
                        message: String::new(),
                    }
                }
                Err(message) => {
                    tracing::error!("segmentation for `{}` failed: {message}", req.affordance);
                    SegmentAffordancesResponse {
                        success: false,
                        message,
                        ..Default::default()
                    }
                }
            };
            if let Err(e) = server.async_send_response(id, resp).await {
                tracing::warn!("response not sent: {e:?}");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use affgrasp_cell::msgs::standard::Time;

    fn image(sec: i32) -> Image {
        let mut im = Image::default();
        im.header.stamp = Time { sec, nanosec: 0 };
        im
    }

    fn frames(depth: &[i32], color: &[i32]) -> Frames {
        Frames {
            color: color.iter().map(|s| image(*s)).collect(),
            depth: depth.iter().map(|s| (image(*s), f64::from(*s))).collect(),
            info: Some(CameraInfo::default()),
        }
    }

    fn request(sec: i32) -> SegmentAffordancesRequest {
        let mut r = SegmentAffordancesRequest::default();
        r.detections.header.stamp = Time { sec, nanosec: 0 };
        r
    }

    #[test]
    fn the_detections_frame_else_the_newest_complete_pair() {
        // the newest depth image (3) has no colour image yet, and frame 4 lost its depth image
        let f = frames(&[1, 2, 3], &[1, 2, 4]);
        let stamp = |r: &SegmentAffordancesRequest| {
            let (c, d, _) = f.for_request(r, 3.0, 10.0).unwrap();
            assert_eq!(c.header.stamp, d.header.stamp);
            d.header.stamp.sec
        };
        assert_eq!(stamp(&request(1)), 1);
        assert_eq!(stamp(&request(3)), 2);
        assert_eq!(stamp(&request(4)), 2);
        assert_eq!(stamp(&request(9)), 2);
        let e = frames(&[3], &[4])
            .for_request(&request(3), 3.0, 10.0)
            .unwrap_err();
        assert!(e.contains("same stamp"), "{e}");
        let e = (frames(&[], &[]).for_request(&request(3), 3.0, 10.0)).unwrap_err();
        assert!(e.contains("no depth image received"), "{e}");
    }

    #[test]
    fn frames_age_on_the_nodes_clock() {
        // received at clock times 1 to 3; on sim time the clock stands still while the sim stalls
        let f = frames(&[1, 2, 3], &[1, 2, 3]);
        assert!(f.for_request(&request(3), 3.9, 1.0).is_ok());
        let e = f.for_request(&request(3), 4.5, 1.0).unwrap_err();
        assert!(e.contains("silent for 1.5 s"), "{e}");
    }
}

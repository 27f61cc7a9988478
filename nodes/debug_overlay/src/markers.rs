//! What perception found as RViz / Foxglove markers in the base frame, with no DDS: the detections
//! (boxes with their labels; the task's target green, the chosen object orange), the chosen
//! object's graspable (blue) and functional (red) parts as point lists from the depth image, the
//! best grasps as gripper sketches, the grasp the executor chose (yellow) and the task's words
//! above its target.

use std::collections::HashMap;

use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::image::{depth_metres, mask_in_image, ImageError};
use affgrasp_core::robot::{RobotError, RobotModel};
use affgrasp_wire::affgrasp::{
    AffordanceSegmentation, GraspCandidateArray, ObjectDetection, ObjectDetectionArray,
};
use affgrasp_wire::standard::{
    ColorRGBA, Header, Image, Marker, MarkerArray, Point, Pose, PoseStamped, Quaternion, Time,
    Vector3,
};
use nalgebra::{Isometry3, Point3};

const TARGET: ColorRGBA = ColorRGBA::rgba(0.1, 0.8, 0.2, 0.35);
const CHOSEN: ColorRGBA = ColorRGBA::rgba(1.0, 0.55, 0.0, 0.35);
const OTHER: ColorRGBA = ColorRGBA::rgba(0.7, 0.7, 0.7, 0.25);
const TEXT: ColorRGBA = ColorRGBA::rgba(1.0, 1.0, 1.0, 1.0);
const GRASPABLE: ColorRGBA = ColorRGBA::rgba(0.0, 0.3, 1.0, 1.0);
const FUNCTIONAL: ColorRGBA = ColorRGBA::rgba(1.0, 0.0, 0.0, 1.0);
const CHOSEN_GRASP: ColorRGBA = ColorRGBA::rgba(1.0, 0.9, 0.0, 1.0);
/// The opening drawn for a chosen grasp that is none of the candidates shown, m.
const OPEN_WIDTH: f64 = 0.05;

/// The gripper as lines in the tcp frame (z = approach, y = closing axis), from the URDF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperSketch {
    /// z of the fingers' top (towards the palm) and of their tips, in the tcp frame
    pub finger_z: (f64, f64),
}

impl GripperSketch {
    /// The finger's collision shape placed in the tcp frame at joint value 0.
    pub fn from_robot(robot: &RobotModel, tcp: &str, finger: &str) -> Result<Self, RobotError> {
        let poses = robot.link_poses(&HashMap::new());
        let frame = |l: &str| {
            poses
                .get(l)
                .ok_or_else(|| RobotError::UnknownLink(l.into()))
        };
        let in_tcp = frame(tcp)?.inverse() * frame(finger)?;
        let shape = robot
            .collision_shapes
            .iter()
            .find(|s| s.link == finger)
            .ok_or_else(|| RobotError::Invalid {
                path: robot.name.clone(),
                what: format!("`{finger}` has no box, cylinder or sphere collision shape"),
            })?;
        let (lo, hi) = shape.shape.bounds(&(in_tcp * shape.origin));
        Ok(GripperSketch {
            finger_z: (lo.z, hi.z),
        })
    }

    /// Line-list points: both fingers at `width` apart, the palm between their tops, and the
    /// approach back from the palm.
    fn lines(&self, width: f64) -> Vec<Point> {
        let (top, tip) = self.finger_z;
        let y = width / 2.0;
        let p = |y: f64, z: f64| Point { x: 0.0, y, z };
        vec![
            p(y, top),
            p(y, tip),
            p(-y, top),
            p(-y, tip),
            p(-y, top),
            p(y, top),
            p(0.0, top),
            p(0.0, top - 0.06),
        ]
    }
}

/// The chosen object's parts in the base frame, from one depth frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PartPoints {
    pub graspable: Vec<Point3<f64>>,
    pub functional: Vec<Point3<f64>>,
}

/// Every `stride`-th pixel of each part mask with a depth reading, placed in the base frame.
pub fn part_points(
    seg: &AffordanceSegmentation,
    depth: &Image,
    camera: &PinholeCamera,
    camera_in_base: &Isometry3<f64>,
    stride: u32,
) -> Result<PartPoints, ImageError> {
    let z = depth_metres(depth)?;
    let (w, h) = (depth.width, depth.height);
    let b = &seg.r#box;
    let bbox = (b.x_offset, b.y_offset, b.width, b.height);
    let stride = stride.max(1);
    let points = |mask: &Image| -> Result<Vec<Point3<f64>>, ImageError> {
        let m = mask_in_image(mask, bbox, w, h)?;
        let mut out = vec![];
        for v in (b.y_offset..(b.y_offset + b.height).min(h)).step_by(stride as usize) {
            for u in (b.x_offset..(b.x_offset + b.width).min(w)).step_by(stride as usize) {
                let i = (v * w + u) as usize;
                if m[i] && z[i] > 0.0 {
                    out.push(camera_in_base * camera.deproject(u as f64, v as f64, z[i] as f64));
                }
            }
        }
        Ok(out)
    };
    Ok(PartPoints {
        graspable: points(&seg.graspable_mask)?,
        functional: points(&seg.functional_mask)?,
    })
}

/// What there is to show; anything missing is left out.
#[derive(Default)]
pub struct Scene<'a> {
    pub detections: Option<&'a ObjectDetectionArray>,
    pub segmentation: Option<&'a AffordanceSegmentation>,
    pub parts: Option<&'a PartPoints>,
    pub grasps: Option<&'a GraspCandidateArray>,
    /// How many of the best grasps to show.
    pub max_grasps: usize,
    /// The grasp the executor chose (`/primitive_executor/chosen_grasp`).
    pub chosen_grasp: Option<&'a PoseStamped>,
    pub task: Option<&'a str>,
}

fn marker(frame: &str, stamp: Time, ns: &str, id: i32, kind: i32) -> Marker {
    Marker {
        header: Header {
            stamp,
            frame_id: frame.to_string(),
        },
        ns: ns.into(),
        id,
        kind,
        action: Marker::ADD,
        pose: Pose::default(),
        scale: Vector3 {
            x: 1.0,
            y: 1.0,
            z: 1.0,
        },
        ..Default::default()
    }
}

fn at(p: &Point3<f64>) -> Point {
    Point {
        x: p.x,
        y: p.y,
        z: p.z,
    }
}

fn box_top(d: &ObjectDetection, above: f64) -> Pose {
    Pose {
        position: Point {
            z: d.base_centroid.z + d.base_size.z / 2.0 + above,
            ..d.base_centroid
        },
        orientation: Quaternion::default(),
    }
}

/// The whole picture as one array in `base_frame`, stamped `stamp`. It starts with a DELETEALL,
/// so each array replaces the last in a viewer.
pub fn markers(
    scene: &Scene<'_>,
    gripper: &GripperSketch,
    base_frame: &str,
    stamp: Time,
) -> MarkerArray {
    let mut out = vec![Marker {
        action: Marker::DELETEALL,
        ..marker(base_frame, stamp, "", 0, 0)
    }];
    let chosen = scene.segmentation.map(|s| s.object_id.as_str());
    let mut target = None;
    if let Some(dets) = scene.detections {
        for (i, d) in dets.detections.iter().enumerate() {
            let is_target = !dets.target_id.is_empty() && d.id == dets.target_id;
            if is_target {
                target = Some(d);
            }
            let color = if is_target {
                TARGET
            } else if chosen == Some(d.id.as_str()) {
                CHOSEN
            } else {
                OTHER
            };
            let sz = d.base_size;
            out.push(Marker {
                pose: Pose {
                    position: d.base_centroid,
                    orientation: Quaternion::default(),
                },
                scale: Vector3 {
                    x: sz.x.max(0.005),
                    y: sz.y.max(0.005),
                    z: sz.z.max(0.005),
                },
                color,
                ..marker(base_frame, stamp, "detections", i as i32, Marker::CUBE)
            });
            let role = if is_target {
                " (target)"
            } else if chosen == Some(d.id.as_str()) {
                " (chosen)"
            } else {
                ""
            };
            out.push(Marker {
                pose: box_top(d, 0.03),
                scale: Vector3 {
                    x: 0.0,
                    y: 0.0,
                    z: 0.025,
                },
                color: TEXT,
                text: format!("{} {}{role} {:.2}", d.id, d.label, d.score),
                ..marker(
                    base_frame,
                    stamp,
                    "labels",
                    i as i32,
                    Marker::TEXT_VIEW_FACING,
                )
            });
        }
    }
    if let Some(parts) = scene.parts {
        for (id, (points, color)) in [
            (&parts.graspable, GRASPABLE),
            (&parts.functional, FUNCTIONAL),
        ]
        .into_iter()
        .enumerate()
        {
            if points.is_empty() {
                continue;
            }
            out.push(Marker {
                scale: Vector3 {
                    x: 0.004,
                    y: 0.004,
                    z: 0.0,
                },
                color,
                points: points.iter().map(at).collect(),
                ..marker(base_frame, stamp, "parts", id as i32, Marker::POINTS)
            });
        }
    }
    if let Some(grasps) = scene.grasps {
        let mut ranked: Vec<_> = grasps.grasps.iter().collect();
        ranked.sort_by(|a, b| b.score.total_cmp(&a.score));
        for (k, g) in ranked.into_iter().take(scene.max_grasps.max(1)).enumerate() {
            let fade = 1.0 - 0.6 * k as f32 / scene.max_grasps.max(1) as f32;
            out.push(Marker {
                header: Header {
                    stamp,
                    frame_id: if grasps.header.frame_id.is_empty() {
                        base_frame.to_string()
                    } else {
                        grasps.header.frame_id.clone()
                    },
                },
                pose: g.pose,
                scale: Vector3 {
                    x: if k == 0 { 0.004 } else { 0.002 },
                    y: 0.0,
                    z: 0.0,
                },
                color: ColorRGBA::rgba(0.0, fade, 0.9 * fade, 1.0),
                points: gripper.lines(g.width),
                text: format!("{} {} {:.2}", g.object_id, g.part, g.score),
                ..marker(base_frame, stamp, "grasps", k as i32, Marker::LINE_LIST)
            });
        }
    }
    if let Some(chosen) = scene.chosen_grasp {
        let width = scene
            .grasps
            .and_then(|gs| gs.grasps.iter().find(|g| g.pose == chosen.pose))
            .map_or(OPEN_WIDTH, |g| g.width);
        out.push(Marker {
            header: Header {
                stamp,
                frame_id: chosen.header.frame_id.clone(),
            },
            pose: chosen.pose,
            scale: Vector3 {
                x: 0.006,
                y: 0.0,
                z: 0.0,
            },
            color: CHOSEN_GRASP,
            points: gripper.lines(width),
            text: "chosen".into(),
            ..marker(base_frame, stamp, "chosen_grasp", 0, Marker::LINE_LIST)
        });
    }
    if let Some(task) = scene.task {
        let pose = match target {
            Some(d) => box_top(d, 0.08),
            None => Pose::default(),
        };
        out.push(Marker {
            pose,
            scale: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.04,
            },
            color: TARGET,
            text: task.to_string(),
            ..marker(base_frame, stamp, "task", 0, Marker::TEXT_VIEW_FACING)
        });
    }
    MarkerArray { markers: out }
}

#[cfg(test)]
mod tests {
    use super::*;
    use affgrasp_core::image::mask_image;
    use affgrasp_wire::affgrasp::GraspCandidate;
    use affgrasp_wire::standard::{CameraInfo, RegionOfInterest};

    const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");

    fn detection(id: &str, label: &str, x: f64) -> ObjectDetection {
        ObjectDetection {
            id: id.into(),
            label: label.into(),
            score: 0.9,
            base_centroid: Point { x, y: 0.1, z: 0.03 },
            base_size: Vector3 {
                x: 0.1,
                y: 0.05,
                z: 0.06,
            },
            ..Default::default()
        }
    }

    #[test]
    fn the_gripper_sketch_has_the_urdf_fingers() {
        let robot = RobotModel::from_file(URDF).unwrap();
        let g = GripperSketch::from_robot(&robot, "tcp", "left_finger_link").unwrap();
        // affgrasp_arm.urdf: finger joint 40 mm below the palm, fingers 55 mm long, tcp 80 mm
        // below the palm: the fingers span -40 mm .. +15 mm along the approach
        assert!((g.finger_z.0 + 0.040).abs() < 1e-9, "{:?}", g.finger_z);
        assert!((g.finger_z.1 - 0.015).abs() < 1e-9, "{:?}", g.finger_z);
        assert!(GripperSketch::from_robot(&robot, "tcp", "no_such_link").is_err());
    }

    #[test]
    fn every_layer_is_in_the_array_with_its_roles() {
        let dets = ObjectDetectionArray {
            target_id: "obj_1".into(),
            detections: vec![
                detection("obj_0", "knife", 0.4),
                detection("obj_1", "cake", 0.6),
            ],
            ..Default::default()
        };
        let seg = AffordanceSegmentation {
            object_id: "obj_0".into(),
            ..Default::default()
        };
        let parts = PartPoints {
            graspable: vec![Point3::new(0.4, 0.1, 0.02)],
            functional: vec![Point3::new(0.45, 0.1, 0.02), Point3::new(0.46, 0.1, 0.02)],
        };
        let mk = |score: f32, w| GraspCandidate {
            pose: Pose {
                position: Point {
                    x: score as f64,
                    ..Default::default()
                },
                ..Default::default()
            },
            score,
            width: w,
            object_id: "obj_0".into(),
            part: "grasp".into(),
        };
        let grasps = GraspCandidateArray {
            header: Header {
                frame_id: "base_link".into(),
                ..Default::default()
            },
            grasps: vec![mk(0.2, 0.01), mk(0.9, 0.03), mk(0.5, 0.02)],
        };
        let sketch = GripperSketch {
            finger_z: (-0.04, 0.015),
        };
        let chosen = PoseStamped {
            header: grasps.header.clone(),
            pose: grasps.grasps[2].pose,
        };
        let scene = Scene {
            detections: Some(&dets),
            segmentation: Some(&seg),
            parts: Some(&parts),
            grasps: Some(&grasps),
            max_grasps: 2,
            chosen_grasp: Some(&chosen),
            task: Some("cut cake"),
        };
        let a = markers(&scene, &sketch, "base_link", Time { sec: 3, nanosec: 0 });
        assert_eq!(a.markers[0].action, Marker::DELETEALL);
        let of = |ns: &str| a.markers.iter().filter(|m| m.ns == ns).collect::<Vec<_>>();
        let boxes = of("detections");
        assert_eq!(boxes.len(), 2);
        assert_eq!((boxes[0].color, boxes[1].color), (CHOSEN, TARGET));
        assert_eq!(boxes[1].scale.z, 0.06);
        assert!(of("labels")[1].text.contains("cake (target)"));
        let p = of("parts");
        assert_eq!((p[0].points.len(), p[1].points.len()), (1, 2));
        // the best two grasps, best first, each as its fingers apart by its width
        let g = of("grasps");
        assert_eq!(g.len(), 2);
        assert!(
            g[0].text.ends_with("0.90") && g[1].text.ends_with("0.50"),
            "{:?}",
            g[0].text
        );
        let finger_gap = g[0].points[0].y - g[0].points[2].y;
        assert!((finger_gap - 0.03).abs() < 1e-12);
        assert_eq!(g[0].points.len() % 2, 0);
        let c = of("chosen_grasp");
        assert_eq!((c.len(), c[0].color), (1, CHOSEN_GRASP));
        assert!(
            (c[0].points[0].y - c[0].points[2].y - 0.02).abs() < 1e-12,
            "its candidate's width"
        );
        let task = of("task");
        assert_eq!(task[0].text, "cut cake");
        assert!(task[0].pose.position.z > 0.06, "above the target's box");
        assert!(a.markers.iter().all(|m| m.header.stamp.sec == 3));
    }

    #[test]
    fn part_points_are_the_mask_pixels_placed_by_depth() {
        let (w, h) = (8u32, 6u32);
        let info = CameraInfo {
            width: w,
            height: h,
            k: [100.0, 0.0, 4.0, 0.0, 100.0, 3.0, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        let camera = PinholeCamera::from_camera_info(&info).unwrap();
        let mut z = vec![0.5f32; (w * h) as usize];
        z[(3 * w + 7) as usize] = 0.0; // one pixel without depth
        let depth = Image {
            width: w,
            height: h,
            encoding: "32FC1".into(),
            step: w * 4,
            data: z.iter().flat_map(|v| v.to_le_bytes()).collect(),
            ..Default::default()
        };
        // a 4x2 box at (4, 2): graspable its left half, functional its right
        let local = |left: bool| -> Vec<bool> { (0..8).map(|i| (i % 4 < 2) == left).collect() };
        let seg = AffordanceSegmentation {
            r#box: RegionOfInterest {
                x_offset: 4,
                y_offset: 2,
                width: 4,
                height: 2,
                do_rectify: false,
            },
            graspable_mask: mask_image(Header::default(), 4, 2, &local(true)),
            functional_mask: mask_image(Header::default(), 4, 2, &local(false)),
            ..Default::default()
        };
        let shift = Isometry3::translation(1.0, 0.0, 0.0);
        let p = part_points(&seg, &depth, &camera, &shift, 1).unwrap();
        assert_eq!(p.graspable.len(), 4);
        assert_eq!(p.functional.len(), 3, "the pixel without depth is left out");
        let first = p.graspable[0];
        assert!(
            (first.x - (1.0 + 0.0)).abs() < 1e-9 && (first.z - 0.5).abs() < 1e-6,
            "{first}"
        );
        let bad = Image {
            encoding: "rgb8".into(),
            ..depth
        };
        assert!(part_points(&seg, &bad, &camera, &shift, 1).is_err());
    }
}

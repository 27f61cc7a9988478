//! The sim-rendered camera frames the crates' tests share (`tests/data/frames`, written by its
//! `render_fixtures.py`): per scene, the depth image, the colour image, per-pixel labels and a
//! legend with the camera's intrinsics and pose and every object geom's ground-truth geometry.
//! A frame that is missing or damaged panics the test that loads it, naming the file.
//!
//! [`phrasings`]: the task-string phrasing sets (`tests/data/phrasings`); [`readme`]: a node
//! README's parameter table against its config; [`frame_damage`]: damaged RGB-D frames for the
//! camera nodes' fuzz tests.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use affgrasp_core::camera::PinholeCamera;
use affgrasp_wire::standard::{CameraInfo, Header, Image};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};

pub mod frame_damage;
pub mod phrasings;
pub mod readme;

/// One rendered frame.
pub struct Fixture {
    pub camera: PinholeCamera,
    /// the camera's optical frame in `base_link`, as rendered
    pub camera_in_base: Isometry3<f64>,
    /// m along the optical axis, row-major; 0 where there is no reading
    pub depth: Vec<f32>,
    /// 8-bit RGB, row-major
    pub rgb: Vec<u8>,
    /// per-pixel index into the legend, `meta["labels"]` (0: nothing rendered)
    pub labels: Vec<u8>,
    /// the JSON legend
    pub meta: serde_json::Value,
}

/// Where the frames are.
pub fn frames_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/frames")
}

fn read_png(path: &Path) -> (png::OutputInfo, Vec<u8>) {
    let file = File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    buf.truncate(info.buffer_size());
    (info, buf)
}

impl Fixture {
    /// The frame of scene `name`.
    pub fn load(name: &str) -> Fixture {
        let dir = frames_dir();
        let legend = dir.join(format!("{name}.json"));
        let text = std::fs::read_to_string(&legend)
            .unwrap_or_else(|e| panic!("{}: {e}", legend.display()));
        let meta: serde_json::Value =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", legend.display()));
        let f = |k: &str| {
            meta[k]
                .as_f64()
                .unwrap_or_else(|| panic!("{}: no number `{k}`", legend.display()))
        };
        let camera = PinholeCamera {
            width: f("width") as u32,
            height: f("height") as u32,
            fx: f("fx"),
            fy: f("fy"),
            cx: f("cx"),
            cy: f("cy"),
        };
        let p: Vec<f64> = serde_json::from_value(meta["camera_position"].clone()).unwrap();
        let q: Vec<f64> = serde_json::from_value(meta["camera_quat_wxyz"].clone()).unwrap();
        let camera_in_base = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
        );
        let unit = f("depth_unit_m") as f32;
        let (info, raw) = read_png(&dir.join(format!("{name}_depth.png")));
        assert_eq!(info.bit_depth, png::BitDepth::Sixteen, "{name}_depth.png");
        let depth: Vec<f32> = raw
            .chunks_exact(2)
            .map(|b| f32::from(u16::from_be_bytes([b[0], b[1]])) * unit)
            .collect();
        let (_, rgb) = read_png(&dir.join(format!("{name}_rgb.png")));
        let (_, labels) = read_png(&dir.join(format!("{name}_labels.png")));
        let n = (camera.width * camera.height) as usize;
        assert_eq!(
            (depth.len(), rgb.len(), labels.len()),
            (n, 3 * n, n),
            "frame {name}: image sizes"
        );
        Fixture {
            camera,
            camera_in_base,
            depth,
            rgb,
            labels,
            meta,
        }
    }

    /// The colour image as a sensor_msgs/Image (`rgb8`) with `header`.
    pub fn color_image(&self, header: &Header) -> Image {
        let (w, h) = (self.camera.width, self.camera.height);
        Image {
            header: header.clone(),
            width: w,
            height: h,
            encoding: "rgb8".into(),
            step: w * 3,
            data: self.rgb.clone(),
            ..Default::default()
        }
    }

    /// The depth image as a sensor_msgs/Image (`32FC1`, metres) with `header`.
    pub fn depth_image(&self, header: &Header) -> Image {
        let (w, h) = (self.camera.width, self.camera.height);
        Image {
            header: header.clone(),
            width: w,
            height: h,
            encoding: "32FC1".into(),
            step: w * 4,
            data: self.depth.iter().flat_map(|d| d.to_le_bytes()).collect(),
            ..Default::default()
        }
    }

    /// The camera's sensor_msgs/CameraInfo (pinhole, no distortion) with `header`.
    pub fn camera_info(&self, header: &Header) -> CameraInfo {
        let c = &self.camera;
        CameraInfo {
            header: header.clone(),
            width: c.width,
            height: c.height,
            k: [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0],
            p: [
                c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
            ],
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            ..Default::default()
        }
    }

    /// Legend indices whose entry satisfies `pred`.
    pub fn label_ids(&self, pred: impl Fn(&serde_json::Value) -> bool) -> Vec<u8> {
        self.meta["labels"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
            .filter(|(_, l)| pred(l))
            .map(|(i, _)| i as u8)
            .collect()
    }

    /// The full-image mask of the pixels labelled one of `ids`.
    pub fn mask_of(&self, ids: &[u8]) -> Vec<bool> {
        self.labels.iter().map(|l| ids.contains(l)).collect()
    }

    /// The full-image mask of the pixels whose legend entry satisfies `pred`.
    pub fn mask(&self, pred: impl Fn(&serde_json::Value) -> bool) -> Vec<bool> {
        self.mask_of(&self.label_ids(pred))
    }

    /// The joint positions `/joint_states` gave at this frame, rad and m.
    pub fn joint_positions(&self) -> std::collections::HashMap<String, f64> {
        serde_json::from_value(self.meta["joint_positions"].clone())
            .unwrap_or_else(|e| panic!("frame {}: no `joint_positions`: {e}", self.meta["scene"]))
    }

    pub fn robot_mask(&self) -> Vec<bool> {
        self.mask(|l| l["kind"] == "robot")
    }

    /// Object instance ids in the legend, sorted.
    pub fn instances(&self) -> Vec<String> {
        let mut v: Vec<String> = self.meta["labels"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|l| l["instance"].as_str().map(String::from))
            .collect();
        v.sort();
        v.dedup();
        v
    }

    pub fn instance_mask(&self, instance: &str) -> Vec<bool> {
        self.mask(|l| l["instance"] == instance)
    }

    pub fn part_mask(&self, instance: &str, part: &str) -> Vec<bool> {
        self.mask(|l| l["instance"] == instance && l["part"] == part)
    }

    /// The axis-aligned box (centre, edge lengths; base frame) of `instance`'s visible points,
    /// from the table top (z = 0) up to the highest: as the detector measures an object.
    pub fn object_box(&self, instance: &str) -> (Point3<f64>, Vector3<f64>) {
        let mask = self.instance_mask(instance);
        assert!(mask.contains(&true), "no object {instance} in the frame");
        let w = self.camera.width as usize;
        let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
        for (k, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
            let z = self.depth[k];
            if z <= 0.0 {
                continue;
            }
            let (u, v) = ((k % w) as f64, (k / w) as f64);
            let p = self.camera_in_base * self.camera.deproject(u, v, f64::from(z));
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        lo.z = 0.0;
        (Point3::from((lo + hi) / 2.0), hi - lo)
    }
}

/// Intersection over union of two masks of one size (0 where both are empty).
pub fn iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_loads_with_its_camera_labels_and_a_box_per_object() {
        let f = Fixture::load("knife_cake");
        assert_eq!((f.camera.width, f.camera.height), (640, 480));
        assert!(f.instances().contains(&"knife_1".to_string()));
        let handle = f.part_mask("knife_1", "grasp");
        let knife = f.instance_mask("knife_1");
        assert!(handle.contains(&true));
        let inside = handle.iter().zip(&knife).all(|(h, k)| !h || *k);
        assert!(inside, "a part's pixels are its object's");
        assert!(iou(&handle, &knife) > 0.0 && iou(&handle, &knife) < 1.0);
        let (c, size) = f.object_box("cake_1");
        assert!(c.z > 0.0 && size.iter().all(|s| *s > 0.02), "{c} {size}");
    }

    #[test]
    #[should_panic(expected = "no_such_scene.json")]
    fn a_missing_frame_panics_naming_its_file() {
        Fixture::load("no_such_scene");
    }
}

//! Sim-rendered fixtures (tests/data, written by tests/data/render_fixtures.py).
#![allow(dead_code)]

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use affgrasp_cell::camera::PinholeCamera;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

pub struct Fixture {
    pub camera: PinholeCamera,
    pub camera_in_base: Isometry3<f64>,
    pub depth: Vec<f32>,
    pub rgb: Vec<u8>,
    pub labels: Vec<u8>,
    pub meta: serde_json::Value,
}

pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
}

fn read_png(path: &Path) -> (png::OutputInfo, Vec<u8>) {
    let file = File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(BufReader::new(file)).read_info().unwrap();
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info, buf)
}

impl Fixture {
    pub fn load(name: &str) -> Fixture {
        let dir = data_dir();
        let meta: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap(),
        )
        .unwrap();
        let f = |k: &str| meta[k].as_f64().unwrap();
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
        assert_eq!(info.bit_depth, png::BitDepth::Sixteen);
        let depth = raw
            .chunks_exact(2)
            .map(|b| f32::from(u16::from_be_bytes([b[0], b[1]])) * unit)
            .collect::<Vec<_>>();
        let (_, rgb) = read_png(&dir.join(format!("{name}_rgb.png")));
        let (_, labels) = read_png(&dir.join(format!("{name}_labels.png")));
        let n = (camera.width * camera.height) as usize;
        assert_eq!((depth.len(), rgb.len(), labels.len()), (n, 3 * n, n));
        Fixture {
            camera,
            camera_in_base,
            depth,
            rgb,
            labels,
            meta,
        }
    }

    /// Label indices whose legend entry satisfies `pred`.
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

    pub fn mask_of(&self, ids: &[u8]) -> Vec<bool> {
        self.labels.iter().map(|l| ids.contains(l)).collect()
    }

    pub fn robot_mask(&self) -> Vec<bool> {
        self.mask_of(&self.label_ids(|l| l["kind"] == "robot"))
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
        self.mask_of(&self.label_ids(|l| l["instance"] == instance))
    }

    pub fn part_mask(&self, instance: &str, part: &str) -> Vec<bool> {
        self.mask_of(&self.label_ids(|l| l["instance"] == instance && l["part"] == part))
    }
}

pub fn iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}

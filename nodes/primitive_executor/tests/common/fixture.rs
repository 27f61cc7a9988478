//! Sim-rendered depth fixtures (tests/data, written by nodes/detector/tests/data/render_fixtures.py)
//! as the executor sees a frame: the depth image with its camera, and the objects' boxes from
//! their labelled pixels (as the detector measures them).

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use affgrasp_cell::camera::PinholeCamera;
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use primitive_executor::scene::DepthView;

/// The arm's joints in the fixtures: the sim's home (sim_bridge's HOME_POSITIONS).
pub const SIM_HOME: [f64; 6] = [0.0, -0.073, 1.9905, 0.0, 1.2241, 0.0];

/// The sim's camera frame (sim_bridge's CAMERA_LINK), fixed to the base in the URDF.
pub const CAMERA_FRAME: &str = "camera_optical_frame";

pub struct Fixture {
    pub view: DepthView,
    /// the camera pose the fixture was rendered with
    pub camera_in_base: Isometry3<f64>,
    labels: Vec<u8>,
    meta: serde_json::Value,
}

fn read_png(path: &Path) -> Vec<u8> {
    let file = File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(BufReader::new(file)).read_info().unwrap();
    let mut buf = vec![0u8; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

impl Fixture {
    pub fn load(name: &str) -> Fixture {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests")
            .join("data");
        let text = std::fs::read_to_string(dir.join(format!("{name}.json")))
            .unwrap_or_else(|e| panic!("fixture {name}: {e}"));
        let meta: serde_json::Value = serde_json::from_str(&text).unwrap();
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
        let depth = read_png(&dir.join(format!("{name}_depth.png")))
            .chunks_exact(2)
            .map(|b| f32::from(u16::from_be_bytes([b[0], b[1]])) * unit)
            .collect();
        let labels = read_png(&dir.join(format!("{name}_labels.png")));
        Fixture {
            view: DepthView {
                depth,
                camera,
                frame: CAMERA_FRAME.into(),
            },
            camera_in_base,
            labels,
            meta,
        }
    }

    /// The axis-aligned box (centre, edge lengths; base frame) of `instance`'s visible points,
    /// from the table top (z = 0) up to the highest.
    pub fn object_box(&self, instance: &str) -> (Point3<f64>, Vector3<f64>) {
        let ids: Vec<usize> = self.meta["labels"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
            .filter(|(_, l)| l["instance"] == instance)
            .map(|(i, _)| i)
            .collect();
        assert!(!ids.is_empty(), "no object {instance} in the fixture");
        let cam = &self.view.camera;
        let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
        for (k, l) in self.labels.iter().enumerate() {
            let z = self.view.depth[k];
            if !ids.contains(&usize::from(*l)) || z <= 0.0 {
                continue;
            }
            let (u, v) = (
                (k % cam.width as usize) as f64,
                (k / cam.width as usize) as f64,
            );
            let p = self.camera_in_base * cam.deproject(u, v, f64::from(z));
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        lo.z = 0.0;
        (Point3::from((lo + hi) / 2.0), hi - lo)
    }
}

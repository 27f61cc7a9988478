//! The pinhole camera model of sensor_msgs/CameraInfo (REP-103 optical frame: z forward, x right,
//! y down), and depth-image back-projection.

use nalgebra::{Point2, Point3};

use affgrasp_wire::standard::CameraInfo;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    #[error("camera info has zero size, a focal length that is not a positive number, or a centre that is not a number (width {width}, height {height}, fx {fx}, fy {fy}, cx {cx}, cy {cy})")]
    Degenerate {
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    },
    #[error("distortion model {0:?} with non-zero coefficients is not supported (rectify first)")]
    Distorted(String),
}

impl PinholeCamera {
    pub fn from_camera_info(info: &CameraInfo) -> Result<Self, CameraError> {
        let (fx, fy, cx, cy) = (info.k[0], info.k[4], info.k[2], info.k[5]);
        let focal = |f: f64| f > 0.0 && f.is_finite();
        if info.width == 0
            || info.height == 0
            || !focal(fx)
            || !focal(fy)
            || !cx.is_finite()
            || !cy.is_finite()
        {
            return Err(CameraError::Degenerate {
                width: info.width,
                height: info.height,
                fx,
                fy,
                cx,
                cy,
            });
        }
        if info.d.iter().any(|d| *d != 0.0) {
            return Err(CameraError::Distorted(info.distortion_model.clone()));
        }
        Ok(PinholeCamera {
            width: info.width,
            height: info.height,
            fx,
            fy,
            cx,
            cy,
        })
    }

    /// Pixel (u right, v down) of a point in the optical frame; None behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        (p.z > 0.0)
            .then(|| Point2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// The 3-D point at pixel (u, v) with depth `z` along the optical axis.
    pub fn deproject(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        Point3::new((u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> CameraInfo {
        CameraInfo {
            width: 640,
            height: 480,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0],
            ..Default::default()
        }
    }

    #[test]
    fn projection_inverts_back_projection() {
        let cam = PinholeCamera::from_camera_info(&info()).unwrap();
        let p = cam.deproject(100.5, 400.25, 0.8);
        let px = cam.project(&p).unwrap();
        assert!((px.x - 100.5).abs() < 1e-9 && (px.y - 400.25).abs() < 1e-9);
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn rejects_nan_and_infinite_intrinsics() {
        for (k, v) in [
            (0, f64::NAN),
            (4, f64::NAN),
            (2, f64::NAN),
            (5, f64::NAN),
            (0, f64::INFINITY),
            (4, -1.0),
            (2, f64::NEG_INFINITY),
        ] {
            let mut i = info();
            i.k[k] = v;
            let e = PinholeCamera::from_camera_info(&i).unwrap_err();
            assert!(
                matches!(e, CameraError::Degenerate { .. }),
                "k[{k}] = {v}: {e}"
            );
        }
    }

    #[test]
    fn rejects_degenerate_and_distorted_info() {
        let mut i = info();
        i.k[0] = 0.0;
        assert!(matches!(
            PinholeCamera::from_camera_info(&i),
            Err(CameraError::Degenerate { .. })
        ));
        let mut i = info();
        i.d[0] = 0.1;
        assert!(matches!(
            PinholeCamera::from_camera_info(&i),
            Err(CameraError::Distorted(_))
        ));
    }
}

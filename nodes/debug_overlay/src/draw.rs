//! The overlay itself, with no DDS: an RGB frame with the detections (boxes and classes; the
//! target in green), the chosen object's parts (graspable blue, functional red) and the best
//! grasps (finger line, centre, approach) drawn over it.

use affgrasp_core::camera::PinholeCamera;
use affgrasp_core::image::{mask_in_image, rgb_bytes};
use affgrasp_wire::affgrasp::{AffordanceSegmentation, GraspCandidateArray, ObjectDetectionArray};
use affgrasp_wire::standard::Image;
use nalgebra::{Isometry3, Point3, Vector3};
use opencv::core::{Mat, Point, Rect, Scalar, Vec3b, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;

/// What there is to draw; anything missing is left out.
#[derive(Default)]
pub struct Layers<'a> {
    pub detections: Option<&'a ObjectDetectionArray>,
    pub segmentation: Option<&'a AffordanceSegmentation>,
    pub grasps: Option<&'a GraspCandidateArray>,
    /// How many of the best grasps to draw.
    pub max_grasps: usize,
}

fn bgr(r: f64, g: f64, b: f64) -> Scalar {
    Scalar::new(b, g, r, 0.0)
}

/// The overlay as a BGR image (OpenCV's order).
pub fn draw(
    color: &Image,
    layers: &Layers<'_>,
    camera: &PinholeCamera,
    base_in_camera: &Isometry3<f64>,
) -> anyhow::Result<Mat> {
    let rgb = rgb_bytes(color)?;
    let (w, h) = (color.width as i32, color.height as i32);
    let mut img = Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(0.0))?;
    for v in 0..h {
        for u in 0..w {
            let i = ((v * w + u) * 3) as usize;
            *img.at_2d_mut::<Vec3b>(v, u)? = Vec3b::from([rgb[i + 2], rgb[i + 1], rgb[i]]);
        }
    }
    if let Some(seg) = layers.segmentation {
        for (mask, tint) in [
            (&seg.graspable_mask, [255u8, 80, 0]),
            (&seg.functional_mask, [0u8, 0, 255]),
        ] {
            let b = &seg.r#box;
            let Ok(m) = mask_in_image(
                mask,
                (b.x_offset, b.y_offset, b.width, b.height),
                color.width,
                color.height,
            ) else {
                continue;
            };
            for (i, on) in m.iter().enumerate() {
                if *on {
                    let (u, v) = ((i as i32) % w, (i as i32) / w);
                    let px = img.at_2d_mut::<Vec3b>(v, u)?;
                    for c in 0..3 {
                        px[c] = ((u16::from(px[c]) + u16::from(tint[c])) / 2) as u8;
                    }
                }
            }
        }
    }
    if let Some(dets) = layers.detections {
        for d in &dets.detections {
            let target = d.id == dets.target_id;
            let colour = if target {
                bgr(40.0, 220.0, 40.0)
            } else {
                bgr(240.0, 200.0, 40.0)
            };
            let b = &d.r#box;
            let rect = Rect::new(
                b.x_offset as i32,
                b.y_offset as i32,
                b.width as i32,
                b.height as i32,
            );
            imgproc::rectangle(&mut img, rect, colour, 2, imgproc::LINE_8, 0)?;
            let text = format!("{} {} {:.2}", d.id, d.label, d.score);
            let at = Point::new(b.x_offset as i32, (b.y_offset as i32 - 4).max(10));
            imgproc::put_text(
                &mut img,
                &text,
                at,
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.4,
                colour,
                1,
                imgproc::LINE_AA,
                false,
            )?;
        }
    }
    if let Some(grasps) = layers.grasps {
        let px = |p: Point3<f64>| {
            camera
                .project(&(base_in_camera * p))
                .map(|q| Point::new(q.x as i32, q.y as i32))
        };
        for (k, g) in grasps
            .grasps
            .iter()
            .take(layers.max_grasps.max(1))
            .enumerate()
        {
            let pose = g.pose.to_isometry();
            let y = pose.rotation * Vector3::y() * (g.width / 2.0);
            let z = pose.rotation * Vector3::z() * 0.05;
            let c = Point3::from(pose.translation.vector);
            let colour = if k == 0 {
                bgr(255.0, 0.0, 255.0)
            } else {
                bgr(160.0, 90.0, 160.0)
            };
            if let (Some(a), Some(b), Some(m), Some(back)) =
                (px(c + y), px(c - y), px(c), px(c - z))
            {
                imgproc::line(&mut img, a, b, colour, 2, imgproc::LINE_AA, 0)?;
                imgproc::line(&mut img, back, m, colour, 1, imgproc::LINE_AA, 0)?;
                imgproc::circle(&mut img, m, 3, colour, -1, imgproc::LINE_AA, 0)?;
            }
        }
    }
    Ok(img)
}

/// Writes a BGR image as a PNG.
pub fn write_png(path: &std::path::Path, img: &Mat) -> anyhow::Result<()> {
    let p = path
        .to_str()
        .ok_or_else(|| anyhow::anyhow!("path {} is not UTF-8", path.display()))?;
    if !opencv::imgcodecs::imwrite(p, img, &opencv::core::Vector::new())? {
        anyhow::bail!("OpenCV could not write {p}");
    }
    Ok(())
}

/// A BGR image as sensor_msgs/Image (bgr8).
pub fn to_message(img: &Mat, header: affgrasp_wire::standard::Header) -> anyhow::Result<Image> {
    let size = img.size()?;
    Ok(Image {
        header,
        height: size.height as u32,
        width: size.width as u32,
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: (size.width * 3) as u32,
        data: img.data_bytes()?.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use affgrasp_wire::affgrasp::{GraspCandidate, ObjectDetection};
    use affgrasp_wire::standard::{CameraInfo, Pose, RegionOfInterest};

    #[test]
    fn draws_boxes_masks_and_grasps_where_they_are() {
        let (w, h) = (64u32, 48u32);
        let color = Image {
            width: w,
            height: h,
            encoding: "rgb8".into(),
            step: w * 3,
            data: vec![100; (w * h * 3) as usize],
            ..Default::default()
        };
        let info = CameraInfo {
            width: w,
            height: h,
            k: [50.0, 0.0, 32.0, 0.0, 50.0, 24.0, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        let camera = PinholeCamera::from_camera_info(&info).unwrap();
        let dets = ObjectDetectionArray {
            target_id: "obj_0".into(),
            detections: vec![ObjectDetection {
                id: "obj_0".into(),
                r#box: RegionOfInterest {
                    x_offset: 10,
                    y_offset: 10,
                    width: 20,
                    height: 20,
                    do_rectify: false,
                },
                ..Default::default()
            }],
            ..Default::default()
        };
        let mut functional = vec![false; (w * h) as usize];
        functional[(40 * w + 50) as usize] = true;
        let seg = AffordanceSegmentation {
            r#box: RegionOfInterest {
                x_offset: 0,
                y_offset: 0,
                width: w,
                height: h,
                do_rectify: false,
            },
            functional_mask: affgrasp_core::image::mask_image(
                Default::default(),
                w,
                h,
                &functional,
            ),
            ..Default::default()
        };
        // A grasp 1 m in front of the camera at the image centre (base = camera here).
        let grasp = GraspCandidate {
            pose: Pose::from_isometry(&Isometry3::translation(0.0, 0.0, 1.0)),
            width: 0.2,
            ..Default::default()
        };
        let grasps = GraspCandidateArray {
            grasps: vec![grasp],
            ..Default::default()
        };
        let layers = Layers {
            detections: Some(&dets),
            segmentation: Some(&seg),
            grasps: Some(&grasps),
            max_grasps: 1,
        };
        let img = draw(&color, &layers, &camera, &Isometry3::identity()).unwrap();
        let at = |u: i32, v: i32| *img.at_2d::<Vec3b>(v, u).unwrap();
        assert_eq!(
            at(10, 20),
            Vec3b::from([40, 220, 40]),
            "the target's box is green"
        );
        assert_eq!(
            at(50, 40),
            Vec3b::from([50, 50, 177]),
            "the functional part is tinted red"
        );
        assert_eq!(
            at(32, 24),
            Vec3b::from([255, 0, 255]),
            "the best grasp's centre"
        );
        assert_eq!(
            at(2, 2),
            Vec3b::from([100, 100, 100]),
            "elsewhere the frame is untouched"
        );
        let path = std::env::temp_dir().join(format!("overlay_{}.png", std::process::id()));
        write_png(&path, &img).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 100);
        let _ = std::fs::remove_file(path);
    }
}

//! The depth frame a request's masks came from. The masks carry the stamp of the colour frame
//! they were segmented from; the sim and an aligned RGB-D camera give the depth frame the same
//! stamp. A depth frame lost on the way (camera streams are best-effort) is replaced by the
//! nearest one within a tolerance, as message_filters' approximate-time policy would, and the
//! offset is reported; beyond it the request is refused, never answered from another moment.

use std::collections::VecDeque;

use affgrasp_cell::msgs::standard::{Image, Time};

/// Why no depth frame fits a request.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DepthFrameError {
    #[error("no depth image received yet")]
    NoneYet,
    #[error(
        "no depth frame within {tolerance_s} s of the masks' stamp {stamp}: the nearest of the \
         last {kept} is {offset_s:.3} s away"
    )]
    NoneNear {
        stamp: String,
        tolerance_s: f64,
        kept: usize,
        offset_s: f64,
    },
}

fn seconds(t: &Time) -> f64 {
    f64::from(t.sec) + f64::from(t.nanosec) * 1e-9
}

/// The frame of `frames` at `stamp`, else the nearest within `tolerance_s`, with its offset (s,
/// 0 for the exact one).
pub fn depth_at<'a, T>(
    frames: &'a VecDeque<(Image, T)>,
    stamp: &Time,
    tolerance_s: f64,
) -> Result<(&'a Image, f64), DepthFrameError> {
    if let Some((d, _)) = frames.iter().rev().find(|(d, _)| d.header.stamp == *stamp) {
        return Ok((d, 0.0));
    }
    let want = seconds(stamp);
    let (nearest, offset) = frames
        .iter()
        .map(|(d, _)| (d, (seconds(&d.header.stamp) - want).abs()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .ok_or(DepthFrameError::NoneYet)?;
    if offset <= tolerance_s {
        Ok((nearest, offset))
    } else {
        Err(DepthFrameError::NoneNear {
            stamp: format!("{}.{:09}", stamp.sec, stamp.nanosec),
            tolerance_s,
            kept: frames.len(),
            offset_s: offset,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(sec: i32, nanosec: u32) -> (Image, ()) {
        let mut img = Image::default();
        img.header.stamp = Time { sec, nanosec };
        img.height = nanosec; // tells the frames apart
        (img, ())
    }

    fn kept() -> VecDeque<(Image, ())> {
        [frame(10, 0), frame(10, 33_000_000), frame(10, 66_000_000)].into()
    }

    #[test]
    fn the_frame_of_the_masks_stamp_is_used() {
        let frames = kept();
        let (d, offset) = depth_at(
            &frames,
            &Time {
                sec: 10,
                nanosec: 33_000_000,
            },
            0.05,
        )
        .unwrap();
        assert_eq!((d.height, offset), (33_000_000, 0.0));
    }

    #[test]
    fn a_lost_frame_is_replaced_by_the_nearest_within_the_tolerance() {
        let frames = kept();
        let (d, offset) = depth_at(
            &frames,
            &Time {
                sec: 10,
                nanosec: 40_000_000,
            },
            0.05,
        )
        .unwrap();
        assert_eq!(d.height, 33_000_000);
        assert!((offset - 0.007).abs() < 1e-9, "{offset}");
    }

    #[test]
    fn beyond_the_tolerance_the_request_is_refused_not_answered_from_the_newest() {
        let e = depth_at(
            &kept(),
            &Time {
                sec: 9,
                nanosec: 500_000_000,
            },
            0.05,
        )
        .unwrap_err();
        assert_eq!(
            e,
            DepthFrameError::NoneNear {
                stamp: "9.500000000".into(),
                tolerance_s: 0.05,
                kept: 3,
                offset_s: 0.5,
            }
        );
        assert!(
            e.to_string()
                .contains("nearest of the last 3 is 0.500 s away"),
            "{e}"
        );
        let e = depth_at(
            &kept(),
            &Time {
                sec: 11,
                nanosec: 0,
            },
            0.05,
        )
        .unwrap_err();
        assert!(matches!(e, DepthFrameError::NoneNear { .. }), "{e}");
        let none: VecDeque<(Image, ())> = VecDeque::new();
        assert_eq!(
            depth_at(&none, &Time::default(), 0.05).unwrap_err(),
            DepthFrameError::NoneYet
        );
    }
}

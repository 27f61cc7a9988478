//! The frames a camera-fed service answers from, with one stamp-matching policy for every node.
//!
//! The store keeps the last [`KEPT`] depth images (each with the node's clock when it came: on sim
//! time a simulator that stalls stops its clock too, and its frames do not age meanwhile), the last
//! [`KEPT`] colour images when the node reads colour, and the newest CameraInfo.
//!
//! **The policy.** A *complete* frame is a depth image with, for a node that reads colour, the
//! colour image of the same stamp (the sim and an aligned RGB-D camera stamp both images of one
//! capture alike). A request is answered from:
//! 1. nothing, when no depth image came yet or the newest came more than `max_age_s` ago (a silent
//!    camera is refused, never answered from an old frame);
//! 2. with no stamp asked for, the newest complete frame;
//! 3. with a stamp (the frame a request's detections or masks came from), the complete frame of
//!    that stamp, else the nearest one within `stamp_tolerance_s` (one of its images was lost on
//!    the way: camera streams are best-effort), as message_filters' approximate-time policy
//!    would, with the offset reported; beyond it the request is refused.

use std::collections::VecDeque;

use thiserror::Error;

use affgrasp_wire::standard::{CameraInfo, Image, Time};

/// Images of each stream kept for requests about an earlier frame.
pub const KEPT: usize = 8;

/// Which image streams a node reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Streams {
    /// Colour, depth and the colour camera's CameraInfo (the detector, the segmenter).
    ColorAndDepth,
    /// Depth and the depth camera's CameraInfo (the grasp proposer).
    DepthOnly,
}

/// How old and how far from the asked stamp a frame may be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePolicy {
    /// A newest depth image older than this (node clock) means a silent camera, s.
    pub max_age_s: f64,
    /// With no complete frame at the asked stamp, the nearest within this many seconds is used.
    pub stamp_tolerance_s: f64,
}

/// Why no frame answers a request. The text reaches `/affgrasp/status` unchanged.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FrameError {
    #[error("no depth image received yet")]
    NoDepthYet,
    #[error("the camera has been silent for {age_s:.1} s")]
    Silent { age_s: f64 },
    #[error("no colour and depth images with the same stamp")]
    NoCompleteFrame,
    #[error(
        "no complete frame within {tolerance_s} s of the request's stamp {stamp}: the nearest of \
         the last {kept} is {offset_s:.3} s away"
    )]
    NoneNear {
        stamp: String,
        tolerance_s: f64,
        kept: usize,
        offset_s: f64,
    },
    #[error("no camera info received yet")]
    NoCameraInfo,
}

/// One capture to answer from.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// `Some` for a node that reads colour ([`Streams::ColorAndDepth`]).
    pub color: Option<&'a Image>,
    pub depth: &'a Image,
    pub info: &'a CameraInfo,
    /// How far the frame's stamp is from the asked one, s (0: the asked frame, or none asked).
    pub offset_s: f64,
}

/// The camera streams a node has received.
#[derive(Debug)]
pub struct FrameStore {
    streams: Streams,
    color: VecDeque<Image>,
    depth: VecDeque<(Image, f64)>,
    info: Option<CameraInfo>,
}

fn keep<T>(q: &mut VecDeque<T>, item: T) {
    q.push_back(item);
    if q.len() > KEPT {
        q.pop_front();
    }
}

fn seconds(t: &Time) -> f64 {
    f64::from(t.sec) + f64::from(t.nanosec) * 1e-9
}

impl FrameStore {
    pub fn new(streams: Streams) -> Self {
        FrameStore {
            streams,
            color: VecDeque::new(),
            depth: VecDeque::new(),
            info: None,
        }
    }

    pub fn streams(&self) -> Streams {
        self.streams
    }

    /// A colour image (ignored by a depth-only store).
    pub fn push_color(&mut self, image: Image) {
        if self.streams == Streams::ColorAndDepth {
            keep(&mut self.color, image);
        }
    }

    /// A depth image, received at `now` on the node's clock.
    pub fn push_depth(&mut self, image: Image, now: f64) {
        keep(&mut self.depth, (image, now));
    }

    pub fn push_info(&mut self, info: CameraInfo) {
        self.info = Some(info);
    }

    /// The colour image of `depth`'s capture; for a depth-only store, `Some(None)`.
    fn complete(&self, depth: &Image) -> Option<Option<&Image>> {
        match self.streams {
            Streams::DepthOnly => Some(None),
            Streams::ColorAndDepth => (self.color.iter().rev())
                .find(|c| c.header.stamp == depth.header.stamp)
                .map(Some),
        }
    }

    /// Complete frames, newest first.
    fn complete_frames(&self) -> impl Iterator<Item = (Option<&Image>, &Image)> {
        (self.depth.iter().rev()).filter_map(|(d, _)| self.complete(d).map(|c| (c, d)))
    }

    /// A complete frame and the camera info have come: requests can be answered.
    pub fn ready(&self) -> bool {
        self.info.is_some() && self.complete_frames().next().is_some()
    }

    /// The frame to answer a request about `stamp` (`None`: the newest) at `now`, by the policy
    /// in the module documentation.
    pub fn frame(
        &self,
        stamp: Option<&Time>,
        now: f64,
        policy: &FramePolicy,
    ) -> Result<Frame<'_>, FrameError> {
        let (_, at) = self.depth.back().ok_or(FrameError::NoDepthYet)?;
        let age_s = now - at;
        if age_s > policy.max_age_s {
            return Err(FrameError::Silent { age_s });
        }
        let (color, depth, offset_s) = match stamp {
            None => {
                let (c, d) = self
                    .complete_frames()
                    .next()
                    .ok_or(FrameError::NoCompleteFrame)?;
                (c, d, 0.0)
            }
            Some(stamp) => {
                let want = seconds(stamp);
                let (c, d, offset) = self
                    .complete_frames()
                    .map(|(c, d)| (c, d, (seconds(&d.header.stamp) - want).abs()))
                    // the exact stamp first (an offset of 0), else the nearest; the newer of two
                    // equally near
                    .fold(None, |best: Option<(_, _, f64)>, f| match best {
                        Some(b) if b.2 <= f.2 => Some(b),
                        _ => Some(f),
                    })
                    .ok_or(FrameError::NoCompleteFrame)?;
                let exact = d.header.stamp == *stamp;
                if !exact && offset > policy.stamp_tolerance_s {
                    return Err(FrameError::NoneNear {
                        stamp: format!("{}.{:09}", stamp.sec, stamp.nanosec),
                        tolerance_s: policy.stamp_tolerance_s,
                        kept: self.depth.len(),
                        offset_s: offset,
                    });
                }
                (c, d, if exact { 0.0 } else { offset })
            }
        };
        let info = self.info.as_ref().ok_or(FrameError::NoCameraInfo)?;
        Ok(Frame {
            color,
            depth,
            info,
            offset_s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An image stamped `ms` milliseconds after 10 s, told apart by its height.
    fn image(ms: u32) -> Image {
        let mut im = Image::default();
        im.header.stamp = Time {
            sec: 10,
            nanosec: ms * 1_000_000,
        };
        im.height = ms;
        im
    }

    fn at(ms: u32) -> Time {
        image(ms).header.stamp
    }

    /// Depth images received at node clock 0, 1, 2, ... s.
    fn store(streams: Streams, depth: &[u32], color: &[u32]) -> FrameStore {
        let mut s = FrameStore::new(streams);
        for (i, d) in depth.iter().enumerate() {
            s.push_depth(image(*d), i as f64);
        }
        for c in color {
            s.push_color(image(*c));
        }
        s.push_info(CameraInfo::default());
        s
    }

    const LOOSE: FramePolicy = FramePolicy {
        max_age_s: 100.0,
        stamp_tolerance_s: f64::INFINITY,
    };

    fn depth_of(s: &FrameStore, stamp: Option<u32>, policy: &FramePolicy) -> u32 {
        let f = s.frame(stamp.map(at).as_ref(), 2.0, policy).unwrap();
        if let Some(c) = f.color {
            assert_eq!(c.header.stamp, f.depth.header.stamp);
        }
        f.depth.height
    }

    #[test]
    fn the_asked_frame_else_the_nearest_complete_one() {
        // the newest depth image (300) has no colour image yet, and frame 400 lost its depth
        let s = store(Streams::ColorAndDepth, &[100, 200, 300], &[100, 200, 400]);
        assert!(s.ready());
        assert_eq!(depth_of(&s, Some(100), &LOOSE), 100);
        assert_eq!(depth_of(&s, Some(300), &LOOSE), 200);
        assert_eq!(depth_of(&s, Some(400), &LOOSE), 200);
        assert_eq!(depth_of(&s, Some(900), &LOOSE), 200);
        assert_eq!(depth_of(&s, Some(140), &LOOSE), 100);
        // no stamp asked: the newest complete frame
        assert_eq!(depth_of(&s, None, &LOOSE), 200);
        let f = s.frame(Some(&at(300)), 2.0, &LOOSE).unwrap();
        assert!((f.offset_s - 0.1).abs() < 1e-9, "{}", f.offset_s);
        assert_eq!(s.frame(Some(&at(200)), 2.0, &LOOSE).unwrap().offset_s, 0.0);
    }

    #[test]
    fn beyond_the_tolerance_the_request_is_refused_not_answered_from_another_moment() {
        let s = store(Streams::DepthOnly, &[0, 33, 66], &[]);
        let tight = FramePolicy {
            max_age_s: 100.0,
            stamp_tolerance_s: 0.05,
        };
        assert_eq!(depth_of(&s, Some(33), &tight), 33);
        assert_eq!(depth_of(&s, Some(40), &tight), 33);
        let e = s.frame(Some(&at(600)), 2.0, &tight).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("nearest of the last 3 is 0.534 s away"),
            "{text}"
        );
        assert!(matches!(e, FrameError::NoneNear { kept: 3, .. }));
    }

    #[test]
    fn colour_without_its_depth_image_is_no_frame() {
        let s = store(Streams::ColorAndDepth, &[300], &[400]);
        assert!(!s.ready());
        assert_eq!(
            s.frame(Some(&at(300)), 0.0, &LOOSE).unwrap_err(),
            FrameError::NoCompleteFrame
        );
        assert_eq!(
            s.frame(None, 0.0, &LOOSE).unwrap_err(),
            FrameError::NoCompleteFrame
        );
        let none = FrameStore::new(Streams::ColorAndDepth);
        assert_eq!(
            none.frame(None, 0.0, &LOOSE).unwrap_err(),
            FrameError::NoDepthYet
        );
        assert_eq!(
            FrameError::NoDepthYet.to_string(),
            "no depth image received yet"
        );
    }

    #[test]
    fn a_depth_only_store_ignores_colour_and_needs_camera_info() {
        let mut s = FrameStore::new(Streams::DepthOnly);
        s.push_color(image(100));
        s.push_depth(image(100), 0.0);
        assert!(!s.ready());
        assert_eq!(
            s.frame(None, 0.0, &LOOSE).unwrap_err(),
            FrameError::NoCameraInfo
        );
        s.push_info(CameraInfo::default());
        let f = s.frame(None, 0.0, &LOOSE).unwrap();
        assert!(f.color.is_none());
        assert_eq!(f.depth.height, 100);
    }

    #[test]
    fn frames_age_on_the_nodes_clock() {
        // received at clock times 0 to 2; on sim time the clock stands still while the sim stalls
        let s = store(Streams::ColorAndDepth, &[100, 200, 300], &[100, 200, 300]);
        let policy = FramePolicy {
            max_age_s: 1.0,
            stamp_tolerance_s: 0.05,
        };
        assert!(s.frame(Some(&at(300)), 2.9, &policy).is_ok());
        let e = s.frame(Some(&at(300)), 3.5, &policy).unwrap_err();
        assert_eq!(e.to_string(), "the camera has been silent for 1.5 s");
    }

    #[test]
    fn only_the_last_frames_are_kept() {
        let ms: Vec<u32> = (0..20).map(|i| i * 10).collect();
        let s = store(Streams::ColorAndDepth, &ms, &ms);
        assert_eq!(s.depth.len(), KEPT);
        assert_eq!(s.color.len(), KEPT);
        // the oldest kept frame answers for a stamp before it, within the tolerance
        assert_eq!(depth_of(&s, Some(0), &LOOSE), 120);
    }
}

//! Affordance pseudo-labels from egocentric video, the data collection of Aff-Grasp (Sec. 3.1),
//! without human labels. See the crate README for the formats and the steps.
//!
//! - [`narrations`], [`detections`], [`frames`]: the inputs (EPIC-KITCHENS-100 layouts).
//! - [`geometry`], [`features`], [`cvutil`]: the point rules, ORB + RANSAC, OpenCV glue.
//! - [`segment`]: promptable segmentation behind one trait (GrabCut offline; SAM-style ONNX).
//! - [`hands`]: hand boxes for videos without detections (MediaPipe's palm model as ONNX) and the
//!   contact heuristic.
//! - [`pipeline`]: the steps; [`report`]: what each kept and dropped; [`output`]: the crops.
//! - [`score`]: pseudo-labels against simulated ground truth.

pub mod cvutil;
pub mod detections;
pub mod features;
pub mod frames;
pub mod geometry;
pub mod hands;
pub mod narrations;
pub mod output;
pub mod pipeline;
pub mod report;
pub mod score;
pub mod segment;
pub mod vocab;

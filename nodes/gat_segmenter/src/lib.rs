//! gat_segmenter: affordance segmentation of object crops with the GAT model.
//!
//! - [`model`]: the ONNX model behind one type ([`model::GatModel`]): load once, infer on batches
//!   of crops, decode score maps (ONNX Runtime through `ort`, loaded at run time).
//! - [`metrics`]: mIoU / F1 / Acc as the paper's release defines them.
//! - [`crops`]: crop datasets on disk (AED-sim) and PNG I/O, for `gat_eval` and the tests.
//! - [`selection`]: from score maps to the object chosen for a task (no DDS, no model).
//! - [`segment`]: one SegmentAffordances request answered from one RGB-D frame (no DDS).
//! - [`node`]: the ROS wiring.

pub mod config;
pub mod crops;
pub mod metrics;
pub mod model;
pub mod node;
pub mod segment;
pub mod selection;

pub use node::run;

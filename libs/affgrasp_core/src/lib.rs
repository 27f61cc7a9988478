//! What the Aff-Grasp cell's nodes and its offline tools share, with no DDS in the dependency
//! tree (`affgrasp_cell` re-exports these modules for the nodes).
//!
//! - [`task`]: task strings ("cut the cake", "hand me the scissors") parsed into a use of a tool.
//! - [`vocabulary`]: the object library's types by the words a task uses for them.
//! - [`onnx_runtime`]: where the ONNX Runtime shared library is, and the process's one ONNX
//!   Runtime environment.
//! - [`logging`]: one `tracing` set-up for every node and tool.

pub mod logging;
pub mod onnx_runtime;
pub mod task;
pub mod vocabulary;

//! The shared sim frames (`affgrasp_fixtures`, tests/data/frames) as the executor reads one: the
//! depth image with its camera, in the optical frame the URDF fixes to the base.

pub use affgrasp_fixtures::Fixture;
use primitive_executor::scene::DepthView;

/// The arm's joints in the frames: the sim's home (sim_bridge's HOME_POSITIONS).
pub const SIM_HOME: [f64; 6] = [0.0, -0.073, 1.9905, 0.0, 1.2241, 0.0];

/// The sim's camera frame (sim_bridge's CAMERA_LINK), fixed to the base in the URDF.
pub const CAMERA_FRAME: &str = "camera_optical_frame";

/// The frame's depth image as the executor reads it.
pub fn depth_view(fx: &Fixture) -> DepthView {
    DepthView {
        depth: fx.depth.clone(),
        camera: fx.camera,
        frame: CAMERA_FRAME.into(),
        camera_in_base: fx.camera_in_base,
    }
}

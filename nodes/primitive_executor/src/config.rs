//! Parameters of the primitive executor (ROS parameters; see README.md for the table).

use std::path::PathBuf;

use affgrasp_cell::camera_pose::CameraPoseSource;
use affgrasp_cell::params::Validate;
use affgrasp_cell::perception::ObjectChoice;
use affgrasp_core::depth_filter::DepthProfile;
use serde::Deserialize;

fn d_base() -> String {
    "base_link".into()
}
fn d_tip() -> String {
    "tcp".into()
}
fn d_gripper_joint() -> String {
    "left_finger_joint".into()
}
fn d_velocity_scale() -> f64 {
    0.4
}
fn d_acceleration() -> f64 {
    1.5
}
fn d_acceleration_limit() -> f64 {
    8.0
}
fn d_cartesian_speed() -> f64 {
    0.05
}
fn d_approach() -> f64 {
    0.10
}
fn d_lift() -> f64 {
    0.10
}
/// The most tries of a grasp a task makes.
pub const MAX_GRASP_TRIES: u32 = 10;
/// The most looks at the scene a task's perception takes.
pub const MAX_PERCEPTION_LOOKS: u32 = 5;

fn d_grasp_tries() -> u32 {
    3
}
fn d_perception_looks() -> u32 {
    2
}
fn d_hold() -> f64 {
    2.0
}
fn d_open() -> f64 {
    0.085
}
fn d_effort() -> f64 {
    20.0
}
fn d_ws_min() -> [f64; 3] {
    [-0.30, -0.60, 0.017]
}
fn d_ws_max() -> [f64; 3] {
    [0.85, 0.60, 0.90]
}
fn d_cell_min() -> [f64; 3] {
    [-0.45, -0.75, 0.0]
}
fn d_cell_max() -> [f64; 3] {
    [0.95, 0.75, 1.2]
}
fn d_arm_clearance() -> f64 {
    0.02
}
fn d_gripper_clearance() -> f64 {
    0.001
}
fn d_silence() -> f64 {
    1.0
}
fn d_clock_silence() -> f64 {
    10.0
}
fn d_scene_margin() -> f64 {
    0.015
}
fn d_tolerance() -> f64 {
    0.02
}
fn d_sample() -> f64 {
    0.02
}
fn d_perception_timeout() -> f64 {
    10.0
}
fn d_grasp_min_opening() -> f64 {
    0.001
}
fn d_grasp_min_effort() -> f64 {
    2.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The robot description (required).
    pub urdf_path: PathBuf,
    /// Frame grasp poses are planned in.
    #[serde(default = "d_base")]
    pub base_link: String,
    /// The tool-centre-point link.
    #[serde(default = "d_tip")]
    pub tip_link: String,
    /// The gripper's driven finger joint (opening per finger, metres).
    #[serde(default = "d_gripper_joint")]
    pub gripper_joint: String,
    /// Fraction of the URDF joint velocity limits used for planning, (0, 1].
    #[serde(default = "d_velocity_scale")]
    pub velocity_scale: f64,
    /// Joint acceleration for joint-space moves, rad/s^2.
    #[serde(default = "d_acceleration")]
    pub acceleration: f64,
    /// The limit gate's bound on every joint's acceleration, rad/s^2 (from one trajectory segment
    /// to the next); at least `acceleration`.
    #[serde(default = "d_acceleration_limit")]
    pub acceleration_limit: f64,
    /// Tool speed on straight-line moves (approach, lift, lower), m/s.
    #[serde(default = "d_cartesian_speed")]
    pub cartesian_speed: f64,
    /// Pre-grasp distance back along the approach axis, m.
    #[serde(default = "d_approach")]
    pub approach_distance: f64,
    /// Lift after grasping, m.
    #[serde(default = "d_lift")]
    pub lift_height: f64,
    /// Hold after the lift before reporting done, s (sim time).
    #[serde(default = "d_hold")]
    pub hold_s: f64,
    /// Tries of a task's grasp: one that misses or slips on the lift is released, the arm backs
    /// off, and the scene is perceived and grasped again, up to this many times in all.
    #[serde(default = "d_grasp_tries")]
    pub grasp_tries: u32,
    /// Looks at the scene for one perception: a stage that answers with a failure on one camera
    /// frame (no target found, no object affording the verb, a part with too few points to grasp)
    /// runs again on a newer frame, up to this many in all. Refusals and lost services end the
    /// task at once.
    #[serde(default = "d_perception_looks")]
    pub perception_looks: u32,
    /// Opening before a grasp, m (between the fingers).
    #[serde(default = "d_open")]
    pub gripper_open_width: f64,
    /// Grip force, N (capped by the finger joint's URDF effort limit).
    #[serde(default = "d_effort")]
    pub grip_effort: f64,
    /// Workspace box of the tool-centre point in base_link, m. z min keeps the fingertips
    /// (15 mm beyond the tcp) 2 mm above the table.
    #[serde(default = "d_ws_min")]
    pub workspace_min: [f64; 3],
    #[serde(default = "d_ws_max")]
    pub workspace_max: [f64; 3],
    /// The box, base_link, m, that every collision shape of the arm and gripper and the held
    /// tool stay in; its z min is the table top. Contains the workspace.
    #[serde(default = "d_cell_min")]
    pub cell_min: [f64; 3],
    #[serde(default = "d_cell_max")]
    pub cell_max: [f64; 3],
    /// How far the arm's links stay above the table top, m.
    #[serde(default = "d_arm_clearance")]
    pub arm_clearance: f64,
    /// How far the gripper's body and fingers stay above it, m.
    #[serde(default = "d_gripper_clearance")]
    pub gripper_clearance: f64,
    /// How far the held tool (the corners of its perceived box) stays above it, m.
    #[serde(default = "d_gripper_clearance")]
    pub tool_clearance: f64,
    /// How far every part of the arm, gripper and held tool stays from what the depth camera saw
    /// (the scene's height map), m.
    #[serde(default = "d_scene_margin")]
    pub scene_margin: f64,
    /// The depth it receives: `ideal` (the simulator's exact renders) or `rgbd` (a real RGB-D
    /// camera's), which its scene is smoothed for (`DepthProfile::smoothing`).
    #[serde(default)]
    pub depth_profile: DepthProfile,
    /// Whose camera pose its scene is built with: `urdf`, or `calibrated` (camera_calibrator's).
    #[serde(default)]
    pub camera_pose: CameraPoseSource,
    /// A motion stops when /joint_states is silent this long, s (of /clock on sim time).
    #[serde(default = "d_silence")]
    pub joint_states_timeout_s: f64,
    /// On sim time, a motion also stops when /clock is silent this long, s (wall clock): the
    /// simulator gone. A simulator paused or stalled for less (an overloaded 2-core CI machine
    /// stalled the MuJoCo bridge for 6.6 s) only pauses the motion, as a paused Gazebo does.
    #[serde(default = "d_clock_silence")]
    pub clock_timeout_s: f64,
    /// A move has arrived when every joint is this close to its goal, rad.
    #[serde(default = "d_tolerance")]
    pub goal_tolerance: f64,
    /// Sampling of sent trajectories, s.
    #[serde(default = "d_sample")]
    pub sample_period_s: f64,
    /// Longest wait for each perception service of a task (detect, segment, grasps), s (wall).
    #[serde(default = "d_perception_timeout")]
    pub perception_timeout_s: f64,
    /// A grasp holds while the finger stays open more than this, m per finger (closed on an
    /// object rather than fully closed) ...
    #[serde(default = "d_grasp_min_opening")]
    pub grasp_min_opening: f64,
    /// ... and the finger joint's measured effort stays at least this, N (squeezing it).
    #[serde(default = "d_grasp_min_effort")]
    pub grasp_min_effort: f64,
    /// The sentence encoder the task parser falls back on for words outside its lexicon (a
    /// folder with model.onnx and vocab.txt); empty: where scripts/text_model.sh installs it.
    /// Where it is missing, tasks are read by the exact parser alone, with a warning.
    #[serde(default)]
    pub text_model_dir: PathBuf,
    /// Read tasks by the exact parser alone, without the sentence encoder.
    #[serde(default)]
    pub exact_task_parsing: bool,
    /// Who chooses the object to use: `gat` (the segmenter's affordance score) or `classifier`
    /// (the detector's classifier alone: the trials' `classifier_only` baseline).
    #[serde(default)]
    pub object_choice: ObjectChoice,
}

impl Validate for Config {
    fn validate(&self) -> Result<(), String> {
        let positive = [
            ("acceleration", self.acceleration),
            ("acceleration_limit", self.acceleration_limit),
            ("cartesian_speed", self.cartesian_speed),
            ("approach_distance", self.approach_distance),
            ("grip_effort", self.grip_effort),
            ("gripper_open_width", self.gripper_open_width),
            ("joint_states_timeout_s", self.joint_states_timeout_s),
            ("clock_timeout_s", self.clock_timeout_s),
            ("scene_margin", self.scene_margin),
            ("goal_tolerance", self.goal_tolerance),
            ("sample_period_s", self.sample_period_s),
            ("perception_timeout_s", self.perception_timeout_s),
            ("grasp_min_opening", self.grasp_min_opening),
            ("grasp_min_effort", self.grasp_min_effort),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("`{name}` must be a positive number, got {v}"));
            }
        }
        if !(1..=MAX_GRASP_TRIES).contains(&self.grasp_tries) {
            return Err(format!(
                "`grasp_tries` must be 1 to {MAX_GRASP_TRIES}, got {}",
                self.grasp_tries
            ));
        }
        if !(1..=MAX_PERCEPTION_LOOKS).contains(&self.perception_looks) {
            return Err(format!(
                "`perception_looks` must be 1 to {MAX_PERCEPTION_LOOKS}, got {}",
                self.perception_looks
            ));
        }
        if self.acceleration_limit < self.acceleration {
            return Err(format!(
                "`acceleration_limit` ({}) must be at least `acceleration` ({})",
                self.acceleration_limit, self.acceleration
            ));
        }
        if !(self.velocity_scale > 0.0 && self.velocity_scale <= 1.0) {
            return Err(format!(
                "`velocity_scale` must be in (0, 1], got {}",
                self.velocity_scale
            ));
        }
        for (name, v) in [
            ("lift_height", self.lift_height),
            ("hold_s", self.hold_s),
            ("arm_clearance", self.arm_clearance),
            ("gripper_clearance", self.gripper_clearance),
            ("tool_clearance", self.tool_clearance),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("`{name}` must be a number >= 0, got {v}"));
            }
        }
        let finite = |b: &[f64; 3]| b.iter().all(|v| v.is_finite());
        if !finite(&self.workspace_min) || !finite(&self.workspace_max) {
            return Err("`workspace_min` and `workspace_max` must be finite numbers".into());
        }
        if (0..3).any(|i| self.workspace_min[i] >= self.workspace_max[i]) {
            return Err("`workspace_min` must be below `workspace_max` on every axis".into());
        }
        if !finite(&self.cell_min) || !finite(&self.cell_max) {
            return Err("`cell_min` and `cell_max` must be finite numbers".into());
        }
        if (0..3).any(|i| {
            self.workspace_min[i] < self.cell_min[i] || self.workspace_max[i] > self.cell_max[i]
        }) {
            return Err(format!(
                "the workspace {:?}..{:?} must lie inside the cell's box `cell_min`..`cell_max` {:?}..{:?}",
                self.workspace_min, self.workspace_max, self.cell_min, self.cell_max
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::Config;
    use affgrasp_cell::ros_args::RosArgs;

    fn load(extra: &[(&str, &str)]) -> Result<Config, String> {
        let mut params = vec![("urdf_path".to_string(), "/robot.urdf".to_string())];
        params.extend(extra.iter().map(|(k, v)| (k.to_string(), v.to_string())));
        let args = RosArgs {
            params,
            ..Default::default()
        };
        affgrasp_cell::params::load_config::<Config>(&args, "/primitive_executor")
            .map(|(c, _)| c)
            .map_err(|e| format!("{e:#}"))
    }

    #[test]
    fn a_negative_count_of_grasp_tries_is_refused() {
        let e = load(&[("grasp_tries", "-1")]).unwrap_err();
        assert!(e.contains("-1") && e.contains("u32"), "{e}");
    }

    #[test]
    fn defaults_are_valid() {
        let c = load(&[]).unwrap();
        assert_eq!(c.grasp_min_effort, 2.0);
    }

    #[test]
    fn nan_and_infinite_numbers_are_refused_naming_the_parameter() {
        for (key, value) in [
            ("lift_height", ".nan"),
            ("hold_s", ".nan"),
            ("hold_s", "-1.0"),
            ("lift_height", ".inf"),
            ("workspace_min", "[.nan, 0.0, 0.0]"),
            ("workspace_max", "[0.8, .inf, 0.9]"),
            ("grasp_min_effort", "0.0"),
            ("grasp_min_opening", ".nan"),
            ("goal_tolerance", ".nan"),
            ("arm_clearance", "-0.01"),
            ("gripper_clearance", ".nan"),
            ("tool_clearance", ".inf"),
            ("cell_min", "[0.0, .nan, 0.0]"),
            ("cell_max", "[0.5, 0.5, 0.5]"),
            ("grasp_tries", "0"),
            ("grasp_tries", "11"),
            ("perception_looks", "0"),
            ("perception_looks", "6"),
        ] {
            let e = load(&[(key, value)]).unwrap_err();
            let name = key.split('_').next().unwrap();
            assert!(e.contains(name), "{key}={value}: {e}");
        }
    }
}

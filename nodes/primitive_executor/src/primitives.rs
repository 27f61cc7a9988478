//! Affordance primitives: after the grasp and lift, apply the tool's functional part to the
//! target. The grasp is taken as rigid, so the functional point keeps the offset from the tcp that
//! it had at the grasp.
//!
//! - cut: the blade centre above the target's top, down onto it, sawing strokes along the blade,
//!   up again;
//! - pound: the head above the target, strikes down onto its top and back up.
//!
//! The other affordances are refused until their primitives exist.

use affgrasp_cell::task::Affordance;
use nalgebra::{Isometry3, Point3, Translation3, Vector3};

use crate::stages::{Planner, RefusedGoal, Step};

/// Where the tool and the target are, from perception, in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolUse {
    /// tcp pose at the grasp
    pub grasp: Isometry3<f64>,
    /// the functional part's centroid at the time of the grasp
    pub functional_point: Point3<f64>,
    /// the graspable part's centroid at the time of the grasp
    pub graspable_point: Point3<f64>,
    /// the target's centroid and axis-aligned size
    pub target_centre: Point3<f64>,
    pub target_size: Vector3<f64>,
}

/// Tunables of the primitives (m, m/s, counts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrimitiveParams {
    /// height of the functional point above the target's top before going down
    pub hover: f64,
    /// how far below the target's top the functional point goes (pressing into it)
    pub press: f64,
    /// half length of a sawing stroke
    pub stroke: f64,
    pub strokes: usize,
    pub strikes: usize,
}

impl Default for PrimitiveParams {
    fn default() -> Self {
        PrimitiveParams {
            hover: 0.06,
            press: 0.01,
            stroke: 0.025,
            strokes: 3,
            strikes: 3,
        }
    }
}

impl ToolUse {
    /// The functional point in the tcp frame (fixed once grasped).
    pub fn functional_in_tcp(&self) -> Vector3<f64> {
        (self.grasp.inverse() * self.functional_point).coords
    }

    /// The tcp pose that puts the functional point at `p`, keeping the grasp's orientation.
    pub fn tcp_for(&self, p: Point3<f64>) -> Isometry3<f64> {
        let offset = self.grasp.rotation * self.functional_in_tcp();
        Isometry3::from_parts(Translation3::from(p.coords - offset), self.grasp.rotation)
    }

    fn target_top(&self) -> f64 {
        self.target_centre.z + self.target_size.z / 2.0
    }

    /// Horizontal unit vector from the handle to the functional part (the blade's axis).
    fn tool_axis(&self) -> Vector3<f64> {
        let d = self.functional_point - self.graspable_point;
        let h = Vector3::new(d.x, d.y, 0.0);
        if h.norm() > 1e-6 {
            h.normalize()
        } else {
            Vector3::x()
        }
    }
}

/// Plans the primitive of `affordance` from the arm at `q_now` (holding the tool, lifted).
pub fn plan_primitive(
    planner: &Planner,
    q_now: &[f64],
    affordance: Affordance,
    tool: &ToolUse,
    params: &PrimitiveParams,
) -> Result<Vec<Step>, RefusedGoal> {
    let top = tool.target_top();
    let at = |dz: f64, along: f64| {
        let c = tool.target_centre;
        let a = tool.tool_axis() * along;
        tool.tcp_for(Point3::new(c.x + a.x, c.y + a.y, top + dz))
    };
    let mut steps = Vec::new();
    let (s, mut q) = planner.joint_to("move above target", q_now, &at(params.hover, 0.0))?;
    steps.push(s);
    let line = |stage: &'static str, q0: &[f64], pose: Isometry3<f64>, steps: &mut Vec<Step>| {
        planner.line_to(stage, q0, &pose).map(|(s, q1)| {
            steps.push(s);
            q1
        })
    };
    match affordance {
        Affordance::Cut => {
            q = line("lower onto target", &q, at(-params.press, 0.0), &mut steps)?;
            for _ in 0..params.strokes {
                q = line("saw", &q, at(-params.press, params.stroke), &mut steps)?;
                q = line("saw", &q, at(-params.press, -params.stroke), &mut steps)?;
            }
            line("raise", &q, at(params.hover, 0.0), &mut steps)?;
        }
        Affordance::Pound => {
            for _ in 0..params.strikes {
                q = line("strike", &q, at(-params.press, 0.0), &mut steps)?;
                q = line("raise", &q, at(params.hover, 0.0), &mut steps)?;
            }
        }
        other => return Err(RefusedGoal::NoPrimitive(other)),
    }
    Ok(steps)
}

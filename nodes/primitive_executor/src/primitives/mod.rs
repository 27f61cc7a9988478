//! Affordance primitives: after the grasp and lift, apply the tool's functional part to the
//! target. The grasp is taken as rigid, so the functional point keeps the offset from the tcp that
//! it had at the grasp. The grasp is the one the pick carried out: the pick may have taken the
//! given grasp turned half a turn about its approach axis (see [`Planner::plan_pick`]), and the
//! lifted arm's tcp orientation says which ([`ToolUse::as_held`]).
//!
//! One file per primitive, each planning its own named stages after a common "move above
//! target": [`cut`] (knife, scissors), [`pound`] (hammer), [`pour`] (cup, pan) and [`support`]
//! (spatula, shovel, trowel: slide under and lift, or flip). The other affordances, and the
//! verbs of an affordance whose motion no primitive does ("spread"), are refused until their
//! primitives exist.

use affgrasp_core::task::Affordance;
use std::f64::consts::PI;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::stages::{Planner, RefusedGoal, Step};
use crate::status::Stage;
use crate::trajectory::Turn;

mod cut;
mod handover;
mod pound;
mod pour;
mod support;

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
    /// how far the tool reaches past its functional point along the handle-to-functional axis
    /// at the grasp (m), from perception's outline of it with its flat parts; None: not known
    pub reach: Option<f64>,
}

/// Tunables of the primitives (m, m/s, counts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrimitiveParams {
    /// height of the functional point above the target's top before going down
    pub hover: f64,
    /// cut: how far below the target's top the blade's underside goes (pressing into it)
    pub press: f64,
    /// half length of a sawing stroke
    pub stroke: f64,
    pub strokes: usize,
    pub strikes: usize,
    /// how far below the target's top a strike drives the head's striking face. The tool is
    /// rigid and the arm stiff: whatever goes past the contact turns the tool in the fingers.
    pub strike_press: f64,
    /// s the head rests on the target at the end of a strike (part of the strike's trajectory).
    /// A move counts as done once the joints are within the goal tolerance (0.02 rad, up to
    /// ~1 cm at the head), so a raise sent at once can start before the head reached the target.
    pub strike_settle: f64,
    /// handover: height of the handle's centre above the hand's top
    pub handover_clearance: f64,
    /// handover: s the tool is held still over the hand before waiting for the person
    pub offer_s: f64,
    /// handover: s to wait for the person to take the tool
    pub take_timeout_s: f64,
    /// handover: change of the outside force on the tcp (N, from the joint efforts) that counts
    /// as the hand taking the tool
    pub touch_force: f64,
    /// handover: speed of the carry to the hand, as a fraction of the planning speed
    pub carry_speed: f64,
    /// the lowest the tool's underside passes over the target's top on the way there (m): the
    /// hover is raised for a tool that reaches further below its functional point (a cup)
    pub carry_clearance: f64,
    /// pour: how far the container is tipped (rad), and how long it is held tipped (s)
    pub pour_angle: f64,
    pub pour_s: f64,
    /// pour: the lowest the tipped container's rim, which its contents run over, passes over
    /// the target's top (m)
    pub lip_clearance: f64,
    /// support: how far the held tool is pitched front-down for the slide (rad)
    pub support_pitch: f64,
    /// support: how far below the surface the target rests on the blade's front is planned as
    /// it slides under the target (m; 0: on it). The blade is meant to touch the surface, as a
    /// spatula is scraped along a pan; pressed into it, the tool turns in the fingers and its
    /// front rises.
    pub support_press: f64,
    /// support: how far short of the target's near edge the blade's front is lowered, and how
    /// far past its far edge the slide takes it (m)
    pub support_margin: f64,
    pub support_past: f64,
    /// support: how far the blade is raised with the target on it, and how long it is held
    /// there (m, s)
    pub support_lift: f64,
    pub support_hold_s: f64,
    /// flip: how high above the surface the lifted blade's underside is set down again (m),
    /// how far it is then turned about the target's edge (rad), and how far pushed on across
    /// (m) to tip the target, standing on that edge, onto its top
    pub flip_low: f64,
    pub flip_turn: f64,
    pub flip_push: f64,
}

impl Default for PrimitiveParams {
    fn default() -> Self {
        PrimitiveParams {
            hover: 0.06,
            press: 0.004,
            stroke: 0.025,
            strokes: 3,
            strikes: 3,
            strike_press: 0.003,
            strike_settle: 0.3,
            handover_clearance: 0.05,
            offer_s: 2.0,
            take_timeout_s: 30.0,
            touch_force: 1.5,
            carry_speed: 0.3,
            carry_clearance: 0.03,
            pour_angle: 135f64.to_radians(),
            pour_s: 2.0,
            lip_clearance: 0.02,
            support_pitch: 22f64.to_radians(),
            support_press: 0.0,
            support_margin: 0.015,
            support_past: 0.02,
            support_lift: 0.06,
            support_hold_s: 2.0,
            flip_low: 0.0085,
            flip_turn: 85f64.to_radians(),
            flip_push: 0.03,
        }
    }
}

impl PrimitiveParams {
    /// What is left of a primitive once the stages `done` of it were carried out (then the tool
    /// was lost and grasped again): the strikes and sawing strokes not yet made, at least one of
    /// each, so that the resumed primitive still does its work. A pour or a handover starts over.
    pub fn resumed(&self, done: &[Stage]) -> PrimitiveParams {
        let made = |stage: Stage| done.iter().filter(|s| **s == stage).count();
        PrimitiveParams {
            strikes: self.strikes.saturating_sub(made(Stage::Strike)).max(1),
            // a stroke saws there and back: two stages
            strokes: self.strokes.saturating_sub(made(Stage::Saw) / 2).max(1),
            ..*self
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

    pub(crate) fn target_top(&self) -> f64 {
        self.target_centre.z + self.target_size.z / 2.0
    }

    /// The surface the target rests on (its bottom); the tool lay on the same surface.
    pub(crate) fn support_height(&self) -> f64 {
        self.target_centre.z - self.target_size.z / 2.0
    }

    /// How far the functional part reached below the functional point at the grasp: the tool lay
    /// on the support, so its lowest point was there. Perception's functional point is the
    /// centroid of the part's visible (top) surface, so this is about the part's height. A
    /// top grasp keeps that side facing down: it is the striking face of a hammer's head.
    pub(crate) fn functional_depth(&self) -> f64 {
        (self.functional_point.z - self.support_height()).max(0.0)
    }

    /// This tool use with the grasp the pick carried out, given the tcp pose of the arm holding
    /// the tool: `grasp` or `grasp` turned half a turn about its approach (tcp z) axis, whichever
    /// has the orientation of `tcp_now` (a lift keeps the orientation of the grasp).
    pub fn as_held(&self, tcp_now: &Isometry3<f64>) -> ToolUse {
        let flipped = self.grasp * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI);
        let grasp = if tcp_now.rotation.angle_to(&flipped.rotation)
            < tcp_now.rotation.angle_to(&self.grasp.rotation)
        {
            flipped
        } else {
            self.grasp
        };
        ToolUse { grasp, ..*self }
    }

    /// This tool use with the held tool turned by `yaw` (rad) about the vertical through its
    /// functional point: the same primitive, the handle pointing another way.
    pub fn turned(&self, yaw: f64) -> ToolUse {
        let f = self.functional_point;
        let turn = Translation3::from(f.coords)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
            * Translation3::from(-f.coords);
        ToolUse {
            grasp: turn * self.grasp,
            graspable_point: turn * self.graspable_point,
            ..*self
        }
    }

    /// Horizontal unit vector from the handle to the functional part (the blade's axis).
    pub(crate) fn tool_axis(&self) -> Vector3<f64> {
        Self::axis_between(self.graspable_point, self.functional_point)
    }

    /// Horizontal unit vector from `graspable` to `functional` (x where they are one above the
    /// other).
    pub fn axis_between(graspable: Point3<f64>, functional: Point3<f64>) -> Vector3<f64> {
        let d = functional - graspable;
        let h = Vector3::new(d.x, d.y, 0.0);
        if h.norm() > 1e-6 {
            h.normalize()
        } else {
            Vector3::x()
        }
    }
}

/// The motion a primitive carries out: its affordance's, or another the task's verb asks of
/// that affordance's tool ("flip" the pancake with a spatula).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    Cut,
    Pound,
    Pour,
    /// slide the blade under the target and lift it
    Support,
    /// slide under and lift as [`Motion::Support`], then set the target down on its edge and
    /// turn it over onto the surface
    Flip,
}

/// Verbs of the support affordance that turn the target over.
const FLIP_VERBS: &[&str] = &["flip", "turn over"];

/// Verbs of the support affordance that ask for a motion no primitive has: spreading, digging.
const SUPPORT_VERBS_NOT_PLANNED: &[&str] = &["spread", "dig"];

impl Motion {
    /// The motion that carries out `verb` (as the task wrote it) with a tool of `affordance`;
    /// Err where the affordance has no primitive, or its primitive does not do what the verb
    /// asks.
    pub fn of(affordance: Affordance, verb: &str) -> Result<Motion, RefusedGoal> {
        let verb = verb.to_lowercase();
        match affordance {
            Affordance::Cut => Ok(Motion::Cut),
            Affordance::Pound => Ok(Motion::Pound),
            Affordance::Contain => Ok(Motion::Pour),
            Affordance::Support if FLIP_VERBS.contains(&verb.as_str()) => Ok(Motion::Flip),
            Affordance::Support if SUPPORT_VERBS_NOT_PLANNED.contains(&verb.as_str()) => {
                Err(RefusedGoal::VerbNotPlanned { verb, affordance })
            }
            Affordance::Support => Ok(Motion::Support),
            other => Err(RefusedGoal::NoPrimitive(other)),
        }
    }

    /// The affordance whose tool carries out this motion.
    pub fn affordance(self) -> Affordance {
        match self {
            Motion::Cut => Affordance::Cut,
            Motion::Pound => Affordance::Pound,
            Motion::Pour => Affordance::Contain,
            Motion::Support | Motion::Flip => Affordance::Support,
        }
    }
}

/// Plans the primitive doing `motion` from the arm at `q_now` (holding the tool, lifted).
pub fn plan_primitive(
    planner: &Planner,
    q_now: &[f64],
    motion: Motion,
    tool: &ToolUse,
    params: &PrimitiveParams,
) -> Result<Vec<Step>, RefusedGoal> {
    let held = tool.as_held(&planner.ik.chain.forward(q_now));
    let mut first_refusal = None;
    for turn in TURNS {
        let tool = held.turned(turn.to_radians());
        let mut plan = Plan::new(planner, &tool, q_now);
        let above = params
            .hover
            .max(tool.functional_depth() + params.carry_clearance);
        let planned = plan
            .joint(Stage::MoveAboveTarget, above, 0.0)
            .and_then(|()| match motion {
                Motion::Cut => cut::plan(&mut plan, params),
                Motion::Pound => pound::plan(&mut plan, params),
                Motion::Pour => pour::plan(&mut plan, params),
                Motion::Support => support::plan(&mut plan, params, false),
                Motion::Flip => support::plan(&mut plan, params, true),
            });
        match planned {
            Ok(()) => return Ok(plan.steps),
            Err(e) => {
                first_refusal.get_or_insert(e);
            }
        }
    }
    Err(first_refusal.unwrap_or(RefusedGoal::BadPose))
}

/// Turns of the held tool about the vertical through its functional point that a primitive is
/// tried with, in order, degrees: the tool as it lay first, then its handle pointing further and
/// further round (away from an obstacle beside the target, or into the arm's reach).
pub const TURNS: [f64; 9] = [0.0, 30.0, -30.0, 60.0, -60.0, 90.0, -90.0, 135.0, -135.0];

/// Plans the handover of the held tool to the hand at `tool.target_centre`, from the arm at
/// `q_now` (holding the tool by its functional part, lifted).
pub fn plan_handover(
    planner: &Planner,
    q_now: &[f64],
    tool: &ToolUse,
    params: &PrimitiveParams,
) -> Result<Vec<Step>, RefusedGoal> {
    let tool = &tool.as_held(&planner.ik.chain.forward(q_now));
    let mut plan = Plan::new(planner, tool, q_now);
    handover::plan(&mut plan, params)?;
    Ok(plan.steps)
}

/// A primitive's plan as it grows: the stages so far and the arm's joints at their end.
pub(crate) struct Plan<'a> {
    planner: &'a Planner,
    pub tool: &'a ToolUse,
    steps: Vec<Step>,
    q: Vec<f64>,
}

impl<'a> Plan<'a> {
    /// An empty plan of `tool` (as held) from the arm at `q`.
    fn new(planner: &'a Planner, tool: &'a ToolUse, q: &[f64]) -> Self {
        Plan {
            planner,
            tool,
            steps: Vec::new(),
            q: q.to_vec(),
        }
    }

    /// The tcp pose that puts the functional point `dz` above the target's top, moved `along`
    /// the tool's axis from the target's centre.
    fn at(&self, dz: f64, along: f64) -> Isometry3<f64> {
        let c = self.tool.target_centre;
        let a = self.tool.tool_axis() * along;
        self.tool.tcp_for(Point3::new(
            c.x + a.x,
            c.y + a.y,
            self.tool.target_top() + dz,
        ))
    }

    /// A joint-space move there.
    pub fn joint(&mut self, stage: Stage, dz: f64, along: f64) -> Result<(), RefusedGoal> {
        let (s, q) = self.planner.joint_to(stage, &self.q, &self.at(dz, along))?;
        self.push(s, q);
        Ok(())
    }

    /// A straight-line move there.
    pub fn line(&mut self, stage: Stage, dz: f64, along: f64) -> Result<(), RefusedGoal> {
        self.line_settled(stage, dz, along, 0.0)
    }

    /// A straight-line move there that rests `settle` s at its goal.
    pub fn line_settled(
        &mut self,
        stage: Stage,
        dz: f64,
        along: f64,
        settle: f64,
    ) -> Result<(), RefusedGoal> {
        let pose = self.at(dz, along);
        self.line_pose_settled(stage, &pose, settle)
    }

    /// A joint-space move to a tcp pose at `speed` of the planning speed.
    pub fn joint_pose_gently(
        &mut self,
        stage: Stage,
        pose: &Isometry3<f64>,
        speed: f64,
    ) -> Result<(), RefusedGoal> {
        let (s, q) = self.planner.joint_to_gently(stage, &self.q, pose, speed)?;
        self.push(s, q);
        Ok(())
    }

    /// A straight-line move to a tcp pose.
    pub fn line_pose(&mut self, stage: Stage, pose: &Isometry3<f64>) -> Result<(), RefusedGoal> {
        self.line_pose_settled(stage, pose, 0.0)
    }

    /// A straight-line move to a tcp pose that rests `settle` s at its goal.
    pub fn line_pose_settled(
        &mut self,
        stage: Stage,
        pose: &Isometry3<f64>,
        settle: f64,
    ) -> Result<(), RefusedGoal> {
        let (s, q) = self.planner.line_to_settled(stage, &self.q, pose, settle)?;
        self.push(s, q);
        Ok(())
    }

    /// The tcp carried through `turn` (an arc about its line).
    pub fn arc(&mut self, stage: Stage, turn: &Turn) -> Result<(), RefusedGoal> {
        let (s, q) = self.planner.arc_to(stage, &self.q, turn)?;
        self.push(s, q);
        Ok(())
    }

    /// Where the plan is now, to come back to with [`Plan::rewind`].
    pub fn checkpoint(&self) -> (usize, Vec<f64>) {
        (self.steps.len(), self.q.clone())
    }

    /// Drops the steps planned since `checkpoint`.
    pub fn rewind(&mut self, checkpoint: &(usize, Vec<f64>)) {
        self.steps.truncate(checkpoint.0);
        self.q.clone_from(&checkpoint.1);
    }

    /// A step that does not move the arm.
    pub fn step(&mut self, step: Step) {
        self.steps.push(step);
    }

    pub fn planner(&self) -> &Planner {
        self.planner
    }

    /// The tcp pose at the end of the plan so far.
    pub fn tcp(&self) -> Isometry3<f64> {
        self.planner.ik.chain.forward(&self.q)
    }

    fn push(&mut self, step: Step, q: Vec<f64>) {
        self.steps.push(step);
        self.q = q;
    }
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::*;
    use affgrasp_core::robot::RobotModel;

    use crate::config::Config;

    const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/affgrasp_arm.urdf");
    pub(crate) const HOME: [f64; 6] = [0.0, 0.2, 1.6, 0.0, 1.34, 0.0];

    pub(crate) fn planner() -> Planner {
        let args = affgrasp_cell::ros_args::RosArgs {
            params: vec![("urdf_path".into(), URDF.into())],
            ..Default::default()
        };
        let cfg: Config = affgrasp_cell::params::load_config(&args, "/primitive_executor")
            .unwrap()
            .0;
        Planner::new(RobotModel::from_file(URDF).unwrap(), cfg).unwrap()
    }

    pub(crate) fn top_grasp(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
        )
    }

    /// A hammer lying along +x on the table: handle grasped at x = 0.42, the head's visible top
    /// 11 cm further at 27 mm high; a board with a nail whose top is at 47 mm.
    pub(crate) fn hammer(grasp: Isometry3<f64>) -> ToolUse {
        ToolUse {
            grasp,
            functional_point: Point3::new(0.53, 0.14, 0.027),
            graspable_point: Point3::new(0.37, 0.14, 0.026),
            target_centre: Point3::new(0.55, -0.08, 0.0235),
            target_size: Vector3::new(0.18, 0.13, 0.047),
            reach: None,
        }
    }

    pub(crate) fn last_q(steps: &[Step]) -> Vec<f64> {
        steps
            .iter()
            .rev()
            .find_map(|s| match s {
                Step::Move { trajectory, .. } => trajectory.last_positions().map(<[f64]>::to_vec),
                _ => None,
            })
            .unwrap()
    }
}

#[cfg(test)]
mod tests {
    use super::test_support::*;
    use super::*;

    #[test]
    fn a_resumed_primitive_makes_the_strikes_and_strokes_not_yet_made_and_at_least_one() {
        let p = PrimitiveParams::default();
        let (strike, saw, raise) = (Stage::Strike, Stage::Saw, Stage::Raise);
        assert_eq!(p.resumed(&[]), p);
        let r = p.resumed(&[Stage::MoveAboveTarget, strike, raise, strike]);
        assert_eq!((r.strikes, r.strokes), (p.strikes - 2, p.strokes));
        // a stroke is there and back: half of one is not made
        let r = p.resumed(&[Stage::LowerOntoTarget, saw, saw, saw]);
        assert_eq!((r.strikes, r.strokes), (p.strikes, p.strokes - 1));
        let all = vec![strike; p.strikes + 2];
        assert_eq!(p.resumed(&all).strikes, 1);
        assert_eq!(p.resumed(&vec![saw; 2 * p.strokes]).strokes, 1);
        // nothing else changes
        let r = p.resumed(&[strike]);
        assert_eq!(
            PrimitiveParams {
                strikes: p.strikes,
                ..r
            },
            p
        );
    }

    #[test]
    fn the_verb_picks_the_motion_and_is_refused_where_no_primitive_does_what_it_asks() {
        for (affordance, verb, motion) in [
            (Affordance::Support, "slide", Motion::Support),
            (Affordance::Support, "lift", Motion::Support),
            (Affordance::Support, "flip", Motion::Flip),
            (Affordance::Support, "Turn over", Motion::Flip),
            (Affordance::Cut, "cut", Motion::Cut),
            (Affordance::Contain, "pour", Motion::Pour),
        ] {
            assert_eq!(Motion::of(affordance, verb).ok(), Some(motion), "{verb}");
        }
        for m in [
            Motion::Cut,
            Motion::Pound,
            Motion::Pour,
            Motion::Support,
            Motion::Flip,
        ] {
            assert_eq!(
                Motion::of(m.affordance(), "use")
                    .ok()
                    .map(Motion::affordance),
                Some(m.affordance())
            );
        }
        for verb in ["spread", "Dig"] {
            let e = Motion::of(Affordance::Support, verb).unwrap_err();
            assert!(
                matches!(&e, RefusedGoal::VerbNotPlanned { verb: v, .. } if *v == verb.to_lowercase()),
                "{e:?}"
            );
            assert!(e.to_string().contains("slide"), "{e}");
        }
        assert!(matches!(
            Motion::of(Affordance::Stick, "skewer"),
            Err(RefusedGoal::NoPrimitive(Affordance::Stick))
        ));
    }

    #[test]
    fn the_held_grasp_is_the_one_the_arm_has() {
        let g = top_grasp(0.42, 0.13, 0.019, 0.0);
        let flipped = g * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), PI);
        let lifted = |p: &Isometry3<f64>| Translation3::new(0.0, 0.0, 0.1) * p;
        let tool = hammer(g);
        assert_eq!(tool.as_held(&lifted(&g)).grasp, g);
        let held = tool.as_held(&lifted(&flipped));
        assert!(held.grasp.rotation.angle_to(&flipped.rotation) < 1e-9);
        // The functional point is where it was at the grasp, in either description.
        assert!(
            (held.grasp.inverse() * tool.functional_point
                - flipped.inverse() * tool.functional_point)
                .norm()
                < 1e-12
        );
    }
}

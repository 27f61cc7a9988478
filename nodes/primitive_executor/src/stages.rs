//! Motion primitives as named stages ("open gripper", "move to pre-grasp", "approach", "close
//! gripper", "lift", "hold", ...; [`Stage`]). A whole primitive is planned and every trajectory checked
//! against the limits before anything moves; a goal that cannot be planned is refused.

use affgrasp_core::robot::{JointLimits, RobotError, RobotModel};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use crate::body::{Body, BodyError, BodyLimits, HeldTool};
use crate::config::Config;
use crate::kinematics::IkSolver;
use crate::scene::Scene;
use crate::status::Stage;
use crate::trajectory::{
    arc_move, cartesian_move, check, MotionLimits, PlanError, Trajectory, TrajectoryPoint, Turn,
    Workspace,
};

#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// A checked joint trajectory of the arm.
    Move {
        stage: Stage,
        trajectory: Trajectory,
    },
    /// Gripper to an opening width (m) with a force limit (N). `expect_object`: a close that
    /// must end holding something.
    Gripper {
        stage: Stage,
        width: f64,
        effort: f64,
        expect_object: bool,
    },
    /// Keep still for a while (s of sim time), checking the grasp holds when `holding`.
    Hold {
        stage: Stage,
        seconds: f64,
        holding: bool,
    },
    /// Keep still, holding, until the arm feels a touch: the outside force on the tcp, read from
    /// the joint efforts, changes by more than `threshold` (N) from the start; at most `timeout` s.
    WaitForTouch {
        stage: Stage,
        timeout: f64,
        threshold: f64,
    },
}

impl Step {
    pub fn stage(&self) -> Stage {
        match self {
            Step::Move { stage, .. }
            | Step::Gripper { stage, .. }
            | Step::Hold { stage, .. }
            | Step::WaitForTouch { stage, .. } => *stage,
        }
    }
}

#[derive(Debug, Error)]
pub enum RefusedGoal {
    #[error("{stage}: {source}")]
    Plan { stage: Stage, source: PlanError },
    #[error("grasp pose is in frame `{0}`, which is not fixed to the base in the URDF")]
    UnknownFrame(String),
    #[error("goal pose has a non-finite value or a zero quaternion")]
    BadPose,
    #[error("the tool's box from the detector has a non-finite value or a negative size")]
    BadToolBox,
    #[error("the gripper cannot open to {want:.3} m (at most {max:.3} m)")]
    GripperWidth { want: f64, max: f64 },
    #[error("there is no `{0}` primitive yet (cut, pound, pour and support work)")]
    NoPrimitive(affgrasp_core::task::Affordance),
    #[error(
        "`{verb}` is not planned yet: the `{affordance}` primitive slides the blade under the \
         target and lifts it, or turns it over (say \"slide the spatula under the pancake\" or \
         \"flip the pancake\")"
    )]
    VerbNotPlanned {
        verb: String,
        affordance: affgrasp_core::task::Affordance,
    },
}

/// Why a planner cannot be made for a URDF.
#[derive(Debug, Error)]
pub enum PlannerError {
    #[error(transparent)]
    Robot(#[from] RobotError),
    #[error(transparent)]
    Body(#[from] BodyError),
}

/// Plans primitives for the arm of one URDF.
#[derive(Debug, Clone)]
pub struct Planner {
    pub robot: RobotModel,
    pub ik: IkSolver,
    pub limits: MotionLimits,
    pub gripper_limits: JointLimits,
    pub config: Config,
}

impl Planner {
    pub fn new(robot: RobotModel, config: Config) -> Result<Self, PlannerError> {
        let chain = robot.chain(&config.base_link, &config.tip_link)?;
        let joints = chain.limits();
        let gripper_limits = robot
            .joint(&config.gripper_joint)
            .and_then(|j| j.limits)
            .ok_or_else(|| {
                RobotError::UnknownLink(format!("gripper joint {}", config.gripper_joint))
            })?;
        let limits = MotionLimits {
            joints,
            velocity_scale: config.velocity_scale,
            acceleration: config.acceleration,
            max_acceleration: config.acceleration_limit,
            workspace: Workspace {
                min: Point3::from(config.workspace_min),
                max: Point3::from(config.workspace_max),
            },
            body: Body::new(&robot, &chain, &config.gripper_joint)?,
            body_limits: BodyLimits {
                cell_min: Point3::from(config.cell_min),
                cell_max: Point3::from(config.cell_max),
                arm_clearance: config.arm_clearance,
                gripper_clearance: config.gripper_clearance,
                tool_clearance: config.tool_clearance,
            },
            held: None,
            scene: None,
        };
        Ok(Planner {
            ik: IkSolver::new(chain),
            robot,
            limits,
            gripper_limits,
            config,
        })
    }

    /// This planner for the arm holding `tool`: every trajectory it plans is also checked with
    /// the tool's points.
    pub fn holding(&self, tool: HeldTool) -> Planner {
        let mut p = self.clone();
        p.limits.held = Some(tool);
        p
    }

    /// This planner among `scene`: every trajectory it plans keeps clear of it, going over it
    /// where a joint move would not ([`crate::detour`]).
    pub fn among(&self, scene: Option<Scene>) -> Planner {
        let mut p = self.clone();
        p.limits.scene = scene;
        p
    }

    pub fn joint_names(&self) -> Vec<String> {
        self.ik.chain.joint_names()
    }

    /// A pose given in `frame` expressed in the base frame (frames fixed to the base only).
    pub fn to_base(
        &self,
        frame: &str,
        pose: &Isometry3<f64>,
    ) -> Result<Isometry3<f64>, RefusedGoal> {
        let frame = if frame.is_empty() {
            self.config.base_link.as_str()
        } else {
            frame
        };
        let t = self
            .robot
            .fixed_transform(&self.config.base_link, frame)
            .map_err(|_| RefusedGoal::UnknownFrame(frame.to_string()))?;
        Ok(t * pose)
    }

    fn max_width(&self) -> f64 {
        2.0 * self.gripper_limits.upper
    }

    fn checked(&self, stage: Stage, q0: &[f64], t: Trajectory) -> Result<Step, RefusedGoal> {
        check(&t, q0, &self.ik.chain, &self.limits)
            .map_err(|source| RefusedGoal::Plan { stage, source })?;
        Ok(Step::Move {
            stage,
            trajectory: t,
        })
    }

    pub fn joint_to(
        &self,
        stage: Stage,
        q0: &[f64],
        target: &Isometry3<f64>,
    ) -> Result<(Step, Vec<f64>), RefusedGoal> {
        let q1 = self.ik.solve(target, q0).map_err(|e| RefusedGoal::Plan {
            stage,
            source: e.into(),
        })?;
        let (trajectory, q1) = self.joint_move_clear(stage, q0, &q1, target, &self.limits)?;
        Ok((Step::Move { stage, trajectory }, q1))
    }

    /// [`Planner::joint_to`] at `speed` (0, 1] of the planning velocity and acceleration: a
    /// gentle move for a long tool held off its centre.
    pub fn joint_to_gently(
        &self,
        stage: Stage,
        q0: &[f64],
        target: &Isometry3<f64>,
        speed: f64,
    ) -> Result<(Step, Vec<f64>), RefusedGoal> {
        let q1 = self.ik.solve(target, q0).map_err(|e| RefusedGoal::Plan {
            stage,
            source: e.into(),
        })?;
        let slow = MotionLimits {
            velocity_scale: self.limits.velocity_scale * speed.clamp(1e-3, 1.0),
            acceleration: self.limits.acceleration * speed.clamp(1e-3, 1.0),
            ..self.limits.clone()
        };
        let (trajectory, q1) = self.joint_move_clear(stage, q0, &q1, target, &slow)?;
        Ok((Step::Move { stage, trajectory }, q1))
    }

    pub fn line_to(
        &self,
        stage: Stage,
        q0: &[f64],
        target: &Isometry3<f64>,
    ) -> Result<(Step, Vec<f64>), RefusedGoal> {
        self.line_to_settled(stage, q0, target, 0.0)
    }

    /// [`Planner::line_to`] that ends with the arm kept at the goal for `settle` s (0: not at
    /// all), as one trajectory: its move is done only after the settle, so the arm has arrived
    /// before the next step starts.
    pub fn line_to_settled(
        &self,
        stage: Stage,
        q0: &[f64],
        target: &Isometry3<f64>,
        settle: f64,
    ) -> Result<(Step, Vec<f64>), RefusedGoal> {
        let mut t = cartesian_move(
            &self.ik,
            q0,
            target,
            self.config.cartesian_speed,
            0.005,
            &self.limits,
        )
        .map_err(|source| RefusedGoal::Plan { stage, source })?;
        if let Some(last) = t.points.last().cloned().filter(|_| settle > 0.0) {
            t.points.push(TrajectoryPoint {
                time: last.time + settle,
                velocities: vec![0.0; last.positions.len()],
                positions: last.positions,
            });
        }
        let q1 = t.last_positions().unwrap_or(q0).to_vec();
        Ok((self.checked(stage, q0, t)?, q1))
    }

    /// The tcp carried through `turn` from the arm at `q0` (see [`arc_move`]).
    pub fn arc_to(
        &self,
        stage: Stage,
        q0: &[f64],
        turn: &Turn,
    ) -> Result<(Step, Vec<f64>), RefusedGoal> {
        let t = arc_move(
            &self.ik,
            q0,
            turn,
            self.config.cartesian_speed,
            0.005,
            &self.limits,
        )
        .map_err(|source| RefusedGoal::Plan { stage, source })?;
        let q1 = t.last_positions().unwrap_or(q0).to_vec();
        Ok((self.checked(stage, q0, t)?, q1))
    }

    pub(crate) fn gripper(
        &self,
        stage: Stage,
        width: f64,
        expect_object: bool,
    ) -> Result<Step, RefusedGoal> {
        if width > self.max_width() + 1e-9 || width < 0.0 {
            return Err(RefusedGoal::GripperWidth {
                want: width,
                max: self.max_width(),
            });
        }
        Ok(Step::Gripper {
            stage,
            width,
            effort: self.config.grip_effort.min(self.gripper_limits.effort),
            expect_object,
        })
    }

    /// Pick: open gripper, move to pre-grasp, approach, close gripper, lift, hold.
    /// `grasp` is the tool-centre-point pose at the grasp in the base frame (z = approach).
    /// A parallel-jaw grasp is the same grasp turned half a turn about its approach axis: both
    /// are tried, the one that plans with the least wrist rotation wins.
    pub fn plan_pick(
        &self,
        q_now: &[f64],
        grasp: &Isometry3<f64>,
    ) -> Result<Vec<Step>, RefusedGoal> {
        finite_pose(grasp)?;
        let flipped =
            grasp * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        let mut best: Option<(f64, Vec<Step>)> = None;
        let mut first_err = None;
        for g in [*grasp, flipped] {
            match self.plan_pick_once(q_now, &g) {
                Ok(steps) => {
                    let cost = motion_cost(&steps);
                    if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                        best = Some((cost, steps));
                    }
                }
                // Report the variant that got furthest: a limit hit says more than an IK miss.
                Err(e) => match (&first_err, &e) {
                    (None, _)
                    | (
                        Some(RefusedGoal::Plan {
                            source: PlanError::Ik(_),
                            ..
                        }),
                        RefusedGoal::Plan { .. },
                    ) => first_err = Some(e),
                    _ => {}
                },
            }
        }
        match (best, first_err) {
            (Some((_, steps)), _) => Ok(steps),
            (None, Some(e)) => Err(e),
            (None, None) => Err(RefusedGoal::BadPose),
        }
    }

    fn plan_pick_once(
        &self,
        q_now: &[f64],
        grasp: &Isometry3<f64>,
    ) -> Result<Vec<Step>, RefusedGoal> {
        let approach_axis = grasp.rotation * Vector3::z();
        let pre = Translation3::from(-approach_axis * self.config.approach_distance) * grasp;
        let lifted = Translation3::new(0.0, 0.0, self.config.lift_height) * grasp;
        let mut steps =
            vec![self.gripper(Stage::OpenGripper, self.config.gripper_open_width, false)?];
        let (s, q) = self.joint_to(Stage::MoveToPreGrasp, q_now, &pre)?;
        steps.push(s);
        let (s, q) = self.line_to(Stage::Approach, &q, grasp)?;
        steps.push(s);
        steps.push(self.gripper(Stage::CloseGripper, 0.0, true)?);
        let (s, _) = self.line_to(Stage::Lift, &q, &lifted)?;
        steps.push(s);
        steps.push(Step::Hold {
            stage: Stage::Hold,
            seconds: self.config.hold_s,
            holding: true,
        });
        Ok(steps)
    }

    /// After a grasp that missed or slipped, from the arm at `q_now`: open the gripper, then
    /// retreat back along the gripper's approach axis by `approach_distance`.
    pub fn plan_recovery(&self, q_now: &[f64]) -> Result<Vec<Step>, RefusedGoal> {
        let tcp = self.ik.chain.forward(q_now);
        let back =
            Translation3::from(-(tcp.rotation * Vector3::z()) * self.config.approach_distance);
        let (retreat, _) = self.line_to(Stage::Retreat, q_now, &(back * tcp))?;
        Ok(vec![
            self.gripper(Stage::OpenGripper, self.config.gripper_open_width, false)?,
            retreat,
        ])
    }

    /// Place: move above the place pose, lower, open gripper, retreat.
    pub fn plan_place(
        &self,
        q_now: &[f64],
        place: &Isometry3<f64>,
    ) -> Result<Vec<Step>, RefusedGoal> {
        finite_pose(place)?;
        let above = Translation3::new(0.0, 0.0, self.config.lift_height) * place;
        let (s1, q) = self.joint_to(Stage::MoveAbovePlace, q_now, &above)?;
        let (s2, q) = self.line_to(Stage::Lower, &q, place)?;
        let (s3, _) = self.line_to(Stage::Retreat, &q, &above)?;
        Ok(vec![
            s1,
            s2,
            self.gripper(Stage::OpenGripper, self.config.gripper_open_width, false)?,
            s3,
        ])
    }
}

/// A goal pose with a non-finite value (or from a zero quaternion, which normalises to NaN).
fn finite_pose(pose: &Isometry3<f64>) -> Result<(), RefusedGoal> {
    if pose.translation.vector.iter().all(|v| v.is_finite())
        && pose.rotation.coords.iter().all(|v| v.is_finite())
    {
        Ok(())
    } else {
        Err(RefusedGoal::BadPose)
    }
}

/// Total joint travel of the moves, used to prefer the grasp variant with less wrist rotation.
fn motion_cost(steps: &[Step]) -> f64 {
    let mut cost = 0.0;
    let mut prev: Option<Vec<f64>> = None;
    for s in steps {
        if let Step::Move { trajectory, .. } = s {
            for p in &trajectory.points {
                if let Some(q) = &prev {
                    cost += q
                        .iter()
                        .zip(&p.positions)
                        .map(|(a, b)| (a - b).abs())
                        .sum::<f64>();
                }
                prev = Some(p.positions.clone());
            }
        }
    }
    cost
}

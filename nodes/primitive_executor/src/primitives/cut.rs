//! Cut (knife, scissors): from above the target, the blade's centre down onto the target's top
//! and pressing into it, sawing strokes along the blade, then up again.

use super::{Plan, PrimitiveParams};
use crate::stages::RefusedGoal;
use crate::status::Stage;

pub(crate) fn plan(plan: &mut Plan<'_>, params: &PrimitiveParams) -> Result<(), RefusedGoal> {
    plan.line(Stage::LowerOntoTarget, -params.press, 0.0)?;
    for _ in 0..params.strokes {
        plan.line(Stage::Saw, -params.press, params.stroke)?;
        plan.line(Stage::Saw, -params.press, -params.stroke)?;
    }
    plan.line(Stage::Raise, params.hover, 0.0)
}

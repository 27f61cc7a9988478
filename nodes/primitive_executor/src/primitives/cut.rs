//! Cut (knife, scissors): from above the target, the blade's underside down onto the target's
//! top and a little into it, sawing strokes along the blade, then up again.
//!
//! The tool is rigid and the arm stiff: whatever the blade is driven past the contact presses
//! the tool's weight off the fingers and turns it in them, so the press is a few millimetres.

use super::{Plan, PrimitiveParams};
use crate::stages::RefusedGoal;
use crate::status::Stage;

pub(crate) fn plan(plan: &mut Plan<'_>, params: &PrimitiveParams) -> Result<(), RefusedGoal> {
    // The functional point is the blade's visible top: its underside is its depth below.
    let edge = plan.tool.functional_depth() - params.press;
    plan.line(Stage::LowerOntoTarget, edge, 0.0)?;
    for _ in 0..params.strokes {
        plan.line(Stage::Saw, edge, params.stroke)?;
        plan.line(Stage::Saw, edge, -params.stroke)?;
    }
    plan.line(Stage::Raise, params.hover, 0.0)
}

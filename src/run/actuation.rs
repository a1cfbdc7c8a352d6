//! The actuation test a controller needs: every coordinate must be drivable by some muscle or
//! actuator (`model::actuators::undriven_coordinates` at the model's default pose).
//! `validate` and the runs that need the controller (simulate, compare, studies) call it;
//! import, inspect and static optimisation do not need it.

use crate::error::{Result, SinewError};
use crate::model::actuators::undriven_coordinates;
use crate::problem::Problem;

/// `Ok` when every coordinate of `p` can be driven at its default pose; otherwise an error
/// naming the coordinates nothing drives and how to add actuators for them.
pub fn check_actuated(p: &Problem) -> Result<()> {
    let undriven = undriven_coordinates(&p.model, &p.actuators, &p.default_q);
    if undriven.is_empty() {
        return Ok(());
    }
    let names = p.model.tree.coordinate_names();
    let list: Vec<&str> = undriven.iter().map(|&i| names[i].as_str()).collect();
    let what = if p.actuators.is_empty() { "no muscle" } else { "no muscle or actuator" };
    Err(SinewError::Infeasible {
        context: format!("{}: the controller", p.path.display()),
        reason: format!(
            "the model is under-actuated: {what} can drive {} {} at the default pose (a rank test of the actuation map: \
             the muscles' moment arms and the actuators' generalized-force directions span no generalized force on {}). \
             Add actuators for {}: residual or reserve actuators in the problem's `actuators` list (`CoordinateActuator`s, \
             as in an OpenSim actuator file)",
            if list.len() == 1 { "coordinate" } else { "coordinates" },
            list.join(", "),
            if list.len() == 1 { "it" } else { "them" },
            if list.len() == 1 { "it" } else { "them" },
        ),
    })
}

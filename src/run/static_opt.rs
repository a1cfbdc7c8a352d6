//! Static optimisation along a problem's motion reference, as OpenSim's StaticOptimization
//! (the algorithm is [`crate::static_opt::along`]).

use crate::error::{Result, SinewError};
use crate::problem::Problem;
use crate::static_opt::along::{static_opt_along_until, MotionStaticOpt, MotionStaticOptSettings};

/// Static optimisation at every frame of `p`'s motion reference, with its muscles and its
/// actuators (residuals, reserves), under the problem's loads (its `loads` and ExternalLoads:
/// the muscles and actuators balance `τ_ID − τ_ext`); an error when the problem's reference is
/// not a motion.
pub fn static_optimization(p: &Problem, settings: &MotionStaticOptSettings) -> Result<MotionStaticOpt> {
    Ok(static_optimization_until(p, settings, &|| false)?.expect("a run nobody stops finishes"))
}

/// [`static_optimization`], stopped (`Ok(None)`) when `stop` says so (asked before every frame).
pub fn static_optimization_until(
    p: &Problem,
    settings: &MotionStaticOptSettings,
    stop: &dyn Fn() -> bool,
) -> Result<Option<MotionStaticOpt>> {
    let Some(m) = p.reference.motion() else {
        return Err(SinewError::Invalid {
            path: p.path.clone(),
            field: "reference".into(),
            reason: "is not a motion: static optimisation runs along a measured motion (give one with --motion)".into(),
        });
    };
    Ok(static_opt_along_until(&p.model, &p.actuators, &p.loads, m, settings, stop))
}

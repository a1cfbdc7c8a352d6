//! OpenSim `Function` elements as [`FunctionSpec`]s: `LinearFunction`, `Constant`,
//! `SimmSpline`, `NaturalCubicSpline` (which OpenSim 4.6 reads as a `SimmSpline`),
//! `PiecewiseLinearFunction`, `PolynomialFunction` (coefficients highest power first, as
//! OpenSim's) and `MultiplierFunction` (a chain of them read without recursion, as one
//! factor).

use super::xml::{child, elements, Node};
use super::Reader;
use crate::error::Result;
use crate::model::{CoordinateFunction, FunctionSpec};

const SUPPORTED: &str = "LinearFunction, Constant, SimmSpline, NaturalCubicSpline, PiecewiseLinearFunction, PolynomialFunction, MultiplierFunction";

impl Reader<'_> {
    /// A function element as a spec.
    pub(super) fn function(&self, f: Node) -> Result<FunctionSpec> {
        // Multipliers around the function: one factor.
        let mut scale = 1.0;
        let mut scaled = false;
        let mut f = f;
        while f.has_tag("MultiplierFunction") {
            scale *= self.number(f, "scale", Some(1.0))?;
            scaled = true;
            f = child(f, "function")
                .and_then(|w| elements(w).next())
                .ok_or_else(|| self.err(f, "a MultiplierFunction needs a <function>"))?;
        }
        let spec = match f.tag() {
            "LinearFunction" => match super::xml::text(f, "coefficients") {
                None => FunctionSpec::Linear { slope: 1.0, intercept: 0.0 },
                Some(_) => {
                    let c = self.numbers(f, "coefficients", Some(2))?;
                    FunctionSpec::Linear { slope: c[0], intercept: c[1] }
                }
            },
            "Constant" => FunctionSpec::Constant { value: self.number(f, "value", Some(0.0))? },
            "SimmSpline" | "NaturalCubicSpline" | "PiecewiseLinearFunction" => {
                let x = self.numbers(f, "x", None)?;
                let y = self.numbers(f, "y", None)?;
                let spec = if f.has_tag("PiecewiseLinearFunction") {
                    FunctionSpec::PiecewiseLinear { x, y }
                } else {
                    // OpenSim 4.6 registers `NaturalCubicSpline` as a `SimmSpline`.
                    FunctionSpec::SimmSpline { x, y }
                };
                CoordinateFunction::from_spec(&spec).map_err(|why| self.err(f, why))?;
                spec
            }
            "PolynomialFunction" => match super::xml::text(f, "coefficients") {
                // OpenSim's default coefficients: [1].
                None => FunctionSpec::Polynomial { coefficients: vec![1.0] },
                Some(_) => FunctionSpec::Polynomial { coefficients: self.numbers(f, "coefficients", None)? },
            },
            other => return Err(self.err(f, format!("unsupported function `{other}` (supported: {SUPPORTED})"))),
        };
        Ok(if scaled { FunctionSpec::Multiplier { scale, function: Box::new(spec) } } else { spec })
    }

    /// The single function child of a property element (e.g. `<x_location>`).
    pub(super) fn function_in(&self, prop: Node) -> Result<FunctionSpec> {
        let f = elements(prop).next().ok_or_else(|| self.err(prop, "needs a function element"))?;
        self.function(f)
    }
}

//! OpenSim actuator files (`<OpenSimDocument><ForceSet><objects>…`, the reserve and residual
//! actuators of OpenSim's tools, e.g. gait10dof18musc's `gait10dof_Reserve_Actuators.xml`)
//! read into the problem file's [`ActuatorSpec`]s, with OpenSim's defaults.

use super::xml::{child, objects, path_of};
use super::{parse_xml, ImportOptions, Reader};
use crate::error::Result;
use crate::io::actuators::ActuatorSpec;
use std::path::Path;

/// The actuators of an OpenSim actuator file.
#[derive(Clone, Debug, Default)]
pub struct ActuatorFile {
    /// The actuators OpenSim applies, in file order.
    pub actuators: Vec<ActuatorSpec>,
    /// Actuators OpenSim does not apply (`appliesForce` false, OpenSim 3's `isDisabled`
    /// true), left out: XML path and class.
    pub disabled: Vec<String>,
    /// Values read the way OpenSim reads them although they look like a mistake.
    pub warnings: Vec<String>,
}

/// Read an OpenSim actuator file. Errors name the file, the element's XML path
/// (`ForceSet/objects/PointActuator[FX]`) and the reason; an element that is not a
/// `CoordinateActuator`, `PointActuator` or `TorqueActuator` is an error. Body and coordinate
/// names are checked when the actuators are validated against a model
/// ([`crate::io::actuators::validate`]).
pub fn read_actuator_file(path: &Path) -> Result<ActuatorFile> {
    let text = crate::io::read_text(path)?;
    let doc = parse_xml(&text, path)?;
    let options = ImportOptions::default();
    let mut r = Reader::new(path, &options);
    let root = doc.root();
    if !root.has_tag("OpenSimDocument") {
        return Err(r.err(root, format!("expected <OpenSimDocument>, found <{}>", root.tag())));
    }
    let set = child(root, "ForceSet").ok_or_else(|| r.err(root, "no <ForceSet> element"))?;
    let mut out = ActuatorFile::default();
    for f in objects(Some(set)) {
        if !r.applies_force(f) {
            out.disabled.push(format!("{} ({})", path_of(f), f.tag()));
            continue;
        }
        out.actuators.push(r.actuator(f)?);
    }
    out.warnings = r.summary.warnings;
    Ok(out)
}

//! The files of `sinew inverse-dynamics`: `inverse_dynamics.sto` as OpenSim's
//! InverseDynamicsTool writes it ("Inverse Dynamics Generalized Forces", `inDegrees=no`,
//! `<coordinate>_moment` in N·m and `<coordinate>_force` in N, in OpenSim's multibody-tree
//! order) and `inverse_dynamics.png` (one panel per column).

use crate::dynamics::InverseDynamics;
use crate::error::Result;
use crate::io::table::{write_table, TableKind};
use crate::model::Model;
use crate::report::inverse_dynamics::columns;
use std::path::Path;

/// The generalized forces written by `sinew inverse-dynamics`.
pub const INVERSE_DYNAMICS_STO: &str = "inverse_dynamics.sto";
/// Its figure.
pub const INVERSE_DYNAMICS_PNG: &str = "inverse_dynamics.png";
/// OpenSim's name of the table.
pub const TABLE_NAME: &str = "Inverse Dynamics Generalized Forces";

/// Write `id` of `model` as `path` (OpenSim's columns and order).
pub fn write_sto(path: &Path, model: &Model, id: &InverseDynamics) -> Result<()> {
    let cols = columns(model);
    let labels: Vec<String> = cols.iter().map(|(_, l)| l.clone()).collect();
    let rows: Vec<Vec<f64>> =
        id.generalized_force.iter().map(|row| cols.iter().map(|(c, _)| row[*c]).collect()).collect();
    write_table(path, TABLE_NAME, TableKind::Storage, &labels, &id.time, &rows)
}

/// The figure of every column over time, written to `path`.
#[cfg(feature = "plots")]
pub fn figure(path: &Path, title: &str, model: &Model, id: &InverseDynamics) -> Result<()> {
    use crate::output::plot::{line_panels, LineStyle, Panel, Series};
    let panels: Vec<Panel> = columns(model)
        .into_iter()
        .map(|(c, label)| Panel {
            y_label: if label.ends_with("_force") { "N".into() } else { "N·m".into() },
            series: vec![Series {
                label: label.clone(),
                points: id.time.iter().zip(&id.generalized_force).map(|(t, row)| (*t, row[c])).collect(),
                style: LineStyle::Solid,
            }],
            title: label,
            log_y: false,
        })
        .collect();
    line_panels(path, title, "time (s)", &panels, 2).map_err(|e| crate::SinewError::Io {
        path: e.path.clone(),
        action: "plot",
        source: std::io::Error::other(e.reason),
    })
}

//! OpenSim's `ExternalLoads` files (gait.md §2): the XML read into `external_force` load specs
//! ([`LoadSpec::ExternalForce`]), and an `external_force` validated into the core
//! [`ExternalForce`] with its data.
//!
//! What OpenSim 4 does and this reader reproduces (opensim-core `ExternalLoads.cpp`,
//! `ExternalForce.cpp`; measured with OpenSim 4.6 on the tutorial files, /work/oracle/NOTES.md):
//!
//! * each `<ExternalForce>` of `<objects>` names `applied_to_body`, `force_expressed_in_body`
//!   and `point_expressed_in_body` (default `ground`) and three identifiers; an identifier
//!   selects the data columns whose labels **start with** it, in file order, and must select
//!   exactly three (`ground_force_v` → `ground_force_vx`, `_vy`, `_vz`; `ground_force` matches
//!   six and is an error); a blank or `Unassigned` identifier switches that part off;
//! * `appliesForce` false (OpenSim 4) or `isDisabled` true (OpenSim 3) switch a force off;
//!   `data_source_name` is not used (the ExternalLoads' `datafile` supplies every force);
//! * the `datafile` is looked for next to the problem file first (OpenSim's tools look in their
//!   setup file's folder, where they run) and then next to the XML; a note says when the first
//!   hides a different file of the same name next to the XML;
//! * `external_loads_model_kinematics_file` and `lowpass_cutoff_frequency_for_load_kinematics`
//!   are ignored by OpenSim 4, and here: a note says so when they are set;
//! * files are taken as written, quirks included: gait2392's `foot_floor_loads.xml` gives the
//!   right foot the `left_foot_torque_` columns, and OpenSim applies them to both feet.
//!
//! Every error names the file, the XML element (`ExternalLoads[WalkingGRF]/objects/
//! ExternalForce[right]/force_identifier`) or the load field, the column and the reason.

use super::loads::LoadSpec;
use super::osim::xml::{child, elements, name, path_of, text, Document};
use super::table::{read_table, Table};
use crate::error::{Result, SinewError};
use crate::math::filter::TableGrid;
use crate::math::Lowpass;
use crate::model::loads::{DataFrame, ExternalForce, LoadKind, TimeSeries};
use crate::model::Tree;
use std::path::{Path, PathBuf};

/// The identifier value that switches a part of an `ExternalForce` off (besides blank).
pub const UNASSIGNED: &str = "Unassigned";

/// An ExternalLoads file read: one spec per active `ExternalForce`, with the XML element it
/// came from (for errors), and notes for the user.
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalLoadsFile {
    /// The XML file.
    pub path: PathBuf,
    /// `(element path, spec)` per active force, in file order.
    pub forces: Vec<(String, LoadSpec)>,
    /// What was ignored or switched off, and where the data file was found (one line each).
    pub notes: Vec<String>,
}

/// Where a spec came from: the file and the field (or XML element) prefix errors name.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SpecSite<'a> {
    /// The file (a problem file or an ExternalLoads XML).
    pub path: &'a Path,
    /// The field or element, e.g. `loads[2]` or `ExternalLoads/objects/ExternalForce[right]`.
    pub at: &'a str,
    /// `/` between an element and its child (XML), `.` between fields (JSON).
    pub sep: char,
}

impl SpecSite<'_> {
    fn err(&self, field: &str, reason: impl Into<String>) -> SinewError {
        let field = if field.is_empty() { self.at.to_string() } else { format!("{}{}{field}", self.at, self.sep) };
        SinewError::Invalid { path: self.path.to_path_buf(), field, reason: reason.into() }
    }
}

/// Read the ExternalLoads XML at `xml`; `problem_dir` is where the data file is looked for
/// first (the problem file's folder).
pub fn read_external_loads(xml: &Path, problem_dir: &Path) -> Result<ExternalLoadsFile> {
    let text_of = crate::io::read_text(xml)?;
    let doc = Document::parse(&text_of).map_err(|e| SinewError::Parse {
        path: xml.to_path_buf(),
        field: "OpenSimDocument".into(),
        reason: format!("not well-formed XML: {e}"),
    })?;
    let bad = |field: String, reason: String| SinewError::Invalid { path: xml.to_path_buf(), field, reason };
    let root = doc.root();
    let loads = if root.has_tag("ExternalLoads") { Some(root) } else { child(root, "ExternalLoads") };
    let Some(loads) = loads else {
        return Err(bad(root.tag().into(), "no <ExternalLoads> element (is this an ExternalLoads file?)".into()));
    };
    let here = path_of(loads);
    let mut notes = Vec::new();
    for legacy in ["external_loads_model_kinematics_file", "lowpass_cutoff_frequency_for_load_kinematics"] {
        if let Some(v) = text(loads, legacy).filter(|v| !v.is_empty() && *v != UNASSIGNED && *v != "-1") {
            notes.push(format!(
                "note: {}: {here}/{legacy} = `{v}` is ignored (OpenSim 4 ignores it too: the loads are applied as \
                 measured, at the model's posture)",
                xml.display()
            ));
        }
    }
    let data_file = locate_data_file(xml, &here, text(loads, "datafile").unwrap_or(""), problem_dir, &mut notes)?;
    let mut forces = Vec::new();
    for f in child(loads, "objects").into_iter().flat_map(elements) {
        let at = path_of(f);
        if !f.has_tag("ExternalForce") {
            return Err(bad(at, format!("`{}` is not supported (only ExternalForce)", f.tag())));
        }
        let off = text(f, "appliesForce").is_some_and(|v| v.eq_ignore_ascii_case("false"))
            || text(f, "isDisabled").is_some_and(|v| v.eq_ignore_ascii_case("true"));
        if off {
            notes.push(format!("note: {}: {at} is switched off (appliesForce false / isDisabled true)", xml.display()));
            continue;
        }
        let field = |tag: &str| text(f, tag).map(str::to_string);
        let frame = |tag: &str| field(tag).filter(|v| !v.is_empty()).unwrap_or_else(|| "ground".into());
        forces.push((
            at,
            LoadSpec::ExternalForce {
                name: name(f).to_string(),
                known: true,
                applied_to_body: field("applied_to_body").unwrap_or_default(),
                force_expressed_in_body: frame("force_expressed_in_body"),
                point_expressed_in_body: frame("point_expressed_in_body"),
                force_identifier: field("force_identifier"),
                point_identifier: field("point_identifier"),
                torque_identifier: field("torque_identifier"),
                data_file: data_file.clone(),
                lowpass_hz: None,
            },
        ));
    }
    Ok(ExternalLoadsFile { path: xml.to_path_buf(), forces, notes })
}

/// The data file named by `<datafile>`: next to the problem file, else next to the XML.
fn locate_data_file(
    xml: &Path,
    here: &str,
    name: &str,
    problem_dir: &Path,
    notes: &mut Vec<String>,
) -> Result<PathBuf> {
    let field = format!("{here}/datafile");
    if name.is_empty() || name == UNASSIGNED {
        return Err(SinewError::Invalid { path: xml.to_path_buf(), field, reason: "names no data file".into() });
    }
    let xml_dir = xml.parent().unwrap_or(Path::new("."));
    let (first, second) = (problem_dir.join(name), xml_dir.join(name));
    match (first.is_file(), second.is_file()) {
        (true, also) => {
            if also && std::fs::canonicalize(&first).ok() != std::fs::canonicalize(&second).ok() {
                notes.push(format!(
                    "note: {}: the data file {} next to the problem file is used, not {} next to the XML (OpenSim's \
                     tools look in their setup file's folder first)",
                    xml.display(),
                    first.display(),
                    second.display()
                ));
            }
            Ok(absolute(first))
        }
        (false, true) => Ok(absolute(second)),
        (false, false) => Err(SinewError::Invalid {
            path: xml.to_path_buf(),
            field,
            reason: format!("the data file `{name}` is neither at {} nor at {}", first.display(), second.display()),
        }),
    }
}

/// `p` made absolute: a spec's `data_file` is resolved against the problem's folder, which
/// must not prefix a path already found relative to the working directory.
fn absolute(p: PathBuf) -> PathBuf {
    std::path::absolute(&p).unwrap_or(p)
}

/// What an `external_force` needs from the rest of the problem.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoadContext {
    /// The motion's first and last frame (s, its own time), which the data must cover.
    pub window: Option<(f64, f64)>,
    /// The data's time at the run's `t = 0` (s): the motion's first frame.
    pub time_offset_s: f64,
}

/// The fields of an `external_force` spec, borrowed.
pub(crate) struct ExternalForceFields<'a> {
    /// `applied_to_body`.
    pub body: &'a str,
    /// `force_expressed_in_body`.
    pub force_frame: &'a str,
    /// `point_expressed_in_body`.
    pub point_frame: &'a str,
    /// The three identifiers (force, point, torque).
    pub identifiers: [&'a Option<String>; 3],
    /// The data file (absolute, or relative to `dir`).
    pub data_file: &'a Path,
    /// Optional low-pass of the data (Hz).
    pub lowpass_hz: Option<f64>,
}

/// The data tables read so far (two forces of one ExternalLoads share its file), each with
/// the grid its columns are low-passed on, set up once.
#[derive(Debug, Default)]
pub(crate) struct DataTables {
    tables: Vec<Table>,
    /// Per table, its filter grid once a force low-passed some of its columns.
    grids: Vec<Option<TableGrid>>,
    /// Every file read, in order.
    pub files: Vec<PathBuf>,
}

impl DataTables {
    /// The index of the table at `path`, read once.
    fn index(&mut self, path: &Path) -> Result<usize> {
        if let Some(k) = self.tables.iter().position(|t| t.path == path) {
            return Ok(k);
        }
        self.tables.push(read_table(path)?);
        self.grids.push(None);
        self.files.push(path.to_path_buf());
        Ok(self.tables.len() - 1)
    }

    /// Columns `cols` of table `k` as they are, or low-passed by `lowpass` on the table's grid
    /// (one resampling set-up for all the columns of all the forces on the table), with
    /// their times.
    fn series(&mut self, k: usize, cols: &[usize], lowpass: Option<&Lowpass>) -> (Vec<f64>, Vec<Vec<f64>>) {
        let table = &self.tables[k];
        match lowpass {
            None => (table.time.clone(), cols.iter().map(|&c| table.columns[c].clone()).collect()),
            Some(f) => {
                let grid = self.grids[k].get_or_insert_with(|| TableGrid::new(&table.time));
                let raw: Vec<&[f64]> = cols.iter().map(|&c| table.columns[c].as_slice()).collect();
                (grid.time().to_vec(), f.filter_columns(grid, &raw))
            }
        }
    }
}

/// Validate an `external_force` against `tree` into its core form; `dir` anchors a relative
/// data file.
pub(crate) fn validate_external_force(
    spec: &ExternalForceFields,
    tree: &Tree,
    site: &SpecSite,
    dir: &Path,
    ctx: &LoadContext,
    tables: &mut DataTables,
) -> Result<LoadKind> {
    let body_names = || tree.bodies.iter().map(|b| b.name.as_str()).collect::<Vec<_>>().join(", ");
    let body = tree.bodies.iter().position(|b| b.name == spec.body).ok_or_else(|| {
        site.err("applied_to_body", format!("unknown body `{}` (the model's bodies: {})", spec.body, body_names()))
    })?;
    let frame = |field: &str, v: &str| -> Result<DataFrame> {
        if v.is_empty() || v == "ground" {
            return Ok(DataFrame::Ground);
        }
        tree.bodies.iter().position(|b| b.name == v).map(DataFrame::Body).ok_or_else(|| {
            site.err(field, format!("unknown frame `{v}` (`ground` or one of the model's bodies: {})", body_names()))
        })
    };
    let force_frame = frame("force_expressed_in_body", spec.force_frame)?;
    let point_frame = frame("point_expressed_in_body", spec.point_frame)?;
    let [fi, pi, ti] = spec.identifiers.map(active);
    if fi.is_none() && ti.is_none() {
        return Err(site.err(
            "force_identifier",
            "neither a force nor a torque is applied (both identifiers are blank or Unassigned)",
        ));
    }
    if pi.is_some() && fi.is_none() {
        return Err(site.err("point_identifier", "a point is given without a force"));
    }
    let k = tables.index(&dir.join(spec.data_file))?;
    let table = &tables.tables[k];
    check_covers(table, site, ctx)?;
    let lowpass = spec.lowpass_hz.map(Lowpass::new);
    if let Some(f) = &lowpass {
        f.validate_for(min_step(&table.time)).map_err(|e| e.in_file(site.path))?;
    }
    // Each part's three columns (the first part that selects the wrong number is the error),
    // then all of them filtered together.
    let parts = [("force_identifier", fi), ("point_identifier", pi), ("torque_identifier", ti)];
    let mut hits: Vec<[usize; 3]> = Vec::with_capacity(parts.len());
    for (field, id) in parts {
        if let Some(id) = id {
            hits.push(columns(table, site, field, id)?);
        }
    }
    let (time, cols) = tables.series(k, hits.as_flattened(), lowpass.as_ref());
    let mut series = cols.into_iter().map(|c| TimeSeries::new(time.clone(), c));
    let mut part = |id: Option<&str>| -> Option<Box<[TimeSeries; 3]>> {
        id.map(|_| Box::new(std::array::from_fn(|_| series.next().expect("three series per part"))))
    };
    let force = part(fi);
    let point = part(pi);
    let torque = part(ti);
    Ok(LoadKind::ExternalForce(Box::new(ExternalForce {
        body,
        force_frame,
        point_frame,
        force,
        point,
        torque,
        time_offset_s: ctx.time_offset_s,
    })))
}

/// An identifier that is set: not absent, blank or `Unassigned`.
fn active(id: &Option<String>) -> Option<&str> {
    id.as_deref().map(str::trim).filter(|v| !v.is_empty() && *v != UNASSIGNED)
}

/// The data must cover the motion's frames.
fn check_covers(table: &Table, site: &SpecSite, ctx: &LoadContext) -> Result<()> {
    let Some((a, b)) = ctx.window else { return Ok(()) };
    let (first, last) = (table.time[0], table.time[table.time.len() - 1]);
    // Printed times: a frame may lie a rounding error outside the data, and OpenSim's filter
    // puts the frames of a motion whose time step is printed to 8 digits on its own grid (the
    // walk of gait10dof18musc starts at −5e-7 s): half a data sample outside is within the
    // data (the spline's end), as OpenSim, which does not check, evaluates it.
    let sample_s = (last - first) / (table.time.len().max(2) - 1) as f64;
    let slack = (1e-9 * (1.0 + b.abs())).max(0.5 * sample_s);
    if a < first - slack || b > last + slack {
        return Err(site.err(
            "data_file",
            format!(
                "{}: the data span {first} … {last} s, shorter than the motion's frames {a} … {b} s",
                table.path.display()
            ),
        ));
    }
    Ok(())
}

/// The three columns whose labels start with `id`, in file order (OpenSim's prefix rule).
fn columns(table: &Table, site: &SpecSite, field: &str, id: &str) -> Result<[usize; 3]> {
    let hits: Vec<usize> = (0..table.labels.len()).filter(|k| table.labels[*k].starts_with(id)).collect();
    match hits[..] {
        [a, b, c] => Ok([a, b, c]),
        _ => {
            let found = if hits.is_empty() {
                "none".to_string()
            } else {
                hits.iter().map(|k| table.labels[*k].as_str()).collect::<Vec<_>>().join(", ")
            };
            Err(site.err(
                field,
                format!(
                    "`{id}` must select exactly 3 columns of {} by prefix (as OpenSim's ExternalForce), found {}: {found}",
                    table.path.display(),
                    hits.len()
                ),
            ))
        }
    }
}

/// The smallest step between consecutive times (s).
fn min_step(t: &[f64]) -> f64 {
    t.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min)
}

//! The `loads` list of a problem file (serde types) and its validation into [`Loads`].
//! Every error names the file, the field (`loads[i].stiffness_n_m`, …) and the reason.

pub(crate) use super::external_loads::LoadContext;
use super::external_loads::{validate_external_force, DataTables, ExternalForceFields, ExternalLoadsFile, SpecSite};
use super::table::read_named_columns;
use crate::error::{Result, SinewError};
use crate::model::loads::{CoordinateLimit, ForceSource, Load, LoadKind, Loads, TorqueSource};
use crate::model::Tree;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}

/// A scalar (`k I`) or a square matrix given as a list of rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum MatrixSpec {
    /// `k I`.
    Scalar(f64),
    /// Rows.
    Rows(Vec<Vec<f64>>),
}

/// One load as written in the problem file (`"kind": …`). Every kind has a unique `name`
/// and `known` (default true: the controller's model includes it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LoadSpec {
    /// A drive on the joints: constant `torque_nm` by coordinate name (others zero), or a
    /// `table` (CSV or `.sto`, relative to the problem file) with a time column and one
    /// column per coordinate of `coordinates` (default: every coordinate).
    JointTorque {
        /// Unique name.
        name: String,
        /// Known to the controller.
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        known: bool,
        /// Constant torque by coordinate name (N·m, or N on a prismatic coordinate).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        torque_nm: Option<BTreeMap<String, f64>>,
        /// Table of torques (N·m) by coordinate name.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        table: Option<PathBuf>,
        /// The coordinates the table drives (each must be a column); default all.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        coordinates: Vec<String>,
    },
    /// A robot carrying the fraction `fraction` of the weight: `τ = f g(q)`.
    GravityAssist {
        /// Unique name.
        name: String,
        /// Known to the controller.
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        known: bool,
        /// `f` in [0, 1] (dimensionless).
        fraction: f64,
    },
    /// A world force on a body point: constant `force_n` or a `table` with columns `fx_n`,
    /// `fy_n`, `fz_n`.
    BodyForce {
        /// Unique name.
        name: String,
        /// Known to the controller.
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        known: bool,
        /// The body.
        body: String,
        /// The point in the body frame (m).
        #[serde(default)]
        point: [f64; 3],
        /// Constant force (N, world frame).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        force_n: Option<[f64; 3]>,
        /// Table of the force (N, world frame).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        table: Option<PathBuf>,
    },
    /// A spring and damper from a world anchor to a body point:
    /// `F = −K (d − L₀ d/‖d‖) − D ẋ_p`, `d = x_p − anchor`.
    SpringDamper {
        /// Unique name.
        name: String,
        /// Known to the controller.
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        known: bool,
        /// The body.
        body: String,
        /// The point in the body frame (m).
        #[serde(default)]
        point: [f64; 3],
        /// Anchor (m, world frame).
        anchor: [f64; 3],
        /// `K`: a scalar or 3 × 3 (N/m), positive semidefinite.
        stiffness_n_m: MatrixSpec,
        /// `D`: a scalar or 3 × 3 (N·s/m), positive semidefinite; default 0.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        damping_n_s_m: Option<MatrixSpec>,
        /// Rest length `L₀` (m, ≥ 0; default 0).
        #[serde(default)]
        rest_length_m: f64,
    },
    /// A viscous field `F = B ẋ_p` on a body point (B 2 × 2 in the world x–y plane, or
    /// 3 × 3), e.g. the curl field `[[0, 13], [-13, 0]]` N·s/m.
    VelocityField {
        /// Unique name.
        name: String,
        /// Known to the controller.
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        known: bool,
        /// The body.
        body: String,
        /// The point in the body frame (m).
        #[serde(default)]
        point: [f64; 3],
        /// `B` (N·s/m), rows.
        b_n_s_m: Vec<Vec<f64>>,
    },
    /// A passive spring and damper beyond a coordinate's limits (OpenSim's
    /// `CoordinateLimitForce`, [`crate::model::loads::CoordinateLimit`]), in SI units: limits
    /// and transition in rad (m for a translational coordinate), stiffness in N·m/rad (N/m),
    /// damping in N·m·s/rad (N·s/m).
    CoordinateLimit {
        /// Unique name.
        name: String,
        /// Known to the controller.
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        known: bool,
        /// The coordinate (an independent one).
        coordinate: String,
        /// `q_up` (rad or m).
        upper_limit: f64,
        /// `K_up` (N·m/rad or N/m, ≥ 0).
        upper_stiffness: f64,
        /// `q_lo` (rad or m).
        lower_limit: f64,
        /// `K_lo` (N·m/rad or N/m, ≥ 0).
        lower_stiffness: f64,
        /// `c` (N·m·s/rad or N·s/m, ≥ 0; default 0).
        #[serde(default)]
        damping: f64,
        /// `Δ`, the width over which the stiffness ramps up (rad or m, > 0).
        transition: f64,
    },
    /// OpenSim's `ExternalForce` (gait.md §2, [`crate::model::loads::ExternalForce`]): the
    /// force, point and free torque of a data table's columns on a body, with OpenSim's fields;
    /// an ExternalLoads XML ([`crate::io::external_loads`]) reads into these.
    ExternalForce {
        /// Unique name.
        name: String,
        /// Known to the controller.
        #[serde(default = "yes", skip_serializing_if = "is_true")]
        known: bool,
        /// The body the force acts on.
        applied_to_body: String,
        /// The frame of the force and the torque: `ground` (default) or a body.
        #[serde(default = "ground")]
        force_expressed_in_body: String,
        /// The frame of the point: `ground` (default) or a body.
        #[serde(default = "ground")]
        point_expressed_in_body: String,
        /// The prefix of the force's 3 columns (blank or `Unassigned`: no force).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        force_identifier: Option<String>,
        /// The prefix of the point's 3 columns (m; none: the body's origin).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        point_identifier: Option<String>,
        /// The prefix of the free torque's 3 columns (N·m; none: no torque).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        torque_identifier: Option<String>,
        /// The data table (`.mot`/`.sto`/CSV), relative to the problem file.
        data_file: PathBuf,
        /// Low-pass the data at this cut-off (Hz) before the spline (default: as measured, as
        /// OpenSim); a closed loop that needs a smooth `τ̇_ext` wants it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lowpass_hz: Option<f64>,
    },
}

fn ground() -> String {
    "ground".into()
}

impl LoadSpec {
    /// The load's name.
    pub fn name(&self) -> &str {
        match self {
            LoadSpec::JointTorque { name, .. }
            | LoadSpec::GravityAssist { name, .. }
            | LoadSpec::BodyForce { name, .. }
            | LoadSpec::SpringDamper { name, .. }
            | LoadSpec::VelocityField { name, .. }
            | LoadSpec::CoordinateLimit { name, .. }
            | LoadSpec::ExternalForce { name, .. } => name,
        }
    }

    /// Whether the controller knows the load.
    pub fn known(&self) -> bool {
        match self {
            LoadSpec::JointTorque { known, .. }
            | LoadSpec::GravityAssist { known, .. }
            | LoadSpec::BodyForce { known, .. }
            | LoadSpec::SpringDamper { known, .. }
            | LoadSpec::VelocityField { known, .. }
            | LoadSpec::CoordinateLimit { known, .. }
            | LoadSpec::ExternalForce { known, .. } => *known,
        }
    }

    /// A few words for tables (`gravity_assist fraction 0.5`, `velocity_field (unknown)`).
    pub fn describe(&self) -> String {
        let what = match self {
            LoadSpec::GravityAssist { fraction, .. } => format!("gravity_assist fraction {fraction}"),
            LoadSpec::JointTorque { .. } => "joint_torque".into(),
            LoadSpec::BodyForce { body, .. } => format!("body_force on {body}"),
            LoadSpec::SpringDamper { body, .. } => format!("spring_damper on {body}"),
            LoadSpec::VelocityField { body, .. } => format!("velocity_field on {body}"),
            LoadSpec::CoordinateLimit { coordinate, .. } => format!("coordinate_limit on {coordinate}"),
            LoadSpec::ExternalForce { applied_to_body, .. } => format!("external_force on {applied_to_body}"),
        };
        if self.known() {
            what
        } else {
            what + " (unknown)"
        }
    }

    /// The file of a tabulated load.
    pub fn table(&self) -> Option<&Path> {
        match self {
            LoadSpec::JointTorque { table, .. } | LoadSpec::BodyForce { table, .. } => table.as_deref(),
            LoadSpec::ExternalForce { data_file, .. } => Some(data_file),
            _ => None,
        }
    }
}

/// The largest number a load accepts (N, N·m, N/m, N·s/m; m for an anchor): larger ones,
/// finite as they are, make the loads' work and power overflow (and `null` in summary.json).
const MAX_LOAD_VALUE: f64 = 1e12;

struct Cx<'a> {
    path: &'a Path,
    at: String,
    /// Between the load and its field: `.` in a problem file, `/` in an XML file.
    sep: char,
}

impl Cx<'_> {
    fn err(&self, field: &str, reason: impl Into<String>) -> SinewError {
        let field = if field.is_empty() { self.at.clone() } else { format!("{}{}{field}", self.at, self.sep) };
        SinewError::Invalid { path: self.path.to_path_buf(), field, reason: reason.into() }
    }
    /// A finite number of size at most [`MAX_LOAD_VALUE`].
    fn number(&self, field: &str, x: f64) -> Result<f64> {
        if !x.is_finite() {
            return Err(self.err(field, format!("must be a finite number, got {x}")));
        }
        if x.abs() > MAX_LOAD_VALUE {
            return Err(self.err(
                field,
                format!("{x:e} is too large (at most {MAX_LOAD_VALUE:e} in size: larger loads make their work and power overflow)"),
            ));
        }
        Ok(x)
    }
    fn vec3(&self, field: &str, v: [f64; 3]) -> Result<Vector3<f64>> {
        for (i, x) in v.iter().enumerate() {
            self.number(&format!("{field}[{i}]"), *x)?;
        }
        Ok(Vector3::from(v))
    }
    /// A `size × size` matrix of finite numbers, embedded in the upper-left of a 3 × 3.
    fn rows(&self, field: &str, rows: &[Vec<f64>], sizes: &[usize]) -> Result<Matrix3<f64>> {
        let want = sizes.iter().map(|s| format!("{s} × {s}")).collect::<Vec<_>>().join(" or ");
        let k = rows.len();
        if !sizes.contains(&k) || rows.iter().any(|r| r.len() != k) {
            let cols = rows.iter().map(|r| r.len().to_string()).collect::<Vec<_>>().join(", ");
            return Err(
                self.err(field, format!("must be a {want} matrix (a list of rows), got {k} rows of lengths [{cols}]"))
            );
        }
        let mut m = Matrix3::zeros();
        for (i, r) in rows.iter().enumerate() {
            for (j, x) in r.iter().enumerate() {
                m[(i, j)] = self.number(&format!("{field}[{i}][{j}]"), *x)?;
            }
        }
        Ok(m)
    }
    /// A stiffness or damping: a scalar ≥ 0 or a 3 × 3 whose symmetric part is positive
    /// semidefinite (a negative stiffness would push the body away and pump energy in).
    fn semidefinite(&self, field: &str, m: &MatrixSpec) -> Result<Matrix3<f64>> {
        match m {
            MatrixSpec::Scalar(k) => {
                if !(k.is_finite() && *k >= 0.0) {
                    return Err(self.err(field, format!("must be finite and ≥ 0, got {k}")));
                }
                self.number(field, *k)?;
                Ok(Matrix3::identity() * *k)
            }
            MatrixSpec::Rows(rows) => {
                let m = self.rows(field, rows, &[3])?;
                let sym = (m + m.transpose()) * 0.5;
                let lo = SymmetricEigen::new(sym).eigenvalues.min();
                if lo < -1e-12 * sym.norm().max(1.0) {
                    return Err(self.err(
                        field,
                        format!("must be positive semidefinite (its symmetric part has the eigenvalue {lo:.6e} < 0)"),
                    ));
                }
                Ok(m)
            }
        }
    }
}

/// Validate the `loads` list against the model's tree (bodies and coordinates); `path` is
/// the problem file (errors, and the base of relative table paths); `ctx` what an
/// `external_force` needs of the motion. Also returns the table files read.
pub fn validate(specs: &[LoadSpec], tree: &Tree, path: &Path, ctx: &LoadContext) -> Result<(Loads, Vec<PathBuf>)> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut items: Vec<Load> = Vec::with_capacity(specs.len());
    let mut files = Vec::new();
    let mut tables = DataTables::default();
    for (i, spec) in specs.iter().enumerate() {
        let cx = Cx { path, at: format!("loads[{i}]"), sep: '.' };
        check_name(spec.name(), &cx, &items)?;
        let kind = validate_one(spec, tree, &cx, dir, ctx, &mut files, &mut tables)?;
        items.push(Load { name: spec.name().to_string(), known: spec.known(), kind });
    }
    files.append(&mut tables.files);
    Ok((Loads { items }, files))
}

/// The forces of an ExternalLoads file (read by
/// [`crate::io::external_loads::read_external_loads`]) validated and appended to `loads`, each
/// low-passed at `lowpass_hz` if given; errors name the XML element. Returns the data files read.
pub(crate) fn validate_external(
    file: &ExternalLoadsFile,
    tree: &Tree,
    ctx: &LoadContext,
    lowpass_hz: Option<f64>,
    loads: &mut Loads,
) -> Result<Vec<PathBuf>> {
    let dir = file.path.parent().unwrap_or(Path::new("."));
    let mut files = Vec::new();
    let mut tables = DataTables::default();
    for (at, spec) in &file.forces {
        let cx = Cx { path: &file.path, at: at.clone(), sep: '/' };
        let spec = match (spec, lowpass_hz) {
            (LoadSpec::ExternalForce { .. }, Some(hz)) => {
                let mut s = spec.clone();
                if let LoadSpec::ExternalForce { lowpass_hz, .. } = &mut s {
                    *lowpass_hz = Some(hz);
                }
                s
            }
            _ => spec.clone(),
        };
        check_name(spec.name(), &Cx { at: format!("{at}[name]"), ..cx }, &loads.items)?;
        let kind = validate_one(&spec, tree, &cx, dir, ctx, &mut files, &mut tables)?;
        loads.items.push(Load { name: spec.name().to_string(), known: spec.known(), kind });
    }
    files.append(&mut tables.files);
    Ok(files)
}

/// A load's name: non-empty letters, digits, `_` or `-`, unique among `before`.
fn check_name(name: &str, cx: &Cx, before: &[Load]) -> Result<()> {
    if name.is_empty() || name.chars().any(|c| !(c.is_alphanumeric() || c == '_' || c == '-')) {
        return Err(cx.err(
            if cx.sep == '.' { "name" } else { "" },
            format!("`{name}` must be non-empty letters, digits, `_` or `-` (it names CSV columns)"),
        ));
    }
    if let Some(k) = before.iter().position(|l| l.name == name) {
        return Err(cx.err(
            if cx.sep == '.' { "name" } else { "" },
            format!("`{name}` is also the name of loads[{k}]: load names must be unique"),
        ));
    }
    Ok(())
}

/// One load spec into its core kind.
fn validate_one(
    spec: &LoadSpec,
    tree: &Tree,
    cx: &Cx,
    dir: &Path,
    ctx: &LoadContext,
    files: &mut Vec<PathBuf>,
    tables: &mut DataTables,
) -> Result<LoadKind> {
    let coords = tree.coordinate_names();
    let n = coords.len();
    let body_point = |body: &str, point: [f64; 3]| -> Result<crate::model::BodyPoint> {
        let Some(b) = tree.bodies.iter().position(|b| b.name == body) else {
            let known: Vec<&str> = tree.bodies.iter().map(|b| b.name.as_str()).collect();
            return Err(cx.err("body", format!("unknown body `{body}` (the model's bodies: {})", known.join(", "))));
        };
        Ok(tree.body_point(b, &cx.vec3("point", point)?))
    };
    let table_of = |file: &Path, files: &mut Vec<PathBuf>| {
        let full = dir.join(file);
        files.push(full.clone());
        read_named_columns(&full).map(|t| (full, t))
    };
    let kind = match spec {
        LoadSpec::JointTorque { torque_nm, table, coordinates, .. } => match (torque_nm, table) {
            (Some(map), None) => {
                if !coordinates.is_empty() {
                    return Err(cx.err(
                        "coordinates",
                        "lists the columns of a `table`; a constant `torque_nm` names its coordinates itself",
                    ));
                }
                let mut v = vec![0.0; n];
                for (c, x) in map {
                    let Some(k) = coords.iter().position(|x| x == c) else {
                        return Err(cx.err(
                            &format!("torque_nm.{c}"),
                            format!("unknown coordinate `{c}` (the model's coordinates: {})", coords.join(", ")),
                        ));
                    };
                    v[k] = cx.number(&format!("torque_nm.{c}"), *x)?;
                }
                LoadKind::JointTorque(TorqueSource::Constant(v))
            }
            (None, Some(file)) => {
                let (full, t) = table_of(file, files)?;
                let wanted: Vec<String> = if coordinates.is_empty() { coords.clone() } else { coordinates.clone() };
                let mut series = vec![None; n];
                for c in &wanted {
                    let Some(k) = coords.iter().position(|x| x == c) else {
                        return Err(cx.err(
                            "coordinates",
                            format!("unknown coordinate `{c}` (the model's coordinates: {})", coords.join(", ")),
                        ));
                    };
                    series[k] = Some(t.series(c).ok_or_else(|| {
                        cx.err(
                            "table",
                            format!(
                                "{}: the table has no column for coordinate `{c}` (its columns: {})",
                                full.display(),
                                t.names().join(", ")
                            ),
                        )
                    })?);
                }
                if let Some(extra) = t.names().into_iter().find(|h| !wanted.iter().any(|c| c == h)) {
                    return Err(cx.err(
                        "table",
                        format!(
                            "{}: column `{extra}` is not a coordinate this load drives ({})",
                            full.display(),
                            wanted.join(", ")
                        ),
                    ));
                }
                LoadKind::JointTorque(TorqueSource::Table(series))
            }
            _ => return Err(cx.err("", "a joint_torque needs exactly one of `torque_nm` and `table`")),
        },
        LoadSpec::GravityAssist { fraction, .. } => {
            if !(fraction.is_finite() && (0.0..=1.0).contains(fraction)) {
                return Err(cx.err(
                    "fraction",
                    format!("must be in [0, 1] (the share of the weight the robot carries), got {fraction}"),
                ));
            }
            LoadKind::GravityAssist { fraction: *fraction }
        }
        LoadSpec::BodyForce { body, point, force_n, table, .. } => {
            let point = body_point(body, *point)?;
            let force = match (force_n, table) {
                (Some(fv), None) => ForceSource::Constant(cx.vec3("force_n", *fv)?),
                (None, Some(file)) => {
                    let (full, t) = table_of(file, files)?;
                    let col = |c: &str| {
                        t.series(c).ok_or_else(|| {
                            cx.err(
                                "table",
                                format!(
                                    "{}: the table has no column `{c}` (needs fx_n, fy_n, fz_n; its columns: {})",
                                    full.display(),
                                    t.names().join(", ")
                                ),
                            )
                        })
                    };
                    ForceSource::Table(Box::new([col("fx_n")?, col("fy_n")?, col("fz_n")?]))
                }
                _ => return Err(cx.err("", "a body_force needs exactly one of `force_n` and `table`")),
            };
            LoadKind::BodyForce { point, force }
        }
        LoadSpec::SpringDamper { body, point, anchor, stiffness_n_m, damping_n_s_m, rest_length_m, .. } => {
            let point = body_point(body, *point)?;
            if !(rest_length_m.is_finite() && *rest_length_m >= 0.0) {
                return Err(cx.err("rest_length_m", format!("must be finite and ≥ 0, got {rest_length_m}")));
            }
            LoadKind::SpringDamper {
                point,
                anchor: cx.vec3("anchor", *anchor)?,
                stiffness: cx.semidefinite("stiffness_n_m", stiffness_n_m)?,
                damping: match damping_n_s_m {
                    Some(d) => cx.semidefinite("damping_n_s_m", d)?,
                    None => Matrix3::zeros(),
                },
                rest_length_m: *rest_length_m,
            }
        }
        LoadSpec::VelocityField { body, point, b_n_s_m, .. } => {
            let point = body_point(body, *point)?;
            LoadKind::VelocityField { point, b: cx.rows("b_n_s_m", b_n_s_m, &[2, 3])? }
        }
        LoadSpec::CoordinateLimit {
            coordinate,
            upper_limit,
            upper_stiffness,
            lower_limit,
            lower_stiffness,
            damping,
            transition,
            ..
        } => {
            let k = super::coordinate_index(&coords, coordinate).map_err(|why| cx.err("coordinate", why))?;
            for (field, v) in [("upper_limit", upper_limit), ("lower_limit", lower_limit)] {
                if !v.is_finite() {
                    return Err(cx.err(field, format!("must be a finite number, got {v}")));
                }
            }
            for (field, v) in
                [("upper_stiffness", upper_stiffness), ("lower_stiffness", lower_stiffness), ("damping", damping)]
            {
                if !(v.is_finite() && *v >= 0.0) {
                    return Err(cx.err(field, format!("must be finite and ≥ 0, got {v}")));
                }
            }
            if !(transition.is_finite() && *transition > 0.0) {
                return Err(cx.err("transition", format!("must be finite and > 0, got {transition}")));
            }
            LoadKind::CoordinateLimit(CoordinateLimit {
                coordinate: k,
                upper_limit: *upper_limit,
                upper_stiffness: *upper_stiffness,
                lower_limit: *lower_limit,
                lower_stiffness: *lower_stiffness,
                damping: *damping,
                transition: *transition,
            })
        }
        LoadSpec::ExternalForce {
            applied_to_body,
            force_expressed_in_body,
            point_expressed_in_body,
            force_identifier,
            point_identifier,
            torque_identifier,
            data_file,
            lowpass_hz,
            ..
        } => {
            let fields = ExternalForceFields {
                body: applied_to_body,
                force_frame: force_expressed_in_body,
                point_frame: point_expressed_in_body,
                identifiers: [force_identifier, point_identifier, torque_identifier],
                data_file,
                lowpass_hz: *lowpass_hz,
            };
            let site = SpecSite { path: cx.path, at: &cx.at, sep: cx.sep };
            validate_external_force(&fields, tree, &site, dir, ctx, tables)?
        }
    };
    Ok(kind)
}

//! Muscles of an OpenSim model: the path (points of every kind, wraps) and the
//! musculotendon parameters, read into the problem file's muscle form.

use super::xml::{child, elements, name, objects, path_of, text};
use super::*;

impl Reader<'_> {
    pub(super) fn muscle(
        &mut self,
        m: Node,
        coords: &HashMap<String, Coord>,
        body_names: &[String],
        bodies: &[BodySpec],
    ) -> Result<Option<MuscleSpec>> {
        let mname = name(m).to_string();
        let class = m.tag_name().name();
        let gp = child(m, "GeometryPath").ok_or_else(|| self.err(m, "missing <GeometryPath>"))?;
        let mut path = Vec::new();
        let pps = child(gp, "PathPointSet").and_then(|s| child(s, "objects"));
        let mut index_of_point = Vec::new();
        for (k, p) in pps.map(|o| elements(o).collect::<Vec<_>>()).unwrap_or_default().into_iter().enumerate() {
            let frame = text(p, "socket_parent_frame").or_else(|| text(p, "body")).unwrap_or("");
            let body = Self::socket_target(frame).to_string();
            if !body_names.contains(&body) {
                return Err(self.err(p, format!("parent frame `{frame}` is not a body (missing body?)")));
            }
            let coord_name = |s: Option<&str>| s.map(|c| Self::socket_target(c).to_string());
            let mut spec = PathPointSpec { body, point: [0.0; 3], conditional: None, moving: None };
            match p.tag_name().name() {
                "PathPoint" => spec.point = self.vec3(p, "location", None)?.into(),
                "ConditionalPathPoint" => {
                    spec.point = self.vec3(p, "location", None)?.into();
                    let c = coord_name(text(p, "socket_coordinate").or_else(|| text(p, "coordinate")))
                        .ok_or_else(|| self.err(p, "missing <socket_coordinate>"))?;
                    let r = self.numbers(p, "range", Some(2))?;
                    match coords.get(&c) {
                        None => return Err(self.err(p, format!("unknown coordinate `{c}`"))),
                        Some(Coord::Locked(v)) => {
                            if !(r[0] <= *v && *v <= r[1]) {
                                index_of_point.push(None);
                                continue; // never active
                            }
                        }
                        Some(_) => spec.conditional = Some(ConditionalSpec { coordinate: c, range: [r[0], r[1]] }),
                    }
                }
                "MovingPathPoint" => {
                    let mut axes = Vec::new();
                    for (ax, sock) in
                        [("x", "socket_x_coordinate"), ("y", "socket_y_coordinate"), ("z", "socket_z_coordinate")]
                    {
                        let prop = child(p, &format!("{ax}_location"))
                            .ok_or_else(|| self.err(p, format!("missing <{ax}_location>")))?;
                        let f = self.function_in(prop)?;
                        let c = coord_name(text(p, sock).or_else(|| text(p, &format!("{ax}_coordinate"))))
                            .filter(|c| !c.is_empty());
                        let (c, f) = match c.as_ref().and_then(|c| coords.get(c).map(|k| (c, k))) {
                            Some((_, Coord::Locked(v))) => {
                                let val = crate::model::CoordinateFunction::from_spec(&f)
                                    .map_err(|w| self.err(p, w))?
                                    .value(*v);
                                (None, FunctionSpec::Constant { value: val })
                            }
                            Some((c, _)) => (Some(c.clone()), f),
                            None => {
                                if let Some(c) = &c {
                                    return Err(self.err(p, format!("unknown coordinate `{c}`")));
                                }
                                (None, f)
                            }
                        };
                        axes.push(MovingAxisSpec { coordinate: c, function: f });
                    }
                    let z = axes.pop().expect("3");
                    let y = axes.pop().expect("3");
                    let x = axes.pop().expect("3");
                    // Informational location at the defaults.
                    spec.point = [x.function.clone(), y.function.clone(), z.function.clone()]
                        .map(|f| crate::model::CoordinateFunction::from_spec(&f).map(|g| g.value(0.0)).unwrap_or(0.0));
                    spec.point = [0.0; 3];
                    spec.moving = Some(MovingSpec { x, y, z });
                }
                other => {
                    self.unsupported(p, &format!("path point type `{other}`"))?;
                    index_of_point.push(None);
                    continue;
                }
            }
            let _ = k;
            index_of_point.push(Some(path.len()));
            path.push(spec);
        }
        if path.len() < 2 {
            return Err(self.err(gp, format!("muscle `{mname}` needs at least two path points, has {}", path.len())));
        }
        let mut wraps = Vec::new();
        for w in objects(child(gp, "PathWrapSet")) {
            let obj = text(w, "wrap_object").unwrap_or("").to_string();
            let known = bodies.iter().flat_map(|b| b.wrap_objects.iter()).any(|o| o.name == obj);
            if !known {
                if self.opts.skip_unsupported && self.summary.dropped.iter().any(|d| d.contains(&format!("[{obj}]"))) {
                    self.summary.dropped.push(format!("{} (wraps over the dropped `{obj}`)", path_of(w)));
                    continue;
                }
                return Err(self.err(w, format!("unknown wrap object `{obj}`")));
            }
            let r = self.numbers(w, "range", Some(2)).unwrap_or(vec![-1.0, -1.0]);
            // OpenSim: 1-based indices into the path point set; < 1 means the first/last.
            let n_all = index_of_point.len();
            let first = if r[0] < 1.0 { 1 } else { r[0] as usize };
            let last = if r[1] < 1.0 { n_all } else { r[1] as usize };
            let range = if r[0] < 1.0 && r[1] < 1.0 {
                None
            } else {
                // Map onto the imported points (points dropped as never active are skipped).
                let firsts: Vec<usize> = (first..=last.min(n_all)).filter_map(|i| index_of_point[i - 1]).collect();
                match (firsts.first(), firsts.last()) {
                    (Some(a), Some(b)) => Some([a + 1, b + 1]),
                    _ => continue,
                }
            };
            let method = text(w, "method").unwrap_or("hybrid");
            if method != "hybrid" {
                self.notes.push(format!("{}: wrap method `{method}` is computed as `hybrid`.", path_of(w)));
            }
            wraps.push(PathWrapSpec { object: obj, range });
        }
        let f_max = self.number(m, "max_isometric_force", None)?;
        let l_opt = self.number(m, "optimal_fiber_length", None)?;
        let l_slack = self.number(m, "tendon_slack_length", None)?;
        let penn = self.number(m, "pennation_angle_at_optimal", Some(0.0))?;
        let vmax = self.number(m, "max_contraction_velocity", Some(10.0))?;
        // Family parameters, recorded for the curve families (see the summary).
        let params: &[&str] = match class {
            "Thelen2003Muscle" => &[
                "FmaxTendonStrain",
                "FmaxMuscleStrain",
                "KshapeActive",
                "KshapePassive",
                "Af",
                "Flen",
                "minimum_activation",
                "activation_time_constant",
                "deactivation_time_constant",
            ],
            "DeGrooteFregly2016Muscle" => &[
                "tendon_strain_at_one_norm_force",
                "passive_fiber_strain_at_one_norm_force",
                "active_force_width_scale",
                "fiber_damping",
                "activation_time_constant",
                "deactivation_time_constant",
            ],
            _ => &["minimum_activation", "activation_time_constant", "deactivation_time_constant", "fiber_damping"],
        };
        let mut rec = Vec::new();
        for p in params {
            if let Some(t) = text(m, p) {
                rec.push(format!("{p}={t}"));
            }
        }
        self.notes.push(format!("{mname}: {class}({}).", rec.join(", ")));
        let strain = match class {
            "Thelen2003Muscle" => text(m, "FmaxTendonStrain").and_then(|t| t.parse().ok()),
            "DeGrooteFregly2016Muscle" => text(m, "tendon_strain_at_one_norm_force").and_then(|t| t.parse().ok()),
            _ => None,
        };
        Ok(Some(MuscleSpec {
            name: mname,
            model: None,
            f_max,
            l_opt,
            l_slack,
            v_max: Some(vmax * l_opt),
            pennation_deg: Some(penn.to_degrees()),
            strain_at_f_max: strain,
            parallel_element: None,
            thelen2003: None,
            degroote2016: None,
            millard2012: None,
            path: Some(path),
            wraps,
            constant_moment_arms: None,
        }))
    }
}

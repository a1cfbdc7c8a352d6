//! The metabolic probes (`model::metabolics`) against OpenSim 4.6's
//! `Umberger2010MuscleMetabolicsProbe` and `Bhargava2004MuscleMetabolicsProbe`: every option
//! combination of both, every term alone and together, basal off and on, and custom
//! parameters (tests/data/opensim/gait10dof18musc_metabolics.json: 30 muscle states of the 18
//! gait10dof18musc muscles, 6 per probe, with the inputs OpenSim used). Then the models' own
//! laws: the parts add up to the total, a non-negative total where it is forbidden to be
//! negative, the muscle mass from `F_max`, `L_opt`, `σ`, `ρ`; and the errors for missing or
//! invalid parameters.

use crate::common::allocations;
use serde::Deserialize;
use sinew::model::metabolics::{
    bhargava2004, umberger2010, Bhargava2004, MetabolicModel, MetabolicsProbe, MuscleParameters, MuscleProperties,
    MuscleState, ProbeMuscle, Umberger2010, MUSCLE_DENSITY_KG_PER_M3, SPECIFIC_TENSION_PA,
};
use std::path::PathBuf;

/// OpenSim's outputs, one probe: its settings, its muscles' parameters (when not OpenSim's
/// defaults) and `[state, TOTAL, BASAL, muscle…]` rows (W).
#[derive(Deserialize)]
struct ProbeCase {
    name: String,
    settings: MetabolicModel,
    parameters: Option<Vec<MuscleParameters>>,
    expected: Vec<Vec<f64>>,
}

#[derive(Deserialize)]
struct Data {
    body_mass_kg: f64,
    muscle_mass_used: Vec<f64>,
    muscles: Vec<ProbeMuscle>,
    states: Vec<Vec<MuscleState>>,
    probes: Vec<ProbeCase>,
}

fn data() -> Data {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/gait10dof18musc_metabolics.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn probe(d: &Data, case: &ProbeCase) -> MetabolicsProbe {
    let mut muscles = d.muscles.clone();
    if let Some(params) = &case.parameters {
        for (m, q) in muscles.iter_mut().zip(params) {
            m.parameters = *q;
        }
    }
    MetabolicsProbe::new(&case.settings, &muscles, d.body_mass_kg).unwrap()
}

/// |sinew − OpenSim| / max(|OpenSim|, 1 nW).
fn rel(x: f64, y: f64) -> f64 {
    (x - y).abs() / y.abs().max(1e-9)
}

#[test]
fn both_models_equal_opensim_for_every_option() {
    let d = data();
    assert_eq!(d.probes.len(), 185, "every option combination, term and custom probe");
    let mut worst = [(0.0, String::new()), (0.0, String::new())];
    let mut outputs = 0;
    for case in &d.probes {
        let p = probe(&d, case);
        let slot = matches!(case.settings, MetabolicModel::Bhargava2004(_)) as usize;
        for row in &case.expected {
            let r = p.evaluate(&d.states[row[0] as usize]);
            let mine: Vec<f64> =
                [r.total_w, r.basal_w].into_iter().chain(r.muscles.iter().map(|m| m.total_w)).collect();
            assert_eq!(mine.len(), row.len() - 1);
            for (k, (x, y)) in mine.iter().zip(&row[1..]).enumerate() {
                outputs += 1;
                let e = rel(*x, *y);
                if e > worst[slot].0 {
                    worst[slot] = (e, format!("{} state {} output {k}: sinew {x}, OpenSim {y}", case.name, row[0]));
                }
            }
        }
    }
    println!(
        "{outputs} outputs; worst Umberger {:.1e} ({}), Bhargava {:.1e} ({})",
        worst[0].0, worst[0].1, worst[1].0, worst[1].1
    );
    for (e, at) in &worst {
        assert!(*e <= 1e-12, "{e:e} at {at}");
    }
}

#[test]
fn the_test_states_cover_every_branch() {
    // Shortening and lengthening, fibres beyond L_opt, excitation above, equal to and below
    // activation and exactly 0, and Umberger's slow-twitch shortening cap.
    let d = data();
    let mut n = [0usize; 7];
    for s in &d.states {
        for (x, m) in s.iter().zip(&d.muscles) {
            let (l_opt, v_max) = (m.properties.l_opt_m.unwrap(), m.properties.max_contraction_velocity_per_s.unwrap());
            let v_norm = x.fibre_velocity_m_per_s / l_opt;
            let conditions = [
                v_norm <= 0.0,
                v_norm > 0.0,
                x.fibre_length_m > l_opt,
                x.excitation > x.activation,
                x.excitation == x.activation,
                x.excitation == 0.0,
                v_norm <= 0.0
                    && -100.0 / (v_max / 2.5) * v_norm > umberger2010::MAX_SLOW_TWITCH_SHORTENING_RATE_W_PER_KG,
            ];
            for (c, k) in conditions.iter().zip(&mut n) {
                *k += *c as usize;
            }
        }
    }
    assert!(n.iter().all(|&k| k >= 3), "branch counts {n:?}");
}

#[test]
fn defaults_are_opensim_46s() {
    // U_1111_all_b1 and B_0111_all_b1 are the probes with OpenSim's default properties (their
    // settings read back from OpenSim): Bhargava recruitment on in 4.6's Umberger probe.
    let d = data();
    let settings = |name: &str| d.probes.iter().find(|p| p.name == name).unwrap().settings.clone();
    assert_eq!(settings("U_1111_all_b1"), MetabolicModel::Umberger2010(Umberger2010::default()));
    assert_eq!(settings("B_0111_all_b1"), MetabolicModel::Bhargava2004(Bhargava2004::default()));
    assert!(Umberger2010::default().use_bhargava_recruitment_model);
    assert_eq!(MetabolicModel::default(), MetabolicModel::Umberger2010(Umberger2010::default()));
    assert_eq!(MuscleParameters::default().ratio_slow_twitch_fibers, 0.5);
}

#[test]
fn muscle_mass_from_fmax_and_lopt() {
    let d = data();
    let p = MetabolicsProbe::new(&MetabolicModel::default(), &d.muscles, d.body_mass_kg).unwrap();
    for (m, (mine, opensim)) in d.muscles.iter().zip(p.muscle_masses_kg().iter().zip(&d.muscle_mass_used)) {
        assert!(rel(*mine, *opensim) <= 1e-15, "{}: {mine} vs OpenSim's {opensim}", m.name);
    }
    // By hand, hamstrings_r: F_max 2700 N, L_opt 0.123631055838816 m:
    // 2700 / 0.25e6 m² × 1059.7 kg/m³ × 0.1236311 m = 0.0108 × 1059.7 × 0.1236311 = 1.414928 kg.
    assert_eq!(d.muscles[0].name, "hamstrings_r");
    assert!((p.muscle_masses_kg()[0] - 1.414928).abs() < 1e-6);
    assert_eq!((SPECIFIC_TENSION_PA, MUSCLE_DENSITY_KG_PER_M3), (0.25e6, 1059.7));
    // A provided mass wins.
    let mut muscles = d.muscles.clone();
    muscles[0].parameters.provided_muscle_mass = Some(0.5);
    let q = MetabolicsProbe::new(&MetabolicModel::default(), &muscles, d.body_mass_kg).unwrap();
    assert_eq!(q.muscle_masses_kg()[0], 0.5);
}

/// Every probe of the data at every state, with its rates.
fn every_rate(d: &Data, mut f: impl FnMut(&ProbeCase, &sinew::model::metabolics::MetabolicRates)) {
    for case in &d.probes {
        let p = probe(d, case);
        for s in &d.states {
            f(case, &p.evaluate(s));
        }
    }
}

/// The size of a muscle's parts (W), for round-off bounds where they cancel.
fn scale(m: &sinew::model::metabolics::MuscleRates) -> f64 {
    (m.activation_maintenance_w.abs() + m.shortening_w.abs() + m.work_w.abs() + m.minimum_heat_w.abs()).max(1.0)
}

#[test]
fn parts_add_up_to_the_total() {
    let d = data();
    every_rate(&d, |case, r| {
        let mut sum = r.basal_w;
        for m in &r.muscles {
            let parts = m.activation_maintenance_w + m.shortening_w + m.work_w + m.minimum_heat_w;
            assert!((parts - m.total_w).abs() <= 1e-12 * scale(m), "{}: {m:?}", case.name);
            assert!(m.minimum_heat_w >= 0.0 && m.maintenance_w.abs() <= m.activation_maintenance_w.abs() + 1e-12);
            sum += m.total_w;
        }
        assert!((sum - r.total_w).abs() <= 1e-12 * r.total_w.abs().max(1.0));
        assert!((r.total_w_per_kg * d.body_mass_kg - r.total_w).abs() <= 1e-12 * r.total_w.abs().max(1.0));
    });
}

#[test]
fn no_negative_muscle_power_when_forbidden() {
    // With every term on, forbid_negative_total_power keeps each muscle's rate ≥ 0; without
    // it some muscles (lengthening, negative work) fall below 0 at these states.
    let d = data();
    let mut negative_allowed = 0;
    every_rate(&d, |case, r| {
        let (forbid, all_on) = match &case.settings {
            MetabolicModel::Umberger2010(s) => (
                s.forbid_negative_total_power,
                s.activation_maintenance_rate_on && s.shortening_rate_on && s.mechanical_work_rate_on,
            ),
            MetabolicModel::Bhargava2004(s) => (
                s.forbid_negative_total_power,
                s.activation_rate_on && s.maintenance_rate_on && s.shortening_rate_on && s.mechanical_work_rate_on,
            ),
        };
        if !all_on {
            return;
        }
        for m in &r.muscles {
            if forbid {
                // ≥ 0 up to the round-off of the cancelling parts (OpenSim's arithmetic).
                assert!(m.total_w >= -1e-14 * scale(m), "{}: {m:?}", case.name);
            } else if m.total_w < 0.0 {
                negative_allowed += 1;
            }
        }
    });
    assert!(negative_allowed > 0, "the check above would be vacuous");
}

#[test]
fn recruitment_and_maintenance_curve() {
    // Bhargava recruitment: all slow-twitch at rest, the ratio itself at full excitation.
    assert_eq!(umberger2010::recruited_slow_twitch_ratio(0.3, 0.0), 1.0);
    assert!((umberger2010::recruited_slow_twitch_ratio(0.3, 1.0) - 0.3).abs() < 1e-15);
    // g(l̃): the default points, linear between them and beyond.
    let g = |x| bhargava2004::piecewise_linear(&bhargava2004::DEFAULT_MAINTENANCE_FIBRE_LENGTH_DEPENDENCE, x);
    for (x, y) in [(-1.0, 0.5), (0.25, 0.5), (0.75, 0.75), (1.0, 1.0), (1.25, 0.5), (1.75, 0.0), (3.0, 0.0)] {
        assert!((g(x) - y).abs() < 1e-15, "g({x}) = {} ≠ {y}", g(x));
    }
    let rising = [[0.0, 0.0], [1.0, 2.0]];
    assert_eq!(bhargava2004::piecewise_linear(&rising, -1.0), -2.0);
    assert_eq!(bhargava2004::piecewise_linear(&rising, 3.0), 6.0);
}

fn muscle(name: &str, f_max: Option<f64>, l_opt: Option<f64>, v_max: Option<f64>) -> ProbeMuscle {
    ProbeMuscle {
        name: name.into(),
        properties: MuscleProperties { f_max_n: f_max, l_opt_m: l_opt, max_contraction_velocity_per_s: v_max },
        parameters: MuscleParameters::default(),
    }
}

#[test]
fn missing_and_invalid_parameters_are_named() {
    let umberger = MetabolicModel::default();
    let bhargava = MetabolicModel::Bhargava2004(Bhargava2004::default());
    let err = |model: &MetabolicModel, m: ProbeMuscle| MetabolicsProbe::new(model, &[m], 70.0).unwrap_err();
    let e = err(&umberger, muscle("soleus", None, Some(0.05), None));
    assert_eq!(e.field, "muscles.soleus");
    assert!(
        e.reason.contains("umberger2010")
            && e.reason.contains("f_max")
            && e.reason.contains("max_contraction_velocity"),
        "{e}"
    );
    let e = err(&bhargava, muscle("soleus", Some(1000.0), None, None));
    assert_eq!(e.field, "muscles.soleus");
    assert!(
        e.reason.contains("bhargava2004") && e.reason.contains("l_opt") && !e.reason.contains("max_contraction"),
        "{e}"
    );
    // A provided mass needs no F_max for Umberger.
    let mut m = muscle("soleus", None, Some(0.05), Some(10.0));
    m.parameters.provided_muscle_mass = Some(0.4);
    assert!(MetabolicsProbe::new(&umberger, &[m], 70.0).is_ok());

    let full = || muscle("tib_ant", Some(1000.0), Some(0.1), Some(10.0));
    let mut m = full();
    m.parameters.ratio_slow_twitch_fibers = 1.2;
    assert_eq!(err(&umberger, m).field, "muscles.tib_ant.ratio_slow_twitch_fibers");
    let mut m = full();
    m.parameters.provided_muscle_mass = Some(0.0);
    assert_eq!(err(&bhargava, m).field, "muscles.tib_ant.provided_muscle_mass");
    let e = err(&umberger, muscle("tib_ant", Some(-5.0), Some(0.1), Some(10.0)));
    assert_eq!(e.field, "muscles.tib_ant.f_max");
    assert!(MetabolicsProbe::new(&umberger, &[full()], 0.0).is_err());

    let bad = MetabolicModel::Umberger2010(Umberger2010 { aerobic_factor: -1.0, ..Umberger2010::default() });
    assert_eq!(err(&bad, full()).field, "aerobic_factor");
    let b = Bhargava2004 {
        normalized_fiber_length_dependence_on_maintenance_rate: vec![[0.0, 0.5], [0.0, 1.0]],
        ..Bhargava2004::default()
    };
    assert_eq!(
        err(&MetabolicModel::Bhargava2004(b), full()).field,
        "normalized_fiber_length_dependence_on_maintenance_rate[1]"
    );
}

#[test]
fn settings_files_use_opensims_names() {
    let m: MetabolicModel = serde_json::from_str(
        r#"{"model": "umberger2010", "use_Bhargava_recruitment_model": false, "basal_rate_on": false}"#,
    )
    .unwrap();
    let MetabolicModel::Umberger2010(s) = m else { panic!("{m:?}") };
    assert!(!s.use_bhargava_recruitment_model && !s.basal_rate_on && s.forbid_negative_total_power);
    let typo = serde_json::from_str::<MetabolicModel>(r#"{"model": "bhargava2004", "activation_rate": false}"#);
    assert!(typo.unwrap_err().to_string().contains("activation_rate"));
    assert!(serde_json::from_str::<MetabolicModel>(r#"{"model": "margaria1968"}"#).is_err());
}

#[test]
fn evaluation_allocates_nothing() {
    let d = data();
    let p = MetabolicsProbe::new(&MetabolicModel::default(), &d.muscles, d.body_mass_kg).unwrap();
    let mut r = p.rates();
    let before = allocations();
    for s in &d.states {
        p.evaluate_into(s, &mut r);
    }
    assert_eq!(allocations(), before);
    assert!(r.total_w > r.basal_w);
}

/// Static optimisation of Arm26 along its IK motion (6 Hz), and its metabolics.
fn arm26_static_opt() -> (sinew::Problem, sinew::static_opt::along::MotionStaticOpt) {
    let mot = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/arm26_InverseKinematics.mot");
    let p = crate::common::source("arm26.json").with_motion(&mot, Some(6.0)).validate().unwrap();
    let so = sinew::static_opt::along::static_opt_along(
        &p.model,
        p.reference.motion().unwrap(),
        &sinew::static_opt::along::MotionStaticOptSettings::default(),
    );
    assert!(so.failures.is_empty());
    (p, so)
}

#[test]
fn static_opt_metabolics_along_arm26s_motion() {
    use sinew::report::metabolics::{static_opt_metabolics, TOTAL_COLUMN};
    use std::collections::BTreeMap;
    let (p, so) = arm26_static_opt();
    let motion = p.reference.motion().unwrap();
    // The path lengths and rates the static optimisation keeps (and the metabolics reuse) are
    // a fresh pass of its geometry at each frame's q and q̇, to the bit.
    let n = p.model.dof();
    let mut sample =
        sinew::control::ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] };
    let mut ws = sinew::model::Workspace::new(&p.model);
    for (k, &t) in so.time.iter().enumerate() {
        motion.sample_into(t - motion.time[0], &mut sample);
        p.model.muscle_geometry_into(&sample.q, &sample.qd, &mut ws);
        assert_eq!(so.muscle_length_m[k], ws.kin.length.as_slice(), "frame {k}");
        assert_eq!(so.muscle_length_rate_m_s[k], ws.kin.length_rate.as_slice(), "frame {k}");
    }
    let none = BTreeMap::new();
    let t = static_opt_metabolics(&p.model, &so, &MetabolicModel::default(), &none).unwrap();
    let m = p.model.n_muscles();
    assert_eq!(t.model, "umberger2010");
    assert_eq!(t.labels().len(), m + 1);
    assert_eq!(t.labels()[m], TOTAL_COLUMN);
    let rows = t.rows();
    assert_eq!(rows.len(), so.time.len());
    // The basal rate is 1.2 W/kg of the model's mass.
    let body = p.model.tree.total_mass();
    assert!((t.basal_w[0] - 1.2 * body).abs() < 1e-12 && t.body_mass_kg == body);
    for (k, row) in rows.iter().enumerate() {
        // total = basal + Σ muscles, each muscle = the sum of its parts, and none negative
        // (forbid_negative_total_power, on by default).
        let sum: f64 = row[..m].iter().sum::<f64>() + t.basal_w[k];
        assert!((row[m] - sum).abs() <= 1e-12 * sum.abs(), "frame {k}");
        for r in &t.muscles[k] {
            assert!(
                (r.activation_maintenance_w + r.shortening_w + r.work_w + r.minimum_heat_w - r.total_w).abs() <= 1e-9
            );
            assert!(r.total_w >= -1e-12 * scale(r), "frame {k}: {r:?}");
        }
        assert!(row[m] >= t.basal_w[k]);
    }
    // The elbow flexes from 0 to 90° in 1 s: the flexors (BIC, BRA) work, so their
    // shortening heat and positive work appear along the way.
    let bra = p.model.muscle_index("BRA").unwrap();
    assert!(t.muscles.iter().any(|ms| ms[bra].work_w > 0.0 && ms[bra].shortening_w > 0.0));
    // Muscle mass by hand, BIClong (F_max 624.3 N, L_opt 0.1157 m):
    // 624.3 / 0.25e6 × 1059.7 × 0.1157 = 0.0024972 × 1059.7 × 0.1157 = 0.306174925 kg.
    let bic = p.model.muscle_index("BIClong").unwrap();
    assert!((t.muscle_mass_kg[bic] - 0.306174925).abs() < 1e-9, "{}", t.muscle_mass_kg[bic]);
    // The summary: a time average between the smallest and largest frame, per kg.
    let s = t.summary();
    let lo = t.total_w.iter().fold(f64::INFINITY, |a, b| a.min(*b));
    assert!(lo <= s.mean_total_w && s.mean_total_w <= s.peak_total_w);
    assert!((s.mean_total_w_per_kg * body - s.mean_total_w).abs() < 1e-9);
    assert_eq!(s.frames, so.time.len());

    // Basal off: the total is the muscles' sum; Bhargava 2004 runs the same way.
    let off = MetabolicModel::Umberger2010(Umberger2010 { basal_rate_on: false, ..Umberger2010::default() });
    let t0 = static_opt_metabolics(&p.model, &so, &off, &none).unwrap();
    for (k, row) in t0.rows().iter().enumerate() {
        assert!((row[m] - (rows[k][m] - t.basal_w[k])).abs() <= 1e-9, "frame {k}");
    }
    let b =
        static_opt_metabolics(&p.model, &so, &MetabolicModel::Bhargava2004(Bhargava2004::default()), &none).unwrap();
    assert!(b.total_w.iter().all(|v| *v > b.basal_w[0]));

    // Per-muscle parameters by name (and `*`): a slow-twitch BRA costs less heat.
    let mut slow = BTreeMap::new();
    slow.insert("BRA".to_string(), MuscleParameters { ratio_slow_twitch_fibers: 0.9, ..MuscleParameters::default() });
    let ts = static_opt_metabolics(&p.model, &so, &MetabolicModel::default(), &slow).unwrap();
    let heat = |t: &sinew::report::metabolics::MetabolicsTable| {
        t.muscles.iter().map(|ms| ms[bra].activation_maintenance_w).sum::<f64>()
    };
    assert!(heat(&ts) < heat(&t));
    slow.insert("biceps".to_string(), MuscleParameters::default());
    let e = static_opt_metabolics(&p.model, &so, &MetabolicModel::default(), &slow).unwrap_err();
    assert_eq!(e.field, "parameters.biceps");
}

#[test]
fn rigid_tendon_fibre_carries_the_static_optimisation_force() {
    // The metabolic state's active fibre force, along the tendon, is static optimisation's
    // force a·S at every frame (Arm26: Thelen 2003, whose strength includes cos α).
    use sinew::control::ReferenceSample;
    use sinew::static_opt::rigid_tendon_fibre;
    let (p, so) = arm26_static_opt();
    let motion = p.reference.motion().unwrap();
    let n = p.model.dof();
    let mut ws = sinew::model::Workspace::new(&p.model);
    let mut s = ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] };
    for k in (0..so.time.len()).step_by(7) {
        motion.sample_into(motion.time[k] - motion.time[0], &mut s);
        p.model.muscle_geometry_into(&s.q, &s.qd, &mut ws);
        for (i, mu) in p.model.muscles.iter().enumerate() {
            let (l, ld) = (ws.kin.length[i], ws.kin.length_rate[i]);
            let fib = rigid_tendon_fibre(&mu.hill, l, ld);
            let along_tendon =
                fib.active_force_n(&mu.hill, so.activation[k][i]) * mu.hill.cos_pennation(l - mu.hill.l_slack);
            assert!(
                (along_tendon - so.force[k][i]).abs() <= 1e-12 * so.force[k][i].abs().max(1.0),
                "frame {k} {}",
                mu.name
            );
            // The fibre projects onto the line: L_M cos α = x, and v_M = L̇ cos α.
            let x = l - mu.hill.l_slack;
            let cos = mu.hill.cos_pennation(x);
            assert!((fib.fibre_length_m * cos - x).abs() < 1e-15, "frame {k} {}", mu.name);
            assert!((fib.fibre_velocity_m_per_s - ld * cos).abs() < 1e-15);
        }
    }
}

/// `sinew static-opt` of arm26 along its motion into a fresh folder, with `extra` flags.
fn static_opt_cli(tag: &str, extra: &[&str]) -> (std::process::Output, PathBuf) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("sinew-metabolics-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut args = vec![
        "static-opt".to_string(),
        root.join("problems/arm26.json").to_string_lossy().into_owned(),
        "--motion".into(),
        root.join("tests/data/opensim/arm26_InverseKinematics.mot").to_string_lossy().into_owned(),
        "--lowpass-hz".into(),
        "6".into(),
        "--no-plots".into(),
        "--out".into(),
        dir.to_string_lossy().into_owned(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sinew")).args(&args).output().unwrap();
    (out, dir)
}

#[test]
fn static_opt_writes_the_metabolics_of_its_frames_and_none_leaves_the_rest_unchanged() {
    use sinew::report::metabolics::static_opt_metabolics;
    let (out, dir) = static_opt_cli("default", &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("metabolic power (umberger2010"));
    // metabolics.sto is the library's table of the same static optimisation, to its digits.
    let (p, so) = arm26_static_opt();
    let t = static_opt_metabolics(&p.model, &so, &MetabolicModel::default(), &Default::default()).unwrap();
    let table = sinew::io::table::read_table(&dir.join("metabolics.sto")).unwrap();
    assert_eq!(table.labels, t.labels());
    assert_eq!(table.time.len(), t.time.len());
    for (k, want) in t.rows().iter().enumerate() {
        for (j, w) in want.iter().enumerate() {
            let got = table.columns[j][k];
            assert!((got - w).abs() <= 1e-9 * w.abs().max(1.0), "frame {k} column {j}: {got} vs {w}");
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let mean = summary["metabolics"]["mean_total_w"].as_f64().unwrap();
    assert!((mean - t.summary().mean_total_w).abs() <= 1e-12 * mean);
    // `none`: no metabolics.sto, no summary entry, and the same activation table.
    let (out, bare) = static_opt_cli("none", &["--metabolics", "none"]);
    assert!(out.status.success());
    assert!(!bare.join("metabolics.sto").exists());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(bare.join("summary.json")).unwrap()).unwrap();
    assert!(summary.get("metabolics").is_none());
    let sto = |d: &PathBuf| std::fs::read(d.join("static_optimization_activation.sto")).unwrap();
    assert_eq!(sto(&dir), sto(&bare));
    // Bhargava 2004 is another model: another total.
    let (out, b) = static_opt_cli("bhargava", &["--metabolics", "bhargava2004"]);
    assert!(out.status.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["metabolics"]["model"], "bhargava2004");
    assert!((summary["metabolics"]["mean_total_w"].as_f64().unwrap() - mean).abs() > 1e-3);
    // An unknown model is refused by name before anything runs.
    let (out, _) = static_opt_cli("bad", &["--metabolics", "margaria"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("margaria"));
}

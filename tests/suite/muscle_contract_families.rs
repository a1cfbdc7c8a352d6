//! OpenSim's curve families behind the muscle contract (`HillMuscle`): pennation with
//! constant fibre thickness, the force balance `Φ = F_max (a f_L f_V + f_PE + β ṽ) cos α`,
//! activation and its inverse (`rate_at_activation`), and the problem-file fields.

use crate::common::*;
use sinew::model::curves::{pennation, DeGroote2016, Thelen2003};
use sinew::model::{CurveFamily, Curves, HillMuscle, OpenSimCurves, OpenSimFamily};
use sinew::Problem;
use std::path::Path;

fn muscle(family: OpenSimFamily, pennation_deg: f64) -> HillMuscle {
    HillMuscle {
        f_max: 1000.0,
        l_opt: 0.1,
        l_slack: 0.12,
        v_max: 1.0,
        curves: Curves::OpenSim(OpenSimCurves { family, pennation_rad: pennation_deg.to_radians() }),
    }
}

fn families() -> Vec<HillMuscle> {
    let thelen = Thelen2003 { fmax_tendon_strain: 0.033, ..Thelen2003::default() };
    vec![
        muscle(OpenSimFamily::Thelen2003(thelen), 22.0),
        muscle(OpenSimFamily::DeGroote2016(DeGroote2016 { fiber_damping: 0.05, ..DeGroote2016::default() }), 15.0),
        muscle(OpenSimFamily::Millard2012(Box::default()), 27.0),
        muscle(OpenSimFamily::Millard2012(Box::default()), 0.0),
        muscle(OpenSimFamily::Schutte1993(Box::new(schutte_curves())), 3.1),
    ]
}

fn schutte_curves() -> sinew::model::curves::Schutte1993 {
    sinew::model::curves::Schutte1993::new(&sinew::model::curves::Schutte1993Params::default()).unwrap()
}

/// The fibre force along the line `F_max (a f_L f_V(ṽ; a) + f_PE + β ṽ) cos α` computed from
/// the curves directly, as OpenSim's equilibrium muscles do.
fn tendon_force_from_fibre(m: &HillMuscle, x: f64, u: f64, a: f64) -> f64 {
    let Curves::OpenSim(o) = &m.curves else { unreachable!() };
    let h = m.l_opt * o.pennation_rad.sin();
    let l_m = x.hypot(h);
    let p = pennation(l_m, m.l_opt, o.pennation_rad);
    let l = l_m / m.l_opt;
    let v = -u * p.cos_alpha / m.v_max;
    let (f_l, f_pe, f_v, beta) = match &o.family {
        OpenSimFamily::Thelen2003(t) => {
            (t.active_force_length(l), t.passive_force_length(l), t.force_velocity_at(v, a), 0.0)
        }
        OpenSimFamily::DeGroote2016(d) => {
            (d.active_force_length(l), d.passive_force_length(l), d.force_velocity(v), d.fiber_damping)
        }
        OpenSimFamily::Millard2012(c) => {
            (c.active_force_length(l), c.passive_force_length(l), c.force_velocity(v), c.fiber_damping())
        }
        OpenSimFamily::Schutte1993(c) => {
            (c.active_force_length(l), c.passive_force_length(l), c.force_velocity(v), c.fiber_damping())
        }
    };
    m.f_max * (a * f_l * f_v + f_pe + beta * v) * p.cos_alpha
}

#[test]
fn activation_balances_the_fibre_and_inverts() {
    for m in families() {
        let tag = format!("{:?}", m.family());
        for k in 0..40 {
            let l = 0.6 + 0.02 * k as f64;
            let Curves::OpenSim(o) = &m.curves else { unreachable!() };
            let x = pennation(l * m.l_opt, m.l_opt, o.pennation_rad).along_tendon;
            for &a in &[0.05, 0.3, 0.8] {
                for &u in &[-0.5, -0.1, 0.0, 0.2, 0.6] {
                    let phi = tendon_force_from_fibre(&m, x, u, a);
                    // Where the active demand is not positive no activation carries it.
                    if m.normalised_active_force(phi, x) > 1e-6 {
                        let got = m.activation(phi, x, u);
                        assert!((got - a).abs() < 1e-9, "{tag}: l̃ {l}, u {u}: activation {got} vs {a}");
                        let back = m.rate_at_activation(phi, x, a);
                        assert!((back - u).abs() < 1e-8, "{tag}: l̃ {l}: rate_at_activation {back} vs {u}");
                    }
                }
            }
        }
    }
}

#[test]
fn tendon_and_pennation_follow_the_contract() {
    for m in families() {
        let Curves::OpenSim(o) = &m.curves else { unreachable!() };
        // cos α at the optimal fibre length is cos α_opt.
        let x_opt = m.l_opt * o.pennation_rad.cos();
        assert!((m.cos_pennation(x_opt) - o.pennation_rad.cos()).abs() < 1e-14);
        // There f_L is 1 (Schutte's: its own spline's value at l̃ = 1, 0.98 for OpenSim's default).
        let peak = if m.family() == CurveFamily::Schutte1993 { schutte_curves().active_force_length(1.0) } else { 1.0 };
        assert!((m.force_length(x_opt) - peak).abs() < 1e-12);
        for k in 1..=100 {
            let s = m.l_slack * (1.0 + 0.0008 * k as f64);
            assert!((m.tendon_length(m.force(s)) - s).abs() < 1e-12 * s);
            let fd = (m.force(s + 1e-9) - m.force(s - 1e-9)) / 2e-9;
            assert!((fd - m.force_slope(s)).abs() < 1e-5 * m.force_slope(s).max(1.0));
        }
        // f_V = 0 at the maximum shortening rate, and the inverse maps back.
        for x in [0.8 * x_opt, x_opt, 1.2 * x_opt] {
            assert!(m.force_velocity(m.max_shortening_rate(x), x).abs() < 1e-12);
            for g in [0.2, 0.7, 1.0, 1.2] {
                let u = m.force_velocity_inverse(g, x);
                assert!((m.force_velocity(u, x) - g).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn shoulder_thelen_uses_mobl_arms_parameters() {
    let p = load("shoulder_thelen.json");
    let mobl = [("DELT1", 1218.9, 22.0), ("SUPSP", 499.2, 7.0), ("CORB", 208.2, 27.0)];
    for (name, f_max, pen) in mobl {
        let mu = p.model.muscles.iter().find(|m| m.name == name).unwrap();
        assert_eq!(mu.hill.family(), CurveFamily::Thelen2003);
        assert_eq!(mu.hill.f_max, f_max);
        assert!((mu.hill.v_max - 10.0 * mu.hill.l_opt).abs() < 1e-15);
        assert_eq!(mu.hill.minimum_activation(), 0.01);
        let Curves::OpenSim(o) = &mu.hill.curves else { panic!("{name} is not an OpenSim family") };
        assert!((o.pennation_rad - f64::to_radians(pen)).abs() < 1e-15);
        let OpenSimFamily::Thelen2003(t) = &o.family else { panic!() };
        assert_eq!((t.fmax_tendon_strain, t.kshape_passive, t.flen), (0.033, 5.0, 1.4));
    }
    // The authors' shoulder keeps the authors' family.
    let s = load("shoulder.json");
    assert!(s.model.muscles.iter().all(|m| m.hill.family() == CurveFamily::Authors));
}

/// The shoulder problem with `edit` applied to its JSON.
fn shoulder_with(edit: impl FnOnce(&mut serde_json::Value)) -> sinew::Result<Problem> {
    let text = std::fs::read_to_string(problem_path("shoulder.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    Problem::from_json_str(&v.to_string(), Path::new("<edited shoulder>"))
}

#[test]
fn problem_files_select_families_per_muscle() {
    let p = shoulder_with(|v| {
        v["muscle_defaults"]["model"] = "millard2012".into();
        v["muscle_defaults"]["millard2012"] = serde_json::json!({
            "TendonForceLengthCurve": {"strain_at_one_norm_force": 0.033}, "minimum_activation": 0.0 });
        v["muscles"][0]["model"] = "degroote2016".into();
        v["muscles"][0]["degroote2016"] = serde_json::json!({"tendon_strain_at_one_norm_force": 0.04});
        v["muscles"][1]["model"] = "authors".into();
    })
    .unwrap();
    let fams: Vec<CurveFamily> = p.model.muscles.iter().map(|m| m.hill.family()).collect();
    assert_eq!(&fams[..3], &[CurveFamily::DeGroote2016, CurveFamily::Authors, CurveFamily::Millard2012]);
    assert_eq!(p.model.muscles[2].hill.minimum_activation(), 0.0);

    let bad = |edit: fn(&mut serde_json::Value), field: &str| {
        let e = shoulder_with(edit).unwrap_err().to_string();
        assert!(e.contains(field), "{e} should name {field}");
    };
    bad(|v| v["muscle_defaults"]["thelen2003"] = serde_json::json!({"flen": 0.5}), "muscle_defaults.thelen2003.flen");
    bad(
        |v| {
            v["muscles"][0]["model"] = "thelen2003".into();
            v["muscles"][0]["millard2012"] = serde_json::json!({});
        },
        "muscles[0].millard2012",
    );
    bad(
        |v| {
            v["muscles"][0]["model"] = "thelen2003".into();
            v["muscles"][0]["pennation_deg"] = 95.0.into();
        },
        "muscles[0].pennation_deg",
    );
    bad(
        |v| {
            v["muscles"][0]["model"] = "degroote2016".into();
            v["muscles"][0]["strain_at_f_max"] = 0.03.into();
        },
        "muscles[0].strain_at_f_max",
    );
}

/// The tendon force with its slope from one curve evaluation (the closed loop's; one
/// inversion of Millard's curve) is, bit for bit, what `force` and `force_slope` give: every
/// family, from slack to well past `F_max`.
#[test]
fn tendon_force_and_slope_together_equal_each_alone() {
    let mut all = families();
    all.push(HillMuscle {
        f_max: 800.0,
        l_opt: 0.09,
        l_slack: 0.2,
        v_max: 0.9,
        curves: Curves::Authors(sinew::model::AuthorsCurves::default()),
    });
    for m in &all {
        for k in 0..=120 {
            let s = m.l_slack * (0.98 + 0.1 * k as f64 / 120.0);
            let (f, df) = m.force_and_slope(s);
            assert_eq!(f.to_bits(), m.force(s).to_bits(), "{:?} Φ at {s}", m.family());
            assert_eq!(df.to_bits(), m.force_slope(s).to_bits(), "{:?} Φ′ at {s}", m.family());
        }
    }
}

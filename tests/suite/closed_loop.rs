//! The closed loop (method.md §2–§5): the paper experiment with the pseudoinverse, the
//! Lyapunov certificate, resolver independence of q(t), the planar-arm reach, and the
//! exactness of Ψ̇.

use crate::common::*;
use serde_json::json;
use sinew::math::DVec;
use sinew::resolver::{make_resolver, ResolveStatus, ResolverKind};
use sinew::run::simulate::simulate;
use sinew::sim::SimOptions;
use sinew::{Problem, SinewError};

fn run(p: &Problem, seed: u64, kind: ResolverKind) -> sinew::sim::Simulation {
    let mut o = p.sim_options();
    o.seed = seed;
    o.resolver = kind;
    simulate(p, &o).expect("simulation runs")
}

fn with(name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> Problem {
    Problem::from_json_str(&edited(name, edit), &problem_path(name)).unwrap()
}

/// The text of bundled problem `name` after `edit`.
fn edited(name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(problem_path(name)).unwrap()).unwrap();
    edit(&mut v);
    v.to_string()
}

fn max_joint_error_deg(p: &Problem, r: &sinew::sim::StepRecord) -> f64 {
    let target = p.reference.target();
    (0..target.len()).map(|j| (r.q[j] - target[j]).to_degrees().abs()).fold(0.0, f64::max)
}

#[test]
fn paper_experiment_converges_with_a_decreasing_lyapunov_function() {
    let p = load("shoulder.json");
    for seed in 0..10 {
        let sim = run(&p, seed, ResolverKind::Pinv);
        let steps = &sim.trace.steps;
        // Initial posture within ±10° of the target, at rest.
        let init_err = max_joint_error_deg(&p, &steps[0]);
        assert!(init_err <= 10.0 + 1e-9, "seed {seed}: initial error {init_err}°");
        assert!(steps[0].qd.amax() == 0.0);
        // Within 1° by 4 s (and staying), within 0.05° at 5 s.
        for r in steps.iter().filter(|r| r.t >= 4.0) {
            let e = max_joint_error_deg(&p, r);
            assert!(e < 1.0, "seed {seed}: {e}° at t = {}", r.t);
        }
        let last = steps.last().unwrap();
        assert!((last.t - 5.0).abs() < 1e-9);
        let e_end = max_joint_error_deg(&p, last);
        assert!(e_end < 0.05, "seed {seed}: {e_end}° at 5 s");
        // V decreases monotonically.
        for w in steps.windows(2) {
            assert!(
                w[1].v <= w[0].v * (1.0 + 1e-12),
                "seed {seed}: V rose from {} to {} at t = {}",
                w[0].v,
                w[1].v,
                w[1].t
            );
        }
        // Actual V̇ = design V̇ wherever B_S has full row rank (the pinv meets B_S u = b).
        let mut checked = 0;
        for r in steps {
            if r.status == ResolveStatus::Solved {
                let gap = (r.v_rate_actual - r.v_rate_design).abs();
                assert!(
                    gap <= 1e-6 * r.v_rate_design.abs(),
                    "seed {seed} t = {}: V̇ {} vs {}",
                    r.t,
                    r.v_rate_actual,
                    r.v_rate_design
                );
                assert!(r.v_rate_actual < 0.0);
                checked += 1;
            }
        }
        assert!(checked > steps.len() * 9 / 10, "seed {seed}: only {checked} full-rank steps");
    }
}

#[test]
fn weighted_pinv_gives_the_same_motion() {
    // The outer loop fixes the error dynamics; any resolver meeting the torque-rate equation
    // gives the same q(t).
    let p = load("shoulder.json");
    let w = with("shoulder.json", |v| {
        v["resolver"]["weights"] = json!({"DELT1": 5.0, "SUPSP": 0.2, "TMIN": 3.0, "CORB": 10.0})
    });
    let a = run(&p, 2, ResolverKind::Pinv);
    let b = run(&w, 2, ResolverKind::Pinv);
    let mut max_dq: f64 = 0.0;
    let mut max_du: f64 = 0.0;
    for (ra, rb) in a.trace.steps.iter().zip(&b.trace.steps) {
        max_dq = max_dq.max((&ra.q - &rb.q).amax());
        max_du = max_du.max((&ra.u - &rb.u).amax());
    }
    assert!(max_du > 1e-3, "the weights must change the rates (max Δu = {max_du} m/s)");
    assert!(max_dq < 1e-6, "q(t) differs by {max_dq} rad");
}

#[test]
fn planar_arm_tracks_the_minimum_jerk_reach() {
    let p = load("planar_arm.json");
    let sim = run(&p, 0, ResolverKind::Pinv);
    let s = sinew::report::summarise(&p, &sim);
    assert!(s.tracking.rms_error_deg < 0.5, "RMS error {}°", s.tracking.rms_error_deg);
    let last = sim.trace.steps.last().unwrap();
    assert!((last.q[0].to_degrees() - 75.0).abs() < 0.05 && (last.q[1].to_degrees() - 100.0).abs() < 0.05);
}

#[test]
fn psi_rate_is_the_exact_time_derivative() {
    // Ψ depends on (q, q̇, t); its total derivative is the directional derivative along
    // (q̇, q̈, 1). Compare with a central difference along that direction.
    let shoulder_move = with(
        "shoulder.json",
        |v| v["reference"] = json!({"type": "minimum_jerk", "from_deg": [40.0, 20.0, -35.0], "to_deg": [50.0, 27.0, -45.0], "start_s": 0.0, "duration_s": 1.0}),
    );
    for p in [load("planar_arm.json"), shoulder_move, load("shoulder.json")] {
        let sim = run(&p, 1, ResolverKind::Pinv);
        let cl = p.closed_loop();
        let mut resolver = make_resolver(ResolverKind::Pinv, &p.resolver);
        let (n, m) = (p.model.dof(), p.model.n_muscles());
        for k in [50, 300, 700] {
            let r = &sim.trace.steps[k];
            let mut x = DVec::zeros(2 * n + m);
            x.rows_mut(0, n).copy_from(&r.q);
            x.rows_mut(n, n).copy_from(&r.qd);
            x.rows_mut(2 * n, m).copy_from(&r.s);
            let ev = cl.evaluate(resolver.as_mut(), r.t, &x);
            let h = 1e-5;
            let mut psi_at = |s: f64| {
                let mut y = x.clone();
                for j in 0..n {
                    y[j] += s * r.qd[j];
                    y[n + j] += s * ev.plant.qdd[j];
                }
                cl.evaluate(resolver.as_mut(), r.t + s, &y).control.psi
            };
            let (plus, minus) = (psi_at(h), psi_at(-h));
            let fd = (plus - minus) / (2.0 * h);
            let err = (&fd - &ev.control.psi_rate).amax();
            let scale = ev.control.psi_rate.amax().max(1e-3);
            assert!(
                err < 1e-6 * scale.max(1.0),
                "{}: Ψ̇ {:?} vs central difference {:?}",
                p.name,
                ev.control.psi_rate.as_slice(),
                fd.as_slice()
            );
        }
    }
}

#[test]
fn lyapunov_matrix_solves_the_lyapunov_equation() {
    let p = load("shoulder.json");
    let c = &p.controller;
    let a = c.a_matrix();
    let res = a.transpose() * &c.p + &c.p * &a + &c.q;
    assert!(res.amax() < 1e-12 * c.p.amax(), "residual {}", res.amax());
    assert!(c.p.clone().symmetric_eigenvalues().min() > 0.0);
}

#[test]
fn a_posture_that_cannot_be_held_is_rejected() {
    let weak_text = edited("shoulder.json", |v| {
        for m in v["muscles"].as_array_mut().unwrap() {
            let f = m["f_max"].as_f64().unwrap();
            m["f_max"] = json!(f * 0.01);
        }
    });
    let weak = Problem::from_json_str(&weak_text, &problem_path("shoulder.json")).unwrap();
    let err = simulate(&weak, &weak.sim_options()).unwrap_err();
    assert!(matches!(err, SinewError::Infeasible { .. }), "{err}");
    assert!(err.to_string().contains("cannot be held"), "{err}");
    // And the CLI exits non-zero with that message.
    let dir = std::env::temp_dir().join(format!("sinew-weak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("weak.json");
    std::fs::write(&file, &weak_text).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["simulate", file.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be held"));
    assert!(!dir.join("out").join("summary.json").exists(), "nothing written for a failed run");
}

#[test]
fn a_singular_configuration_is_an_error_not_a_panic() {
    // At q2 = 90° the shoulder's first and last joint axes align (gimbal lock): M(q) is
    // singular and the backstepping law, which needs M⁻¹, cannot be evaluated.
    let locked = with("shoulder.json", |v| {
        v["initial_state"] = json!({"type": "fixed", "q_deg": [50.0, 90.0, -45.0]});
        v["reference"] = json!({"type": "step", "target_deg": [50.0, 90.0, -45.0]});
    });
    let err = simulate(&locked, &SimOptions { t_end_s: 0.5, ..locked.sim_options() }).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, SinewError::Infeasible { .. }), "{msg}");
    assert!(msg.contains("singular") || msg.contains("finite"), "{msg}");
}

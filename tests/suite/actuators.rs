//! Residual and reserve actuators (issue 32): OpenSim's double pendulum driven by its
//! CoordinateActuators alone (every resolver tracks, V̇ actual = design; static optimisation
//! reproduces inverse dynamics), the pseudoinverse and the QP on `[B_S D]` against the weighted
//! least norm written out here, `Ḋ` against central differences of `D(q)`, the certificate on
//! a muscle model with reserves, and gait10dof18musc's walk with its strong actuator file and
//! ground reactions against OpenSim 4.6's StaticOptimization.

use crate::common::*;
use sinew::io::problem::{ActuatorPatch, ProblemSource};
use sinew::io::table::read_table;
use sinew::math::{DMat, DVec, SplitMix64};
use sinew::resolver::{
    make_resolver, ActuatorRates, InnerProblem, Pinv, PinvSettings, QpResolver, QpSettings, ResolveStatus, Resolver,
    ResolverKind,
};
use sinew::run::simulate::simulate;
use sinew::static_opt::along::MotionStaticOptSettings;
use sinew::Problem;
use std::path::{Path, PathBuf};
use std::process::Command;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(name)
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-actuators-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A bundled problem with a reserve of optimal force `f_opt` on every coordinate.
fn with_reserves(path: &Path, f_opt: f64) -> Problem {
    let patch = ActuatorPatch::read(&[], false, Some(f_opt), None).unwrap();
    ProblemSource::read(path).unwrap().with_actuators(&patch).unwrap().validate().unwrap()
}

/// Every step the resolver solved keeps V̇ actual = design (relative `tol`), V never rises,
/// and most steps are solved.
fn assert_certificate(p: &Problem, sim: &sinew::sim::Simulation, tol: f64) {
    let steps = &sim.trace.steps;
    let mut solved = 0;
    for r in steps {
        if r.status == ResolveStatus::Solved {
            let gap = (r.v_rate_actual - r.v_rate_design).abs();
            assert!(
                gap <= tol * r.v_rate_design.abs().max(1e-12),
                "{} t = {}: V̇ actual {} vs design {}",
                p.name,
                r.t,
                r.v_rate_actual,
                r.v_rate_design
            );
            solved += 1;
        }
    }
    assert!(solved > steps.len() * 9 / 10, "{}: only {solved} of {} steps solved", p.name, steps.len());
    for w in steps.windows(2) {
        assert!(
            w[1].v <= w[0].v * (1.0 + 1e-9) + 1e-15,
            "{}: V rose from {} to {} at {}",
            p.name,
            w[0].v,
            w[1].v,
            w[1].t
        );
    }
}

#[test]
fn the_double_pendulum_tracks_with_every_resolver_and_keeps_its_certificate() {
    let p = ProblemSource::read(&data("double_pendulum.osim")).unwrap().validate().unwrap();
    assert_eq!((p.model.n_muscles(), p.actuators.len()), (0, 2));
    let target = p.reference.target();
    let mut finals = Vec::new();
    for kind in [ResolverKind::Pinv, ResolverKind::Qp, ResolverKind::Effort] {
        let mut o = p.sim_options();
        o.resolver = kind;
        let sim = simulate(&p, &o).unwrap();
        assert_certificate(&p, &sim, 1e-6);
        let last = sim.trace.steps.last().unwrap();
        let err_deg = (0..2).map(|j| (last.q[j] - target[j]).to_degrees().abs()).fold(0.0, f64::max);
        assert!(err_deg < 0.05, "{kind:?}: final error {err_deg}°");
        // The actuators hold the pendulum against gravity at the end: f = g(q) (no muscles).
        let g = p.model.dynamics(last.q.as_slice(), &[0.0, 0.0]).gravity;
        let held = (&last.actuator_force - &g).amax();
        assert!(
            held < 1e-3 * g.amax().max(1.0),
            "{kind:?}: f {:?} vs g {:?}",
            last.actuator_force.as_slice(),
            g.as_slice()
        );
        finals.push(last.q.clone());
    }
    // q(t) does not depend on the resolver (each meets [B_S D](u, ḟ) = b exactly).
    for q in &finals[1..] {
        assert!((q - &finals[0]).amax() < 1e-6, "{:?} vs {:?}", q.as_slice(), finals[0].as_slice());
    }
}

#[test]
fn static_optimisation_of_the_double_pendulum_is_its_inverse_dynamics() {
    // A swing of both joints (degrees), 2 s at 100 Hz.
    let dir = tmp_dir("dp");
    let motion = dir.join("swing.mot");
    let mut text = String::from("swing\nversion=1\nnRows=201\nnColumns=3\ninDegrees=yes\nendheader\ntime\tq1\tq2\n");
    for k in 0..=200 {
        let t = k as f64 * 0.01;
        let w = std::f64::consts::TAU * 0.7;
        text += &format!("{t:.2}\t{:.10}\t{:.10}\n", -30.0 + 40.0 * (w * t).sin(), -50.0 + 30.0 * (1.3 * w * t).cos());
    }
    std::fs::write(&motion, text).unwrap();
    let p = ProblemSource::read(&data("double_pendulum.osim")).unwrap().with_motion(&motion, None).validate().unwrap();
    let so = sinew::static_optimization(&p, &MotionStaticOptSettings::default()).unwrap();
    let id = sinew::run::inverse_dynamics::inverse_dynamics(&p).unwrap();
    assert_eq!(so.time.len(), 201);
    assert!(so.failures.is_empty(), "{:?}", so.failures);
    let mut worst: f64 = 0.0;
    for (k, tau) in id.generalized_force.iter().enumerate() {
        for j in 0..2 {
            // Torq1 on q1, Torq2 on q2, optimal force 1: x · F_opt = τ.
            let e = (so.actuator_force[k][j] - tau[j]).abs() / tau[j].abs().max(1.0);
            worst = worst.max(e);
            assert!((so.actuator_control[k][j] - so.actuator_force[k][j]).abs() < 1e-15);
        }
    }
    println!("static optimisation vs inverse dynamics: {worst:.1e}");
    assert!(worst < 1e-9, "static optimisation vs inverse dynamics: {worst}");
}

#[test]
fn pinv_and_qp_with_actuators_are_the_weighted_least_norm_when_nothing_constrains_the_qp() {
    // The shoulder with a reserve of 2 N·m on each joint: unknowns (u, ḟ), weights (w, 1/F²).
    let p = with_reserves(&problem_path("shoulder.json"), 2.0);
    let (n, m, k) = (p.model.dof(), p.model.n_muscles(), p.actuators.len());
    assert_eq!(k, n);
    let cl = p.closed_loop();
    let limits = wide_limits(m);
    let mut rng = SplitMix64::new(32);
    let mut compared = 0;
    for trial in 0..200 {
        let base = random_state(&p, &mut rng);
        let mut x = DVec::zeros(cl.state_len());
        x.rows_mut(0, base.len()).copy_from(&base);
        for j in 0..k {
            x[2 * n + m + j] = 2.0 * (2.0 * rng.uniform() - 1.0);
        }
        let mut pinv = Pinv::new(PinvSettings::default());
        let ev = cl.evaluate(&mut pinv, rng.uniform(), &x);
        if ev.resolution.status != ResolveStatus::Solved {
            continue;
        }
        let a = &ev.actuators;
        // Written out independently: (u, ḟ) = W⁻¹Aᵀ(AW⁻¹Aᵀ)⁻¹b with A = [B_S D].
        let mut b_full = DMat::zeros(n, m + k);
        b_full.columns_mut(0, m).copy_from(&ev.b_s);
        b_full.columns_mut(m, k).copy_from(&a.map.d);
        let mut w = DVec::from_element(m + k, 1.0);
        for j in 0..k {
            w[m + j] = 1.0 / (2.0 * 2.0);
        }
        let winv = DMat::from_diagonal(&w.map(|x| 1.0 / x));
        let awa = &b_full * &winv * b_full.transpose();
        let uf = &winv * b_full.transpose() * awa.lu().solve(&ev.b).unwrap();
        let got = DVec::from_iterator(m + k, ev.resolution.u.iter().chain(ev.resolution.f_rate.iter()).copied());
        let e = (&got - &uf).amax() / uf.amax();
        assert!(e < 1e-8, "trial {trial}: pinv vs weighted least norm {e}");
        // The QP on the same problem with the muscles' windows out of the way.
        let ip = InnerProblem {
            model: &p.model,
            b_s: &ev.b_s,
            b: &ev.b,
            muscles: &ev.muscles,
            weights: &DVec::from_element(m, 1.0),
            recruitment: &DVec::zeros(m),
            limits: &limits,
            lookahead_s: 1e-3,
            kinematics: &ev.model.kin,
            torque: &ev.tau,
            static_opt_cost: Default::default(),
            actuators: Some(ActuatorRates {
                actuators: &p.actuators,
                map: &a.map.d,
                b_full: &a.b_full,
                weights: &a.weights,
                recruitment: &a.recruitment,
                force: &a.force,
            }),
        };
        let lo: Vec<f64> = (0..m)
            .map(|i| {
                let st = &ev.muscles;
                sinew::resolver::rate_bounds(
                    &p.model.muscles[i].hill,
                    &limits[i],
                    st.s[i],
                    st.phi[i],
                    st.l_ce[i],
                    st.length_rate[i],
                    1e-3,
                )
                .lo
            })
            .collect();
        if (0..m).any(|i| uf[i] <= lo[i] + 1e-6 * uf.amax()) {
            continue; // the tendon-slack side of a window would be active: not this test's case
        }
        let qp = QpResolver::new(QpSettings::default()).resolve(&ip);
        assert_eq!(qp.status, ResolveStatus::Solved, "trial {trial}");
        let got = DVec::from_iterator(m + k, qp.u.iter().chain(qp.f_rate.iter()).copied());
        let e = (&got - &uf).amax() / uf.amax();
        assert!(e < 1e-6, "trial {trial}: QP vs weighted least norm {e}");
        compared += 1;
    }
    println!("{compared} states compared");
    assert!(compared > 50, "only {compared} states compared");
}

#[test]
fn the_rate_of_the_actuation_map_is_its_central_difference_along_the_motion() {
    // Point actuators in body and in ground, torque actuators between bodies: D(q) changes
    // with q, and the closed loop's Ḋ = dD/dt along q̇.
    let p = ProblemSource::read(&data("elements/actuators.osim")).unwrap().validate().unwrap();
    let (n, m, k) = (p.model.dof(), p.model.n_muscles(), p.actuators.len());
    let cl = p.closed_loop();
    let mut rng = SplitMix64::new(7);
    let mut resolver = make_resolver(ResolverKind::Pinv, &p.resolver);
    let mut largest: f64 = 0.0;
    for _ in 0..20 {
        let base = random_state(&p, &mut rng);
        let mut x = DVec::zeros(2 * n + m + k);
        x.rows_mut(0, base.len()).copy_from(&base);
        let ev = cl.evaluate(resolver.as_mut(), 0.0, &x);
        let h = 1e-6;
        let d_at = |s: f64| {
            let mut y = x.clone();
            for j in 0..n {
                y[j] += s * x[n + j];
            }
            cl.evaluate(make_resolver(ResolverKind::Pinv, &p.resolver).as_mut(), 0.0, &y).actuators.map.d
        };
        let fd = (d_at(h) - d_at(-h)) / (2.0 * h);
        let err = (&fd - &ev.actuators.map.d_rate).amax();
        largest = largest.max(ev.actuators.map.d_rate.amax());
        assert!(err < 1e-7 * fd.amax().max(1.0), "Ḋ {} vs central difference {}", ev.actuators.map.d_rate, fd);
    }
    assert!(largest > 1e-2, "the test states move D: largest |Ḋ| {largest}");
}

#[test]
fn a_muscle_model_with_reserves_keeps_its_certificate_with_every_resolver() {
    let p = with_reserves(&problem_path("shoulder.json"), 5.0);
    for kind in [ResolverKind::Pinv, ResolverKind::Qp, ResolverKind::Effort] {
        let mut o = p.sim_options();
        o.resolver = kind;
        o.t_end_s = 2.0;
        let sim = simulate(&p, &o).unwrap();
        assert_certificate(&p, &sim, 1e-6);
        assert!(sim.trace.steps.iter().all(|r| r.actuator_force.len() == 3));
    }
}

#[cfg(feature = "cli")]
#[test]
fn gait10dof18musc_walk_with_the_strong_actuators_and_ground_reactions_is_opensims_static_optimization() {
    // OpenSim 4.6's StaticOptimization of the same walk (0.5–1.9 s, 6 Hz, the strong actuator
    // file appended, the ground reactions applied), run by tools/crosscheck/opensim_gait_so.py
    // with its convergence criterion at 1e-8 (`g10_tight`; at its default 1e-4 OpenSim's own
    // activations move by up to 6.3e-3): every muscle activation and actuator control.
    let g = |f: &str| data(&format!("gait10dof18musc/{f}"));
    let dir = tmp_dir("g10");
    let o = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["static-opt", g("subject01.osim").to_str().unwrap(), "--motion"])
        .arg(g("subject01_walk_IK.mot"))
        .args(["--lowpass-hz", "6", "--t-start", "0.5", "--t-end", "1.9", "--external-loads"])
        .arg(g("subject01_walk_grf.xml"))
        .arg("--actuators")
        .arg(g("gait10dof18musc_Strong_actuators.xml"))
        .args(["--no-plots", "--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("85 frames") && stdout.contains(" 0 failed"), "{stdout}");
    // The report names the residuals and says whether they are within OpenSim's limits.
    assert!(stdout.contains("residual force") && stdout.contains("EXCEEDS"), "{stdout}");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("residual FY") && stderr.contains("25 N"), "{stderr}");
    let mine = read_table(&dir.join("static_optimization_activation.sto")).unwrap();
    let theirs = read_table(&data("oracle/g10_so_strong_tight_activation.sto")).unwrap();
    assert_eq!(mine.time.len(), theirs.time.len());
    let mut names = 0;
    let mut worst = (0.0, String::new());
    for (c, label) in theirs.labels.iter().enumerate() {
        let mc = mine.labels.iter().position(|l| l == label).unwrap_or_else(|| panic!("no column {label}"));
        for r in 0..theirs.time.len() {
            assert!((mine.time[r] - theirs.time[r]).abs() < 1e-9);
            let e = (mine.columns[mc][r] - theirs.columns[c][r]).abs();
            if e > worst.0 {
                worst = (e, format!("{label} at {} s", theirs.time[r]));
            }
        }
        names += 1;
    }
    assert_eq!(names, 18 + 10, "18 muscles, 3 residuals and 7 reserves");
    println!("largest |sinew − OpenSim| {:.2e} ({})", worst.0, worst.1);
    assert!(worst.0 < 5e-4, "largest difference {:.2e} ({})", worst.0, worst.1);
}

#[test]
fn a_frame_that_cannot_be_met_names_the_coordinates_and_the_actuators_at_their_bounds() {
    // Issue 34 item 1, OpenSim's "too weak" diagnosis in words a user can act on.
    let g = |f: &str| data(&format!("gait10dof18musc/{f}"));
    let walk = |patch: &ActuatorPatch| {
        let s = ProblemSource::read(&g("subject01.osim")).unwrap().with_motion(&g("subject01_walk_IK.mot"), Some(6.0));
        let s = ProblemSource {
            file: sinew::io::problem::with_window(&s.file, Some(0.5), Some(1.9)).unwrap(),
            path: s.path,
        };
        let p = s.with_external_loads(Some(&g("subject01_walk_grf.xml")), None).with_actuators(patch).unwrap();
        sinew::static_optimization(&p.validate().unwrap(), &MotionStaticOptSettings::default()).unwrap()
    };
    // Muscles alone: nothing moves the pelvis and nothing crosses the lumbar joint.
    let bare = walk(&ActuatorPatch::read(&[], false, None, None).unwrap());
    assert_eq!(bare.failures.len(), 85);
    let why = &bare.failures[0].reason;
    assert!(
        why.contains("pelvis_tx") && why.contains("unmet") && why.contains("residual or reserve actuator on"),
        "{why}"
    );
    // Residuals on the pelvis and a lumbar reserve held within ±1 N·m: the lumbar torque is
    // unmet and its reserve named at its bound.
    let dir = tmp_dir("weak");
    let xml = dir.join("weak_lumbar.xml");
    let ca = |name: &str, coordinate: &str, f: f64, bound: &str| {
        format!(
            "<CoordinateActuator name=\"{name}\"><coordinate>{coordinate}</coordinate><optimal_force>{f}</optimal_force>\
             <min_control>-{bound}</min_control><max_control>{bound}</max_control></CoordinateActuator>"
        )
    };
    let body: String = [
        ca("tilt", "pelvis_tilt", 1000.0, "Inf"),
        ca("tx", "pelvis_tx", 1000.0, "Inf"),
        ca("ty", "pelvis_ty", 1000.0, "Inf"),
        ca("lumbar_weak", "lumbar_extension", 1.0, "1"),
    ]
    .concat();
    std::fs::write(&xml, format!("<OpenSimDocument Version=\"40000\"><ForceSet name=\"weak\"><objects>{body}</objects></ForceSet></OpenSimDocument>")).unwrap();
    let weak = walk(&ActuatorPatch::read(&[xml], false, None, None).unwrap());
    let f = weak
        .failures
        .iter()
        .find(|f| f.reason.contains("lumbar_extension"))
        .expect("a frame short on the lumbar joint");
    assert!(f.reason.contains("at a bound: ") && f.reason.contains("lumbar_weak"), "{}", f.reason);
    assert!(f.reason.contains("N·m unmet"), "{}", f.reason);
}

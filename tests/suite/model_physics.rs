//! Physical laws of the rigid-body model: M symmetric positive definite, passivity of
//! Ṁ − 2C, g = ∂U/∂q, kinetic energy from body velocities equals ½ q̇ᵀMq̇, and energy
//! conservation of the passive linkage under RK4.

use crate::common::*;
use sinew::math::DVec;
use sinew::math::SplitMix64;

const PROBLEMS: [&str; 2] = ["shoulder.json", "planar_arm.json"];
const STATES: usize = 50;

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for name in PROBLEMS {
        let p = load(name);
        let mut rng = SplitMix64::new(1);
        for _ in 0..STATES {
            let q = random_vectors(&mut rng, p.model.dof(), 3.0);
            let m = p.model.mass_matrix(&q);
            let raw = {
                // Asymmetry of the unsymmetrised Newton–Euler columns.
                let n = p.model.dof();
                let f = p.model.tree.frames(&q);
                let mut a = sinew::math::DMat::zeros(n, n);
                for j in 0..n {
                    let mut e = vec![0.0; n];
                    e[j] = 1.0;
                    let col = p.model.tree.inverse_dynamics_in(&f, &vec![0.0; n], &e, false);
                    for i in 0..n {
                        a[(i, j)] = col[i];
                    }
                }
                a
            };
            assert!((&raw - raw.transpose()).norm() < 1e-12 * raw.norm(), "{name}: M not symmetric");
            // Two independent algorithms: composite rigid body (M) and Newton–Euler columns.
            assert!((&m - &raw).norm() < 1e-12 * raw.norm(), "{name}: CRBA ≠ Newton–Euler columns");
            let eig = m.clone().symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "{name}: M not positive definite at {q:?}: {eig}");
        }
    }
}

#[test]
fn kinetic_energy_from_velocities_equals_quadratic_form() {
    for name in PROBLEMS {
        let p = load(name);
        let mut rng = SplitMix64::new(2);
        for _ in 0..STATES {
            let n = p.model.dof();
            let q = random_vectors(&mut rng, n, 3.0);
            let qd = random_vectors(&mut rng, n, 4.0);
            let m = p.model.mass_matrix(&q);
            let v = DVec::from_column_slice(&qd);
            let quad = 0.5 * v.dot(&(&m * &v));
            let t = p.model.tree.kinetic_energy(&q, &qd);
            assert!((quad - t).abs() < 1e-12 * t.max(1e-12), "{name}: {quad} vs {t}");
        }
    }
}

#[test]
fn mdot_minus_two_c_is_skew_along_the_velocity() {
    // q̇ᵀ Ṁ q̇ = 2 q̇ᵀ c(q, q̇): power balance of the passive linkage (dE/dt = q̇ᵀτ).
    let h = 1e-6;
    for name in PROBLEMS {
        let p = load(name);
        let mut rng = SplitMix64::new(3);
        for _ in 0..STATES {
            let n = p.model.dof();
            let q = random_vectors(&mut rng, n, 3.0);
            let qd = random_vectors(&mut rng, n, 4.0);
            let shift = |s: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + s * b).collect() };
            let mdot = (p.model.mass_matrix(&shift(h)) - p.model.mass_matrix(&shift(-h))) / (2.0 * h);
            let v = DVec::from_column_slice(&qd);
            let c = p.model.dynamics(&q, &qd).coriolis;
            let lhs = v.dot(&(&mdot * &v));
            let rhs = 2.0 * v.dot(&c);
            let scale = lhs.abs().max(rhs.abs()).max(1e-9);
            assert!((lhs - rhs).abs() < 1e-6 * scale, "{name}: q̇ᵀṀq̇ = {lhs}, 2q̇ᵀc = {rhs}");
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_potential_energy() {
    let h = 1e-6;
    let p = load("shoulder.json");
    let mut rng = SplitMix64::new(4);
    for _ in 0..STATES {
        let q = random_vectors(&mut rng, 3, 3.0);
        let g = p.model.dynamics(&q, &[0.0; 3]).gravity;
        for j in 0..3 {
            let mut a = q.clone();
            let mut b = q.clone();
            a[j] += h;
            b[j] -= h;
            let fd = (p.model.tree.potential_energy(&a) - p.model.tree.potential_energy(&b)) / (2.0 * h);
            assert!((fd - g[j]).abs() < 1e-6 * g.amax().max(1e-3), "joint {j}: {fd} vs {}", g[j]);
        }
    }
}

/// Largest |E(t) − E(0)| and the peak kinetic energy of the passive shoulder (no muscle
/// force: M q̈ = −c − g) released at rest from `q0_deg`, integrated by RK4 with step `h`
/// over `t_end`, and the largest |q2| reached (deg).
fn passive_energy_drift(q0_deg: [f64; 3], h: f64, t_end: f64) -> (f64, f64, f64) {
    let p = load("shoulder.json");
    let model = &p.model;
    let n = model.dof();
    let accel = |x: &DVec| -> DVec {
        let (q, qd) = (x.rows(0, n), x.rows(n, n));
        let d = model.dynamics(q.as_slice(), qd.as_slice());
        let qdd = d.mass_matrix.cholesky().unwrap().solve(&(-(&d.coriolis + &d.gravity)));
        let mut out = DVec::zeros(2 * n);
        out.rows_mut(0, n).copy_from(&qd);
        out.rows_mut(n, n).copy_from(&qdd);
        out
    };
    let mut x = DVec::zeros(2 * n);
    for j in 0..n {
        x[j] = q0_deg[j].to_radians();
    }
    let energy = |x: &DVec| model.mechanical_energy(&x.as_slice()[..n], &x.as_slice()[n..]);
    let e0 = energy(&x);
    let (mut peak_ke, mut max_dev, mut q2_max): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for _ in 0..(t_end / h).round() as usize {
        let k1 = accel(&x);
        let k2 = accel(&(&x + &k1 * (h / 2.0)));
        let k3 = accel(&(&x + &k2 * (h / 2.0)));
        let k4 = accel(&(&x + &k3 * h));
        x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        peak_ke = peak_ke.max(model.tree.kinetic_energy(&x.as_slice()[..n], &x.as_slice()[n..]));
        max_dev = max_dev.max((energy(&x) - e0).abs());
        q2_max = q2_max.max(x[1].to_degrees().abs());
    }
    (max_dev, peak_ke, q2_max)
}

// The shoulder's three revolutes in series (Z, then Y, then X) are Euler angles: at
// q2 = ±90° the first and last axes align, M(q) is singular, and joint-space velocities
// blow up (gimbal lock). A passive arm released near the hanging posture spins about its
// long axis into that singularity, where any fixed-step integrator loses accuracy. The
// conservation tests therefore use swings that stay clear of it, and check that they do.

#[test]
fn passive_shoulder_conserves_energy_under_rk4() {
    let (dev, peak_ke, q2_max) = passive_energy_drift([-30.0, -30.0, -45.0], 1e-3, 2.0);
    assert!(q2_max < 60.0, "premise: the swing stays clear of gimbal lock (max |q2| = {q2_max}°)");
    assert!(peak_ke > 1.0, "the arm should swing (peak KE {peak_ke} J)");
    assert!(dev < 1e-8 * peak_ke, "energy drift {dev} J vs peak KE {peak_ke} J");
}

#[test]
fn energy_drift_is_fourth_order_truncation() {
    // A swing that passes closer to the singularity drifts more, but only by RK4 truncation
    // (≈ h⁴: halving the step divides the drift by ≈ 16), never by a model inconsistency.
    let (d1, ke, q2_max) = passive_energy_drift([-30.0, 27.0, -60.0], 1e-3, 2.0);
    let (d2, _, _) = passive_energy_drift([-30.0, 27.0, -60.0], 5e-4, 2.0);
    assert!(q2_max < 80.0, "max |q2| = {q2_max}°");
    assert!(d1 < 1e-6 * ke, "drift {d1} J vs peak KE {ke} J");
    assert!(d1 / d2 > 10.0, "drift ratio {} for a halved step (expected ≈ 16)", d1 / d2);
}

#[test]
fn moment_arms_and_their_rates_match_finite_differences() {
    let h = 1e-6;
    for name in PROBLEMS {
        let p = load(name);
        let model = &p.model;
        let (n, m) = (model.dof(), model.n_muscles());
        let mut rng = SplitMix64::new(5);
        for _ in 0..STATES {
            let q = random_vectors(&mut rng, n, 1.5);
            let qd = random_vectors(&mut rng, n, 3.0);
            let k = model.muscle_kinematics(&q, &qd);
            for j in 0..n {
                let (mut a, mut b) = (q.clone(), q.clone());
                a[j] += h;
                b[j] -= h;
                let fd = (model.muscle_lengths(&a) - model.muscle_lengths(&b)) / (2.0 * h);
                for i in 0..m {
                    let r = k.moment_arms[(i, j)];
                    assert!(
                        (-fd[i] - r).abs() < 1e-7 * r.abs().max(1e-3),
                        "{name} muscle {i} joint {j}: −∂L/∂q = {} vs R = {r}",
                        -fd[i]
                    );
                }
            }
            // dL/dt = −R q̇ and dR/dt by central differences along q̇.
            let v = DVec::from_column_slice(&qd);
            let ldot = -(&k.moment_arms * &v);
            assert!((&ldot - &k.length_rate).amax() < 1e-12, "{name}: dL/dt ≠ −R q̇");
            let shift = |s: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + s * b).collect() };
            let rdot = (model.moment_arms(&shift(h)) - model.moment_arms(&shift(-h))) / (2.0 * h);
            let scale = rdot.amax().max(1e-3);
            assert!((&rdot - &k.moment_arm_rate).amax() < 1e-6 * scale, "{name}: dR/dt mismatch");
        }
    }
}

#[test]
fn straight_muscle_arm_equals_axis_component_of_d_cross_f() {
    // Paper Eqn. 2: for one straight segment, R_ij = z_jᵀ (d × F̂) with d from joint centre to
    // the humerus attachment and F̂ the unit pull toward the ground point.
    let p = load("shoulder.json");
    let model = &p.model;
    let q = [0.4, -0.3, 0.6];
    let f = model.tree.frames(&q);
    let arms = model.moment_arms(&q);
    for (i, mu) in model.muscles.iter().enumerate() {
        let sinew::model::Geometry::Path(pts) = &mu.geometry else { panic!("shoulder muscles are paths") };
        let ground = pts[0].local;
        let k = pts[1].frame.unwrap();
        let att = f.origin[k] + f.rot[k] * pts[1].local;
        let pull = (ground - att).normalize();
        for j in 0..3 {
            let d = att - f.origin[j];
            let expect = f.axis[j].dot(&d.cross(&pull));
            assert!((expect - arms[(i, j)]).abs() < 1e-12, "{} joint {j}", mu.name);
        }
    }
}

/// The path lengths alone (`muscle_lengths_into`, what the run's metabolics evaluate) are the
/// lengths of the full geometry pass to the bit, over wrapped (arm26: cylinders and
/// ellipsoids), conditional and moving points (leg6dof9musc) and constant-arm muscles.
#[test]
fn lengths_alone_equal_the_full_geometry_pass() {
    for name in ["arm26.json", "leg6dof9musc.json", "shoulder.json", "planar_arm.json"] {
        let p = load(name);
        let n = p.model.dof();
        let (mut full, mut alone) = (sinew::model::Workspace::new(&p.model), sinew::model::Workspace::new(&p.model));
        let mut rng = SplitMix64::new(7);
        for _ in 0..STATES {
            let q = random_vectors(&mut rng, n, 1.5);
            p.model.muscle_geometry_into(&q, &vec![0.0; n], &mut full);
            p.model.muscle_lengths_into(&q, &mut alone);
            assert_eq!(full.kin.length.as_slice(), alone.kin.length.as_slice(), "{name} at q = {q:?}");
        }
    }
}

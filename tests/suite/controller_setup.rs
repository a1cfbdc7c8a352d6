//! The controller's set-up on long chains (issue 29, item 2): the Lyapunov matrix `P` of
//! `AᵀP + PA = −Q` for diagonal gains, checked against two independent solutions (the dense
//! Kronecker system for small `n`, and the residual and positive definiteness for every `n`),
//! on a grid of gains where the Schur-based solve used to fail (a defective eigenvalue of
//! multiplicity `2n` when `kp = kd²/4`), and whole problems of 23 joints that validate.

use sinew::control::{Backstepping, ControllerSettings, PerJoint};
use sinew::math::DMat;

/// `P` from the dense Kronecker form `(I ⊗ Aᵀ + Aᵀ ⊗ I) vec P = −vec Q` (column-major vec),
/// by LU: O(n⁶), an independent check for small `n`.
fn kronecker_solve(a: &DMat, q: &DMat) -> DMat {
    let d = a.nrows();
    let mut k = DMat::zeros(d * d, d * d);
    let at = a.transpose();
    for col in 0..d {
        for row in 0..d {
            let r = row + d * col;
            // (Aᵀ P)[row, col] = Σ_i Aᵀ[row, i] P[i, col]
            for i in 0..d {
                k[(r, i + d * col)] += at[(row, i)];
            }
            // (P A)[row, col] = Σ_i P[row, i] A[i, col]
            for i in 0..d {
                k[(r, row + d * i)] += a[(i, col)];
            }
        }
    }
    let rhs = sinew::math::DVec::from_iterator(d * d, (0..d * d).map(|r| -q[(r % d, r / d)]));
    let x = k.lu().solve(&rhs).expect("the Kronecker system is regular for a stable A");
    DMat::from_fn(d, d, |i, j| x[i + d * j])
}

fn settings(kp: f64, kd: f64) -> ControllerSettings {
    ControllerSettings { kp: PerJoint::Uniform(kp), kd: PerJoint::Uniform(kd), ..ControllerSettings::default() }
}

const GAINS: [f64; 4] = [1.0, 3.0, 4.0, 5.0];

#[test]
fn every_chain_of_6_to_60_joints_sets_up_for_every_gain_pair() {
    let mut failed = Vec::new();
    for n in 6..=60 {
        for kp in GAINS {
            for kd in GAINS {
                match Backstepping::new(&settings(kp, kd), n) {
                    Ok(c) => {
                        let (a, q) = (c.a_matrix(), &c.q);
                        let r = (a.transpose() * &c.p + &c.p * &a + q).amax();
                        assert!(r < 1e-12 * c.p.amax().max(1.0), "n = {n}, kp = {kp}, kd = {kd}: residual {r:e}");
                        assert!(
                            c.p.clone().cholesky().is_some(),
                            "n = {n}, kp = {kp}, kd = {kd}: P not positive definite"
                        );
                    }
                    Err(e) => failed.push(format!("n = {n}, kp = {kp}, kd = {kd}: {e}")),
                }
            }
        }
    }
    assert!(failed.is_empty(), "{} of {} set-ups failed:\n{}", failed.len(), 55 * 16, failed.join("\n"));
}

#[test]
fn the_lyapunov_matrix_equals_the_kronecker_solution_for_small_chains() {
    for n in 1..=6 {
        for kp in GAINS {
            for kd in GAINS {
                // Per-joint gains that differ, so that the blocks are not all alike.
                let kps: Vec<f64> = (0..n).map(|j| kp * (1.0 + 0.25 * j as f64)).collect();
                let kds: Vec<f64> = (0..n).map(|j| kd * (1.0 + 0.1 * j as f64)).collect();
                let qps: Vec<f64> = (0..n).map(|j| 1.0 + 0.5 * j as f64).collect();
                let qvs: Vec<f64> = (0..n).map(|j| 2.0 - 0.2 * j as f64).collect();
                let s = ControllerSettings {
                    kp: PerJoint::Each(kps.clone()),
                    kd: PerJoint::Each(kds.clone()),
                    q_position: PerJoint::Each(qps.clone()),
                    q_velocity: PerJoint::Each(qvs.clone()),
                    ..ControllerSettings::default()
                };
                let c = Backstepping::new(&s, n).expect("diagonal positive gains always set up");
                let p = &c.p;
                let expect = kronecker_solve(&c.a_matrix(), &c.q);
                assert_eq!(c.q.diagonal().as_slice(), [qps.as_slice(), qvs.as_slice()].concat().as_slice());
                assert_eq!(c.kp.as_slice(), kps.as_slice());
                let err = (p - &expect).amax() / expect.amax();
                assert!(err < 1e-12, "n = {n}, kp = {kp}, kd = {kd}: relative error {err:e}");
            }
        }
    }
}

#[test]
fn the_lyapunov_matrix_solves_the_equation_for_chains_up_to_40_joints() {
    for n in [1, 2, 7, 13, 23, 31, 40] {
        for kp in GAINS {
            for kd in GAINS {
                let kps: Vec<f64> = (0..n).map(|j| kp + 0.5 * (j % 3) as f64).collect();
                let kds: Vec<f64> = (0..n).map(|j| kd + 0.25 * (j % 4) as f64).collect();
                let s = ControllerSettings {
                    kp: PerJoint::Each(kps.clone()),
                    kd: PerJoint::Each(kds.clone()),
                    ..ControllerSettings::default()
                };
                let c = Backstepping::new(&s, n).unwrap_or_else(|e| panic!("n = {n}, kp = {kp}, kd = {kd}: {e}"));
                let (a, q, p) = (c.a_matrix(), &c.q, &c.p);
                let r = (a.transpose() * p + p * &a + q).amax();
                assert!(r < 1e-12 * p.amax().max(1.0), "n = {n}, kp = {kp}, kd = {kd}: residual {r:e}");
                assert!((p - p.transpose()).amax() == 0.0, "P is symmetric");
                assert!(p.clone().cholesky().is_some(), "n = {n}: P must be positive definite");
                // Decoupled joints: P couples only a joint's angle with its own speed.
                for i in 0..2 * n {
                    for j in 0..2 * n {
                        if i % n != j % n {
                            assert_eq!(p[(i, j)], 0.0, "n = {n}: P[{i}, {j}] couples two joints");
                        }
                    }
                }
            }
        }
    }
}

/// A chain of `n` revolute joints (unit links, 1 kg each) with one muscle per joint spanning
/// it, as a problem file: a model whose set-up needs a controller of size `n`.
fn chain_problem_json(n: usize, kp: f64, kd: f64) -> String {
    let mut joints = Vec::new();
    let mut bodies = Vec::new();
    let mut muscles = Vec::new();
    for j in 0..n {
        let parent = if j == 0 { "null".to_string() } else { format!("\"b{}\"", j - 1) };
        let origin = if j == 0 { "[0, 0, 0]" } else { "[0, -1, 0]" };
        joints.push(format!(
            r#"{{"name": "j{j}", "kind": "revolute", "parent": {parent}, "origin": {origin}, "axis": [0, 0, 1]}}"#
        ));
        bodies.push(format!(
            r#"{{"name": "b{j}", "joint": "j{j}", "mass": 1.0, "com": [0, -0.5, 0], "inertia": {{"ixx": 0.1, "iyy": 0.1, "izz": 0.1}}}}"#
        ));
        let (origin_body, origin_y) = if j == 0 { ("ground".to_string(), 0.3) } else { (format!("b{}", j - 1), -0.7) };
        muscles.push(format!(
            r#"{{"name": "m{j}", "f_max": 500, "l_opt": 0.1, "l_slack": 0.2, "path": [{{"body": "{origin_body}", "point": [0.1, {origin_y}, 0]}}, {{"body": "b{j}", "point": [0.1, -0.2, 0]}}]}}"#
        ));
    }
    let zeros = vec!["0"; n].join(", ");
    format!(
        r#"{{"name": "chain{n}", "gravity": [0, -9.81, 0], "joints": [{}], "bodies": [{}], "muscles": [{}],
            "controller": {{"kp": {kp}, "kd": {kd}}}, "reference": {{"type": "step", "target_deg": [{zeros}]}}}}"#,
        joints.join(", "),
        bodies.join(", "),
        muscles.join(", ")
    )
}

#[test]
fn a_23_joint_chain_with_default_gains_validates() {
    // kp = kd = 4 (the defaults) on 23 joints: gait2354's and gait2392's size, which stopped
    // with "the Lyapunov equation has no solution".
    let p = sinew::Problem::from_json_str(&chain_problem_json(23, 4.0, 4.0), std::path::Path::new("chain23.json"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.controller.p.nrows(), 46);
}

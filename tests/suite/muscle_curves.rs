//! The Hill-type muscle curves of model-shoulder.md: inverses, end points, monotonicity and
//! C¹ continuity of the force–velocity curve at u = 0.

use crate::common::*;

#[test]
fn every_bundled_muscle_has_consistent_curves() {
    for name in ["shoulder.json", "planar_arm.json"] {
        let p = load(name);
        for mu in &p.model.muscles {
            let h = &mu.hill;
            let c = h.authors().expect("bundled problems use the authors' curves");
            let tag = format!("{name}/{}", mu.name);
            // Series element and its inverse.
            for k in 1..=50 {
                let s = h.l_slack * (1.0 + 0.05 * k as f64 / 50.0);
                let back = h.tendon_length(h.force(s));
                assert!((back - s).abs() < 1e-12 * s, "{tag}: Φ⁻¹(Φ(S)) = {back} vs {s}");
                // Φ′ by central differences.
                let d = 1e-9;
                let fd = (h.force(s + d) - h.force(s - d)) / (2.0 * d);
                assert!((fd - h.force_slope(s)).abs() < 1e-5 * h.force_slope(s), "{tag}: Φ′");
            }
            assert_eq!(h.force(h.l_slack * 0.99), 0.0, "{tag}: slack tendon carries no force");
            assert!((h.force(h.l_slack * (1.0 + c.strain_at_f_max)) - h.f_max).abs() < 1e-9 * h.f_max);
            // Force–velocity end points.
            assert!((h.force_velocity(0.0, h.l_opt) - 1.0).abs() < 1e-15, "{tag}: g(0) = 1");
            assert!(h.force_velocity(h.v_max, h.l_opt).abs() < 1e-15, "{tag}: g(V_m) = 0");
            assert!((h.force_velocity(-1e9 * h.v_max, h.l_opt) - c.fv_g_max).abs() < 1e-6, "{tag}: g → g_max");
            // Strictly decreasing on a fine grid spanning both branches.
            let grid: Vec<f64> = (-400..=400).map(|k| k as f64 / 200.0 * h.v_max).filter(|u| *u <= h.v_max).collect();
            for w in grid.windows(2) {
                assert!(
                    h.force_velocity(w[1], h.l_opt) < h.force_velocity(w[0], h.l_opt),
                    "{tag}: g not decreasing at {}",
                    w[0]
                );
            }
            // Continuity of value and slope at 0.
            let e = 1e-7 * h.v_max;
            let slope_right = (h.force_velocity(e, h.l_opt) - h.force_velocity(0.0, h.l_opt)) / e;
            let slope_left = (h.force_velocity(0.0, h.l_opt) - h.force_velocity(-e, h.l_opt)) / e;
            let expect = -(1.0 + c.fv_shape_a) / (c.fv_shape_a * h.v_max);
            assert!(
                (h.force_velocity(e, h.l_opt) - h.force_velocity(-e, h.l_opt)).abs() < 1e-5,
                "{tag}: g continuous at 0"
            );
            assert!((slope_right - expect).abs() < 1e-4 * expect.abs(), "{tag}: right slope {slope_right} vs {expect}");
            assert!((slope_left - expect).abs() < 1e-4 * expect.abs(), "{tag}: left slope {slope_left} vs {expect}");
            // Inverse on both branches.
            for u in grid.iter().filter(|u| u.abs() > 0.0 && **u < h.v_max) {
                let back = h.force_velocity_inverse(h.force_velocity(*u, h.l_opt), h.l_opt);
                assert!((back - u).abs() < 1e-9 * h.v_max, "{tag}: g⁻¹(g({u})) = {back}");
            }
            assert_eq!(h.force_velocity_inverse(c.fv_g_max, h.l_opt), f64::NEG_INFINITY);
            // Force–length peak and activation recovery.
            assert!((h.force_length(h.l_opt) - 1.0).abs() < 1e-15);
            let (a, l_ce, u) = (0.37, 0.9 * h.l_opt, 0.1 * h.v_max);
            let phi = a * h.f_max * h.force_length(l_ce) * h.force_velocity(u, h.l_opt) + h.parallel_force(l_ce);
            assert!((h.activation(phi, l_ce, u) - a).abs() < 1e-12, "{tag}: activation recovery");
        }
    }
}

/// Thelen's toe constants are the bits the library's `exp`/`exp_m1` give for `k_toe` (the
/// curves used to compute them at every evaluation; a different constant would move every
/// Thelen tendon force).
#[test]
fn thelen_toe_constants_are_the_exponentials_of_k_toe() {
    use sinew::model::curves::thelen2003::{EXPM1_K_TOE, EXP_K_TOE, K_TOE};
    assert_eq!(EXP_K_TOE.to_bits(), K_TOE.exp().to_bits());
    assert_eq!(EXPM1_K_TOE.to_bits(), K_TOE.exp_m1().to_bits());
}

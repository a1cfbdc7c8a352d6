//! The closed loop on a walk (issue 35): gait10dof18musc along its RRA kinematics, 0.6–1.9 s,
//! with the measured ground reactions known to the controller and the pipeline's residual and
//! reserve actuators, as `sinew simulate subject01.osim --motion subject_adjusted_Kinematics_q.sto
//! --external-loads subject01_walk_grf.xml --actuators gait10dof_Reserve_Actuators.xml
//! --t-start 0.6 --t-end 1.9` runs it: the choices a closed loop needs are made and reported,
//! the QP and effort resolvers track within CMC's figures (0.05° RMS per rotational coordinate,
//! 1 mm per translation) with every muscle inside its window, and the certificate holds: the
//! delivered torque rate is the required one at every record.

use crate::common::opensim_data;
use sinew::io::problem::{with_window, ActuatorPatch, ClosedLoopPreparation, ProblemSource};
use sinew::model::MotionType;
use sinew::report::{summarise, LIMIT_TOLERANCE};
use sinew::{simulate, Problem, ResolverKind};

/// The walk as `sinew simulate` prepares it from the command line.
fn walk() -> (Problem, ClosedLoopPreparation) {
    let g = |n: &str| opensim_data(&format!("gait10dof18musc/{n}"));
    let s =
        ProblemSource::read(&g("subject01.osim")).unwrap().with_motion(&g("subject_adjusted_Kinematics_q.sto"), None);
    let s = ProblemSource { file: with_window(&s.file, Some(0.6), Some(1.9)).unwrap(), path: s.path };
    let patch = ActuatorPatch::read(&[g("gait10dof_Reserve_Actuators.xml")], false, None, None).unwrap();
    let s = s.with_external_loads(Some(&g("subject01_walk_grf.xml")), None).with_actuators(&patch).unwrap();
    let (s, prep) = s.for_closed_loop();
    (s.validate().unwrap(), prep)
}

#[test]
fn a_closed_loop_along_a_motion_reports_what_it_chose() {
    let (p, prep) = walk();
    let chosen = |k: &str| prep.choices.iter().find(|c| c.setting == k).map(|c| c.value);
    // The unfiltered RRA kinematics (19 µs … 1 ms steps) could not be splined for a jerk; the
    // loads are filtered at the same cut-off; a model without a problem file gets tracking gains.
    assert_eq!(chosen("reference.lowpass_hz"), Some(6.0));
    assert_eq!(chosen("external_loads_lowpass_hz"), Some(6.0));
    assert_eq!(chosen("controller.kp"), Some(400.0));
    assert_eq!(chosen("resolver.limits.window_margin"), Some(2e-3));
    assert_eq!(p.reference.motion().unwrap().lowpass.map(|f| f.cutoff_hz), Some(6.0));
    // A problem file's own sections are kept: only the filters are chosen for it.
    let s = crate::common::source("gait10dof18musc_walk.json");
    let kp = s.file.controller.kp.clone();
    let (s, prep) = s.for_closed_loop();
    assert!(prep.choices.iter().all(|c| !c.setting.starts_with("controller") && !c.setting.starts_with("simulation")));
    assert_eq!(s.file.controller.kp, kp);
}

#[test]
fn qp_and_effort_track_the_walk_within_cmc_figures_inside_every_window() {
    let (p, _) = walk();
    let types = p.model.tree.motion_types().to_vec();
    for resolver in [ResolverKind::Qp, ResolverKind::Effort] {
        let mut o = p.sim_options();
        o.resolver = resolver;
        let run = simulate(&p, &o).unwrap();
        let s = summarise(&p, &run);
        let t = &s.tracking;
        assert_eq!(t.rms_error_per_coordinate.len(), types.len());
        for (j, ty) in types.iter().enumerate() {
            let (rms, limit) =
                (t.rms_error_per_coordinate[j], if *ty == MotionType::Translational { 1e-3 } else { 0.05 });
            assert!(rms <= limit, "{resolver:?}: {} RMS error {rms} (limit {limit})", t.coordinates[j]);
        }
        // Every muscle inside its window: activation in [a_min, a_max], force in [F_min, F_max].
        let v = &s.violations;
        assert_eq!(
            (
                v.steps_activation_below_min,
                v.steps_activation_above_max,
                v.steps_force_below_min,
                v.steps_force_above_max
            ),
            (0, 0, 0, 0),
            "{resolver:?}"
        );
        for r in &run.trace.steps {
            for (i, lim) in p.limits.iter().enumerate() {
                let a = r.activation[i];
                assert!(a >= lim.a_min - LIMIT_TOLERANCE && a <= lim.a_max + LIMIT_TOLERANCE, "{resolver:?}: a = {a}");
            }
        }
        // The certificate: the torque rate delivered is the one the law requires, at every record.
        assert!(s.lyapunov.max_zeta_rate_error < 1e-8, "{resolver:?}: {}", s.lyapunov.max_zeta_rate_error);
        assert_eq!(s.lyapunov.frac_vdot_positive, 0.0, "{resolver:?}");
        // The residuals carry what the ground reactions and the kinematics disagree on: the
        // pelvis forces stay within OpenSim's "OK" limit of 25 N RMS, far below the peak.
        let acts = s.actuators.as_ref().expect("the actuators' report");
        for a in acts.actuators.iter().filter(|a| a.name == "FX" || a.name == "FY") {
            assert!(a.rms < 25.0, "{resolver:?}: {} RMS {} N", a.name, a.rms);
        }
    }
}

#[test]
fn the_effort_resolver_follows_static_optimisation_along_the_walk() {
    use sinew::static_opt::along::{static_opt_along_until, MotionStaticOptSettings};
    let (p, _) = walk();
    let mut o = p.sim_options();
    o.resolver = ResolverKind::Effort;
    let run = simulate(&p, &o).unwrap();
    // Static optimisation along the same (filtered) walk, every 50th frame of the resampled
    // table (about every millisecond).
    let motion = p.reference.motion().unwrap();
    let settings = MotionStaticOptSettings { step_interval: 50, ..MotionStaticOptSettings::default() };
    let so = static_opt_along_until(&p.model, &p.actuators, &p.loads, motion, &settings, &|| false).unwrap();
    let t0 = motion.time[0];
    let steps = &run.trace.steps;
    let m = p.model.n_muscles();
    let (mut sq, mut count, mut worst) = (vec![0.0; m], 0usize, 0.0_f64);
    for (k, t) in so.time.iter().enumerate() {
        // The run's record nearest to the frame (records every ms on the run's clock).
        let i = steps.partition_point(|r| r.t < t - t0).min(steps.len() - 1);
        for j in 0..m {
            sq[j] += (steps[i].activation[j] - so.activation[k][j]).powi(2);
        }
        count += 1;
    }
    let overall = (sq.iter().sum::<f64>() / (count * m) as f64).sqrt();
    for s in &sq {
        worst = worst.max((s / count as f64).sqrt());
    }
    // From the start (the loop starts at static optimisation's first frame: no transient);
    // the worst muscle (bifemsh_r, 0.10) departs for a few tens of ms after each path switch.
    assert!(overall <= 0.05, "RMS {overall} from static optimisation (worst muscle {worst})");
    assert!(worst <= 0.15, "worst muscle RMS {worst}");
}

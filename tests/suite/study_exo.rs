//! The exoskeleton study (issue 36 item 3, `problems/studies/ankle_exo.json`): static
//! optimisation and metabolic cost of gait10dof18musc's walk under a passive ankle spring over
//! its stiffness and an active plantarflexion torque over its peak and onset. Checked against
//! the independent paths to the same numbers: the tutorial's spring as OpenSim 4.6 writes it
//! (`subject01_spring.osim`) through `sinew static-opt`'s own metabolics, OpenSim's own
//! activation changes for that spring, and the physics of more assistance; a sharded run
//! equals the full one.

use crate::common::{g10_walk, opensim_data, problem_path};
use sinew::io::table::read_table;
use sinew::report::metabolics::MetabolicsRequest;
use sinew::run::study::{run_study, RunConfig, Study, StudyReport, VariantReport};
use sinew::static_opt::along::MotionStaticOptSettings;

fn exo() -> StudyReport {
    let study = Study::from_file(problem_path("studies/ankle_exo.json")).unwrap();
    run_study(&study, &RunConfig::default()).unwrap()
}

fn variant<'a>(r: &'a StudyReport, name: &str) -> &'a VariantReport {
    r.variant(name).unwrap_or_else(|| panic!("no variant {name}"))
}

/// The time-averaged static-optimisation metabolic power (W) of `model` along the walk.
fn direct_metabolic_w(model: &str) -> f64 {
    let p = g10_walk(model);
    let so = sinew::static_optimization(&p, &MotionStaticOptSettings::default()).unwrap();
    let (t, _) = MetabolicsRequest::Default.static_opt(&p.model, &so).unwrap();
    t.unwrap().summary().mean_total_w
}

/// The time average (trapezoidal) of a column of an OpenSim table.
fn time_mean(file: &str, column: &str) -> f64 {
    let t = read_table(&opensim_data("oracle").join(file)).unwrap();
    let y = &t.columns[t.labels.iter().position(|l| l == column).unwrap()];
    let n = t.time.len();
    (1..n).map(|k| 0.5 * (y[k] + y[k - 1]) * (t.time[k] - t.time[k - 1])).sum::<f64>() / (t.time[n - 1] - t.time[0])
}

#[test]
fn the_exoskeleton_study_agrees_with_the_independent_paths() {
    let r = exo();
    assert!(r.complete && r.failed_runs() == 0, "every variant runs");
    let base = variant(&r, "no assistance");
    let spring = variant(&r, "spring 30 N·m/° (tutorial)");
    // The baseline and the tutorial spring equal `sinew static-opt` on the OpenSim models
    // (the spring there as OpenSim 4.6 wrote it, here as the study's JSON load).
    let (b, s) = (direct_metabolic_w("subject01.osim"), direct_metabolic_w("subject01_spring.osim"));
    assert!((base.metabolic_w.unwrap() - b).abs() < 1e-9 * b, "{:?} vs {b}", base.metabolic_w);
    assert!((spring.metabolic_w.unwrap() - s).abs() < 1e-6 * s, "{:?} vs {s}", spring.metabolic_w);
    let change = spring.metabolic_change_pct.unwrap();
    assert!((change - 100.0 * (s - b) / b).abs() < 1e-4, "{change}");
    // The tutorial spring saves energy, by a few per cent (same sign and order as measured with
    // unpowered ankle exoskeletons: Collins, Wiggin & Sawicki 2015, 7.2 ± 2.6 %).
    assert!((-10.0..-1.0).contains(&change), "{change} %");
    // Its activation changes are OpenSim's own for that spring (time averages; the issue asks
    // within 0.03).
    for m in ["soleus_r", "gastroc_r", "tib_ant_r"] {
        let mine =
            spring.muscles.iter().find(|x| x.name == m).unwrap().delta.as_ref().unwrap().mean_activation.unwrap();
        let theirs = time_mean("g10_so_spring_strong_tight_activation.sto", m)
            - time_mean("g10_so_strong_tight_activation.sto", m);
        assert!((mine - theirs).abs() < 1e-3, "{m}: sinew {mine:+.4}, OpenSim {theirs:+.4}");
    }
    // More plantarflexion assistance, less soleus: monotone in the active torque's peak.
    for when in ["early", "late"] {
        let soleus = |peak: u32| {
            let v = variant(&r, &format!("active {peak} N·m {when}"));
            v.muscles.iter().find(|x| x.name == "soleus_r").unwrap().mean_activation.unwrap()
        };
        let base_soleus = base.muscles.iter().find(|x| x.name == "soleus_r").unwrap().mean_activation.unwrap();
        assert!(base_soleus > soleus(10) && soleus(10) > soleus(20) && soleus(20) > soleus(30), "{when}");
    }
    // The report names the best variant and draws the metabolic change.
    let text = sinew::output::study::table(&r);
    assert!(text.contains("metabolic power over the motion") && text.contains("best: "), "{text}");
}

#[cfg(feature = "cli")]
#[test]
fn a_sharded_exoskeleton_study_equals_the_full_one() {
    let dir = std::env::temp_dir().join(format!("sinew-exo-{}", std::process::id()));
    let study = problem_path("studies/ankle_exo.json").display().to_string();
    let sinew = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (full, parts, merged) = (dir.join("full"), dir.join("parts"), dir.join("merged"));
    let s = |p: &std::path::Path| p.display().to_string();
    sinew(&["study", &study, "--no-plots", "-q", "--out", &s(&full)]);
    for k in 0..2 {
        sinew(&["study", &study, "--no-plots", "-q", "--shard", &format!("{k}/2"), "--out", &s(&parts)]);
    }
    sinew(&["study-merge", &s(&parts), "--no-plots", "-q", "--out", &s(&merged)]);
    let variants = |d: &std::path::Path| -> serde_json::Value {
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("study.json")).unwrap()).unwrap();
        v["variants"].clone()
    };
    let (a, b) = (variants(&full), variants(&merged));
    assert!(a.as_array().unwrap().iter().all(|v| v["metabolic_w"].is_number()));
    assert_eq!(a, b, "the merged shards give the full study's variants");
    let _ = std::fs::remove_dir_all(&dir);
}

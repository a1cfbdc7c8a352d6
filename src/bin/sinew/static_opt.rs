//! `sinew static-opt`: static optimisation along a motion, as OpenSim's StaticOptimization.

use crate::args::{ActuatorArgs, MotionOn};
use crate::report::Report;
use crate::simulate::motion_notes;
use anyhow::{bail, Result};
use sinew::io::atomic::{ensure_dir, wait_for_flushes, write_json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What `sinew static-opt` was asked for besides the problem.
pub struct StaticOptArgs {
    pub motion: MotionOn,
    pub out: Option<PathBuf>,
    pub no_plots: bool,
    pub actuators: ActuatorArgs,
    /// `--metabolics`: `None` is the default (Umberger 2010 where the muscles allow it).
    pub metabolics: Option<String>,
    /// `--step-interval`: every N-th frame.
    pub step_interval: usize,
    /// `--joint-reactions SPEC`: the reactions to compute from the frames' forces.
    pub joint_reactions: Option<String>,
    /// `--activation-exponent P` and `--no-muscle-physiology` (OpenSim's options).
    pub options: sinew::static_opt::FrameOptions,
}

pub fn run(problem: &Path, a: StaticOptArgs) -> Result<Report> {
    use sinew::report::static_opt::StaticOptSummary;
    use sinew::static_opt::along::MotionStaticOptSettings;
    let clock = std::time::Instant::now();
    let StaticOptArgs { motion: on, out, no_plots, actuators, metabolics, step_interval, joint_reactions, options } = a;
    let metabolic = sinew::report::metabolics::MetabolicsRequest::parse(metabolics.as_deref(), "--metabolics")?;
    let motion = on.motion.as_path();
    let p = on.load(problem, &actuators)?;
    let Some(m) = p.reference.motion() else { bail!("{}: not a motion", motion.display()) };
    let settings = MotionStaticOptSettings { step_interval, options, ..MotionStaticOptSettings::default() };
    settings.validate().map_err(|e| anyhow::anyhow!("--{}: {}", e.field.replace('_', "-"), e.reason))?;
    let dir = out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}-static-opt", p.name)));
    ensure_dir(&dir)?;
    // The figure's buffers are made (and the font parsed) on a thread while the frames are
    // solved.
    let canvas = (!no_plots).then(|| {
        let muscles: Vec<String> = p.model.muscles.iter().map(|m| m.name.clone()).collect();
        let actuators = p.actuators.items.len();
        std::thread::spawn(move || sinew::output::figures::static_opt_canvas(&muscles, actuators))
    });
    let started = clock.elapsed().as_secs_f64();
    let requests = joint_reactions
        .as_deref()
        .map(|spec| {
            sinew::dynamics::ReactionRequest::parse_list(spec, &p.model)
                .map_err(|e| anyhow::anyhow!("--joint-reactions: {e}"))
        })
        .transpose()?;
    let so = sinew::static_optimization(&p, &settings)?;
    // From here the figure's top half is drawn on a thread of its own while the rest is
    // computed and the tables are written; then this thread draws the bottom half.
    let rest = || -> Result<_> {
        let reactions = requests
            .as_deref()
            .map(|r| sinew::run::joint_reaction::joint_reactions_of_static_opt(&p, &so, r))
            .transpose()?;
        // Metabolic rates of every frame (the default is skipped, with a note, when a muscle
        // lacks what it needs).
        let (energy, note) = metabolic.static_opt(&p.model, &so)?;
        let computed = clock.elapsed().as_secs_f64();
        sinew::output::opensim::write_static_opt_tables(&so, &dir, &p.name)?;
        if let Some(t) = &energy {
            sinew::output::opensim::write_metabolics_sto(t, &dir, &p.name)?;
        }
        if let Some(r) = &reactions {
            sinew::output::joint_reactions::write_sto(
                &dir.join(sinew::output::joint_reactions::JOINT_REACTION_STO),
                r,
            )?;
        }
        Ok((reactions, energy, note, computed, clock.elapsed().as_secs_f64()))
    };
    let (done, figure) = if no_plots {
        (rest(), Ok(()))
    } else {
        let title = format!("Static optimization activations, {}", p.name);
        let figure = dir.join(sinew::output::opensim::ACTIVATION_PNG);
        let canvas = canvas.and_then(|h| h.join().ok());
        sinew::output::figures::static_opt_figure_split(&figure, &title, &so, canvas, rest)
    };
    let (reactions, energy, note, computed, written) = done?;
    figure?;
    if let (false, Some(r)) = (no_plots, &reactions) {
        sinew::output::joint_reactions::figure(
            &dir.join(sinew::output::joint_reactions::JOINT_REACTION_PNG),
            &format!("Joint reactions, {}", p.name),
            r,
        )?;
    }
    // The figures' time is what they added after the tables were written.
    let drawn = clock.elapsed().as_secs_f64();
    let mut summary = StaticOptSummary::of(&p, m, &so);
    summary.metabolics = energy.as_ref().map(|t| t.summary());
    summary.joint_reactions =
        reactions.as_ref().map(|r| sinew::report::joint_reactions::JointReactionSummary::of(&p.model, r));
    let flush_wait = wait_for_flushes()?;
    summary.wall_split_s = Some(sinew::report::WallSplit {
        setup: started,
        compute: computed - started,
        recording: 0.0,
        writing: written - computed,
        figures: drawn - written,
        flush_wait,
        total: clock.elapsed().as_secs_f64(),
    });
    write_json(&dir.join("summary.json"), &summary)?;
    let mut s = String::new();
    writeln!(
        s,
        "{}: static optimization over {} frames of {}{}: {:.2} µs per frame (inverse dynamics + QP), {} failed, largest torque residual {:.2e} N·m",
        p.name,
        summary.frames,
        motion.display(),
        on.lowpass_hz.map_or(String::new(), |f| format!(" (low-pass {f} Hz)")),
        summary.mean_us_per_frame,
        summary.failed_frames,
        summary.max_torque_residual_nm
    )?;
    writeln!(s, "{:<18} {:>10}", "muscle", "peak a")?;
    for (name, a) in summary.muscles.iter().zip(&summary.peak_activation) {
        writeln!(s, "{name:<18} {a:>10.4}")?;
    }
    if let Some(report) = &summary.actuators {
        s += &sinew::output::summary::actuators_table(report);
    }
    if let Some(e) = &summary.metabolics {
        writeln!(
            s,
            "metabolic power ({}, excitation = activation): mean {:.1} W ({:.2} W/kg), peak {:.1} W, basal {:.1} W",
            e.model, e.mean_total_w, e.mean_total_w_per_kg, e.peak_total_w, e.basal_w
        )?;
    }
    if let Some(r) = &summary.joint_reactions {
        writeln!(s, "joint reactions ({:.2} µs per frame):", r.mean_us_per_frame)?;
        s += &r.table();
    }
    writeln!(
        s,
        "wrote static_optimization_activation.sto, static_optimization_force.sto, {}{}summary.json{} to {}",
        if energy.is_some() { "metabolics.sto, " } else { "" },
        if reactions.is_some() { "joint_reaction.sto, " } else { "" },
        if no_plots { "" } else { " and a figure" },
        dir.display()
    )?;
    let mut warnings = motion_notes(&p);
    if let Some(report) = &summary.actuators {
        warnings.extend(sinew::report::actuators::warnings(report, None));
    }
    warnings.extend(note);
    // Failed frames: one line (summary.json lists them all); every frame failed is an error,
    // after the files (which hold the best achievable activations) are written.
    if let Some(line) = sinew::report::static_opt::failure_line(&so) {
        if summary.failed_frames == summary.frames {
            // The motion's notes (e.g. degrees read as radians) often say why: before the error.
            for w in &warnings {
                eprintln!("{w}");
            }
            bail!(
                "{}: {line} (the best achievable activations are in {}; summary.json lists every frame)",
                p.name,
                dir.display()
            );
        }
        warnings.push(format!("warning: {line} (summary.json lists them all)"));
    }
    Ok(Report { stdout: s, warnings })
}

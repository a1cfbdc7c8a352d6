//! The `sinew` command-line tool. See `sinew --help` and the README.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use sinew::output::{ensure_dir, write_atomic, write_json};
use sinew::report::{summarise, RunSummary};
use sinew::sim::{simulate, SimOptions};
use sinew::{Problem, ResolverKind};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "sinew",
    version,
    about = "Backstepping control of muscle-driven musculoskeletal models, with redundancy resolution by pseudoinverse or QP"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Load and check a problem file; print a short summary.
    Validate {
        /// Problem file (JSON).
        problem: PathBuf,
    },
    /// Model quantities at one state: M, c, g, muscle lengths and moment arms.
    Inspect {
        /// Problem file (JSON).
        problem: PathBuf,
        /// Joint angles (rad), comma separated.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, required = true)]
        q: Vec<f64>,
        /// Joint velocities (rad/s), comma separated; default 0.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qd: Option<Vec<f64>>,
        /// Read --q in degrees and --qd in deg/s instead.
        #[arg(long)]
        deg: bool,
        /// Print one JSON object (the interface other tools read).
        #[arg(long)]
        json: bool,
    },
    /// Run one closed-loop simulation; write trajectory.csv, summary.json and plots.
    Simulate {
        /// Problem file (JSON).
        problem: PathBuf,
        /// Resolver (default: the problem file's).
        #[arg(long)]
        resolver: Option<ResolverKind>,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Run each resolver on the same problem and seed; print a side-by-side table and write
    /// compare.json plus comparison figures.
    Compare {
        /// Problem file (JSON).
        problem: PathBuf,
        /// Resolvers, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "pinv,qp")]
        resolvers: Vec<ResolverKind>,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Run a what-if weighting study (every variant × seed, in parallel); print a table and
    /// write study.json, study.csv and figures (or, with --shard, a partial result).
    Study {
        /// Study file (JSON).
        study: PathBuf,
        /// Output folder (default `out/<study name>/`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all available cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only shard K of N (0-based K, e.g. `$SLURM_ARRAY_TASK_ID/4`): the jobs whose
        /// index ≡ K (mod N); writes `study-part-K-of-N.json` for `sinew study-merge`.
        #[arg(long, value_parser = parse_shard_arg)]
        shard: Option<(usize, usize)>,
        /// Reuse finished jobs' results in `DIR/runs/` that belong to this study.
        #[arg(long)]
        resume: bool,
        /// Skip the PNG figures.
        #[arg(long)]
        no_plots: bool,
    },
    /// Convert an OpenSim 4 model (.osim) into a sinew problem file; print what was imported
    /// and what was skipped.
    Import {
        /// OpenSim model file.
        model: PathBuf,
        /// Problem file to write (JSON).
        #[arg(long)]
        out: PathBuf,
        /// Drop unsupported elements that change kinematics or paths (with a warning written
        /// into the problem's description) instead of failing.
        #[arg(long)]
        skip_unsupported: bool,
    },
    /// Merge the partial results of a sharded study into the full report (same table,
    /// study.json, study.csv and figures as one unsharded run).
    StudyMerge {
        /// Folders holding `study-part-K-of-N.json` files (or such files).
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output folder (default: the first folder given).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Skip the PNG figures.
        #[arg(long)]
        no_plots: bool,
    },
}

fn parse_shard_arg(s: &str) -> std::result::Result<(usize, usize), String> {
    sinew::study::parse_shard(s)
}

/// Flags shared by the commands that simulate; each overrides the problem file's setting.
#[derive(clap::Args)]
struct RunArgs {
    /// Seed of the random initial posture.
    #[arg(long)]
    seed: Option<u64>,
    /// Duration (s).
    #[arg(long)]
    t_end: Option<f64>,
    /// Step (s).
    #[arg(long)]
    dt: Option<f64>,
    /// Output folder.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Skip the PNG figures.
    #[arg(long)]
    no_plots: bool,
}

impl RunArgs {
    fn options(&self, p: &Problem) -> SimOptions {
        let mut o = SimOptions::from_problem(p);
        o.seed = self.seed.unwrap_or(o.seed);
        o.t_end_s = self.t_end.unwrap_or(o.t_end_s);
        o.dt_s = self.dt.unwrap_or(o.dt_s);
        o
    }

    fn out_dir(&self, default: String) -> PathBuf {
        self.out.clone().unwrap_or_else(|| PathBuf::from("out").join(default))
    }
}

fn vector_arg(name: &str, v: &[f64], n: usize, deg: bool) -> Result<Vec<f64>> {
    if v.len() != n {
        bail!("--{name}: got {} values, the model has {n} joints", v.len());
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        bail!("--{name}: value {} ({}) is not a finite number", i + 1, v[i]);
    }
    Ok(v.iter().map(|x| if deg { x.to_radians() } else { *x }).collect())
}

fn rows(m: &sinew::math::DMat) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect()
}

fn inspect(problem: &Path, q: &[f64], qd: Option<&[f64]>, deg: bool, json: bool) -> Result<()> {
    let p = load_problem(problem)?;
    let n = p.model.dof();
    let q = vector_arg("q", q, n, deg)?;
    let qd = match qd {
        Some(v) => vector_arg("qd", v, n, deg)?,
        None => vec![0.0; n],
    };
    let d = p.model.dynamics(&q, &qd);
    let k = p.model.muscle_kinematics(&q, &qd);
    let muscles: Vec<serde_json::Value> = p
        .model
        .muscles
        .iter()
        .enumerate()
        .map(|(i, mu)| {
            serde_json::json!({
                "name": mu.name,
                "length": k.length[i],
                "length_rate": k.length_rate[i],
                "moment_arms": k.moment_arms.row(i).iter().copied().collect::<Vec<f64>>(),
                "moment_arm_rates": k.moment_arm_rate.row(i).iter().copied().collect::<Vec<f64>>(),
            })
        })
        .collect();
    if json {
        let v = serde_json::json!({
            "q": q, "qd": qd,
            "coordinates": p.model.tree.coordinate_names(),
            "mass_matrix": rows(&d.mass_matrix),
            "coriolis": d.coriolis.as_slice(),
            "gravity": d.gravity.as_slice(),
            "total_mass": p.model.tree.total_mass(),
            "kinetic_energy": p.model.tree.kinetic_energy(&q, &qd),
            "potential_energy": p.model.tree.potential_energy(&q),
            "muscles": muscles,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let names = p.model.tree.coordinate_names();
    println!(
        "{} at q = {:?} deg, q̇ = {:?} rad/s",
        p.name,
        q.iter().map(|x| round(x.to_degrees(), 4)).collect::<Vec<_>>(),
        qd
    );
    println!("joints: {}", names.join(", "));
    println!("mass matrix M(q) (kg·m²):");
    for r in rows(&d.mass_matrix) {
        println!("  {}", r.iter().map(|x| format!("{x:12.6e}")).collect::<Vec<_>>().join(" "));
    }
    println!("coriolis c(q, q̇) (N·m): {}", fmt_vec(d.coriolis.as_slice()));
    println!("gravity  g(q)    (N·m): {}", fmt_vec(d.gravity.as_slice()));
    println!("total mass: {:.5} kg", p.model.tree.total_mass());
    println!("{:<18} {:>10}  moment arms (mm) per joint", "muscle", "length (m)");
    for (i, mu) in p.model.muscles.iter().enumerate() {
        let arms: Vec<String> = k.moment_arms.row(i).iter().map(|x| format!("{:8.2}", x * 1000.0)).collect();
        println!("{:<18} {:>10.5}  {}", mu.name, k.length[i], arms.join(" "));
    }
    Ok(())
}

fn round(x: f64, d: i32) -> f64 {
    let s = 10f64.powi(d);
    (x * s).round() / s
}

fn fmt_vec(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:12.6e}")).collect::<Vec<_>>().join(" ")
}

fn validate(problem: &Path) -> Result<()> {
    let p = load_problem(problem)?;
    let m = &p.model;
    println!("{}: ok", problem.display());
    println!("  name: {}", p.name);
    println!("  degrees of freedom: {} ({})", m.dof(), m.tree.coordinate_names().join(", "));
    println!(
        "  bodies: {} ({})",
        m.tree.bodies.len(),
        m.tree.bodies.iter().map(|b| b.name.as_str()).collect::<Vec<_>>().join(", ")
    );
    println!(
        "  muscles: {} ({})",
        m.n_muscles(),
        m.muscles.iter().map(|mu| mu.name.as_str()).collect::<Vec<_>>().join(", ")
    );
    println!("  total mass: {:.5} kg", m.tree.total_mass());
    println!(
        "  reference target: {:?} deg",
        p.reference.target().iter().map(|x| round(x.to_degrees(), 3)).collect::<Vec<_>>()
    );
    Ok(())
}

/// Print the one-screen summary of a run.
fn print_summary(s: &RunSummary) {
    let settle = s.tracking.settling_time_s.map_or("never".to_string(), |t| format!("{t:.3} s"));
    println!(
        "{} / {} / seed {}: RMS error {:.3}°, final error {:.4}°, settling {} | V {:.3e} → {:.3e} | {} evaluations, {:.1} µs mean solve, {} saturated | wall {:.2} s",
        s.problem, s.resolver, s.seed, s.tracking.rms_error_deg, s.tracking.final_error_deg, settle, s.lyapunov.v0, s.lyapunov.v_end,
        s.resolver_stats.evaluations, s.resolver_stats.mean_solve_us, s.resolver_stats.saturated, s.wall_time_s
    );
    println!(
        "{:<18} {:>10} {:>10} {:>11} {:>10} {:>10}",
        "muscle", "force (N)", "F/F_max", "activation", "act share", "effort"
    );
    for m in &s.muscles {
        println!(
            "{:<18} {:>10.2} {:>10.4} {:>11.4} {:>10.3} {:>10.3}",
            m.name, m.final_force_n, m.final_force_frac, m.final_activation, m.final_activation_share, m.effort_share
        );
    }
}

fn compare_cmd(problem: &Path, resolvers: &[ResolverKind], args: &RunArgs) -> Result<()> {
    let p = load_problem(problem)?;
    need_muscles(&p)?;
    if resolvers.is_empty() {
        bail!("--resolvers: name at least one resolver");
    }
    let o = args.options(&p);
    let dir = args.out_dir(format!("{}-compare", p.name));
    let runs = sinew::compare::compare(&p, resolvers, &o)?;
    print!("{}", sinew::compare::table(&runs.comparison));
    if args.no_plots {
        ensure_dir(&dir)?;
        write_json(&dir.join("compare.json"), &runs.comparison)?;
        println!("wrote compare.json to {}", dir.display());
    } else {
        let files = sinew::compare::write_outputs(&dir, &runs)?;
        println!("wrote compare.json and {} figures to {}", files.len() - 1, dir.display());
    }
    Ok(())
}

fn simulate_cmd(problem: &Path, resolver: Option<ResolverKind>, args: &RunArgs) -> Result<()> {
    let p = load_problem(problem)?;
    need_muscles(&p)?;
    let mut o = args.options(&p);
    o.resolver = resolver.unwrap_or(o.resolver);
    let no_plots = args.no_plots;
    let dir = args.out_dir(format!("{}-{}", p.name, o.resolver));
    let run = simulate(&p, &o)?;
    let summary = summarise(&p, &run);
    ensure_dir(&dir)?;
    let mut csv = Vec::new();
    run.trace.write_csv(&mut csv).context("formatting trajectory.csv")?;
    write_atomic(&dir.join("trajectory.csv"), &csv)?;
    write_json(&dir.join("summary.json"), &summary)?;
    print_summary(&summary);
    if !no_plots {
        let files = sinew::figures::run_figures(&dir, &p.name, o.resolver.name(), &run.trace)?;
        println!("wrote trajectory.csv, summary.json and {} figures to {}", files.len(), dir.display());
    } else {
        println!("wrote trajectory.csv, summary.json to {}", dir.display());
    }
    Ok(())
}

struct StudyArgs {
    out: Option<PathBuf>,
    jobs: Option<usize>,
    shard: Option<(usize, usize)>,
    resume: bool,
    no_plots: bool,
}

fn study_cmd(path: &Path, a: StudyArgs) -> Result<()> {
    use sinew::study::{part_file_name, run_study_with, table, RunConfig, Study};
    let study = Study::from_file(path)?;
    let dir = a.out.unwrap_or_else(|| PathBuf::from("out").join(&study.definition.name));
    let cfg = RunConfig {
        jobs: a.jobs.unwrap_or(0),
        shard: a.shard,
        out_dir: Some(dir.clone()),
        resume: a.resume,
        plots: !a.no_plots,
    };
    let report = run_study_with(&study, &cfg, &())?;
    let failed = report.failed_runs();
    let e = report.execution;
    let counts = format!(
        "{} runs reused from runs/, {} simulated in {:.1} s on {} thread(s)",
        e.reused, e.simulated, report.wall_time_s, e.threads
    );
    match a.shard {
        Some((k, n)) => {
            println!(
                "shard {k}/{n} of study `{}`: {} of {} jobs ({} failed); {counts}; wrote {}",
                study.definition.name,
                report.runs.len(),
                report.study.total_jobs,
                failed,
                dir.join(part_file_name(k, n)).display()
            );
            println!("merge all shards with: sinew study-merge {} --out DIR", dir.display());
        }
        None => {
            print!("{}", table(&report));
            println!(
                "\n{} runs ({} failed): {counts}; wrote study.json, study.csv{} and runs/ to {}",
                report.runs.len(),
                failed,
                if a.no_plots { "" } else { ", figures" },
                dir.display()
            );
        }
    }
    Ok(())
}

fn study_merge_cmd(parts: &[PathBuf], out: Option<PathBuf>, no_plots: bool) -> Result<()> {
    let report = sinew::study::merge_parts(parts)?;
    let dir = out.unwrap_or_else(|| parts[0].clone());
    print!("{}", sinew::study::table(&report));
    let files = sinew::study::write_report(&dir, &report, !no_plots)?;
    println!(
        "\nmerged {} simulations ({} failed) from {} input(s); wrote {} files to {}",
        report.runs.len(),
        report.failed_runs(),
        parts.len(),
        files.len(),
        dir.display()
    );
    Ok(())
}

/// A problem file, or an OpenSim model converted in memory (`.osim`).
fn load_problem(path: &Path) -> Result<Problem> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("osim")) {
        let imp = sinew::osim::import_file(path, &sinew::osim::ImportOptions::default())?;
        return Ok(Problem::from_parsed(imp.problem, path)?);
    }
    Ok(Problem::from_file(path)?)
}

/// A model without muscles can be inspected but not controlled.
fn need_muscles(p: &Problem) -> Result<()> {
    if p.model.n_muscles() == 0 {
        bail!("{}: the model has no muscles: nothing to resolve (inspect and validate work)", p.path.display());
    }
    Ok(())
}

fn import_cmd(model: &Path, out: &Path, skip_unsupported: bool) -> Result<()> {
    let t0 = std::time::Instant::now();
    let imp = sinew::osim::import_file(model, &sinew::osim::ImportOptions { skip_unsupported })?;
    // Validate before writing: nothing is written for a model sinew cannot load.
    Problem::from_parsed(imp.problem.clone(), out)?;
    let mut text = serde_json::to_string_pretty(&imp.problem)?;
    text.push('\n');
    write_atomic(out, text.as_bytes())?;
    print!("{}", imp.summary.to_text());
    println!("wrote {} in {:.1} ms", out.display(), t0.elapsed().as_secs_f64() * 1e3);
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Validate { problem } => validate(&problem),
        Command::Inspect { problem, q, qd, deg, json } => inspect(&problem, &q, qd.as_deref(), deg, json),
        Command::Simulate { problem, resolver, run } => simulate_cmd(&problem, resolver, &run),
        Command::Compare { problem, resolvers, run } => compare_cmd(&problem, &resolvers, &run),
        Command::Study { study, out, jobs, shard, resume, no_plots } => {
            study_cmd(&study, StudyArgs { out, jobs, shard, resume, no_plots })
        }
        Command::StudyMerge { parts, out, no_plots } => study_merge_cmd(&parts, out, no_plots),
        Command::Import { model, out, skip_unsupported } => import_cmd(&model, &out, skip_unsupported),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

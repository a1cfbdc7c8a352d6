//! `cargo run --example compare_solvers [SEED]`: the paper's shoulder experiment solved once
//! with the pseudoinverse (the paper's baseline) and once with the QP (activation, rate and
//! tension bounds), printed side by side.

use sinew::output::compare::table;
use sinew::run::compare::compare;
use sinew::{Problem, ResolverKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/shoulder.json");
    let problem = Problem::from_file(path)?;
    let mut options = problem.sim_options();
    options.seed = match std::env::args().nth(1) {
        Some(s) => s.parse().map_err(|_| format!("SEED must be a whole number, got `{s}`"))?,
        None => 0,
    };
    let runs = compare(&problem, &ResolverKind::ALL, &options)?;
    print!("{}", table(&runs.comparison));
    println!(
        "\nHow to read this: both resolvers deliver the torque rate the backstepping law asks for, so\n\
         tracking and the Lyapunov rows agree. They differ in how the load is shared: the pseudoinverse\n\
         minimises Σu² with no bounds (activations may exceed 1 and muscles may go slack), the QP keeps\n\
         every activation in [a_min, a_max] and every force in [F_min, F_max] (LIMITS rows). Run\n\
         `sinew compare problems/shoulder.json` for compare.json and the figures."
    );
    Ok(())
}

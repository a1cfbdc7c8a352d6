//! A what-if weighting study built in code: what happens to the load sharing of the shoulder
//! when the supraspinatus (SUPSP) is weakened to 40 % of its capacity, or protected by a
//! tenfold weight? Run with `cargo run --release --example weighting_study`.

use sinew::io::study::StudyFile;
use sinew::io::study::VariantSpec;
use sinew::run::study::{run_study, RunConfig, Study};
use std::path::Path;

fn main() -> Result<(), sinew::SinewError> {
    let definition = StudyFile {
        name: "supraspinatus".into(),
        base: "problems/shoulder.json".into(),
        seeds: vec![0].into(),
        variants: vec![
            VariantSpec::new("baseline"),
            VariantSpec::new("SUPSP at 40 %").capacity("SUPSP", 0.4),
            VariantSpec::new("protect SUPSP").weight("SUPSP", 10.0),
        ],
        ..StudyFile::default() // QP resolver, the problem's 5 s
    };
    // The base path is relative to the crate root (where `cargo run` starts).
    let study = Study::new(definition, Path::new(env!("CARGO_MANIFEST_DIR")).join("study.json").as_path())?;
    let report = run_study(&study, &RunConfig::default())?;

    println!("final activation share per muscle, % (Δ vs baseline, percentage points)");
    print!("{:<16}", "variant");
    for m in &report.study.muscles {
        print!("{m:>14}");
    }
    println!("   takes over");
    for v in &report.variants {
        print!("{:<16}", v.name);
        if v.muscles.is_empty() {
            println!("failed: {}", v.failures.join("; "));
            continue;
        }
        for m in &v.muscles {
            let share = format!("{:.1}", 100.0 * m.final_activation_share);
            match &m.delta {
                Some(d) if !v.is_baseline => {
                    print!("{:>14}", format!("{share} ({:+.1})", 100.0 * d.final_activation_share))
                }
                _ => print!("{share:>14}"),
            }
        }
        let t: Vec<String> = v.takes_over.iter().map(|t| format!("{} +{:.0} N", t.muscle, t.delta_force_n)).collect();
        println!("   {}", t.join(", "));
    }
    // `sinew::output::study::table(&report)` gives the table of `sinew study`.
    Ok(())
}

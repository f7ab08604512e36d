//! How far past its soft slip limit does the paper's OCP put its optimum where the limit could
//! be kept? (issue 11; docs/nmpc.md §1.4, §6.4)
//!
//! ```text
//! cargo run --release --example nmpc_slip_residual
//! ```
//!
//! Solves every file of the committed problem set (`tests/data/problems/`, 164 files, N = 10)
//! with each prediction scheme and the default settings. Where the solution (converged or
//! stalled) predicts a slip past the enforced limit s_lim and the zero-regeneration plan
//! (friction alone, T_m = 0, evaluated in the same OCP) predicts none, the limit was feasible
//! and the excess is the soft penalty's residual: it prints how many such files there are, the
//! smallest, (upper) median and largest residual in % of s_lim, and the five largest.

use brakeblend::optimizer::problem_file::{evaluate_str, solve_str};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/problems");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    for scheme in ["linearly_implicit_euler", "sdirk2"] {
        let (mut violating, mut residuals) = (0usize, Vec::<(f64, String)>::new());
        for path in &files {
            let name = path.display().to_string();
            let mut problem: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path)?)?;
            problem["solver"] = serde_json::json!({ "prediction_scheme": scheme });
            let sol = solve_str(&problem.to_string(), &name)?;
            let excess = sol.violations.max_slip_violation_enforced;
            if !(sol.status == "converged" || sol.status == "stalled") || excess <= 0.0 {
                continue;
            }
            violating += 1;
            problem["initial_guess_nm"] = serde_json::json!(vec![0.0; sol.horizon]);
            let friction_only = evaluate_str(&problem.to_string(), &name)?;
            if friction_only.violations.max_slip_violation_enforced <= 0.0 {
                let short = path
                    .file_name()
                    .map_or(name.clone(), |f| f.to_string_lossy().into_owned());
                residuals.push((100.0 * excess / sol.parameters.slip_limit_enforced, short));
            }
        }
        residuals.sort_by(|a, b| b.0.total_cmp(&a.0));
        let median = if residuals.is_empty() {
            0.0
        } else {
            let mut r: Vec<f64> = residuals.iter().map(|x| x.0).collect();
            r.sort_by(f64::total_cmp);
            r[r.len() / 2]
        };
        println!(
            "{scheme}: {violating} of {} solutions past s_lim; {} of them where friction alone keeps it: smallest {:.2} %, upper median {median:.2} %, largest {:.2} % of s_lim",
            files.len(),
            residuals.len(),
            residuals.last().map_or(0.0, |x| x.0),
            residuals.first().map_or(0.0, |x| x.0)
        );
        for (r, f) in residuals.iter().take(5) {
            println!("  {f}: {r:.2} %");
        }
    }
    Ok(())
}

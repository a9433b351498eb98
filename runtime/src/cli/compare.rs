//! `dnmpc compare`: its arguments, and the command that plans, flies,
//! writes the results folder and prints a short table.

use std::path::PathBuf;

use clap::Args;

use crate::compare::{self, Comparison, Request};
use crate::output::{check_results_dir, write_results, DEFAULT_OUT};
use crate::settings::ConfigSource;

/// `--duration-scale` of `--quick`.
pub const QUICK_SCALE: f64 = 0.1;

/// Arguments of `dnmpc compare`.
#[derive(Debug, Args, Clone, Default)]
pub struct CompareArgs {
    /// Results folder to write, new or an earlier results folder (replaced); default `results`.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Named set of overrides applied before --set: default (SPEC.md) or literal (the paper's literal reading).
    #[arg(long, value_name = "NAME", default_value = "default")]
    pub profile: String,
    /// Configurations to compare, comma-separated; default the paper's four: cnmpc-f,cnmpc-r,dnmpc,mpc-pid.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub configs: Vec<String>,
    /// Do not fly the cascaded-PID baseline as a reference column.
    #[arg(long)]
    pub no_baseline: bool,
    /// Multiply the three scenario durations by F (0 < F <= 1; shortened runs for testing).
    #[arg(long, value_name = "F", conflicts_with = "quick")]
    pub duration_scale: Option<f64>,
    /// Shortened scenarios, same as --duration-scale 0.1.
    #[arg(long)]
    pub quick: bool,
    /// Runs in parallel (threads), 1 to 16.
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub jobs: usize,
    /// Configuration.
    #[command(flatten)]
    pub source: ConfigSource,
}

impl CompareArgs {
    /// What `cargo run --release` with no arguments runs: `dnmpc compare --out results`.
    pub fn default_run() -> CompareArgs {
        CompareArgs {
            out: Some(PathBuf::from(DEFAULT_OUT)),
            profile: "default".into(),
            jobs: 2,
            ..CompareArgs::default()
        }
    }

    /// What these arguments ask the comparison to fly (validated by
    /// [`compare::plan()`]).
    pub fn request(&self) -> Request {
        Request {
            profile: self.profile.clone(),
            configs: self.configs.clone(),
            baseline: !self.no_baseline,
            duration_scale: if self.quick {
                QUICK_SCALE
            } else {
                self.duration_scale.unwrap_or(1.0)
            },
            jobs: self.jobs,
            source: self.source.clone(),
        }
    }
}

/// `dnmpc compare`: validates everything, flies, writes the folder and
/// prints a short table.
pub fn run(args: CompareArgs) -> anyhow::Result<()> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_OUT));
    check_results_dir(&out)?;
    let plan = compare::plan(&args.request())?;
    println!(
        "dnmpc {} compare | profile {} | {} configurations x {} scenarios on {} threads{}",
        crate::VERSION,
        plan.profile.name,
        plan.configs.len(),
        plan.scenarios.len(),
        plan.jobs,
        if plan.duration_scale != 1.0 {
            format!(" | durations x {}", plan.duration_scale)
        } else {
            String::new()
        }
    );
    for s in &plan.profile_skipped {
        println!("  profile override {} skipped: {}", s.set, s.reason);
    }
    let cmp = compare::execute(&plan, true)?;
    write_results(&out, &cmp)?;
    print_summary(&cmp);
    println!(
        "wrote {} (report.html, report.md, summary.json) in {:.1} s of flight",
        out.display(),
        cmp.wall_time_s
    );
    Ok(())
}

fn print_summary(cmp: &Comparison) {
    println!(
        "  {:<12} {:<11} {:>9} {:>9} {:>9} {:>10} {:>7} {:>9}",
        "config", "scenario", "RMSE x", "RMSE y", "RMSE z", "mean (ms)", "failed", "diverged"
    );
    let p = &cmp.plan;
    let ns = p.scenarios.len();
    for (i, r) in cmp.runs.iter().enumerate() {
        let m = &r.run.metrics;
        println!(
            "  {:<12} {:<11} {:>9.4} {:>9.4} {:>9.4} {:>10.4} {:>7} {:>9}",
            p.configs[i / ns],
            p.scenarios[i % ns],
            m.rmse.x,
            m.rmse.y,
            m.rmse.z,
            m.solve_time.mean_ms,
            m.health.failed_solves,
            if m.health.diverged { "YES" } else { "no" }
        );
    }
}

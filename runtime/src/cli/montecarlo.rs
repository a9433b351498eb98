//! `dnmpc montecarlo`: its arguments, and the command that plans, flies
//! the runs not yet in the folder, writes the results and prints a table.

use std::path::PathBuf;

use clap::Args;

use crate::montecarlo::{self, store, Outcome, Request};
use crate::settings::ConfigSource;

/// Arguments of `dnmpc montecarlo`.
#[derive(Debug, Args, Clone)]
pub struct MonteCarloArgs {
    /// Results folder: new, or an earlier campaign's with the same settings (resumed: its finished runs are kept); default `montecarlo`.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Configurations, comma-separated; default cnmpc-f,cnmpc-r,dnmpc,mpc-pid (pid is accepted too).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub configs: Vec<String>,
    /// Scenarios, comma-separated, of step, infinity, rectangles; default infinity.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub scenarios: Vec<String>,
    /// Draws per configuration and scenario; same as --set montecarlo.draws=N (default 1000).
    #[arg(long, value_name = "N")]
    pub draws: Option<u32>,
    /// Runs in parallel (threads), 1 to 64; default the number of cores.
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Test hook: stop once K runs are written, leaving the folder as a killed campaign does.
    #[arg(long, value_name = "K", hide = true)]
    pub stop_after: Option<usize>,
    /// Configuration.
    #[command(flatten)]
    pub source: ConfigSource,
}

impl MonteCarloArgs {
    /// What these arguments ask for (validated by [`montecarlo::plan()`]).
    pub fn request(&self) -> Request {
        Request {
            configs: self.configs.clone(),
            scenarios: self.scenarios.clone(),
            draws: self.draws,
            jobs: self.jobs.unwrap_or_else(|| {
                std::thread::available_parallelism().map_or(1, |n| n.get().min(64))
            }),
            stop_after: self.stop_after,
            source: self.source.clone(),
        }
    }
}

/// `dnmpc montecarlo`: validates everything before writing anything.
pub fn run(args: MonteCarloArgs) -> anyhow::Result<()> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(montecarlo::DEFAULT_OUT));
    let plan = montecarlo::plan(&args.request())?;
    // The folder's lock, held to the end of the campaign.
    let _lock = store::prepare(&out, &plan.settings)?;
    let total = plan.keys().len();
    println!(
        "dnmpc {} montecarlo | {} configurations x {} scenarios x {} draws = {} runs on {} threads | seed {}",
        crate::VERSION,
        plan.configs.len(),
        plan.scenarios.len(),
        plan.settings.montecarlo.draws,
        total,
        plan.jobs,
        plan.settings.montecarlo.seed
    );
    match montecarlo::execute(&plan, &out, true)? {
        Outcome::Stopped { written } => {
            println!(
                "stopped after {written} runs (--stop-after); run the same command again to resume"
            );
        }
        Outcome::Complete {
            records,
            flown,
            wall_time_s,
        } => {
            let summary = montecarlo::write_results(&plan, &out, &records)?;
            println!(
                "  {:<10} {:<11} {:>6} {:>8} {:>17} {:>9} {:>9} {:>9} {:>10}",
                "config",
                "scenario",
                "runs",
                "success",
                "Wilson 95 %",
                "RMSE p50",
                "p90",
                "p99",
                "solve p99"
            );
            for r in &summary.rows {
                println!(
                    "  {:<10} {:<11} {:>6} {:>7.1}% {:>7.1}% - {:>5.1}% {:>9.4} {:>9.4} {:>9.4} {:>7.3} ms",
                    r.config,
                    r.scenario,
                    r.runs,
                    100.0 * r.rate(),
                    100.0 * r.wilson.0,
                    100.0 * r.wilson.1,
                    r.rmse[0],
                    r.rmse[1],
                    r.rmse[2],
                    r.solve_ms[1]
                );
            }
            println!(
                "flew {flown} of {total} runs in {wall_time_s:.1} s ({} were in the folder); wrote {} (summary.md, runs.csv)",
                total - flown,
                out.display()
            );
        }
    }
    Ok(())
}

//! `dnmpc montecarlo`: the configurations flown through the scenarios under
//! N draws of the uncertain quantities (`[montecarlo]` settings), on all
//! cores, resumable, into a results folder.
//!
//! - [`draw`]: draw `i` of the campaign, a function of (seed, `i`) alone,
//!   and the `--set disturbances.*` overlay it becomes;
//! - [`store`]: the folder: one small file per finished run (written under
//!   a temporary name and renamed, so that a kill leaves only whole runs),
//!   the campaign's settings, the rows of `runs.csv` and `timings.csv`;
//! - [`runs`]: the plan of a campaign and its runs on a rayon pool, with a
//!   progress bar; runs already in the folder are not flown again;
//! - [`summary`]: success rates with Wilson intervals, RMSE and solve-time
//!   percentiles, `summary.csv` and `summary.md`;
//! - [`figures`]: RMSE distributions, success against wind speed and mass
//!   error and against the inertia asymmetry, the worst runs' x-y paths.
//!
//! ```text
//! montecarlo/
//!   campaign.toml   the campaign's settings (dnmpc run --config campaign.toml re-flies a row)
//!   runs/           one file per finished run (what a resumed campaign keeps)
//!   runs.csv        one row per run, sorted by (configuration, scenario, draw); deterministic
//!   timings.csv     the measured solve times and wall time of each run (not deterministic)
//!   summary.csv     per configuration and scenario: success rate, Wilson 95 %, RMSE percentiles
//!   summary.md      the same, the definitions, and the solve-time percentiles
//!   fig-*.svg       the figures
//! ```

pub mod draw;
pub mod figures;
pub mod runs;
pub mod store;
pub mod summary;

pub use draw::Draw;
pub use runs::{execute, plan, Outcome, Plan, Request};
pub use store::Record;
pub use summary::{wilson, Summary};

/// Default results folder of `dnmpc montecarlo`.
pub const DEFAULT_OUT: &str = "montecarlo";

/// The default configurations: the paper's four.
pub const DEFAULT_CONFIGS: [&str; 4] = ["cnmpc-f", "cnmpc-r", "dnmpc", "mpc-pid"];

/// The default scenario.
pub const DEFAULT_SCENARIOS: [&str; 1] = ["infinity"];

/// One run of a campaign: configuration, scenario, draw.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Key {
    /// Configuration name.
    pub config: String,
    /// Scenario name.
    pub scenario: String,
    /// Draw index (0-based).
    pub draw: u32,
}

/// Writes the results of a complete campaign into `out`: `runs.csv`,
/// `timings.csv`, `summary.csv`, `summary.md` and the figures (the worst
/// runs re-flown), each under a temporary name renamed when complete.
pub fn write_results(
    plan: &Plan,
    out: &std::path::Path,
    records: &[Record],
) -> anyhow::Result<Summary> {
    let refs: Vec<&Record> = records.iter().collect();
    store::write_tables(out, &refs)?;
    let summary = Summary::new(records, &plan.settings);
    store::write_csv(
        &out.join("summary.csv"),
        &summary::SUMMARY_COLUMNS,
        summary.csv_rows(),
    )?;
    let md = summary.markdown(&plan.settings, &plan.configs, &plan.scenarios, plan.jobs);
    store::write_atomic(&out.join("summary.md"), md.as_bytes())?;
    let fig = |e: Box<dyn std::error::Error + Send + Sync>| anyhow::anyhow!("figure: {e}");
    for s in &plan.scenarios {
        let mut figs = vec![
            figures::rmse_distribution(plan, records, s).map_err(fig)?,
            figures::success_against(plan, records, s, figures::Against::Wind).map_err(fig)?,
            figures::success_against(plan, records, s, figures::Against::Mass).map_err(fig)?,
            figures::success_against(plan, records, s, figures::Against::Asymmetry).map_err(fig)?,
        ];
        figs.push(figures::worst_paths(plan, records, s)?);
        for f in figs {
            store::write_atomic(&out.join(&f.file), f.svg.as_bytes())?;
        }
    }
    Ok(summary)
}

//! `dnmpc compare`: the paper's whole experiment in one command.
//!
//! Flies every configuration (default: the paper's four, `cnmpc-f`,
//! `cnmpc-r`, `dnmpc`, `mpc-pid`, plus the cascaded-PID baseline as a
//! reference column) through the three scenarios (step 10 s, infinity 40 s,
//! rectangles 26 s). This module decides and flies; [`crate::output`]
//! writes the results folder, [`crate::report`] the report in it, and
//! [`crate::cli`] holds the command's arguments.
//!
//! - [`profile`](mod@profile): named lists of `key=value` overrides applied before the
//!   user's `--set` ([`PROFILES`]);
//! - [`plan`](mod@plan): a [`Request`] validated into a [`Plan`] (settings,
//!   configurations, scenarios), nothing flown or written;
//! - [`runs`]: the runs of a plan on a pool of threads, with a progress bar;
//! - [`result`]: the finished [`Comparison`] and its [`RunResult`]s, what
//!   the report and the results folder are made from.

pub mod plan;
pub mod profile;
pub mod result;
pub mod runs;

pub use plan::{plan, Plan, Request, Skipped};
pub use profile::{profile, Profile, ProfileOverride, PROFILES};
pub use result::{Comparison, RunResult};
pub use runs::execute;

/// The paper's four configurations, the default `--configs`.
pub const DEFAULT_CONFIGS: [&str; 4] = ["cnmpc-f", "cnmpc-r", "dnmpc", "mpc-pid"];

/// The baseline flown beside them as a reference column (not in the paper).
pub const BASELINE: &str = "pid";

/// The scenarios of the comparison, in report order.
pub const SCENARIOS: [&str; 3] = ["step", "infinity", "rectangles"];

/// The name of a run's folder in the results folder.
pub fn run_folder(config: &str, scenario: &str) -> String {
    format!("{config}-{scenario}")
}

//! `dnmpc compare`: the paper's whole experiment in one command.
//!
//! Flies every configuration (default: the paper's four, `cnmpc-f`,
//! `cnmpc-r`, `dnmpc`, `mpc-pid`, plus the cascaded-PID baseline as a
//! reference column) through the three scenarios (step 10 s, infinity 40 s,
//! rectangles 26 s) and writes a results folder:
//!
//! ```text
//! results/
//!   summary.json            every metric, the settings used, version, profile
//!   settings.toml           the effective settings (reusable with --config)
//!   report.md, report.html  Tables 3 and 4 beside the paper's, health, discussion
//!   fig-*.svg               the figures (inlined in report.html)
//!   <config>-<scenario>/    summary.json and trace.csv of each run
//! ```
//!
//! Runs are independent and go to a pool of `--jobs` threads (default 2);
//! each run builds its own controller and writes into its own slot, so the
//! results do not depend on scheduling (only the measured solve times do).
//! A controller that itself runs on two threads (DNMPC with
//! `dnmpc.threads = true`) is flown alone, after the others, so that its
//! solve times are not measured against a competing run.
//!
//! Profiles are named lists of `key=value` overrides applied before the
//! user's `--set` (see [`PROFILES`]).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use crate::cli::ConfigSource;
use crate::controllers;
use crate::error::{Error, Result};
use crate::report;
use crate::scenario::Scenario;
use crate::settings::{leaf_keys, Settings};
use crate::sim::{simulate, Run};

/// The paper's four configurations, the default `--configs`.
pub const DEFAULT_CONFIGS: [&str; 4] = ["cnmpc-f", "cnmpc-r", "dnmpc", "mpc-pid"];

/// The baseline flown beside them as a reference column (not in the paper).
pub const BASELINE: &str = "pid";

/// The scenarios of the comparison, in report order.
pub const SCENARIOS: [&str; 3] = ["step", "infinity", "rectangles"];

/// `--duration-scale` of `--quick`.
pub const QUICK_SCALE: f64 = 0.1;

/// Default results folder.
pub const DEFAULT_OUT: &str = "results";

/// One override of a profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProfileOverride {
    /// Dotted settings key.
    pub key: &'static str,
    /// Value, as `--set` takes it.
    pub value: &'static str,
    /// Applied only if the settings have this key (an option a controller
    /// may not offer); a missing required key is an error.
    pub optional: bool,
    /// What the override reads literally.
    pub why: &'static str,
}

/// A named list of overrides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Profile {
    /// Name, as `--profile` takes it.
    pub name: &'static str,
    /// One line on what it is.
    pub description: &'static str,
    /// The overrides, applied in order before the user's `--set`.
    pub overrides: &'static [ProfileOverride],
}

/// The profiles of `dnmpc compare --profile`.
pub const PROFILES: &[Profile] = &[
    Profile {
        name: "default",
        description: "SPEC.md's defaults: rotor-feasible input box, w_max at thrust-to-weight 2, soft tilt bound, tuned attitude PID, standard gyroscopic sign",
        overrides: &[],
    },
    Profile {
        name: "literal",
        description: "the paper's literal reading: literal input box, printed gyroscopic sign, printed attitude-PID gains, hard tilt bound",
        overrides: &[
            ProfileOverride {
                key: "constraints.input_set",
                value: "literal",
                optional: false,
                why: "the obvious reading of the unprinted input set: 0 <= T <= 4 b w_max^2, |M| <= l b w_max^2 (not realisable by the rotors)",
            },
            ProfileOverride {
                key: "plant.gyroscopic_sign",
                value: "printed",
                optional: false,
                why: "equation (4) as printed: a minus in both gyroscopic rows",
            },
            ProfileOverride {
                key: "mpc_pid.pid_gains",
                value: "printed",
                optional: true,
                why: "MPC-PID's attitude PID with the printed gains KP = 25, KI = 0.1, KD = 15",
            },
            ProfileOverride {
                key: "constraints.tilt_bound",
                value: "hard",
                optional: true,
                why: "the 15 degree tilt bound as a hard state bound where the angle is a state",
            },
        ],
    },
];

/// The profile called `name`.
pub fn profile(name: &str) -> Result<&'static Profile> {
    PROFILES.iter().find(|p| p.name == name).ok_or_else(|| {
        Error::invalid(
            "--profile",
            format!(
                "unknown profile '{name}'; allowed: {}",
                PROFILES
                    .iter()
                    .map(|p| p.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
    })
}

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
}

/// A profile override that was not applied, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Skipped {
    /// The `key=value`.
    pub set: String,
    /// Why it was skipped.
    pub reason: String,
}

/// Everything decided before flying: validated settings, configurations,
/// scenarios.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The profile.
    pub profile: &'static Profile,
    /// The profile's overrides that were applied (`key=value`).
    pub profile_sets: Vec<String>,
    /// The profile's optional overrides the settings do not offer.
    pub profile_skipped: Vec<Skipped>,
    /// The user's `--set`s, applied after the profile.
    pub user_sets: Vec<String>,
    /// The `--config` file.
    pub config_file: Option<PathBuf>,
    /// The settings every run uses (durations already scaled).
    pub settings: Settings,
    /// The compared configurations, then the baseline if any.
    pub configs: Vec<String>,
    /// The baseline among `configs`, if flown.
    pub baseline: Option<String>,
    /// Scenario names.
    pub scenarios: Vec<String>,
    /// Factor applied to the scenario durations.
    pub duration_scale: f64,
    /// Threads.
    pub jobs: usize,
}

/// One finished run with its wall time.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The run.
    pub run: Run,
    /// Wall time of the simulation (s).
    pub wall_time_s: f64,
}

impl RunResult {
    /// Mean solver iterations over the steps that ran an optimisation.
    pub fn mean_iterations(&self) -> f64 {
        let (n, sum) = self
            .run
            .trace
            .iter()
            .filter(|r| r.status.is_some())
            .fold((0usize, 0u64), |(n, s), r| (n + 1, s + r.iterations as u64));
        if n == 0 {
            0.0
        } else {
            sum as f64 / n as f64
        }
    }
}

impl RunResult {
    /// Failed solves by kind: `(max-iterations, infeasible, numerical error)`.
    pub fn failures_by_kind(&self) -> (u64, u64, u64) {
        use crate::controller::SolveStatus as S;
        let mut out = (0, 0, 0);
        for r in &self.run.trace {
            match r.status {
                Some(S::MaxIterations) => out.0 += 1,
                Some(S::Infeasible) => out.1 += 1,
                Some(S::NumericalError) => out.2 += 1,
                _ => {}
            }
        }
        out
    }

    /// Total variation of the four rotor speeds per second of flight,
    /// `sum_k sum_i |w_i(k) - w_i(k-1)| / t` (rad/s per s): how much the
    /// rotor commands move (the paper's Figures 6 and 7 compare it by eye).
    pub fn rotor_variation(&self) -> f64 {
        let tr = &self.run.trace;
        let t = self.run.metrics.simulated_time;
        if tr.len() < 2 || t <= 0.0 {
            return f64::NAN;
        }
        let tv: f64 = tr
            .windows(2)
            .map(|w| {
                (0..4)
                    .map(|i| (w[1].rotor_speeds[i] - w[0].rotor_speeds[i]).abs())
                    .sum::<f64>()
            })
            .sum();
        tv / t
    }

    /// Maximum `|w_T|`, `w_T = -w1 + w2 - w3 + w4` (rad/s), the rotor-speed
    /// imbalance of the gyroscopic term.
    pub fn max_abs_wt(&self) -> f64 {
        self.run
            .trace
            .iter()
            .map(|r| {
                let w = r.rotor_speeds;
                (-w[0] + w[1] - w[2] + w[3]).abs()
            })
            .fold(0.0, f64::max)
    }
}

/// A finished comparison.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// What was flown.
    pub plan: Plan,
    /// `runs[c * scenarios.len() + s]` is configuration `c` in scenario `s`.
    pub runs: Vec<RunResult>,
    /// Wall time of all runs (s).
    pub wall_time_s: f64,
}

impl Comparison {
    /// The run of `config` in `scenario`.
    pub fn get(&self, config: &str, scenario: &str) -> Option<&RunResult> {
        let c = self.plan.configs.iter().position(|x| x == config)?;
        let s = self.plan.scenarios.iter().position(|x| x == scenario)?;
        self.runs.get(c * self.plan.scenarios.len() + s)
    }

    /// Whether the scenarios ran at their full (paper) durations.
    pub fn full_length(&self) -> bool {
        self.plan.duration_scale == 1.0
    }
}

/// Validates the arguments into a [`Plan`]: profile, settings, durations,
/// controllers (each built once), scenarios. Nothing is written.
pub fn plan(args: &CompareArgs) -> Result<Plan> {
    let profile = profile(&args.profile)?;
    let keys = leaf_keys();
    let mut profile_sets = Vec::new();
    let mut profile_skipped = Vec::new();
    for o in profile.overrides {
        let set = format!("{}={}", o.key, o.value);
        if keys.iter().any(|k| k == o.key) {
            profile_sets.push(set);
        } else if o.optional {
            profile_skipped.push(Skipped {
                set,
                reason: "these settings have no such key (the option is not offered by this build)"
                    .into(),
            });
        } else {
            return Err(Error::invalid(
                "--profile",
                format!(
                    "profile '{}' sets '{}', which these settings do not have; see `dnmpc config --print`",
                    profile.name, o.key
                ),
            ));
        }
    }
    let mut sets = profile_sets.clone();
    sets.extend(args.source.set.iter().cloned());
    let mut settings = Settings::load(args.source.config.as_deref(), &sets)?;
    let scale = if args.quick {
        QUICK_SCALE
    } else {
        args.duration_scale.unwrap_or(1.0)
    };
    if !(scale.is_finite() && scale > 0.0 && scale <= 1.0) {
        return Err(Error::invalid(
            "--duration-scale",
            format!("got {scale}; allowed: a number in (0, 1]"),
        ));
    }
    if scale != 1.0 {
        let sc = &mut settings.scenario;
        sc.step.duration *= scale;
        sc.infinity.duration *= scale;
        sc.rectangles.duration *= scale;
        settings.validate()?;
    }
    if !(1..=16).contains(&args.jobs) {
        return Err(Error::invalid(
            "--jobs",
            format!("got {}; allowed: 1 to 16", args.jobs),
        ));
    }
    let mut configs: Vec<String> = if args.configs.is_empty() {
        DEFAULT_CONFIGS.iter().map(|s| s.to_string()).collect()
    } else {
        args.configs.iter().map(|s| s.trim().to_string()).collect()
    };
    let mut seen = Vec::new();
    for c in &configs {
        if c.is_empty() || seen.contains(c) {
            return Err(Error::invalid(
                "--configs",
                format!(
                    "'{}' is empty or repeated; allowed: distinct names of {}",
                    c,
                    controllers::CONTROLLER_NAMES.join(", ")
                ),
            ));
        }
        seen.push(c.clone());
    }
    let baseline = (!args.no_baseline && !configs.iter().any(|c| c == BASELINE)).then(|| {
        configs.push(BASELINE.to_string());
        BASELINE.to_string()
    });
    for c in &configs {
        controllers::build(c, &settings)?;
    }
    let scenarios: Vec<String> = SCENARIOS.iter().map(|s| s.to_string()).collect();
    for s in &scenarios {
        Scenario::from_name(s, &settings)?;
    }
    Ok(Plan {
        profile,
        profile_sets,
        profile_skipped,
        user_sets: args.source.set.clone(),
        config_file: args.source.config.clone(),
        settings,
        configs,
        baseline,
        scenarios,
        duration_scale: scale,
        jobs: args.jobs,
    })
}

/// Whether `config` itself runs on two threads under `settings` (then it
/// is flown alone).
fn uses_two_threads(config: &str, settings: &Settings) -> bool {
    if config != "dnmpc" {
        return false;
    }
    let tree = toml::Value::try_from(settings).ok();
    tree.as_ref()
        .and_then(|t| t.get("dnmpc"))
        .and_then(|d| d.get("threads"))
        .and_then(|v| v.as_bool())
        .unwrap_or(false)
}

/// A rough relative cost per simulated second of each configuration, only
/// to start the longest runs first (it orders the work, never the results).
fn relative_cost(config: &str) -> f64 {
    match config {
        "cnmpc-f" => 40.0,
        "cnmpc-r" | "mpc-pid" => 3.0,
        "dnmpc" => 1.0,
        "pid" => 0.1,
        _ => 5.0,
    }
}

fn fly(plan: &Plan, c: usize, s: usize) -> anyhow::Result<RunResult> {
    let config = &plan.configs[c];
    let scenario_name = &plan.scenarios[s];
    let mut ctrl = controllers::build(config, &plan.settings)?;
    let scenario = Scenario::from_name(scenario_name, &plan.settings)?;
    let start = Instant::now();
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        simulate(&plan.settings, ctrl.as_mut(), &scenario)
    }))
    .map_err(|e| {
        let msg = e
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| e.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(no message)".into());
        anyhow::anyhow!("run {config}-{scenario_name} panicked: {msg}")
    })?;
    Ok(RunResult {
        run,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// Flies every run of the plan on `plan.jobs` threads, showing a progress
/// bar on stderr if `progress` and stdout is a terminal.
pub fn execute(plan: &Plan, progress: bool) -> anyhow::Result<Comparison> {
    let ns = plan.scenarios.len();
    let n = plan.configs.len() * ns;
    let durations: Vec<f64> = plan
        .scenarios
        .iter()
        .map(|s| {
            Scenario::from_name(s, &plan.settings)
                .map(|sc| sc.duration)
                .unwrap_or(0.0)
        })
        .collect();
    // longest runs first (better load balance); exclusive runs last, alone
    let mut shared: Vec<usize> = Vec::new();
    let mut exclusive: Vec<usize> = Vec::new();
    for i in 0..n {
        if plan.jobs > 1 && uses_two_threads(&plan.configs[i / ns], &plan.settings) {
            exclusive.push(i);
        } else {
            shared.push(i);
        }
    }
    let cost = |i: usize| durations[i % ns] * relative_cost(&plan.configs[i / ns]);
    shared.sort_by(|&a, &b| cost(b).total_cmp(&cost(a)).then(a.cmp(&b)));
    let bar = progress_bar(n as u64, progress);
    let slots: Vec<Mutex<Option<anyhow::Result<RunResult>>>> =
        (0..n).map(|_| Mutex::new(None)).collect();
    let running: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let start = Instant::now();
    let pool = |order: &[usize], threads: usize| {
        let next = AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for _ in 0..threads.min(order.len()).max(1) {
                scope.spawn(|| loop {
                    let j = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&i) = order.get(j) else { break };
                    let (c, s) = (i / ns, i % ns);
                    let name = run_folder(&plan.configs[c], &plan.scenarios[s]);
                    {
                        let mut r = running.lock().expect("running lock");
                        r.push(name.clone());
                        bar.set_message(r.join(", "));
                    }
                    let result = fly(plan, c, s);
                    *slots[i].lock().expect("slot lock") = Some(result);
                    {
                        let mut r = running.lock().expect("running lock");
                        r.retain(|x| *x != name);
                        bar.set_message(r.join(", "));
                    }
                    bar.inc(1);
                });
            }
        });
    };
    pool(&shared, plan.jobs);
    pool(&exclusive, 1);
    let wall_time_s = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let mut runs = Vec::with_capacity(n);
    for (i, slot) in slots.into_iter().enumerate() {
        let r = slot
            .into_inner()
            .expect("slot lock")
            .with_context(|| format!("run {i} did not finish"))?;
        runs.push(r?);
    }
    Ok(Comparison {
        plan: plan.clone(),
        runs,
        wall_time_s,
    })
}

fn progress_bar(n: u64, progress: bool) -> indicatif::ProgressBar {
    if !progress || !std::io::stdout().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs  {msg}",
    ) {
        bar.set_style(style);
    }
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// Top-level files a results folder may hold (besides `fig-*.svg` and the
/// run folders).
pub const RESULT_FILES: [&str; 4] = ["summary.json", "settings.toml", "report.md", "report.html"];

/// Checks that `dir` may be written: it does not exist, or it is a folder
/// holding nothing but what an earlier `dnmpc compare` wrote there (the
/// files of [`RESULT_FILES`], `fig-*.svg`, and run folders
/// `<config>-<scenario>` holding only a run's files), which is then
/// replaced. Anything else is refused, so that `--out .` never deletes
/// unrelated files.
pub fn check_results_dir(dir: &Path) -> Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    let refuse = |why: String| Error::InvalidValue {
        key: "--out".into(),
        reason: format!(
            "{} {why}; allowed: a new folder or an earlier results folder of dnmpc compare",
            dir.display()
        ),
    };
    if !dir.is_dir() {
        return Err(refuse("exists and is not a folder".into()));
    }
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, &e))? {
        let e = e.map_err(|e| Error::io(dir, &e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let path = e.path();
        let file_type = e.file_type().map_err(|e| Error::io(&path, &e))?;
        if file_type.is_file()
            && (RESULT_FILES.contains(&name.as_str())
                || (name.starts_with("fig-") && name.ends_with(".svg")))
        {
            continue;
        }
        let run_dir = file_type.is_dir()
            && SCENARIOS
                .iter()
                .any(|s| name.len() > s.len() + 1 && name.ends_with(&format!("-{s}")))
            && crate::output::check_out_dir(&path).is_ok();
        if !run_dir {
            return Err(refuse(format!(
                "holds '{name}', which dnmpc compare did not write"
            )));
        }
    }
    Ok(())
}

/// One run in the top-level `summary.json`.
#[derive(Debug, Serialize)]
struct RunEntry<'a> {
    controller: &'a str,
    scenario: &'a str,
    folder: String,
    control_period: f64,
    wall_time_s: f64,
    mean_iterations: f64,
    metrics: &'a crate::sim::Metrics,
}

/// The top-level `summary.json`.
#[derive(Debug, Serialize)]
struct CompareSummary<'a> {
    kind: &'static str,
    dnmpc_version: &'static str,
    profile: &'static str,
    profile_description: &'static str,
    profile_overrides: &'a [String],
    profile_skipped: &'a [Skipped],
    user_overrides: &'a [String],
    config_file: Option<String>,
    duration_scale: f64,
    configurations: &'a [String],
    baseline: Option<&'a str>,
    scenarios: &'a [String],
    jobs: usize,
    wall_time_s: f64,
    runs: Vec<RunEntry<'a>>,
    paper: report::paper::PaperData,
    derived: crate::settings::Derived,
    settings: &'a Settings,
}

/// The name of a run's folder.
pub fn run_folder(config: &str, scenario: &str) -> String {
    format!("{config}-{scenario}")
}

/// The content of the top-level `summary.json`.
pub fn summary_json(cmp: &Comparison) -> String {
    let p = &cmp.plan;
    let ns = p.scenarios.len();
    let runs = cmp
        .runs
        .iter()
        .enumerate()
        .map(|(i, r)| RunEntry {
            controller: &p.configs[i / ns],
            scenario: &p.scenarios[i % ns],
            folder: run_folder(&p.configs[i / ns], &p.scenarios[i % ns]),
            control_period: r.run.period,
            wall_time_s: r.wall_time_s,
            mean_iterations: r.mean_iterations(),
            metrics: &r.run.metrics,
        })
        .collect();
    let s = CompareSummary {
        kind: "dnmpc-compare",
        dnmpc_version: crate::VERSION,
        profile: p.profile.name,
        profile_description: p.profile.description,
        profile_overrides: &p.profile_sets,
        profile_skipped: &p.profile_skipped,
        user_overrides: &p.user_sets,
        config_file: p.config_file.as_ref().map(|f| f.display().to_string()),
        duration_scale: p.duration_scale,
        configurations: &p.configs,
        baseline: p.baseline.as_deref(),
        scenarios: &p.scenarios,
        jobs: p.jobs,
        wall_time_s: cmp.wall_time_s,
        runs,
        paper: report::paper::data(),
        derived: p.settings.derived(),
        settings: &p.settings,
    };
    let mut json = serde_json::to_string_pretty(&s).expect("summary serialises");
    json.push('\n');
    json
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, &e))
}

/// Writes the results folder `dir` atomically: everything goes to a
/// temporary sibling folder that replaces `dir` (an earlier results folder,
/// see [`check_results_dir`]) at the end.
pub fn write_results(dir: &Path, cmp: &Comparison) -> anyhow::Result<()> {
    check_results_dir(dir)?;
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, &e))?;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| DEFAULT_OUT.into());
    let tmp = parent.join(format!(".{name}-{}.tmp", std::process::id()));
    let result = write_into(&tmp, cmp).and_then(|()| {
        if dir.exists() {
            std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, &e))?;
        }
        std::fs::rename(&tmp, dir).map_err(|e| Error::io(dir, &e))?;
        Ok(())
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

fn write_into(tmp: &Path, cmp: &Comparison) -> anyhow::Result<()> {
    if tmp.exists() {
        std::fs::remove_dir_all(tmp).map_err(|e| Error::io(tmp, &e))?;
    }
    std::fs::create_dir_all(tmp).map_err(|e| Error::io(tmp, &e))?;
    let p = &cmp.plan;
    for (i, r) in cmp.runs.iter().enumerate() {
        let ns = p.scenarios.len();
        let sub = tmp.join(run_folder(&p.configs[i / ns], &p.scenarios[i % ns]));
        crate::output::write_files(&sub, &r.run, &p.settings)?;
    }
    write_file(&tmp.join("summary.json"), &summary_json(cmp))?;
    write_file(&tmp.join("settings.toml"), &p.settings.to_commented_toml())?;
    let rep = report::build(cmp);
    for f in &rep.figures {
        write_file(&tmp.join(&f.file), &f.svg)?;
    }
    write_file(&tmp.join("report.md"), &rep.doc.to_markdown())?;
    write_file(&tmp.join("report.html"), &rep.doc.to_html())?;
    Ok(())
}

/// `dnmpc compare`: validates everything, flies, writes the folder and
/// prints a short table.
pub fn run(args: CompareArgs) -> anyhow::Result<()> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_OUT));
    check_results_dir(&out)?;
    let plan = plan(&args)?;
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
    let cmp = execute(&plan, true)?;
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

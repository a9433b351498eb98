//! The plan of a campaign and its runs: every (configuration, scenario,
//! draw) not yet in the folder, flown on a rayon pool of `--jobs` threads
//! (the costliest first; the order changes nothing but the wall time),
//! each written to its own file as it finishes.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use super::draw::Draw;
use super::store::{self, Record};
use super::{Key, DEFAULT_CONFIGS, DEFAULT_SCENARIOS};
use crate::controllers;
use crate::error::{Error, Result};
use crate::scenario::{Scenario, SCENARIO_NAMES};
use crate::settings::{ConfigSource, Settings};
use crate::sim::{simulate, Run};

/// What a campaign is asked to fly, as the command line gives it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Request {
    /// Configurations; empty means [`DEFAULT_CONFIGS`].
    pub configs: Vec<String>,
    /// Scenarios; empty means [`DEFAULT_SCENARIOS`].
    pub scenarios: Vec<String>,
    /// Draws per configuration and scenario; `None` keeps `montecarlo.draws`.
    pub draws: Option<u32>,
    /// Threads, 1 to 64.
    pub jobs: usize,
    /// Stop once this many runs have been written (a test hook: the folder
    /// is then left as a killed campaign leaves it).
    pub stop_after: Option<usize>,
    /// Configuration file and `--set` overrides.
    pub source: ConfigSource,
}

/// A validated campaign: nothing flown or written yet.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The campaign's settings (each run overlays its draw on them).
    pub settings: Settings,
    /// Configurations, in report order.
    pub configs: Vec<String>,
    /// Scenarios, in report order.
    pub scenarios: Vec<String>,
    /// Threads.
    pub jobs: usize,
    /// See [`Request::stop_after`].
    pub stop_after: Option<usize>,
}

impl Plan {
    /// Every run of the campaign, in report order: configuration, scenario, draw.
    pub fn keys(&self) -> Vec<Key> {
        let mut out = Vec::new();
        for c in &self.configs {
            for s in &self.scenarios {
                for draw in 0..self.settings.montecarlo.draws {
                    out.push(Key {
                        config: c.clone(),
                        scenario: s.clone(),
                        draw,
                    });
                }
            }
        }
        out
    }
}

fn names(given: &[String], default: &[&str], field: &str, allowed: &[&str]) -> Result<Vec<String>> {
    let list: Vec<String> = if given.is_empty() {
        default.iter().map(|s| s.to_string()).collect()
    } else {
        given.iter().map(|s| s.trim().to_string()).collect()
    };
    for (i, c) in list.iter().enumerate() {
        if !allowed.contains(&c.as_str()) || list[..i].contains(c) {
            return Err(Error::invalid(
                field,
                format!(
                    "'{c}' is unknown or repeated; allowed: distinct names of {}",
                    allowed.join(", ")
                ),
            ));
        }
    }
    Ok(list)
}

/// Validates a [`Request`]: settings (with `dnmpc.threads = false`, bit
/// for bit the same flight, as the pool already uses every core), names,
/// threads; every controller built and every scenario made once.
pub fn plan(request: &Request) -> Result<Plan> {
    let mut sets = request.source.set.clone();
    if let Some(d) = request.draws {
        sets.push(format!("montecarlo.draws={d}"));
    }
    sets.push("dnmpc.threads=false".into());
    let settings = Settings::load(request.source.config.as_deref(), &sets)?;
    let configs = names(
        &request.configs,
        &DEFAULT_CONFIGS,
        "--configs",
        controllers::CONTROLLER_NAMES,
    )?;
    let scenarios = names(
        &request.scenarios,
        &DEFAULT_SCENARIOS,
        "--scenarios",
        &SCENARIO_NAMES[..3],
    )?;
    if !(1..=64).contains(&request.jobs) {
        return Err(Error::invalid(
            "--jobs",
            format!("got {}; allowed: 1 to 64", request.jobs),
        ));
    }
    if request.stop_after == Some(0) {
        return Err(Error::invalid("--stop-after", "got 0; allowed: at least 1"));
    }
    // the extremes of the draws' ranges must be valid settings too
    let probe = Draw::new(&settings.montecarlo, 0);
    probe.settings(&settings)?;
    for c in &configs {
        controllers::build(c, &settings)?;
    }
    for s in &scenarios {
        Scenario::from_name(s, &settings)?;
    }
    Ok(Plan {
        settings,
        configs,
        scenarios,
        jobs: request.jobs,
        stop_after: request.stop_after,
    })
}

/// How a campaign ended.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// Every run is in the folder; the records in report order.
    Complete {
        /// One per run, sorted by key in report order.
        records: Vec<Record>,
        /// Runs flown now (the rest were in the folder already).
        flown: usize,
        /// Wall time of the runs flown now (s).
        wall_time_s: f64,
    },
    /// Stopped by `--stop-after` after writing this many runs.
    Stopped {
        /// Runs written.
        written: usize,
    },
}

/// A rough relative cost per simulated second, only to start the costliest
/// runs first (it orders the work, never the results).
fn relative_cost(config: &str) -> f64 {
    match config {
        "cnmpc-f" => 25.0,
        "cnmpc-r" | "mpc-pid" => 3.5,
        "dnmpc" => 1.0,
        _ => 0.5,
    }
}

/// Flies the run `key` of the plan: its draw over the campaign's settings.
pub fn fly(plan: &Plan, key: &Key) -> anyhow::Result<(Run, Draw, Settings)> {
    let draw = Draw::new(&plan.settings.montecarlo, key.draw);
    let settings = draw.settings(&plan.settings)?;
    let mut ctrl = controllers::build(&key.config, &settings)?;
    let scenario = Scenario::from_name(&key.scenario, &settings)?;
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        simulate(&settings, ctrl.as_mut(), &scenario)
    }))
    .map_err(|e| {
        let msg = e
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| e.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(no message)".into());
        anyhow::anyhow!(
            "run {} {} draw {} panicked: {msg}",
            key.config,
            key.scenario,
            key.draw
        )
    })?;
    Ok((run, draw, settings))
}

/// The `[montecarlo]` field of the 3-D RMSE threshold of a success on
/// `scenario`: `max_rmse` (the infinity), `max_rmse_step`, `max_rmse_rectangles`.
pub fn max_rmse_key(scenario: &str) -> &'static str {
    match scenario {
        "step" => "max_rmse_step",
        "rectangles" => "max_rmse_rectangles",
        _ => "max_rmse",
    }
}

/// The 3-D RMSE threshold of a success on `scenario` (m), [`max_rmse_key`]'s value.
pub fn max_rmse(settings: &Settings, scenario: &str) -> f64 {
    let mc = &settings.montecarlo;
    match max_rmse_key(scenario) {
        "max_rmse_step" => mc.max_rmse_step,
        "max_rmse_rectangles" => mc.max_rmse_rectangles,
        _ => mc.max_rmse,
    }
}

/// Whether a run is a success: not diverged, tilt within
/// `constraints.max_tilt + montecarlo.tilt_margin`, 3-D RMSE at most the
/// scenario's [`max_rmse`].
pub fn success(run: &Run, settings: &Settings) -> bool {
    let h = &run.metrics.health;
    !h.diverged
        && h.max_tilt <= settings.constraints.max_tilt + settings.montecarlo.tilt_margin
        && run.metrics.rmse.xyz <= max_rmse(settings, &run.scenario)
}

/// The record of a flown run; `times` = (wall, CPU) seconds.
fn record(plan: &Plan, key: &Key, times: (f64, f64), run: &Run, draw: &Draw) -> Record {
    let (wall_s, cpu_s) = times;
    let m = &run.metrics;
    Record {
        key: key.clone(),
        seed: draw.seed,
        mass_scale: draw.mass_scale,
        inertia_scale: draw.inertia_scale,
        wind_speed: draw.wind_speed,
        wind_direction: draw.wind_direction,
        motor_time_constant: draw.motor_time_constant,
        rmse: [m.rmse.x, m.rmse.y, m.rmse.z, m.rmse.xyz],
        max_tilt: m.health.max_tilt,
        max_abs_psi: m.health.max_abs_psi,
        failed_solves: m.health.failed_solves,
        diverged: m.health.diverged,
        simulated_time: m.simulated_time,
        success: success(run, &plan.settings),
        sets: draw.set_args(&plan.settings.montecarlo),
        solve_ms: [
            m.solve_time.median_ms,
            m.solve_time.p99_ms,
            m.solve_time.max_ms,
        ],
        solves: m.solve_time.count,
        wall_s,
        cpu_s,
    }
}

/// Flies every run of `plan` not yet in the folder `out` (prepared by
/// [`store::prepare`]), writing each to its own file; then reads every run
/// back from the folder. A progress bar on stderr if `progress` and stderr
/// is a terminal.
pub fn execute(plan: &Plan, out: &Path, progress: bool) -> anyhow::Result<Outcome> {
    let done = store::read_records(out)?;
    let mut pending: Vec<Key> = plan
        .keys()
        .into_iter()
        .filter(|k| !done.contains_key(k))
        .collect();
    let duration = |s: &str| {
        Scenario::from_name(s, &plan.settings)
            .map(|sc| sc.duration)
            .unwrap_or(0.0)
    };
    let cost = |k: &Key| relative_cost(&k.config) * duration(&k.scenario);
    pending.sort_by(|a, b| cost(b).total_cmp(&cost(a)).then(a.cmp(b)));
    let bar = progress_bar(pending.len() as u64, progress);
    let written = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.jobs)
        .stack_size(8 << 20)
        .build()?;
    let start = Instant::now();
    // Each thread takes the next pending run, longest first (greedy list
    // scheduling); a parallel iterator's halving split would leave one
    // thread with the expensive front of the list.
    let next = AtomicUsize::new(0);
    pool.broadcast(|_| {
        while let Some(key) = pending.get(next.fetch_add(1, Ordering::SeqCst)) {
            if stop.load(Ordering::SeqCst) {
                return;
            }
            let t0 = Instant::now();
            let c0 = cpu_time::ThreadTime::now();
            let result = fly(plan, key).and_then(|(run, draw, _)| {
                let times = (t0.elapsed().as_secs_f64(), c0.elapsed().as_secs_f64());
                let r = record(plan, key, times, &run, &draw);
                store::write_record(out, &r)?;
                Ok(())
            });
            match result {
                Ok(()) => {
                    let n = written.fetch_add(1, Ordering::SeqCst) + 1;
                    bar.inc(1);
                    if plan.stop_after.is_some_and(|k| n >= k) {
                        stop.store(true, Ordering::SeqCst);
                    }
                }
                Err(e) => {
                    stop.store(true, Ordering::SeqCst);
                    failure.lock().expect("failure lock").get_or_insert(e);
                }
            }
        }
    });
    let wall_time_s = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    if let Some(e) = failure.into_inner().expect("failure lock") {
        return Err(e);
    }
    let flown = written.load(Ordering::SeqCst);
    if stop.load(Ordering::SeqCst) {
        return Ok(Outcome::Stopped { written: flown });
    }
    let mut all = store::read_records(out)?;
    let mut records = Vec::new();
    for k in plan.keys() {
        let r = all
            .remove(&k)
            .ok_or_else(|| anyhow::anyhow!("run {} did not read back", store::run_file(&k)))?;
        records.push(r);
    }
    Ok(Outcome::Complete {
        records,
        flown,
        wall_time_s,
    })
}

fn progress_bar(n: u64, progress: bool) -> indicatif::ProgressBar {
    if !progress || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs, eta {eta}",
    ) {
        bar.set_style(style);
    }
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

/// The folder a request writes by default.
pub fn default_out() -> PathBuf {
    PathBuf::from(super::DEFAULT_OUT)
}

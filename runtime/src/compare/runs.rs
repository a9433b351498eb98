//! The runs of a comparison: independent runs on a pool of `plan.jobs`
//! threads (longest first), with a progress bar.
//!
//! Each run builds its own controller and writes into its own slot, so the
//! results do not depend on scheduling (only the measured solve times do).
//! A controller that itself runs on two threads (DNMPC with
//! `dnmpc.threads = true`) is flown alone, after the others, so that its
//! solve times are not measured against a competing run.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;

use super::plan::Plan;
use super::result::{Comparison, RunResult};
use super::run_folder;
use crate::controllers;
use crate::scenario::Scenario;
use crate::settings::Settings;
use crate::sim::simulate;

/// Whether `config` itself runs on two threads under `settings` (then it
/// is flown alone).
fn uses_two_threads(config: &str, settings: &Settings) -> bool {
    config == "dnmpc" && settings.dnmpc.threads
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

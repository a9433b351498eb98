//! The results folder of `dnmpc compare`: the top-level `summary.json`,
//! `settings.toml`, the report (`report.md`, `report.html`, `fig-*.svg`) and
//! one run folder per run, written under a temporary name and renamed when
//! complete.
//!
//! ```text
//! results/
//!   summary.json            every metric, the settings used, version, profile
//!   settings.toml           the effective settings (reusable with --config)
//!   report.md, report.html  Tables 3 and 4 beside the paper's, health, discussion
//!   fig-*.svg               the figures (inlined in report.html)
//!   <config>-<scenario>/    summary.json and trace.csv of each run
//! ```

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{check_out_dir, write_files};
use crate::compare::{run_folder, Comparison, Skipped, SCENARIOS};
use crate::error::{Error, Result};
use crate::report;
use crate::settings::{Derived, Settings};
use crate::sim::Metrics;

/// Default results folder.
pub const DEFAULT_OUT: &str = "results";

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
            && check_out_dir(&path).is_ok();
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
    metrics: &'a Metrics,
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
    derived: Derived,
    settings: &'a Settings,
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
        write_files(&sub, &r.run, &p.settings)?;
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

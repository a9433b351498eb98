//! What dnmpc writes: the run folder of `dnmpc run` (`summary.json` and
//! `trace.csv`, and the obstacles scenario's x-y figure, here) and the results folder of `dnmpc compare`
//! ([`results`]), each written under a temporary name and renamed when
//! complete, so that a failed run leaves nothing.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::metrics::ObstacleMetrics;
use crate::settings::{Derived, Settings};
use crate::sim::{Metrics, Run};
use crate::state::{wrench, STATE_NAMES};

pub mod results;

pub use results::{check_results_dir, summary_json, write_results, DEFAULT_OUT, RESULT_FILES};

/// The content of `summary.json`.
#[derive(Debug, Serialize)]
pub struct Summary<'a> {
    /// The dnmpc version.
    pub dnmpc_version: &'a str,
    /// Controller name.
    pub controller: &'a str,
    /// Scenario name.
    pub scenario: &'a str,
    /// Control period (s).
    pub control_period: f64,
    /// The metrics.
    pub metrics: &'a Metrics,
    /// Clearance to the keep-out cylinders (obstacles scenario only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub obstacles: Option<&'a ObstacleMetrics>,
    /// The derived plant constants used.
    pub derived: Derived,
    /// The full settings used.
    pub settings: &'a Settings,
}

/// The `trace.csv` header: time, state, reference, controller output,
/// rotor speeds, solve time per step.
pub fn trace_header() -> Vec<String> {
    let mut h = vec!["t".to_string()];
    h.extend(STATE_NAMES.iter().map(|s| s.to_string()));
    h.extend(["x_ref", "y_ref", "z_ref", "psi_ref"].map(String::from));
    h.extend(wrench::NAMES.iter().map(|s| s.to_string()));
    h.extend(["w1", "w2", "w3", "w4"].map(String::from));
    h.extend(["solve_time_s", "critical_path_s", "iterations", "status"].map(String::from));
    h
}

/// The files of a run folder (the figure in the obstacles scenario only).
pub const RUN_FILES: [&str; 3] = ["summary.json", "trace.csv", crate::report::obstacles::FILE];

/// Checks that `dir` may be written: it does not exist, or it is a
/// directory holding nothing but the files of an earlier run (which is then
/// replaced). Anything else is refused, so that `--out .` or `--out ~`
/// never deletes unrelated files.
pub fn check_out_dir(dir: &Path) -> Result<()> {
    if !dir.exists() {
        return Ok(());
    }
    let refuse = |why: &str| Error::InvalidValue {
        key: "--out".into(),
        reason: format!(
            "{} {why}; allowed: a new folder or an earlier run folder (only {})",
            dir.display(),
            RUN_FILES.join(", ")
        ),
    };
    if !dir.is_dir() {
        return Err(refuse("exists and is not a folder"));
    }
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, &e))?;
    for e in entries {
        let e = e.map_err(|e| Error::io(dir, &e))?;
        let name = e.file_name();
        if !RUN_FILES.iter().any(|f| name == *f) {
            return Err(refuse("holds other files"));
        }
    }
    Ok(())
}

/// Writes the run folder `dir` (replacing an earlier run there) atomically:
/// all files go to a temporary sibling folder that is renamed at the end.
pub fn write_run(dir: &Path, run: &Run, settings: &Settings) -> Result<()> {
    check_out_dir(dir)?;
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, &e))?;
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "run".into());
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = write_files(&tmp, run, settings).and_then(|()| {
        if dir.exists() {
            std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, &e))?;
        }
        std::fs::rename(&tmp, dir).map_err(|e| Error::io(dir, &e))
    });
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    result
}

/// Writes a run's `summary.json` and `trace.csv` into the folder `tmp`
/// (created, or emptied first), without the rename of [`write_run`].
pub fn write_files(tmp: &Path, run: &Run, settings: &Settings) -> Result<()> {
    if tmp.exists() {
        std::fs::remove_dir_all(tmp).map_err(|e| Error::io(tmp, &e))?;
    }
    std::fs::create_dir_all(tmp).map_err(|e| Error::io(tmp, &e))?;
    let summary = Summary {
        dnmpc_version: crate::VERSION,
        controller: &run.controller,
        scenario: &run.scenario,
        control_period: run.period,
        metrics: &run.metrics,
        obstacles: run.obstacles.as_ref(),
        derived: settings.derived(),
        settings,
    };
    let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    let path = tmp.join("summary.json");
    let mut f = std::fs::File::create(&path).map_err(|e| Error::io(&path, &e))?;
    f.write_all(json.as_bytes())
        .and_then(|()| f.write_all(b"\n"))
        .map_err(|e| Error::io(&path, &e))?;
    let path = tmp.join("trace.csv");
    let csv_err = |e: csv::Error| Error::Io {
        file: path.clone(),
        reason: e.to_string(),
    };
    let mut w = csv::Writer::from_path(&path).map_err(csv_err)?;
    w.write_record(trace_header()).map_err(csv_err)?;
    for r in &run.trace {
        let mut rec: Vec<String> = Vec::with_capacity(36);
        rec.push(r.t.to_string());
        rec.extend(r.state.iter().map(|v| v.to_string()));
        rec.extend(r.reference.position.iter().map(|v| v.to_string()));
        rec.push(r.reference.psi.to_string());
        rec.extend(r.wrench.iter().map(|v| v.to_string()));
        rec.extend(r.rotor_speeds.iter().map(|v| v.to_string()));
        rec.push(r.solve_time.to_string());
        rec.push(r.critical_path.to_string());
        rec.push(r.iterations.to_string());
        rec.push(match r.status {
            Some(s) => serde_json::to_value(s)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default(),
            None => String::new(),
        });
        w.write_record(&rec).map_err(csv_err)?;
    }
    w.flush().map_err(|e| Error::io(&path, &e))?;
    if let Some(o) = &run.obstacles {
        let so = &settings.scenario.obstacles;
        let margin = if so.avoid && run.controller == "cnmpc-r" {
            so.margin
        } else {
            0.0
        };
        let fig =
            crate::report::obstacles::xy_obstacles(run, o, margin).map_err(|e| Error::Io {
                file: tmp.join(crate::report::obstacles::FILE),
                reason: format!("drawing the figure: {e}"),
            })?;
        let path = tmp.join(&fig.file);
        std::fs::write(&path, fig.svg).map_err(|e| Error::io(&path, &e))?;
    }
    Ok(())
}

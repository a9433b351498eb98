//! The campaign folder: one small CSV file per finished run under `runs/`
//! (written under a temporary name and renamed, so that a killed campaign
//! leaves only whole runs: a file that does not read back is flown again),
//! `campaign.toml` (the campaign's settings, checked on resume), and the
//! final files, each written under a temporary name and renamed.

use std::collections::BTreeMap;
use std::path::Path;

use super::Key;
use crate::error::{Error, Result};
use crate::settings::Settings;

/// The columns of `runs.csv`: the key, the draw, the metrics, the
/// success, and the `--set` overlay that re-flies the run.
pub const RUN_COLUMNS: [&str; 22] = [
    "config",
    "scenario",
    "draw",
    "seed",
    "mass_scale",
    "inertia_scale_x",
    "inertia_scale_y",
    "inertia_scale_z",
    "wind_speed",
    "wind_direction",
    "motor_time_constant",
    "rmse_x",
    "rmse_y",
    "rmse_z",
    "rmse_xyz",
    "max_tilt",
    "max_abs_psi",
    "failed_solves",
    "diverged",
    "simulated_time",
    "success",
    "sets",
];

/// The columns of `timings.csv`: the key and the measured times of the run.
pub const TIMING_COLUMNS: [&str; 9] = [
    "config",
    "scenario",
    "draw",
    "solve_median_ms",
    "solve_p99_ms",
    "solve_max_ms",
    "solves",
    "wall_s",
    "cpu_s",
];

/// The campaign's settings file in the folder.
pub const CAMPAIGN_FILE: &str = "campaign.toml";

/// The folder of the per-run files.
pub const RUNS_DIR: &str = "runs";

/// The file a running campaign holds an exclusive lock on ([`lock`]).
pub const LOCK_FILE: &str = "campaign.lock";

/// One finished run: what `runs.csv` and `timings.csv` hold of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Configuration, scenario, draw.
    pub key: Key,
    /// The run's `disturbances.seed`.
    pub seed: u64,
    /// The plant's mass factor.
    pub mass_scale: f64,
    /// The plant's inertia factors.
    pub inertia_scale: [f64; 3],
    /// Mean wind speed (m/s).
    pub wind_speed: f64,
    /// Mean wind direction (rad).
    pub wind_direction: f64,
    /// Motor time constant (s).
    pub motor_time_constant: f64,
    /// RMSE x, y, z, 3-D (m).
    pub rmse: [f64; 4],
    /// Maximum tilt (rad).
    pub max_tilt: f64,
    /// Maximum |psi| (rad).
    pub max_abs_psi: f64,
    /// Failed solves.
    pub failed_solves: u64,
    /// Whether the run diverged.
    pub diverged: bool,
    /// Simulated time (s).
    pub simulated_time: f64,
    /// Whether the run is a success under `[montecarlo]`.
    pub success: bool,
    /// The `--set` overlay of the draw.
    pub sets: String,
    /// Median, 99th percentile and maximum solve time (ms), measured.
    pub solve_ms: [f64; 3],
    /// Number of solves.
    pub solves: usize,
    /// Wall time of the run (s), measured.
    pub wall_s: f64,
    /// CPU time of the thread that flew the run (s), measured: what the
    /// run costs whatever else the machine does.
    pub cpu_s: f64,
}

impl Record {
    /// The row of `runs.csv` (numbers written so that they parse back exactly).
    pub fn run_row(&self) -> Vec<String> {
        let k = &self.key;
        let mut r = vec![k.config.clone(), k.scenario.clone(), k.draw.to_string()];
        r.push(self.seed.to_string());
        r.push(self.mass_scale.to_string());
        r.extend(self.inertia_scale.iter().map(f64::to_string));
        r.push(self.wind_speed.to_string());
        r.push(self.wind_direction.to_string());
        r.push(self.motor_time_constant.to_string());
        r.extend(self.rmse.iter().map(f64::to_string));
        r.push(self.max_tilt.to_string());
        r.push(self.max_abs_psi.to_string());
        r.push(self.failed_solves.to_string());
        r.push(self.diverged.to_string());
        r.push(self.simulated_time.to_string());
        r.push(self.success.to_string());
        r.push(self.sets.clone());
        r
    }

    /// The row of `timings.csv`.
    pub fn timing_row(&self) -> Vec<String> {
        let k = &self.key;
        let mut r = vec![k.config.clone(), k.scenario.clone(), k.draw.to_string()];
        r.extend(self.solve_ms.iter().map(f64::to_string));
        r.push(self.solves.to_string());
        r.push(self.wall_s.to_string());
        r.push(self.cpu_s.to_string());
        r
    }

    /// A record from its two rows; `None` if anything does not parse.
    fn from_rows(run: &csv::StringRecord, timing: &[&str]) -> Option<Record> {
        let f = |i: usize| run.get(i)?.parse::<f64>().ok();
        let t = |i: usize| timing.get(i)?.parse::<f64>().ok();
        if run.len() != RUN_COLUMNS.len() || timing.len() != TIMING_COLUMNS.len() - 3 {
            return None;
        }
        Some(Record {
            key: Key {
                config: run.get(0)?.to_string(),
                scenario: run.get(1)?.to_string(),
                draw: run.get(2)?.parse().ok()?,
            },
            seed: run.get(3)?.parse().ok()?,
            mass_scale: f(4)?,
            inertia_scale: [f(5)?, f(6)?, f(7)?],
            wind_speed: f(8)?,
            wind_direction: f(9)?,
            motor_time_constant: f(10)?,
            rmse: [f(11)?, f(12)?, f(13)?, f(14)?],
            max_tilt: f(15)?,
            max_abs_psi: f(16)?,
            failed_solves: run.get(17)?.parse().ok()?,
            diverged: run.get(18)?.parse().ok()?,
            simulated_time: f(19)?,
            success: run.get(20)?.parse().ok()?,
            sets: run.get(21)?.to_string(),
            solve_ms: [t(0)?, t(1)?, t(2)?],
            solves: timing.get(3)?.parse().ok()?,
            wall_s: t(4)?,
            cpu_s: t(5)?,
        })
    }
}

/// The file name of a run under `runs/`.
pub fn run_file(key: &Key) -> String {
    format!("{}.{}.{:07}.csv", key.config, key.scenario, key.draw)
}

/// Writes `bytes` to `path` through a temporary sibling renamed at the end
/// (a kill leaves the old file or the new one, never half of one).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, &e))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, &e)
    })
}

fn csv_text(header: &[&str], rows: impl IntoIterator<Item = Vec<String>>) -> Result<Vec<u8>> {
    // writing into memory fails only on a row of the wrong length, a bug
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header).expect("csv into memory");
    for r in rows {
        w.write_record(&r).expect("csv into memory");
    }
    Ok(w.into_inner().expect("csv into memory"))
}

/// Writes a finished run's file under `runs/`.
pub fn write_record(dir: &Path, r: &Record) -> Result<()> {
    let mut header: Vec<&str> = RUN_COLUMNS.to_vec();
    header.extend(&TIMING_COLUMNS[3..]);
    let mut row = r.run_row();
    row.extend(r.timing_row().into_iter().skip(3));
    let text = csv_text(&header, [row])?;
    write_atomic(&dir.join(RUNS_DIR).join(run_file(&r.key)), &text)
}

fn read_record(path: &Path) -> Option<Record> {
    let mut rd = csv::Reader::from_path(path).ok()?;
    let header = rd.headers().ok()?.clone();
    let mut want: Vec<&str> = RUN_COLUMNS.to_vec();
    want.extend(&TIMING_COLUMNS[3..]);
    if header.iter().ne(want.iter().copied()) {
        return None;
    }
    let mut rows = rd.records();
    let row = rows.next()?.ok()?;
    if rows.next().is_some() || row.len() != want.len() {
        return None;
    }
    let run: csv::StringRecord = row.iter().take(RUN_COLUMNS.len()).collect();
    let timing: Vec<&str> = row.iter().skip(RUN_COLUMNS.len()).collect();
    let r = Record::from_rows(&run, &timing)?;
    (run_file(&r.key) == path.file_name()?.to_string_lossy()).then_some(r)
}

/// The finished runs in the folder `dir`, by key; files that do not read
/// back whole (and leftover temporary files, which are removed) are left
/// out, so those runs are flown again.
pub fn read_records(dir: &Path) -> Result<BTreeMap<Key, Record>> {
    let runs = dir.join(RUNS_DIR);
    let mut out = BTreeMap::new();
    if !runs.is_dir() {
        return Ok(out);
    }
    for e in std::fs::read_dir(&runs).map_err(|e| Error::io(&runs, &e))? {
        let e = e.map_err(|e| Error::io(&runs, &e))?;
        let path = e.path();
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.contains(".tmp-") {
            let _ = std::fs::remove_file(&path);
            continue;
        }
        if let Some(r) = read_record(&path) {
            out.insert(r.key.clone(), r);
        }
    }
    Ok(out)
}

/// The names a campaign folder may hold at its top level.
fn is_campaign_entry(name: &str) -> bool {
    [
        CAMPAIGN_FILE,
        RUNS_DIR,
        LOCK_FILE,
        "runs.csv",
        "timings.csv",
        "summary.csv",
        "summary.md",
    ]
    .contains(&name)
        || (name.starts_with("fig-") && name.ends_with(".svg"))
        || (name.starts_with('.') && name.contains(".tmp-"))
}

/// Takes an exclusive lock on the folder's [`LOCK_FILE`], held until the
/// returned file is dropped: a second `dnmpc montecarlo` on the same folder
/// is refused instead of flying the same runs and rewriting the same tables.
fn lock(dir: &Path) -> Result<std::fs::File> {
    let path = dir.join(LOCK_FILE);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| Error::io(&path, &e))?;
    match file.try_lock() {
        Ok(()) => Ok(file),
        Err(std::fs::TryLockError::WouldBlock) => Err(Error::invalid(
            "--out",
            format!(
                "{} is in use by another dnmpc montecarlo (it holds {LOCK_FILE}); allowed: a folder no other campaign is writing",
                dir.display()
            ),
        )),
        Err(std::fs::TryLockError::Error(e)) => Err(Error::io(&path, &e)),
    }
}

/// Prepares the folder `dir` for the campaign of `settings`: a new or empty
/// folder gets `campaign.toml` and `runs/`; a folder of an earlier campaign
/// is resumed if its settings are these (the number of draws aside);
/// anything else is refused (nothing written), and so is a folder another
/// campaign is writing. The folder stays locked to this campaign until the
/// returned file is dropped.
pub fn prepare(dir: &Path, settings: &Settings) -> Result<std::fs::File> {
    let refuse = |why: String| {
        Error::invalid(
            "--out",
            format!(
                "{} {why}; allowed: a new folder, or a folder of a campaign with the same settings (resumed)",
                dir.display()
            ),
        )
    };
    let campaign = dir.join(CAMPAIGN_FILE);
    if dir.exists() {
        if !dir.is_dir() {
            return Err(refuse("exists and is not a folder".into()));
        }
        let mut empty = true;
        for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, &e))? {
            let e = e.map_err(|e| Error::io(dir, &e))?;
            if e.file_name() == LOCK_FILE {
                continue;
            }
            empty = false;
            if !is_campaign_entry(&e.file_name().to_string_lossy()) {
                return Err(refuse(format!(
                    "holds {}, which a campaign does not write",
                    e.file_name().to_string_lossy()
                )));
            }
        }
        if !empty {
            if !campaign.is_file() {
                return Err(refuse(format!("has no {CAMPAIGN_FILE}")));
            }
            let mut earlier = Settings::load(Some(&campaign), &[])
                .map_err(|e| refuse(format!("has a {CAMPAIGN_FILE} that does not load ({e})")))?;
            earlier.montecarlo.draws = settings.montecarlo.draws;
            if earlier != *settings {
                return Err(refuse(format!(
                    "holds a campaign of other settings (see its {CAMPAIGN_FILE})"
                )));
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, &e))?;
    let held = lock(dir)?;
    let runs = dir.join(RUNS_DIR);
    std::fs::create_dir_all(&runs).map_err(|e| Error::io(&runs, &e))?;
    write_atomic(&campaign, settings.to_commented_toml().as_bytes())?;
    Ok(held)
}

/// Writes `runs.csv` and `timings.csv` of `records` (in the given order).
pub fn write_tables(dir: &Path, records: &[&Record]) -> Result<()> {
    let runs = csv_text(&RUN_COLUMNS, records.iter().map(|r| r.run_row()))?;
    write_atomic(&dir.join("runs.csv"), &runs)?;
    let timings = csv_text(&TIMING_COLUMNS, records.iter().map(|r| r.timing_row()))?;
    write_atomic(&dir.join("timings.csv"), &timings)
}

/// Writes a CSV file of `rows` under `header`.
pub fn write_csv(path: &Path, header: &[&str], rows: Vec<Vec<String>>) -> Result<()> {
    write_atomic(path, &csv_text(header, rows)?)
}

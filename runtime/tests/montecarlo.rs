//! `dnmpc montecarlo` on tiny campaigns (two cheap configurations, a 1.5 s
//! step, a few draws): the same seed gives the same result files bit for
//! bit whatever `--jobs`; a campaign stopped or killed in the middle
//! resumes to the same result; a row of `runs.csv` re-flies exactly from
//! `campaign.toml` and its `sets`; the Wilson interval against published
//! values; bad settings are one `error:` line with exit status 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use dnmpc_runtime::montecarlo::summary::{wilson, TIMING_HEADING, Z95};
use dnmpc_runtime::montecarlo::{Draw, Key};
use dnmpc_runtime::settings::Settings;
use dnmpc_runtime::{controllers, simulate, Scenario};

fn dnmpc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dnmpc"))
        .args(args)
        .output()
        .expect("run dnmpc")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dnmpc-mc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The tiny campaign: dnmpc and mpc-pid, a 1.5 s step, `draws` draws, a
/// threshold at which some runs succeed and some do not.
fn tiny(out: &Path, draws: u32, extra: &[&str]) -> Output {
    tiny_of("dnmpc,mpc-pid", out, draws, extra)
}

/// The tiny campaign of the configurations `configs`.
fn tiny_of(configs: &str, out: &Path, draws: u32, extra: &[&str]) -> Output {
    let draws = draws.to_string();
    let mut args = vec![
        "montecarlo",
        "--out",
        out.to_str().unwrap(),
        "--configs",
        configs,
        "--scenarios",
        "step",
        "--draws",
        &draws,
        "--set",
        "scenario.step.duration=1.5",
        "--set",
        "montecarlo.max_rmse_step=4.5",
    ];
    args.extend_from_slice(extra);
    dnmpc(&args)
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "status {:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()))
}

/// `summary.md` up to its measured section.
fn deterministic_md(dir: &Path) -> String {
    let text = String::from_utf8(read(dir, "summary.md")).unwrap();
    let at = text.find(TIMING_HEADING).expect("timing section");
    text[..at].to_string()
}

/// The files of a result that depend on the seed alone, compared bit for bit.
fn assert_same_result(a: &Path, b: &Path) {
    let mut figs: Vec<String> = std::fs::read_dir(a)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("fig-") && n.ends_with(".svg"))
        .collect();
    figs.sort();
    assert_eq!(figs.len(), 5, "{figs:?}");
    for f in ["runs.csv", "summary.csv"]
        .iter()
        .map(|s| s.to_string())
        .chain(figs)
    {
        assert!(read(a, &f) == read(b, &f), "{f} differs");
    }
    assert_eq!(deterministic_md(a), deterministic_md(b));
    // timings.csv: the same runs, in the same order
    let keys = |d: &Path| -> Vec<String> {
        String::from_utf8(read(d, "timings.csv"))
            .unwrap()
            .lines()
            .map(|l| l.splitn(4, ',').take(3).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(keys(a), keys(b));
}

fn run_files(dir: &Path) -> usize {
    std::fs::read_dir(dir.join("runs"))
        .map(|d| {
            d.filter(|e| {
                let n = e.as_ref().unwrap().file_name();
                let n = n.to_string_lossy();
                n.ends_with(".csv") && !n.starts_with('.')
            })
            .count()
        })
        .unwrap_or(0)
}

#[test]
fn same_seed_same_files_whatever_the_jobs() {
    let (a, b, c) = (scratch("jobs1"), scratch("jobs2"), scratch("seed2"));
    ok(&tiny(&a, 3, &["--jobs", "1"]));
    ok(&tiny(&b, 3, &["--jobs", "2"]));
    assert_same_result(&a, &b);
    let runs = String::from_utf8(read(&a, "runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 1 + 6);
    // rows sorted by configuration (as given), scenario, draw
    let keys: Vec<&str> = runs
        .lines()
        .skip(1)
        .map(|l| l.rsplitn(2, ",\"--set").last().unwrap())
        .collect();
    assert!(keys[0].starts_with("dnmpc,step,0,") && keys[5].starts_with("mpc-pid,step,2,"));
    // some runs succeed, some do not: the threshold is between their RMSEs
    assert!(
        runs.contains(",true,\"") && runs.contains(",false,\""),
        "{runs}"
    );
    // another seed, other draws
    ok(&tiny(&c, 3, &["--set", "montecarlo.seed=2"]));
    assert!(read(&a, "runs.csv") != read(&c, "runs.csv"));
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_stopped_campaign_resumes_to_the_same_result() {
    let (whole, part) = (scratch("whole"), scratch("part"));
    ok(&tiny(&whole, 4, &["--jobs", "2"]));
    let o = tiny(&part, 4, &["--jobs", "1", "--stop-after", "3"]);
    ok(&o);
    assert_eq!(run_files(&part), 3);
    assert!(!part.join("runs.csv").exists());
    // a file that does not read back whole is not trusted: flown again
    let runs = part.join("runs");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&runs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    let text = std::fs::read(&names[0]).unwrap();
    std::fs::write(&names[0], &text[..text.len() * 2 / 3]).unwrap();
    std::fs::write(runs.join(".dnmpc.step.0000003.csv.tmp-1"), "config,sce").unwrap();
    let o = tiny(&part, 4, &["--jobs", "2"]);
    ok(&o);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("flew 6 of 8 runs"), "{out}");
    assert_same_result(&whole, &part);
    assert_eq!(run_files(&part), 8);
    assert!(!runs.join(".dnmpc.step.0000003.csv.tmp-1").exists());
    // a finished campaign run again flies nothing and writes the same
    let o = tiny(&part, 4, &[]);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("flew 0 of 8 runs"));
    assert_same_result(&whole, &part);
    // more draws extend the campaign: the first four are kept
    let o = tiny(&part, 5, &[]);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("flew 2 of 10 runs"));
    for d in [whole, part] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_killed_campaign_resumes_to_the_same_result() {
    let (whole, killed) = (scratch("unkilled"), scratch("killed"));
    let args = |out: &Path| {
        vec![
            "montecarlo".to_string(),
            "--out".into(),
            out.to_str().unwrap().into(),
            "--configs".into(),
            "dnmpc".into(),
            "--scenarios".into(),
            "step".into(),
            "--draws".into(),
            "40".into(),
            "--jobs".into(),
            "2".into(),
            "--set".into(),
            "scenario.step.duration=2".into(),
        ]
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_dnmpc"))
        .args(args(&killed))
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while run_files(&killed) < 2 && start.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let at_kill = run_files(&killed);
    assert!(
        (2..40).contains(&at_kill),
        "killed with {at_kill} of 40 runs written"
    );
    assert!(!killed.join("runs.csv").exists());
    let o = dnmpc(&args(&killed).iter().map(String::as_str).collect::<Vec<_>>());
    ok(&o);
    let o = dnmpc(&args(&whole).iter().map(String::as_str).collect::<Vec<_>>());
    ok(&o);
    for f in ["runs.csv", "summary.csv", "fig-worst-step.svg"] {
        assert!(read(&whole, f) == read(&killed, f), "{f} differs");
    }
    for d in [whole, killed] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_row_re_flies_from_campaign_toml_and_its_sets() {
    let d = scratch("refly");
    ok(&tiny(&d, 2, &[]));
    let mut rd = csv::Reader::from_path(d.join("runs.csv")).unwrap();
    let header = rd.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for row in rd.records() {
        let row = row.unwrap();
        let sets: Vec<String> = row[col("sets")]
            .split("--set ")
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect();
        let s = Settings::load(Some(&d.join("campaign.toml")), &sets).unwrap();
        let mut ctrl = controllers::build(&row[col("config")], &s).unwrap();
        let sc = Scenario::from_name(&row[col("scenario")], &s).unwrap();
        let run = simulate(&s, ctrl.as_mut(), &sc);
        assert_eq!(run.metrics.rmse.xyz.to_string(), row[col("rmse_xyz")]);
        assert_eq!(
            run.metrics.health.max_tilt.to_string(),
            row[col("max_tilt")]
        );
        // and the draw is a function of (seed, index) alone
        let key = Key {
            config: row[col("config")].into(),
            scenario: row[col("scenario")].into(),
            draw: row[col("draw")].parse().unwrap(),
        };
        let draw = Draw::new(&s.montecarlo, key.draw);
        assert_eq!(draw.set_args(&s.montecarlo), row[col("sets")]);
        assert_eq!(draw.mass_scale.to_string(), row[col("mass_scale")]);
    }
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn wilson_interval_matches_published_values() {
    // statsmodels proportion_confint(k, n, method="wilson"), alpha 0.05
    for (k, n, lo, hi) in [
        (8, 10, 0.4901625, 0.9433178),
        (0, 10, 0.0, 0.2775328),
        (10, 10, 0.7224672, 1.0),
        (50, 100, 0.4038315, 0.5961685),
    ] {
        let (l, h) = wilson(k, n, Z95);
        assert!(
            (l - lo).abs() < 1e-6 && (h - hi).abs() < 1e-6,
            "{k}/{n}: ({l}, {h}), expected ({lo}, {hi})"
        );
    }
    assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
}

fn assert_bad(args: &[&str], needle: &str, out: &Path) {
    let mut all = vec!["montecarlo", "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let o = dnmpc(&all);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error:") && err.contains(needle), "{err}");
}

#[test]
fn bad_settings_are_one_line_and_exit_2() {
    let d = scratch("bad");
    for (set, needle) in [
        ("montecarlo.mass_error=2", "montecarlo.mass_error"),
        ("montecarlo.inertia_error=-0.1", "montecarlo.inertia_error"),
        ("montecarlo.wind_speed_max=nan", "montecarlo.wind_speed_max"),
        ("montecarlo.draws=0", "montecarlo.draws"),
        ("montecarlo.noise=[0.1,0.1,0.1]", "montecarlo.noise"),
        ("montecarlo.noise=[0,0,-1,0]", "montecarlo.noise[2]"),
        ("montecarlo.max_rmse=0", "montecarlo.max_rmse"),
        ("montecarlo.max_rmse_step=-1", "montecarlo.max_rmse_step"),
        (
            "montecarlo.max_rmse_rectangles=inf",
            "montecarlo.max_rmse_rectangles",
        ),
        ("montecarlo.tilt_margin=5", "montecarlo.tilt_margin"),
        ("montecarlo.seed=-1", "montecarlo.seed"),
        ("montecarlo.colour=1", "montecarlo.colour"),
    ] {
        assert_bad(&["--set", set], needle, &d);
        assert!(!d.exists(), "{set}: wrote {}", d.display());
    }
    assert_bad(&["--jobs", "0"], "--jobs", &d);
    assert_bad(&["--configs", "dnmpc,dnmpc"], "--configs", &d);
    assert_bad(&["--scenarios", "trajectory"], "--scenarios", &d);
    assert!(!d.exists());
    // a folder of other files, or of a campaign of other settings
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("notes.txt"), "mine").unwrap();
    assert_bad(&["--draws", "1"], "notes.txt", &d);
    std::fs::remove_file(d.join("notes.txt")).unwrap();
    ok(&tiny_of("dnmpc", &d, 1, &[]));
    let o = tiny_of("dnmpc", &d, 1, &["--set", "montecarlo.seed=9"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("other settings"));
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_folder_in_use_is_refused_and_its_runs_carry_cpu_times() {
    let d = scratch("lock");
    ok(&tiny(&d, 2, &[]));
    // Another campaign holds the folder's lock: a second one on it is refused
    // with one line, exit 2, and writes nothing.
    let lock = std::fs::OpenOptions::new()
        .write(true)
        .open(d.join("campaign.lock"))
        .expect("the campaign's lock file");
    lock.try_lock().expect("the lock is free after a campaign");
    let before = read(&d, "runs.csv");
    let o = tiny(&d, 4, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("in use by another dnmpc montecarlo"), "{err}");
    assert_eq!(run_files(&d), 4, "nothing flown while locked");
    assert!(read(&d, "runs.csv") == before);
    drop(lock);
    // Released, the same command extends the campaign.
    ok(&tiny(&d, 4, &[]));
    assert_eq!(run_files(&d), 8);
    // Every run's CPU time is measured: positive, and at most its wall time
    // (one thread flies a run) plus the clocks' granularity.
    let text = String::from_utf8(read(&d, "timings.csv")).unwrap();
    let mut rows = text.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let (wall, cpu) = (
        header.iter().position(|h| *h == "wall_s").unwrap(),
        header.iter().position(|h| *h == "cpu_s").unwrap(),
    );
    let mut n = 0;
    for row in rows {
        let f: Vec<f64> = row.split(',').skip(3).map(|v| v.parse().unwrap()).collect();
        let (w, c) = (f[wall - 3], f[cpu - 3]);
        assert!(c > 0.0 && c <= w + 0.02, "cpu {c} s, wall {w} s");
        n += 1;
    }
    assert_eq!(n, 8);
    let md = String::from_utf8(read(&d, "summary.md")).unwrap();
    assert!(md.contains("CPU per run (s)") && md.contains("The runs' CPU time in all"));
    let _ = std::fs::remove_dir_all(&d);
}

/// The success threshold is the scenario's: a step campaign (its own
/// transient RMSE about 1.7 m, over the infinity's 1 m) succeeds under the
/// defaults, and summary.md states each scenario's criterion.
#[test]
fn a_step_campaign_succeeds_under_the_defaults() {
    let d = scratch("step-defaults");
    let args = [
        "montecarlo",
        "--out",
        d.to_str().unwrap(),
        "--configs",
        "dnmpc",
        "--scenarios",
        "step,infinity",
        "--draws",
        "3",
    ];
    ok(&dnmpc(&args));
    let text = String::from_utf8(read(&d, "runs.csv")).unwrap();
    let mut rows = text.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (scenario, success, rmse) = (col("scenario"), col("success"), col("rmse_xyz"));
    let mut step = 0;
    for row in rows {
        let f: Vec<&str> = row.split(',').collect();
        assert_eq!(f[success], "true", "{row}");
        if f[scenario] == "step" {
            // over the infinity's threshold: the step's own passes it
            assert!(f[rmse].parse::<f64>().unwrap() > 1.0, "{row}");
            step += 1;
        }
    }
    assert_eq!(step, 3);
    let md = String::from_utf8(read(&d, "summary.md")).unwrap();
    assert!(
        md.contains("2.2 m on the step (montecarlo.max_rmse_step), 1 m on the infinity (montecarlo.max_rmse)"),
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

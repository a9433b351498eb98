//! Fuzzing the runtime's inputs (issue 16, "inputs that never crash"): the
//! TOML settings and `--set` overrides, trajectory CSV files, and the OCP
//! instance JSON of `dnmpc ocp solve`, each with arbitrary bytes and with
//! structure-aware mutations of a valid input; and end to end through the
//! `dnmpc` binary (exit status 2, one line on stderr, nothing written).
//!
//! The property of every case: a result or an error, never a panic, never a
//! hang (each case on its own thread under a time limit), and an `Ok` result
//! holds no NaN or infinity where a written result would carry it.
//!
//! CI size by default; `DNMPC_FUZZ_CASES=N` sets the cases of each target
//! (see `docs/fuzzing.md`).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use dnmpc_runtime::montecarlo::Draw;
use dnmpc_runtime::ocp::solve::{solve_str, SolveOutput};
use dnmpc_runtime::scenario::{Scenario, Trajectory, SCENARIO_NAMES};
use dnmpc_runtime::settings::{leaf_keys, Settings, MAX_DURATION};
use dnmpc_runtime::Reference;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

// ---- harness -------------------------------------------------------------

/// Cases of one target: `DNMPC_FUZZ_CASES` if set, else `ci`.
fn cases(ci: u32) -> u32 {
    std::env::var("DNMPC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(ci)
}

/// Runs `f` on its own thread, with the 8 MiB stack of the binary's main
/// thread (the generated solvers keep their workspace on the stack): `Err`
/// on a panic or when it takes longer than `limit` (the thread is then left
/// behind and the case fails).
fn within<T: Send + 'static>(
    limit: Duration,
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, String> {
    let (tx, rx) = mpsc::channel();
    let worker = std::thread::Builder::new()
        .name("fuzz-case".into())
        .stack_size(8 << 20)
        .spawn(move || {
            let _ = tx.send(f());
        })
        .expect("spawn");
    match rx.recv_timeout(limit) {
        Ok(v) => {
            let _ = worker.join();
            Ok(v)
        }
        Err(mpsc::RecvTimeoutError::Timeout) => Err(format!("no answer within {limit:?}")),
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            let why = match worker.join() {
                Err(p) => p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default(),
                Ok(()) => String::new(),
            };
            Err(format!("panicked: {why}"))
        }
    }
}

/// Runs one fuzz target: every case must give `Ok(accepted?)` within the
/// time limit; prints how many were accepted.
fn run<T: std::fmt::Debug + Clone + Send + 'static>(
    name: &str,
    ci: u32,
    limit: Duration,
    strategy: impl Strategy<Value = T>,
    property: fn(T) -> Result<bool, String>,
) {
    let mut runner = TestRunner::new(Config {
        cases: cases(ci),
        failure_persistence: None,
        max_shrink_iters: 500,
        ..Config::default()
    });
    let accepted = AtomicUsize::new(0);
    let total = AtomicUsize::new(0);
    let result = runner.run(&strategy, |input| {
        total.fetch_add(1, Ordering::Relaxed);
        let shown = input.clone();
        match within(limit, move || property(input)) {
            Ok(Ok(true)) => {
                accepted.fetch_add(1, Ordering::Relaxed);
                Ok(())
            }
            Ok(Ok(false)) => Ok(()),
            Ok(Err(e)) | Err(e) => Err(TestCaseError::fail(format!("{e}\ninput: {shown:?}"))),
        }
    });
    eprintln!(
        "{name}: {} cases, {} accepted",
        total.load(Ordering::Relaxed),
        accepted.load(Ordering::Relaxed)
    );
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
}

/// A fresh scratch folder under the system's temporary folder.
fn scratch(name: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "dnmpc-fuzz-{}-{name}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("scratch");
    d
}

/// Text from bytes, the way a user's file may hold them.
fn lossy(bytes: Vec<u8>) -> String {
    String::from_utf8_lossy(&bytes).into_owned()
}

/// Numbers and near-numbers the mutations put in: the edges of `f64` and of
/// the integers, non-finite spellings, empty and malformed text.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1",
    "-1",
    "0.5",
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "infinity",
    "1e308",
    "-1e308",
    "1.8e308",
    "1e-308",
    "5e-324",
    "1e-320",
    "1e9",
    "-1e9",
    "1e30",
    "1e15",
    "3600.000001",
    "1e400",
    "18446744073709551616",
    "4294967296",
    "4294967295",
    "2147483648",
    "-2147483649",
    "9007199254740993",
    "",
    " ",
    "1e",
    "--1",
    "0x10",
    "1_000",
    "١",
    "\"1\"",
    "true",
    "[]",
    "[1, 2]",
    "[nan, 1, 2]",
    "[1e308, -1e308, 0]",
    "{}",
    "\"\"",
];

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => proptest::sample::select(NUMBERS).prop_map(str::to_string),
        1 => any::<f64>().prop_map(|v| format!("{v:?}")),
        1 => any::<i64>().prop_map(|v| v.to_string()),
        1 => (-40i32..40).prop_map(|e| format!("1e{e}")),
    ]
}

// ---- settings: TOML files and --set --------------------------------------

/// Time limit of a settings case: a load and up to eight flights of 0.3 s
/// (well under a second alone; generous for a loaded 2-core machine).
const SETTINGS_LIMIT: Duration = Duration::from_secs(60);

/// The property of a settings load: an accepted configuration validates,
/// its derived constants are finite, it prints and reads back, and its
/// scenarios and controllers build (or refuse) without a panic.
fn settings_property((toml, sets): (Option<String>, Vec<String>)) -> Result<bool, String> {
    let dir = scratch("settings");
    let path = dir.join("config.toml");
    if let Some(t) = &toml {
        std::fs::write(&path, t).map_err(|e| e.to_string())?;
    }
    let loaded = Settings::load(toml.as_ref().map(|_| path.as_path()), &sets);
    let _ = std::fs::remove_dir_all(&dir);
    let s = match loaded {
        Err(e) => {
            let msg = e.to_string();
            if msg.contains('\n') {
                return Err(format!("not one line: {msg:?}"));
            }
            return Ok(false);
        }
        Ok(s) => s,
    };
    s.validate()
        .map_err(|e| format!("loaded but invalid: {e}"))?;
    let d = s.derived();
    let derived = [d.b, d.d, d.hover_thrust, d.hover_rotor_speed, d.w_max];
    if derived
        .iter()
        .chain(&d.input_min)
        .chain(&d.input_max)
        .any(|v| !v.is_finite())
    {
        return Err(format!("non-finite derived constants {d:?}"));
    }
    let text = s.to_commented_toml();
    let back: Settings =
        toml::from_str(&text).map_err(|e| format!("printed TOML unreadable: {e}"))?;
    if back != s {
        return Err("printed TOML reads back different settings".into());
    }
    // every draw of a valid [montecarlo] is a valid [disturbances] overlay
    for i in [0, 1, 4_000_000_000] {
        Draw::new(&s.montecarlo, i)
            .settings(&s)
            .map_err(|e| format!("draw {i} of [montecarlo] refused: {e}"))?;
    }
    for name in SCENARIO_NAMES {
        if let Ok(sc) = Scenario::from_name(name, &s) {
            check_scenario(&sc)?;
        }
    }
    fly(&s)?;
    Ok(true)
}

/// Flies every controller that builds for 0.3 s of the step (and the PID
/// baseline through every scenario), writes the step run folders as `dnmpc
/// run` does, and checks that they hold no NaN or infinity (besides the
/// `stepinfo` entries that are undefined for so short a run: `null` by
/// definition).
fn fly(s: &Settings) -> Result<(), String> {
    let mut short = s.clone();
    let sc = &mut short.scenario;
    sc.step.duration = sc.step.duration.min(0.3);
    sc.infinity.duration = sc.infinity.duration.min(0.3);
    sc.rectangles.duration = sc.rectangles.duration.min(0.3);
    let dir = scratch("fly");
    let result = (|| {
        for name in dnmpc_runtime::controllers::CONTROLLER_NAMES {
            let Ok(mut ctrl) = dnmpc_runtime::controllers::build(name, &short) else {
                continue;
            };
            let scenarios: &[&str] = if *name == "pid" {
                &["step", "infinity", "rectangles"]
            } else {
                &["step"]
            };
            for scenario in scenarios {
                let sc = Scenario::from_name(scenario, &short).map_err(|e| e.to_string())?;
                let run = dnmpc_runtime::simulate(&short, ctrl.as_mut(), &sc);
                let out = dir.join(format!("{name}-{scenario}"));
                dnmpc_runtime::output::write_run(&out, &run, &short)
                    .map_err(|e| format!("{name} {scenario}: not written: {e}"))?;
                let trace =
                    std::fs::read_to_string(out.join("trace.csv")).map_err(|e| e.to_string())?;
                if let Some(line) = trace.lines().find(|l| {
                    l.split(',')
                        .any(|c| c.parse::<f64>().is_ok_and(|v| !v.is_finite()))
                }) {
                    return Err(format!("{name} {scenario}: trace.csv holds {line}"));
                }
                let summary: serde_json::Value = serde_json::from_str(
                    &std::fs::read_to_string(out.join("summary.json"))
                        .map_err(|e| e.to_string())?,
                )
                .map_err(|e| e.to_string())?;
                let mut metrics = summary["metrics"].clone();
                metrics["stepinfo"] = serde_json::Value::Bool(false);
                for part in [&metrics, &summary["derived"], &summary["settings"]] {
                    if part.to_string().contains("null") {
                        return Err(format!(
                            "{name} {scenario}: summary.json holds a null: {part}"
                        ));
                    }
                }
            }
        }
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// A scenario's duration and initial state are finite and its reference is
/// finite everywhere it is sampled.
fn check_scenario(sc: &Scenario) -> Result<(), String> {
    if !(sc.duration.is_finite() && sc.duration > 0.0 && sc.duration <= MAX_DURATION) {
        return Err(format!("scenario {} lasts {}", sc.name, sc.duration));
    }
    if sc.initial_state.iter().any(|v| !v.is_finite()) {
        return Err(format!(
            "scenario {}: initial state {:?}",
            sc.name, sc.initial_state
        ));
    }
    let n = 64;
    for k in 0..=n + 2 {
        let t = (k as f64 - 1.0) * sc.duration / n as f64;
        let r = sc.sample(t);
        let all = r
            .position
            .iter()
            .chain(&r.velocity)
            .chain(&r.acceleration)
            .chain([&r.psi]);
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "scenario {}: reference at t = {t} is {r:?}",
                sc.name
            ));
        }
    }
    Ok(())
}

/// `key = value` lines of the default configuration, mutated.
#[derive(Debug, Clone)]
enum TomlMutation {
    /// Replace the value of the n-th `key = value` line.
    Value(usize, String),
    /// Replace the key of the n-th `key = value` line by another leaf key.
    Key(usize, usize),
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    /// Insert a line of arbitrary text.
    Insert(usize, String),
    /// Cut the file at a byte offset.
    Truncate(usize),
}

fn toml_mutation() -> impl Strategy<Value = TomlMutation> {
    let i = any::<usize>();
    prop_oneof![
        8 => (i, number()).prop_map(|(a, v)| TomlMutation::Value(a, v)),
        2 => (i, i).prop_map(|(a, b)| TomlMutation::Key(a, b)),
        2 => i.prop_map(TomlMutation::DeleteLine),
        2 => i.prop_map(TomlMutation::DuplicateLine),
        1 => (i, i).prop_map(|(a, b)| TomlMutation::SwapLines(a, b)),
        2 => (i, prop_oneof![
            Just("[quadrotor]".to_string()),
            Just("[quadrotor.m]".to_string()),
            Just("[[mpc]]".to_string()),
            Just("[nope]".to_string()),
            Just("x = 1".to_string()),
            Just("mpc = 3".to_string()),
            Just("quadrotor.m = 0.7".to_string()),
            Just("\"quadrotor\".\"m\" = 1".to_string()),
            Just("m = { a = 1 }".to_string()),
            Just("= 1".to_string()),
            "[ -~]{0,30}",
        ]).prop_map(|(a, l)| TomlMutation::Insert(a, l)),
        1 => i.prop_map(TomlMutation::Truncate),
    ]
}

fn apply_toml(base: &str, muts: &[TomlMutation]) -> String {
    let keys = leaf_keys();
    let mut lines: Vec<String> = base.lines().map(str::to_string).collect();
    let assignments = |lines: &[String]| -> Vec<usize> {
        (0..lines.len())
            .filter(|&i| !lines[i].starts_with('#') && lines[i].contains(" = "))
            .collect()
    };
    for m in muts {
        if lines.is_empty() {
            lines.push(String::new());
        }
        let n = lines.len();
        match m {
            TomlMutation::Value(a, _) | TomlMutation::Key(a, _) => {
                let asg = assignments(&lines);
                if asg.is_empty() {
                    continue;
                }
                let at = asg[a % asg.len()];
                let (k, old) = lines[at].split_once(" = ").expect("assignment");
                lines[at] = match m {
                    TomlMutation::Value(_, v) => format!("{k} = {v}"),
                    TomlMutation::Key(_, b) => {
                        let key = keys[b % keys.len()].rsplit('.').next().unwrap_or("m");
                        format!("{key} = {old}")
                    }
                    _ => unreachable!(),
                };
            }
            TomlMutation::DeleteLine(a) => {
                lines.remove(a % n);
            }
            TomlMutation::DuplicateLine(a) => {
                let l = lines[a % n].clone();
                lines.insert(a % n, l);
            }
            TomlMutation::SwapLines(a, b) => lines.swap(a % n, b % n),
            TomlMutation::Insert(a, l) => lines.insert(a % (n + 1), l.clone()),
            TomlMutation::Truncate(a) => {
                let text = lines.join("\n");
                let mut cut = a % (text.len() + 1);
                while !text.is_char_boundary(cut) {
                    cut -= 1;
                }
                lines = text[..cut].lines().map(str::to_string).collect();
            }
        }
    }
    lines.join("\n") + "\n"
}

/// `--set` arguments: a real leaf (or section) key with an odd value, or
/// arbitrary text.
fn set_arg() -> impl Strategy<Value = String> {
    let keys = leaf_keys();
    let n = keys.len();
    prop_oneof![
        6 => (0..n, number()).prop_map(move |(k, v)| format!("{}={v}", keys[k])),
        1 => (0..n, "[a-z_.]{0,12}", number()).prop_map(|(_, k, v)| format!("{k}={v}")),
        1 => "[ -~]{0,40}",
        1 => any::<String>(),
    ]
}

#[test]
fn fuzz_settings_arbitrary_toml_bytes() {
    run(
        "settings toml bytes",
        1_000,
        SETTINGS_LIMIT,
        proptest::collection::vec(any::<u8>(), 0..300).prop_map(|b| (Some(lossy(b)), vec![])),
        settings_property,
    );
}

#[test]
fn fuzz_settings_mutated_default_toml() {
    let base = Settings::default().to_commented_toml();
    run(
        "settings toml mutations",
        1_200,
        SETTINGS_LIMIT,
        proptest::collection::vec(toml_mutation(), 1..5)
            .prop_map(move |m| (Some(apply_toml(&base, &m)), vec![])),
        settings_property,
    );
}

#[test]
fn fuzz_settings_set_overrides() {
    run(
        "settings --set",
        2_500,
        SETTINGS_LIMIT,
        proptest::collection::vec(set_arg(), 1..4).prop_map(|sets| (None, sets)),
        settings_property,
    );
}

// ---- trajectory CSV ------------------------------------------------------

const TRAJECTORY: &str = include_str!("data/trajectory.csv");

/// The property of a trajectory file: an accepted file has finite,
/// strictly increasing times and finite samples, and its scenario (read
/// from the file, as `dnmpc run --trajectory` does) has a finite reference
/// everywhere.
fn trajectory_property(text: String) -> Result<bool, String> {
    let path = Path::new("traj.csv");
    let traj = match Trajectory::parse(path, &text) {
        Err(e) => {
            let msg = e.to_string();
            if msg.contains('\n') || !msg.starts_with("traj.csv:") {
                return Err(format!("not a one-line file:line message: {msg:?}"));
            }
            return Ok(false);
        }
        Ok(t) => t,
    };
    if traj.t.iter().any(|t| !t.is_finite()) || traj.t.windows(2).any(|w| w[0] >= w[1]) {
        return Err(format!("times not finite and increasing: {:?}", traj.t));
    }
    let dir = scratch("traj");
    let file = dir.join("traj.csv");
    std::fs::write(&file, &text).map_err(|e| e.to_string())?;
    let s = Settings::default()
        .with(
            "scenario.trajectory.file",
            &toml::Value::String(file.display().to_string()).to_string(),
        )
        .map_err(|e| e.to_string())?;
    let scenario = Scenario::from_name("trajectory", &s);
    let _ = std::fs::remove_dir_all(&dir);
    // the samples themselves, also between and outside the rows
    let (t0, t1) = (traj.t[0], traj.t[traj.t.len() - 1]);
    let mut ts: Vec<f64> = traj.t.clone();
    ts.extend(traj.t.windows(2).map(|w| w[0] + 0.5 * (w[1] - w[0])));
    ts.extend([t0 - 1.0, t1 + 1.0, 0.0, f64::MIN_POSITIVE]);
    for t in ts {
        let r = traj.sample(t);
        let all = r.position.iter().chain(&r.velocity).chain([&r.psi]);
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(format!("sample at t = {t} is {r:?}"));
        }
    }
    match scenario {
        Ok(sc) => check_scenario(&sc)?,
        Err(e) if e.to_string().contains('\n') => return Err(format!("not one line: {e}")),
        Err(_) => {}
    }
    Ok(true)
}

#[derive(Debug, Clone)]
enum CsvMutation {
    /// Replace one cell (row, column) by a number-ish text.
    Cell(usize, usize, String),
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    /// Delete one cell of a row.
    DeleteCell(usize, usize),
    /// Duplicate one cell of a row.
    DuplicateCell(usize, usize),
    /// Insert an arbitrary line.
    Insert(usize, String),
    /// Replace the header.
    Header(String),
    /// Line ends to `\r\n` or `\r`, a byte-order mark, no final newline.
    Ends(u8),
}

fn csv_mutation() -> impl Strategy<Value = CsvMutation> {
    let i = any::<usize>();
    prop_oneof![
        8 => (i, i, number()).prop_map(|(r, c, v)| CsvMutation::Cell(r, c, v)),
        2 => i.prop_map(CsvMutation::DeleteLine),
        2 => i.prop_map(CsvMutation::DuplicateLine),
        1 => (i, i).prop_map(|(a, b)| CsvMutation::SwapLines(a, b)),
        1 => (i, i).prop_map(|(a, b)| CsvMutation::DeleteCell(a, b)),
        1 => (i, i).prop_map(|(a, b)| CsvMutation::DuplicateCell(a, b)),
        1 => (i, "[-0-9.,e \"tn\\r]{0,30}").prop_map(|(a, l)| CsvMutation::Insert(a, l)),
        1 => prop_oneof![
            Just("t,x,y,z".to_string()),
            Just("t,x,y,z,psi".to_string()),
            Just("t, x ,y,z".to_string()),
            Just("\"t\",x,y,z".to_string()),
            Just("t,x,y".to_string()),
            Just("T,X,Y,Z".to_string()),
            Just(String::new()),
            "[a-z,]{0,15}",
        ]
        .prop_map(CsvMutation::Header),
        1 => (0u8..4).prop_map(CsvMutation::Ends),
    ]
}

fn apply_csv(base: &str, muts: &[CsvMutation]) -> String {
    let mut lines: Vec<String> = base.lines().map(str::to_string).collect();
    let mut ends = "\n";
    let mut bom = false;
    for m in muts {
        if lines.is_empty() {
            lines.push(String::new());
        }
        let n = lines.len();
        let cells = |l: &str| l.split(',').map(str::to_string).collect::<Vec<_>>();
        match m {
            CsvMutation::Cell(r, c, v) => {
                let r = 1 + r % n.max(2).saturating_sub(1).max(1);
                let r = r.min(n - 1);
                let mut cs = cells(&lines[r]);
                let k = c % cs.len();
                cs[k] = v.clone();
                lines[r] = cs.join(",");
            }
            CsvMutation::DeleteLine(a) => {
                lines.remove(a % n);
            }
            CsvMutation::DuplicateLine(a) => {
                let l = lines[a % n].clone();
                lines.insert(a % n, l);
            }
            CsvMutation::SwapLines(a, b) => lines.swap(a % n, b % n),
            CsvMutation::DeleteCell(a, b) | CsvMutation::DuplicateCell(a, b) => {
                let mut cs = cells(&lines[a % n]);
                let k = b % cs.len();
                if matches!(m, CsvMutation::DeleteCell(..)) {
                    cs.remove(k);
                } else {
                    cs.insert(k, cs[k].clone());
                }
                lines[a % n] = cs.join(",");
            }
            CsvMutation::Insert(a, l) => lines.insert(a % (n + 1), l.clone()),
            CsvMutation::Header(h) => lines[0] = h.clone(),
            CsvMutation::Ends(e) => match e {
                0 => ends = "\r\n",
                1 => ends = "\r",
                2 => bom = true,
                _ => ends = "",
            },
        }
    }
    let body = lines.join(if ends.is_empty() { "\n" } else { ends });
    format!("{}{body}{ends}", if bom { "\u{feff}" } else { "" })
}

#[test]
fn fuzz_trajectory_arbitrary_bytes() {
    run(
        "trajectory bytes",
        2_000,
        Duration::from_secs(10),
        proptest::collection::vec(any::<u8>(), 0..300).prop_map(lossy),
        trajectory_property,
    );
}

#[test]
fn fuzz_trajectory_csv_alphabet() {
    run(
        "trajectory text",
        2_000,
        Duration::from_secs(10),
        (
            any::<bool>(),
            proptest::collection::vec(
                (
                    prop_oneof![3 => Just(true), 1 => Just(false)],
                    proptest::collection::vec(
                        prop_oneof![
                            4 => (-100.0..100.0f64).prop_map(|v| v.to_string()),
                            1 => number(),
                            1 => "[-0-9.e \"]{0,6}",
                        ],
                        6,
                    ),
                    0u8..10,
                ),
                0..12,
            ),
        )
            .prop_map(|(psi, rows)| {
                // mostly increasing times and the header's width, so that
                // more files get past the first rows
                let ncol = if psi { 5 } else { 4 };
                let mut text = if psi { "t,x,y,z,psi\n" } else { "t,x,y,z\n" }.to_string();
                for (k, (counted, cells, odd)) in rows.into_iter().enumerate() {
                    let t = if counted {
                        (k as f64 * 0.1).to_string()
                    } else {
                        cells[0].clone()
                    };
                    let n = match odd {
                        0 => ncol - 1,
                        1 => ncol + 1,
                        _ => ncol,
                    };
                    text += &format!("{t},{}\n", cells[1..n].join(","));
                }
                text
            }),
        trajectory_property,
    );
}

#[test]
fn fuzz_trajectory_mutated_file() {
    let no_psi: String = TRAJECTORY
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string() + "\n")
        .collect();
    run(
        "trajectory mutations",
        4_000,
        Duration::from_secs(10),
        (
            any::<bool>(),
            proptest::collection::vec(csv_mutation(), 1..5),
        )
            .prop_map(move |(psi, m)| apply_csv(if psi { TRAJECTORY } else { &no_psi }, &m)),
        trajectory_property,
    );
}

// ---- OCP instance JSON -----------------------------------------------------

/// One instance of each kind of file: plain (Z), with a thrust sequence
/// (X), with `wT` (CNMPC-F, nonconvex and the slowest).
const OCP_FILES: &[&str] = &[
    include_str!("data/ocp/Z.json"),
    include_str!("data/ocp/X.json"),
    include_str!("data/ocp/CNMPC-F.json"),
];

/// The property of `ocp solve`: an accepted file gives a result whose every
/// number is finite (a NaN would be written as `null`).
fn ocp_property(text: String) -> Result<bool, String> {
    match solve_str("fuzz.json", &text) {
        Err(e) => {
            if e.contains('\n') || !e.starts_with("fuzz.json: ") {
                return Err(format!("not a one-line message naming the file: {e:?}"));
            }
            Ok(false)
        }
        Ok(out) => {
            check_ocp_output(&out)?;
            Ok(true)
        }
    }
}

fn check_ocp_output(out: &SolveOutput) -> Result<(), String> {
    for r in &out.instances {
        let numbers = [r.cost, r.max_bound_violation, r.solve_time_us];
        let fine = numbers.iter().all(|v| v.is_finite())
            && r.relative_gap.is_none_or(f64::is_finite)
            && r.reference_cost.is_none_or(f64::is_finite)
            && r.u.iter().chain(&r.x).flatten().all(|v| v.is_finite());
        if !fine {
            return Err(format!("instance {}: a non-finite number in {r:?}", r.id));
        }
    }
    // what `--out` writes (a NaN would be a `null` there)
    serde_json::to_string_pretty(out).map_err(|e| e.to_string())?;
    Ok(())
}

/// Mutations of a JSON tree at a node chosen by index (in a depth-first
/// walk).
#[derive(Debug, Clone)]
enum JsonMutation {
    /// Replace a number (or any node) by a JSON number text.
    Number(usize, String),
    /// Replace a node by a value of another type.
    Retype(usize, u8),
    /// Delete an object's key or an array's element.
    Delete(usize, usize),
    /// Duplicate an array's element.
    Duplicate(usize, usize),
    /// Truncate an array.
    Truncate(usize, usize),
    /// Rename an object's key.
    Rename(usize, usize, String),
}

fn json_mutation() -> impl Strategy<Value = JsonMutation> {
    let i = any::<usize>();
    let json_number = prop_oneof![
        proptest::sample::select(
            &[
                "0",
                "-0",
                "1",
                "-1",
                "1e308",
                "-1e308",
                "1.7976931348623157e308",
                "1e-308",
                "5e-324",
                "1e30",
                "-1e30",
                "1e9",
                "1e15",
                "18446744073709551616",
                "4294967296",
                "-4294967296",
                "1e400",
                "0.05",
                "40",
                "41",
                "39",
                "0.0",
                "100000"
            ][..]
        )
        .prop_map(str::to_string),
        any::<f64>()
            .prop_filter("finite", |v| v.is_finite())
            .prop_map(|v| format!("{v:?}")),
        (-20i32..20).prop_map(|e| format!("1e{e}")),
    ];
    prop_oneof![
        8 => (i, json_number).prop_map(|(a, v)| JsonMutation::Number(a, v)),
        2 => (i, 0u8..6).prop_map(|(a, t)| JsonMutation::Retype(a, t)),
        2 => (i, i).prop_map(|(a, b)| JsonMutation::Delete(a, b)),
        1 => (i, i).prop_map(|(a, b)| JsonMutation::Duplicate(a, b)),
        1 => (i, i).prop_map(|(a, b)| JsonMutation::Truncate(a, b)),
        1 => (i, i, "[A-Za-z_]{0,8}").prop_map(|(a, b, k)| JsonMutation::Rename(a, b, k)),
    ]
}

/// The node with depth-first index `i` (modulo the count), mutably.
fn nth_node(v: &mut serde_json::Value, i: usize) -> &mut serde_json::Value {
    fn count(v: &serde_json::Value) -> usize {
        1 + match v {
            serde_json::Value::Array(a) => a.iter().map(count).sum(),
            serde_json::Value::Object(o) => o.values().map(count).sum(),
            _ => 0,
        }
    }
    fn walk(v: &mut serde_json::Value, mut i: usize) -> &mut serde_json::Value {
        if i == 0 {
            return v;
        }
        i -= 1;
        let children: Vec<&mut serde_json::Value> = match v {
            serde_json::Value::Array(a) => a.iter_mut().collect(),
            serde_json::Value::Object(o) => o.values_mut().collect(),
            _ => unreachable!("index within the count"),
        };
        for c in children {
            let n = count(c);
            if i < n {
                return walk(c, i);
            }
            i -= n;
        }
        unreachable!("index within the count")
    }
    let n = count(v);
    walk(v, i % n)
}

fn apply_json(base: &str, muts: &[JsonMutation]) -> String {
    use serde_json::Value;
    let mut v: Value = serde_json::from_str(base).expect("seed parses");
    for m in muts {
        match m {
            JsonMutation::Number(a, num) => {
                let node = nth_node(&mut v, *a);
                // the text goes in verbatim below: numbers serde_json cannot
                // hold (1e400) stay text
                *node = match serde_json::from_str::<Value>(num) {
                    Ok(x) => x,
                    Err(_) => Value::String(format!("\u{1}{num}")),
                };
            }
            JsonMutation::Retype(a, t) => {
                let node = nth_node(&mut v, *a);
                *node = match t {
                    0 => Value::Null,
                    1 => Value::Bool(true),
                    2 => Value::String("x".into()),
                    3 => Value::Array(vec![]),
                    4 => Value::Object(Default::default()),
                    _ => Value::Array(vec![node.clone(), node.clone()]),
                };
            }
            JsonMutation::Delete(a, b)
            | JsonMutation::Duplicate(a, b)
            | JsonMutation::Truncate(a, b)
            | JsonMutation::Rename(a, b, _) => match nth_node(&mut v, *a) {
                Value::Array(arr) if !arr.is_empty() => {
                    let k = b % arr.len();
                    match m {
                        JsonMutation::Delete(..) => {
                            arr.remove(k);
                        }
                        JsonMutation::Duplicate(..) => arr.insert(k, arr[k].clone()),
                        JsonMutation::Truncate(..) => arr.truncate(k),
                        _ => {}
                    }
                }
                Value::Object(obj) if !obj.is_empty() => {
                    let key = obj.keys().nth(b % obj.len()).cloned().expect("key");
                    let old = obj.remove(&key).expect("value");
                    if let JsonMutation::Rename(_, _, new) = m {
                        obj.insert(new.clone(), old);
                    } else if let JsonMutation::Duplicate(..) = m {
                        obj.insert(key, old);
                    }
                }
                _ => {}
            },
        }
    }
    let text = v.to_string();
    // put the numbers serde_json could not hold back as bare text
    let mut out = String::with_capacity(text.len());
    let mut rest = text.as_str();
    while let Some(at) = rest.find("\"\\u0001") {
        out.push_str(&rest[..at]);
        let after = &rest[at + 7..];
        let end = after.find('"').unwrap_or(after.len());
        out.push_str(&after[..end]);
        rest = &after[(end + 1).min(after.len())..];
    }
    out.push_str(rest);
    out
}

#[test]
fn fuzz_ocp_arbitrary_bytes() {
    run(
        "ocp bytes",
        2_000,
        Duration::from_secs(30),
        proptest::collection::vec(any::<u8>(), 0..300).prop_map(lossy),
        ocp_property,
    );
}

#[test]
fn fuzz_ocp_truncated_and_spliced_text() {
    run(
        "ocp text cuts",
        600,
        Duration::from_secs(30),
        (
            0..OCP_FILES.len(),
            any::<usize>(),
            any::<usize>(),
            "[ -~]{0,8}",
        )
            .prop_map(|(f, a, b, ins)| {
                let t = OCP_FILES[f];
                let (a, b) = (a % t.len(), b % t.len());
                let (a, b) = (a.min(b), a.max(b));
                format!("{}{ins}{}", &t[..a], &t[b..])
            }),
        ocp_property,
    );
}

#[test]
fn fuzz_ocp_mutated_instances() {
    run(
        "ocp mutations",
        1_000,
        Duration::from_secs(30),
        (
            prop_oneof![3 => Just(0usize), 3 => Just(1usize), 1 => Just(2usize)],
            proptest::collection::vec(json_mutation(), 1..4),
        )
            .prop_map(|(f, m)| apply_json(OCP_FILES[f], &m)),
        ocp_property,
    );
}

#[test]
fn every_seed_is_accepted() {
    let limit = Duration::from_secs(30);
    for f in OCP_FILES {
        assert_eq!(within(limit, || ocp_property(f.to_string())), Ok(Ok(true)));
    }
    let t = TRAJECTORY.to_string();
    assert_eq!(within(limit, || trajectory_property(t)), Ok(Ok(true)));
    let base = Settings::default().to_commented_toml();
    assert_eq!(
        within(limit, || settings_property((Some(base), vec![]))),
        Ok(Ok(true))
    );
}

// ---- regressions: the crashes the fuzzing found ---------------------------

/// The error of a settings load, as text (a panic fails the test).
fn settings_error(sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    within(Duration::from_secs(10), move || {
        Settings::load(None, &sets)
            .map(|_| ())
            .unwrap_err()
            .to_string()
    })
    .expect("no panic")
}

/// Found: `--set quadrotor.cp=1e-308` (and any `ct`, `cp`, `rho`, `r`, `l`
/// small enough) made the allocation (5) singular in `f64`: building
/// CNMPC-F panicked ("the allocation matrix (5) is invertible"). The
/// quadrotor's physical parameters now lie in 1e-6 to 1e6.
#[test]
fn tiny_rotor_constants_are_errors_not_a_singular_allocation() {
    for set in [
        "quadrotor.cp=1e-308",
        "quadrotor.ct=1e-300",
        "quadrotor.r=1e-80",
    ] {
        let e = settings_error(&[set]);
        let key = set.split('=').next().unwrap();
        assert!(e.contains(key) && e.contains("1e-6 to 1e6"), "{e}");
    }
    let e = settings_error(&["quadrotor.thrust_to_weight=1e308"]);
    assert!(e.contains("quadrotor.thrust_to_weight"), "{e}");
}

/// Found: `constraints.slack_c1 = 3.4e-309` (a subnormal number) made
/// every CNMPC-F and CNMPC-R solve fail. Subnormal numbers are now refused.
#[test]
fn subnormal_numbers_are_errors() {
    for set in [
        "constraints.slack_c1=3.410620419186693e-309",
        "quadrotor.ax=1e-320",
    ] {
        let e = settings_error(&[set]);
        let key = set.split('=').next().unwrap();
        assert!(e.contains(key) && e.contains("subnormal"), "{set}: {e}");
    }
    assert!(Settings::load(
        None,
        &["quadrotor.ax=0".into(), "quadrotor.ax=1e-300".into()]
    )
    .is_ok());
}

/// Found (end to end, `run --config`): `pid.pos_kp_xy = 1e308` overflowed
/// the velocity setpoint to infinity and the PID baseline wrote NaN moments
/// into trace.csv. Every number of the settings is now at most 1e9 in
/// magnitude.
#[test]
fn huge_gains_are_errors_not_nan_commands() {
    for set in [
        "pid.pos_kp_xy=1e308",
        "attitude_pid.kd=1e300",
        "cnmpc_f.q=[1e12, 1, 1]",
        "sim.divergence_distance=1e10",
    ] {
        let e = settings_error(&[set]);
        let key = set.split('=').next().unwrap();
        assert!(e.contains(key) && e.contains("to 1e9"), "{set}: {e}");
    }
}

/// Found: `--set scenario.infinity.period=1e-258` (or amplitudes near
/// 1e308) gave an infinite reference acceleration, fed forward by the PID
/// baseline into NaN commands.
#[test]
fn scenario_geometry_is_bounded() {
    let e = settings_error(&["scenario.infinity.period=1e-258"]);
    assert!(
        e.contains("scenario.infinity.period") && e.contains("0.01"),
        "{e}"
    );
    let e = settings_error(&["scenario.infinity.ax=1e300"]);
    assert!(
        e.contains("scenario.infinity.ax") && e.contains("1e6"),
        "{e}"
    );
    let e = settings_error(&["scenario.step.target=[1e300, 0, 4]"]);
    assert!(e.contains("scenario.step.target[0]"), "{e}");
}

/// Found: a header with a quoted line break (`"t\nx",y,z`) or a cell with
/// one gave an error message of two lines.
#[test]
fn trajectory_errors_stay_on_one_line() {
    for text in [
        "\"\u{e}\n\u{e}\"\n0,0,0,0\n",
        "t,x,y,z\n0,0,0,0\n1,\"1\n2\",0,0\n",
    ] {
        let e = Trajectory::parse(Path::new("traj.csv"), text)
            .unwrap_err()
            .to_string();
        assert!(!e.contains('\n') && e.starts_with("traj.csv:"), "{e:?}");
    }
}

/// Found: values near 1e308 (`0,1e308,...`) overflowed the interpolation
/// into an infinite velocity and NaN positions; found by review of the same
/// formula: rows 5e-324 s apart did the same. Values are now at most 1e9 in
/// magnitude, rows at least 1e-6 s apart.
#[test]
fn trajectory_values_and_steps_are_bounded() {
    let p = Path::new("traj.csv");
    let e = Trajectory::parse(p, "t,x,y,z\n0,1e308,0,0\n1,0,0,0\n").unwrap_err();
    assert!(
        e.to_string().starts_with("traj.csv:2:") && e.to_string().contains("1e9"),
        "{e}"
    );
    let e = Trajectory::parse(p, "t,x,y,z\n0,0,0,0\n5e-324,1,0,0\n").unwrap_err();
    assert!(
        e.to_string().starts_with("traj.csv:3:") && e.to_string().contains("1e-6"),
        "{e}"
    );
    let t = Trajectory::parse(p, "t,x,y,z\n-1e9,-1e9,0,0\n1e9,1e9,0,0\n").unwrap();
    assert!(t.sample(0.5).velocity[0].is_finite());
}

// ---- end to end through the binary -----------------------------------------

fn dnmpc(args: &[&str], cwd: &Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_dnmpc"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run dnmpc")
}

/// The files left in `dir`, besides `keep`.
fn left_in(dir: &Path, keep: &[&str]) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("read scratch")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| !keep.contains(&n.as_str()))
        .collect()
}

/// One command on one input file: exit 0 with `out` written and free of
/// NaN, or exit 2 with one line on stderr and nothing written.
fn cli_case(file: &str, text: &str, args: &[&str], out: &str) -> Result<bool, String> {
    let dir = scratch("cli");
    std::fs::write(dir.join(file), text).map_err(|e| e.to_string())?;
    let o = dnmpc(args, &dir);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    let result = match o.status.code() {
        Some(0) => {
            let path = dir.join(out);
            if !path.exists() {
                Err(format!("exit 0 but {out} not written"))
            } else if path.is_file() {
                let written = std::fs::read_to_string(&path).map_err(|e| e.to_string())?;
                let v: serde_json::Value =
                    serde_json::from_str(&written).map_err(|e| e.to_string())?;
                let numbers = v["instances"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .flat_map(|i| [&i["cost"], &i["u"], &i["x"], &i["max_bound_violation"]])
                    .map(|n| n.to_string())
                    .collect::<String>();
                if numbers.contains("null") {
                    Err(format!("{out} holds a null: {numbers}"))
                } else {
                    Ok(true)
                }
            } else {
                let trace =
                    std::fs::read_to_string(path.join("trace.csv")).map_err(|e| e.to_string())?;
                let summary = std::fs::read_to_string(path.join("summary.json"))
                    .map_err(|e| e.to_string())?;
                if trace.contains("NaN") || trace.contains("inf") {
                    Err(format!("{out}/trace.csv holds a NaN or an infinity"))
                } else if summary.replace("null", "").len() != summary.len()
                    && !summary.contains("\"stepinfo\"")
                {
                    Err(format!("{out}/summary.json holds a null"))
                } else {
                    Ok(true)
                }
            }
        }
        Some(2) => {
            let left = left_in(&dir, &[file]);
            if err.trim_end().lines().count() != 1 || !err.starts_with("error: ") {
                Err(format!("not one error line: {err:?}"))
            } else if !left.is_empty() {
                Err(format!("a rejected input left {left:?} ({err})"))
            } else {
                Ok(false)
            }
        }
        other => Err(format!("exit status {other:?}: {err}")),
    };
    let _ = std::fs::remove_dir_all(&dir);
    result
}

#[test]
fn fuzz_cli_ocp_solve() {
    run(
        "cli ocp solve",
        60,
        Duration::from_secs(60),
        (
            prop_oneof![Just(0usize), Just(1usize)],
            proptest::collection::vec(json_mutation(), 1..4),
        )
            .prop_map(|(f, m)| apply_json(OCP_FILES[f], &m)),
        |text| {
            cli_case(
                "in.json",
                &text,
                &["ocp", "solve", "in.json", "--out", "out.json"],
                "out.json",
            )
        },
    );
}

#[test]
fn fuzz_cli_run_trajectory() {
    run(
        "cli run --trajectory",
        60,
        Duration::from_secs(60),
        proptest::collection::vec(csv_mutation(), 1..4).prop_map(|m| apply_csv(TRAJECTORY, &m)),
        |text| {
            cli_case(
                "t.csv",
                &text,
                &[
                    "run",
                    "--controller",
                    "pid",
                    "--scenario",
                    "trajectory",
                    "--trajectory",
                    "t.csv",
                    "--set",
                    "scenario.trajectory.duration=0.5",
                    "--out",
                    "run",
                ],
                "run",
            )
        },
    );
}

#[test]
fn fuzz_cli_run_config() {
    let base = Settings::default().to_commented_toml();
    run(
        "cli run --config --set",
        60,
        Duration::from_secs(60),
        (
            proptest::collection::vec(toml_mutation(), 0..3),
            prop_oneof![set_arg(), Just("sim.settling_threshold=0.05".to_string())],
        )
            .prop_map(move |(m, set)| (apply_toml(&base, &m), set)),
        |(toml, set)| {
            cli_case(
                "c.toml",
                &toml,
                &[
                    "run",
                    "--controller",
                    "pid",
                    "--scenario",
                    "step",
                    "--config",
                    "c.toml",
                    "--set",
                    &set,
                    "--set",
                    "scenario.step.duration=0.3",
                    "--out",
                    "run",
                ],
                "run",
            )
        },
    );
}

/// The crashes found, end to end: exit status 2, one line naming the
/// field or `file:line`, nothing written.
#[test]
fn cli_regressions_exit_2_and_write_nothing() {
    let z = OCP_FILES[0];
    for (file, text, args, needle) in [
        (
            "c.toml",
            "[quadrotor]\ncp = 1e-308\n",
            &[
                "run",
                "--controller",
                "cnmpc-f",
                "--scenario",
                "step",
                "--config",
                "c.toml",
                "--out",
                "run",
            ][..],
            "quadrotor.cp",
        ),
        (
            "c.toml",
            "",
            &[
                "run",
                "--controller",
                "pid",
                "--scenario",
                "infinity",
                "--config",
                "c.toml",
                "--set",
                "scenario.infinity.period=1e-258",
                "--out",
                "run",
            ][..],
            "scenario.infinity.period",
        ),
        (
            "c.toml",
            "[pid]\npos_kp_xy = 1e308\n",
            &[
                "run",
                "--controller",
                "pid",
                "--scenario",
                "step",
                "--config",
                "c.toml",
                "--out",
                "run",
            ][..],
            "pid.pos_kp_xy",
        ),
        (
            "t.csv",
            "t,x,y,z\n0,1e308,0,0\n1,0,0,0\n",
            &[
                "run",
                "--controller",
                "pid",
                "--scenario",
                "trajectory",
                "--trajectory",
                "t.csv",
                "--out",
                "run",
            ][..],
            "t.csv:2:",
        ),
        (
            "t.csv",
            "\"t\nx\",y,z\n0,0,0\n",
            &[
                "run",
                "--controller",
                "pid",
                "--scenario",
                "trajectory",
                "--trajectory",
                "t.csv",
                "--out",
                "run",
            ][..],
            "t.csv:1:",
        ),
        (
            "in.json",
            &z.replacen("\"R\":[0.09]", "\"R\":[0]", 1),
            &["ocp", "solve", "in.json", "--out", "out.json"][..],
            "model.R[0]",
        ),
        (
            "in.json",
            "{\"name\": \"Z\"",
            &["ocp", "solve", "in.json", "--out", "out.json"][..],
            "in.json: EOF",
        ),
    ] {
        let dir = scratch("cli-regression");
        std::fs::write(dir.join(file), text).unwrap();
        let o = dnmpc(args, &dir);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(needle),
            "{args:?}: {err}"
        );
        assert!(
            left_in(&dir, &[file]).is_empty(),
            "{args:?} wrote something"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// Found: `--set -A` (a value starting with `-`) was taken by clap for an
/// option, and clap's usage error ran to five lines. `--set` now takes any
/// value (the settings reject it in one line), and every usage mistake is
/// one line.
#[test]
fn cli_usage_mistakes_are_one_line() {
    for (args, needle) in [
        (
            &[
                "run",
                "--controller",
                "pid",
                "--scenario",
                "step",
                "--set",
                "-A",
                "--out",
                "run",
            ][..],
            "invalid --set '-A'",
        ),
        (
            &[
                "run",
                "--controller",
                "pid",
                "--scenario",
                "step",
                "--bogus",
            ][..],
            "--bogus",
        ),
        (&["ocp", "solve"][..], "FILE"),
        (&["run", "--scenario", "step"][..], "--controller"),
    ] {
        let dir = scratch("usage");
        let o = dnmpc(args, &dir);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(needle),
            "{args:?}: {err}"
        );
        assert!(left_in(&dir, &[]).is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
/// The message of `ocp solve` on the Z instance with one text replaced.
fn z_instance_error(from: &str, to: &str) -> String {
    let t = OCP_FILES[0].replacen(from, to, 1);
    assert_ne!(t, OCP_FILES[0], "{from}");
    within(Duration::from_secs(30), move || {
        match solve_str("f.json", &t) {
            Ok(out) => format!("accepted: {:?}", out.instances.first().map(|r| r.cost)),
            Err(e) => e,
        }
    })
    .expect("no panic")
}

/// Found: `u_lb` above `u_ub` panicked in `f64::clamp` ("min > max")
/// building the hover start; a reference near 1e308 (or `m = 0`, `Ts =
/// 1e300`) gave an infinite or NaN cost, written as `null`; `R <= 0`, `Q <
/// 0`, `Ts <= 0` went to the solver. The model's numbers are now checked,
/// and a solution that is not finite is an error naming the instance.
#[test]
fn ocp_bad_numbers_are_errors() {
    for (from, to, needle) in [
        (
            "\"u_lb\":[0.0]",
            "\"u_lb\":[20.0]",
            "model.u_lb[0]: allowed: at most u_ub",
        ),
        (
            "\"R\":[0.09]",
            "\"R\":[0]",
            "model.R[0]: allowed: a finite number > 0",
        ),
        (
            "\"Q\":[10]",
            "\"Q\":[-10]",
            "model.Q[0]: allowed: a finite number >= 0",
        ),
        (
            "\"Ts\":0.05",
            "\"Ts\":0",
            "model.Ts: allowed: a finite number > 0",
        ),
        ("\"Ts\":0.05", "\"Ts\":1e300", "not finite"),
        ("\"m\":0.65", "\"m\":0", "not finite"),
        (
            "\"ref\":[[7.690084785534503]",
            "\"ref\":[[1e308]",
            "instance 0 (0): the solution is not finite",
        ),
        ("\"x0\":[7.952390597384914", "\"x0\":[1e200", "not finite"),
    ] {
        let e = z_instance_error(from, to);
        assert!(e.starts_with("f.json: ") && e.contains(needle), "{to}: {e}");
    }
    // a stored optimum of 0: the relative gap is undefined, not NaN or inf
    let t = OCP_FILES[0].replacen("\"cost\":132.24382068888374", "\"cost\":0", 1);
    let out = within(Duration::from_secs(30), move || {
        solve_str("f.json", &t).unwrap()
    })
    .unwrap();
    assert_eq!(out.instances[0].relative_gap, None);
}

//! The `dnmpc` binary: the end-to-end PID flight, a DNMPC flight on the RK4
//! prediction models, the run folder, and every bad-input case (one line
//! naming the field or file:line, exit status 2, nothing written).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dnmpc(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dnmpc"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run dnmpc")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dnmpc-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a bad-input failure: exit 2, one stderr line containing every
/// `needle`, and an empty scratch folder (besides the `keep` files).
fn assert_bad(args: &[&str], needles: &[&str], dir: &Path, keep: &[&str]) {
    let o = dnmpc(args, dir);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: not one line: {err}"
    );
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{n}' missing in: {err}");
    }
    let left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !keep.contains(&n.as_str()))
        .collect();
    assert!(left.is_empty(), "{args:?} left {left:?}");
}

#[test]
fn pid_flies_the_infinity_within_the_tilt_bound() {
    let dir = scratch("infinity");
    let o = dnmpc(
        &[
            "run",
            "--controller",
            "pid",
            "--scenario",
            "infinity",
            "--out",
            "run",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("RMSE"), "{out}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run/summary.json")).unwrap())
            .unwrap();
    let m = &summary["metrics"];
    assert_eq!(m["health"]["diverged"], false);
    assert_eq!(m["health"]["within_tilt_bound"], true);
    assert!(m["health"]["max_tilt"].as_f64().unwrap() <= 0.2618);
    assert_eq!(m["simulated_time"].as_f64().unwrap(), 40.0);
    assert!(m["rmse"]["x"].as_f64().unwrap() < 0.5);
    assert!(m["rmse"]["y"].as_f64().unwrap() < 0.5);
    assert_eq!(summary["dnmpc_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(summary["settings"]["quadrotor"]["m"], 0.65);
    let trace = std::fs::read_to_string(dir.join("run/trace.csv")).unwrap();
    let mut lines = trace.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("t,x,y,z,U,V,W,phi,theta,psi,P,Q,R,x_ref,y_ref,z_ref,psi_ref,T,Mphi,Mtheta,Mpsi,w1,w2,w3,w4,solve_time_s"));
    assert_eq!(lines.count(), 4000);
    // no temporary left beside the run folder
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
}

#[test]
fn pid_flies_step_and_rectangles_within_the_tilt_bound() {
    let dir = scratch("others");
    for sc in ["step", "rectangles"] {
        let o = dnmpc(
            &["run", "--controller", "pid", "--scenario", sc, "--out", sc],
            &dir,
        );
        assert!(o.status.success(), "{}", stderr(&o));
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(sc).join("summary.json")).unwrap(),
        )
        .unwrap();
        let h = &s["metrics"]["health"];
        assert_eq!(h["diverged"], false, "{sc}");
        assert_eq!(h["within_tilt_bound"], true, "{sc}: {}", h["max_tilt"]);
        if sc == "step" {
            let si = &s["metrics"]["stepinfo"];
            assert!(si["RiseTime"].as_f64().unwrap() > 0.5);
            assert!(si["Overshoot"].as_f64().unwrap() < 5.0);
        }
    }
}

/// `--set mpc.discretization=rk4` flies DNMPC on the generated RK4 agents
/// through the 5 m step: recorded in the run folder, no failed solve,
/// within the tilt bound, settled near the target.
#[test]
fn dnmpc_flies_the_step_on_the_rk4_models() {
    let dir = scratch("rk4");
    let o = dnmpc(
        &[
            "run",
            "--controller",
            "dnmpc",
            "--scenario",
            "step",
            "--set",
            "mpc.discretization=rk4",
            "--out",
            "r",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["settings"]["mpc"]["discretization"], "rk4");
    let m = &s["metrics"];
    assert_eq!(m["samples"], 200);
    assert_eq!(m["health"]["diverged"], false);
    assert_eq!(m["health"]["failed_solves"], 0);
    assert_eq!(m["health"]["within_tilt_bound"], true);
    let si = &m["stepinfo"];
    assert!(si["RiseTime"].as_f64().unwrap() > 0.5);
    assert!(si["Overshoot"].as_f64().unwrap() < 5.0);
    let (lo, hi) = (
        si["SettlingMin"].as_f64().unwrap(),
        si["SettlingMax"].as_f64().unwrap(),
    );
    assert!(lo > 4.0 && hi < 5.25, "settling {lo} .. {hi}");
}

#[test]
fn set_and_config_file_are_applied_and_recorded() {
    let dir = scratch("set");
    std::fs::write(dir.join("c.toml"), "[scenario.step]\nduration = 2\n").unwrap();
    let o = dnmpc(
        &[
            "run",
            "--controller",
            "pid",
            "--scenario",
            "step",
            "--config",
            "c.toml",
            "--set",
            "quadrotor.m=0.7",
            "--out",
            "r",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["settings"]["quadrotor"]["m"], 0.7);
    assert_eq!(s["settings"]["scenario"]["step"]["duration"], 2.0);
    assert_eq!(s["metrics"]["samples"], 200);
}

#[test]
fn trajectory_file_flies() {
    let dir = scratch("traj");
    std::fs::write(
        dir.join("t.csv"),
        "t,x,y,z,psi\n0,0,0,2,0\n3,1,1,2,0.2\n6,1,1,2,0.2\n",
    )
    .unwrap();
    let o = dnmpc(
        &[
            "run",
            "--controller",
            "pid",
            "--scenario",
            "trajectory",
            "--trajectory",
            "t.csv",
            "--out",
            "r",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("r/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["metrics"]["simulated_time"], 6.0);
    assert_eq!(s["metrics"]["health"]["diverged"], false);
}

#[test]
fn config_print_is_complete_commented_toml() {
    let dir = scratch("print");
    let o = dnmpc(&["config", "--print"], &dir);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let parsed: dnmpc_runtime::Settings = toml::from_str(&text).unwrap();
    assert_eq!(parsed, dnmpc_runtime::Settings::default());
    assert!(text.contains("# mass m (kg), eq. (4)"));
    assert!(text.contains("[mpc]") && text.contains("horizon = 40"));
    // and it round-trips through --config
    std::fs::write(dir.join("all.toml"), &text).unwrap();
    let o = dnmpc(&["config", "--print", "--config", "all.toml"], &dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8(o.stdout).unwrap(), text);
}

#[test]
fn help_lists_the_commands_and_what_no_command_does() {
    // With no arguments dnmpc runs the whole comparison (tests/compare.rs);
    // `--help` lists the subcommands and says so.
    let dir = scratch("help");
    let o = dnmpc(&["--help"], &dir);
    assert!(o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    for command in ["run", "config", "compare", "codegen", "ocp"] {
        assert!(out.contains(command), "{command} missing from: {out}");
    }
    assert!(out.contains("Without a command"), "{out}");
}

const RUN: [&str; 5] = ["run", "--controller", "pid", "--scenario", "step"];

fn run_with(extra: &[&str]) -> Vec<String> {
    RUN.iter().chain(extra).map(|s| s.to_string()).collect()
}

fn bad(extra: &[&str], needles: &[&str], dir: &Path, keep: &[&str]) {
    let args = run_with(extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    assert_bad(&args, needles, dir, keep);
}

#[test]
fn bad_unknown_key() {
    let d = scratch("unknown-key");
    bad(
        &["--set", "quadrotor.mass=1", "--out", "r"],
        &["quadrotor.mass", "unknown key", "m,"],
        &d,
        &[],
    );
    bad(
        &["--set", "quadrotr.m=1", "--out", "r"],
        &["quadrotr", "quadrotor"],
        &d,
        &[],
    );
    std::fs::write(d.join("c.toml"), "[quadrotor]\nm = 0.6\nmas = 1\n").unwrap();
    bad(
        &["--config", "c.toml", "--out", "r"],
        &["quadrotor.mas", "unknown key"],
        &d,
        &["c.toml"],
    );
}

#[test]
fn bad_negative_mass() {
    let d = scratch("neg-mass");
    bad(
        &["--set", "quadrotor.m=-0.65", "--out", "r"],
        &["quadrotor.m", "> 0"],
        &d,
        &[],
    );
    std::fs::write(d.join("c.toml"), "[quadrotor]\nm = -1\n").unwrap();
    bad(
        &["--config", "c.toml", "--out", "r"],
        &["quadrotor.m", "> 0"],
        &d,
        &["c.toml"],
    );
}

#[test]
fn bad_nan() {
    let d = scratch("nan");
    bad(
        &["--set", "quadrotor.ixx=nan", "--out", "r"],
        &["quadrotor.ixx", "NaN", "finite"],
        &d,
        &[],
    );
    bad(
        &["--set", "scenario.step.target=[nan, 0, 4]", "--out", "r"],
        &["scenario.step.target[0]", "finite"],
        &d,
        &[],
    );
}

#[test]
fn bad_horizon_zero() {
    let d = scratch("horizon");
    bad(
        &["--set", "mpc.horizon=0", "--out", "r"],
        &["mpc.horizon", ">= 1"],
        &d,
        &[],
    );
    bad(
        &["--set", "mpc.horizon=-3", "--out", "r"],
        &["mpc.horizon"],
        &d,
        &[],
    );
    bad(
        &["--set", "mpc.horizon=2.5", "--out", "r"],
        &["mpc.horizon", "integer"],
        &d,
        &[],
    );
}

#[test]
fn bad_types_and_names() {
    let d = scratch("types");
    bad(
        &["--set", "quadrotor.m=heavy", "--out", "r"],
        &["quadrotor.m", "a number"],
        &d,
        &[],
    );
    bad(
        &["--set", "plant.gyroscopic_sign=odd", "--out", "r"],
        &["plant.gyroscopic_sign", "standard", "printed"],
        &d,
        &[],
    );
    bad(
        &["--set", "constraints.input_set=any", "--out", "r"],
        &["constraints.input_set", "rotor-feasible", "per-rotor"],
        &d,
        &[],
    );
    bad(
        &["--set", "quadrotor", "--out", "r"],
        &["--set", "key=value"],
        &d,
        &[],
    );
    bad(
        &["--config", "missing.toml", "--out", "r"],
        &["missing.toml"],
        &d,
        &[],
    );
    std::fs::write(d.join("bad.toml"), "[quadrotor]\nm = = 1\n").unwrap();
    bad(
        &["--config", "bad.toml", "--out", "r"],
        &["bad.toml:2:"],
        &d,
        &["bad.toml"],
    );
}

#[test]
fn bad_unknown_controller_or_scenario() {
    let d = scratch("names");
    assert_bad(
        &[
            "run",
            "--controller",
            "lqr",
            "--scenario",
            "step",
            "--out",
            "r",
        ],
        &["unknown controller 'lqr'", "pid"],
        &d,
        &[],
    );
    assert_bad(
        &[
            "run",
            "--controller",
            "pid",
            "--scenario",
            "circle",
            "--out",
            "r",
        ],
        &[
            "unknown scenario 'circle'",
            "step",
            "infinity",
            "rectangles",
            "trajectory",
        ],
        &d,
        &[],
    );
}

#[test]
fn bad_trajectory_files() {
    let d = scratch("traj-bad");
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "nonmono.csv",
            "t,x,y,z\n0,0,0,1\n1,1,0,1\n1,2,0,1\n",
            &["nonmono.csv:4:", "increase"],
        ),
        (
            "malformed.csv",
            "t,x,y,z\n0,0,0,1\n1,one,0,1\n",
            &["malformed.csv:3:", "'x'", "number"],
        ),
        (
            "short.csv",
            "t,x,y,z\n0,0,0,1\n1,1,0\n",
            &["short.csv:3:", "fields"],
        ),
        (
            "header.csv",
            "time,x,y,z\n0,0,0,1\n1,1,0,1\n",
            &["header.csv:1:", "t,x,y,z"],
        ),
        (
            "nan.csv",
            "t,x,y,z\n0,0,0,1\n1,NaN,0,1\n",
            &["nan.csv:3:", "finite"],
        ),
    ];
    let names: Vec<&str> = cases.iter().map(|c| c.0).collect();
    for (name, text, needles) in cases {
        std::fs::write(d.join(name), text).unwrap();
        assert_bad(
            &[
                "run",
                "--controller",
                "pid",
                "--scenario",
                "trajectory",
                "--trajectory",
                name,
                "--out",
                "r",
            ],
            needles,
            &d,
            &names,
        );
    }
    assert_bad(
        &[
            "run",
            "--controller",
            "pid",
            "--scenario",
            "trajectory",
            "--out",
            "r",
        ],
        &["scenario.trajectory.file"],
        &d,
        &names,
    );
}

#[test]
fn out_never_replaces_a_folder_that_is_not_a_run() {
    let d = scratch("out");
    std::fs::write(d.join("precious.txt"), "keep me").unwrap();
    bad(
        &["--out", "."],
        &["--out", "other files"],
        &d,
        &["precious.txt"],
    );
    assert!(d.join("precious.txt").exists());
    // an earlier run folder is replaced
    for _ in 0..2 {
        let o = dnmpc(
            &run_with(&["--out", "r", "--set", "scenario.step.duration=0.5"])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            &d,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

#[test]
fn bad_sizes_are_refused_not_allocated() {
    let d = scratch("sizes");
    bad(
        &["--set", "scenario.step.duration=1e12"],
        &["scenario.step.duration", "at most"],
        &d,
        &[],
    );
    bad(
        &["--set", "scenario.rectangles.count=100000000"],
        &["scenario.rectangles.count"],
        &d,
        &[],
    );
    bad(
        &["--set", "mpc.horizon=99999999999"],
        &["mpc.horizon"],
        &d,
        &[],
    );
}

//! `dnmpc run --controller cnmpc-r --scenario obstacles`: with its soft
//! keep-out rows CNMPC-R reaches the goal without entering any cylinder
//! (the clearance recomputed here from `trace.csv`), and the same flight with
//! the rows inactive passes through them; the run folder holds the x-y
//! figure; bad `[scenario.obstacles]` values are one-line errors (exit 2,
//! nothing written).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dnmpc_runtime::settings::Settings;

fn dnmpc(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dnmpc"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run dnmpc")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dnmpc-obstacles-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What a flight of the obstacles scenario gives: the smallest clearance
/// to the default cylinders' surfaces and the samples inside any, from
/// the trace; the last position's distance to the goal; the summary.
struct Flight {
    min_clearance: f64,
    samples_inside: usize,
    goal_distance: f64,
    failed_solves: u64,
    summary: serde_json::Value,
    dir: PathBuf,
}

fn fly(name: &str, sets: &[&str]) -> Flight {
    let dir = scratch(name);
    let mut args = vec![
        "run",
        "--controller",
        "cnmpc-r",
        "--scenario",
        "obstacles",
        "--out",
        "run",
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    let o = dnmpc(&args, &dir);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = dir.join("run");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let o = Settings::default().scenario.obstacles;
    let mut reader = csv::Reader::from_path(run.join("trace.csv")).unwrap();
    let header = reader.headers().unwrap().clone();
    let col = |n: &str| header.iter().position(|h| h == n).unwrap();
    let (cx, cy, cz) = (col("x"), col("y"), col("z"));
    let (mut min_clearance, mut samples_inside, mut last) = (f64::INFINITY, 0, [0.0; 3]);
    for rec in reader.records() {
        let rec = rec.unwrap();
        let p: [f64; 3] = [cx, cy, cz].map(|i| rec[i].parse().unwrap());
        let d = o
            .cylinders
            .iter()
            .filter(|c| c[2] > 0.0)
            .map(|c| (p[0] - c[0]).hypot(p[1] - c[1]) - c[2])
            .fold(f64::INFINITY, f64::min);
        min_clearance = min_clearance.min(d);
        samples_inside += usize::from(d < 0.0);
        last = p;
    }
    let goal_distance = (0..3)
        .map(|i| (last[i] - o.goal[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    Flight {
        min_clearance,
        samples_inside,
        goal_distance,
        failed_solves: summary["metrics"]["health"]["failed_solves"]
            .as_u64()
            .unwrap(),
        summary,
        dir,
    }
}

#[test]
fn cnmpc_r_reaches_the_goal_around_the_cylinders_and_blind_it_passes_through() {
    let avoid = fly("avoid", &[]);
    assert_eq!(avoid.samples_inside, 0, "entered a cylinder");
    assert!(avoid.min_clearance > 0.0, "{}", avoid.min_clearance);
    assert!(
        avoid.goal_distance < 0.05,
        "{} m from the goal",
        avoid.goal_distance
    );
    assert_eq!(avoid.failed_solves, 0);
    // the summary's metrics agree with the trace
    let m = &avoid.summary["obstacles"];
    assert_eq!(m["samples_inside"].as_u64(), Some(0));
    let stated = m["min_clearance"].as_f64().unwrap();
    assert!((stated - avoid.min_clearance).abs() < 1e-9, "{stated}");
    assert_eq!(m["cylinders"].as_array().map(Vec::len), Some(3));
    // the figure: a disc per cylinder and a margin circle about each
    let svg = std::fs::read_to_string(avoid.dir.join("run/fig-xy-obstacles.svg")).unwrap();
    assert_eq!(svg.matches("<polygon").count(), 3, "one disc per cylinder");
    assert!(svg.contains("smallest clearance"));

    let blind = fly("blind", &["scenario.obstacles.avoid=false"]);
    assert!(
        blind.samples_inside > 0,
        "the blind flight missed every cylinder"
    );
    assert!(blind.min_clearance < -0.1, "{}", blind.min_clearance);
    assert!(
        blind.goal_distance < 0.05,
        "{} m from the goal",
        blind.goal_distance
    );
    assert_eq!(
        blind.summary["obstacles"]["samples_inside"].as_u64(),
        Some(blind.samples_inside as u64)
    );
    for d in [avoid.dir, blind.dir] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_obstacle_settings_are_one_line_errors() {
    let dir = scratch("bad");
    for (set, needles) in [
        (
            "scenario.obstacles.cylinders=[[2,0,-1],[0,0,0],[0,0,0]]",
            &["scenario.obstacles.cylinders[0][2]", "0 to 1000 m"][..],
        ),
        (
            "scenario.obstacles.cylinders=[[0.2,0,0.5],[0,0,0],[0,0,0]]",
            &["scenario.obstacles.cylinders[0]", "start"][..],
        ),
        (
            "scenario.obstacles.cylinders=[[2,0,0.5],[0,0,0]]",
            &["scenario.obstacles.cylinders", "3"][..],
        ),
        (
            "scenario.obstacles.speed=0",
            &["scenario.obstacles.speed", "0.01 to 100 m/s"][..],
        ),
        (
            "scenario.obstacles.margin=11",
            &["scenario.obstacles.margin", "0 to 10 m"][..],
        ),
        (
            "scenario.obstacles.goal=[1e7,0,4]",
            &["scenario.obstacles.goal[0]"][..],
        ),
        (
            "mpc.discretization=\"rk4\"",
            &["mpc.discretization", "euler"][..],
        ),
    ] {
        let o = dnmpc(
            &[
                "run",
                "--controller",
                "cnmpc-r",
                "--scenario",
                "obstacles",
                "--out",
                "run",
                "--set",
                set,
            ],
            &dir,
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{set}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{set}: {err}");
        for n in needles {
            assert!(err.contains(n), "{set}: '{n}' missing in {err}");
        }
        assert!(!dir.join("run").exists(), "{set}: wrote the run folder");
    }
    let _ = std::fs::remove_dir_all(dir);
}

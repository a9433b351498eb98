//! End-to-end tests of `dnmpc compare` through the built binary, on
//! shortened scenarios (`--duration-scale`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dnmpc_runtime::compare::{BASELINE, DEFAULT_CONFIGS};
use dnmpc_runtime::controllers::CONTROLLER_NAMES;

const SCALE: &str = "0.05";

fn dnmpc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dnmpc"))
        .args(args)
        .output()
        .expect("the dnmpc binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dnmpc-compare-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The paper's configurations this build offers (all four once they
/// exist); the baseline alone otherwise.
fn configs() -> String {
    let have: Vec<&str> = DEFAULT_CONFIGS
        .iter()
        .copied()
        .filter(|c| CONTROLLER_NAMES.contains(c))
        .collect();
    if have.is_empty() {
        BASELINE.to_string()
    } else {
        have.join(",")
    }
}

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The body rows of the Markdown table that follows `heading`.
fn table_rows(md: &str, heading: &str) -> Vec<Vec<String>> {
    let start = md
        .find(heading)
        .unwrap_or_else(|| panic!("no '{heading}' in report.md"));
    md[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

fn is_number(cell: &str) -> bool {
    let c = cell.trim_end_matches(" †");
    c.parse::<f64>().map(|v| v.is_finite()).unwrap_or(false)
}

#[test]
fn compare_writes_a_complete_results_folder() {
    let dir = scratch("full");
    let out_dir = dir.join("results");
    let configs = configs();
    let out = dnmpc(&[
        "compare",
        "--out",
        out_dir.to_str().unwrap(),
        "--configs",
        &configs,
        "--duration-scale",
        SCALE,
    ]);
    ok(&out);
    let names: Vec<&str> = configs.split(',').chain([BASELINE]).collect();
    for c in &names {
        for s in ["step", "infinity", "rectangles"] {
            for f in ["summary.json", "trace.csv"] {
                let p = out_dir.join(format!("{c}-{s}")).join(f);
                assert!(p.is_file(), "missing {}", p.display());
            }
        }
    }
    for f in [
        "summary.json",
        "settings.toml",
        "report.md",
        "report.html",
        "fig-step.svg",
    ] {
        assert!(out_dir.join(f).is_file(), "missing {f}");
    }
    for s in ["infinity", "rectangles"] {
        for kind in ["xy", "xyz", "rotors"] {
            let f = out_dir.join(format!("fig-{kind}-{s}.svg"));
            assert!(read(&f).contains("<svg"), "{}", f.display());
        }
    }

    // summary.json parses and holds every run with its metrics
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out_dir.join("summary.json"))).unwrap();
    assert_eq!(summary["kind"], "dnmpc-compare");
    assert_eq!(summary["profile"], "default");
    assert_eq!(summary["dnmpc_version"], dnmpc_runtime::VERSION);
    let runs = summary["runs"].as_array().unwrap();
    assert_eq!(runs.len(), names.len() * 3);
    for r in runs {
        assert!(
            r["metrics"]["rmse"]["x"].as_f64().unwrap().is_finite(),
            "{r}"
        );
    }
    assert!(summary["settings"]["quadrotor"]["m"].as_f64().is_some());
    // settings.toml is reusable
    let toml_text = read(&out_dir.join("settings.toml"));
    assert!(toml_text.parse::<toml::Table>().is_ok());

    // report.md: the tables hold numbers, not NaN
    let md = read(&out_dir.join("report.md"));
    assert!(
        !md.contains("NaN") && !md.contains("nan"),
        "NaN in report.md"
    );
    let t3 = table_rows(&md, "Table 3");
    assert_eq!(t3.len(), 8, "{t3:?}");
    for row in &t3 {
        // every dnmpc cell (the paper's columns are numbers too)
        assert!(row[1..].iter().all(|c| is_number(c)), "Table 3 row {row:?}");
    }
    for heading in ["Table 4: infinity", "Table 4: multiple short rectangles"] {
        let rows = table_rows(&md, heading);
        assert!(rows.len() >= 10, "{heading}: {rows:?}");
        let rmse_x = &rows[0];
        assert!(rmse_x[0].starts_with("RMSE x"));
        assert!(rmse_x[1..].iter().all(|c| is_number(c)), "{rmse_x:?}");
        let mean = rows
            .iter()
            .find(|r| r[0].starts_with("mean solve"))
            .unwrap();
        assert!(
            mean[1..].iter().all(|c| is_number(c) || c == "n.p."),
            "{mean:?}"
        );
    }
    let health = table_rows(&md, "Health of every run");
    assert_eq!(health.len(), names.len() * 3);
    assert!(md.contains("Discussion"));
    assert!(md.contains("```toml"));

    // report.html: one self-contained file
    let html = read(&out_dir.join("report.html"));
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.matches("<svg").count() >= 7, "figures inline");
    assert!(!html.contains("http"), "report.html names a URL");
    for bad in ["<img", "<script", "<link", "<iframe", "src=", "url("] {
        assert!(!html.contains(bad), "report.html contains {bad}");
    }
    // links only within the page
    for (i, _) in html.match_indices("href=") {
        assert!(html[i..].starts_with("href=\"#"), "{}", &html[i..i + 40]);
    }

    // a second run replaces the earlier results folder
    let out = dnmpc(&[
        "compare",
        "--out",
        out_dir.to_str().unwrap(),
        "--configs",
        BASELINE,
        "--duration-scale",
        SCALE,
    ]);
    ok(&out);
    assert!(!out_dir.join(format!("{}-step", names[0])).exists() || names[0] == BASELINE);
    let _ = std::fs::remove_dir_all(&dir);
}

/// trace.csv without the measured times (columns solve_time_s and
/// critical_path_s).
fn untimed_trace(p: &Path) -> String {
    let text = read(p);
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let skip: Vec<usize> = ["solve_time_s", "critical_path_s"]
        .iter()
        .map(|n| header.iter().position(|h| h == n).unwrap())
        .collect();
    text.lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !skip.contains(i))
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn results_do_not_depend_on_the_number_of_threads() {
    let dir = scratch("jobs");
    let configs = configs();
    for jobs in ["1", "2"] {
        let out = dnmpc(&[
            "compare",
            "--out",
            dir.join(format!("j{jobs}")).to_str().unwrap(),
            "--configs",
            &configs,
            "--duration-scale",
            SCALE,
            "--jobs",
            jobs,
        ]);
        ok(&out);
    }
    for c in configs.split(',').chain([BASELINE]) {
        for s in ["step", "infinity", "rectangles"] {
            let run = format!("{c}-{s}");
            assert_eq!(
                untimed_trace(&dir.join("j1").join(&run).join("trace.csv")),
                untimed_trace(&dir.join("j2").join(&run).join("trace.csv")),
                "{run}: --jobs 1 and --jobs 2 differ"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn compare_refuses_foreign_folders_and_bad_input() {
    let dir = scratch("refuse");
    std::fs::write(dir.join("precious.txt"), "keep me").unwrap();
    let out = dnmpc(&[
        "compare",
        "--out",
        dir.to_str().unwrap(),
        "--configs",
        BASELINE,
        "--duration-scale",
        SCALE,
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--out"));
    assert_eq!(read(&dir.join("precious.txt")), "keep me");

    let res = dir.join("r");
    for (args, needle) in [
        (vec!["--profile", "nonsense"], "--profile"),
        (vec!["--configs", "warp-drive"], "warp-drive"),
        (vec!["--duration-scale", "2"], "--duration-scale"),
        (vec!["--set", "quadrotor.m=-1"], "quadrotor.m"),
        (vec!["--jobs", "0"], "--jobs"),
    ] {
        let mut a = vec!["compare", "--out", res.to_str().unwrap()];
        a.extend(args.iter().copied());
        let out = dnmpc(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!res.exists(), "{args:?} wrote something");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn literal_profile_runs_and_says_what_goes_wrong() {
    let dir = scratch("literal");
    let out_dir = dir.join("lit");
    let out = dnmpc(&[
        "compare",
        "--profile",
        "literal",
        "--out",
        out_dir.to_str().unwrap(),
        "--configs",
        &configs(),
        "--duration-scale",
        SCALE,
    ]);
    ok(&out);
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out_dir.join("summary.json"))).unwrap();
    assert_eq!(summary["profile"], "literal");
    assert_eq!(summary["settings"]["constraints"]["input_set"], "literal");
    assert_eq!(summary["settings"]["plant"]["gyroscopic_sign"], "printed");
    let md = read(&out_dir.join("report.md"));
    assert!(md.contains("What goes wrong under the literal reading"));
    assert!(md.contains("constraints.input_set=literal"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_still_works() {
    let out = dnmpc(&["--help"]);
    ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("compare"), "{text}");
    let out = dnmpc(&["compare", "--help"]);
    ok(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("--profile"));
}

#[test]
fn a_diverged_run_is_kept_and_marked_in_every_table() {
    // the step starts 5 m from its reference: with a divergence distance
    // of 4.5 m it is stopped at once; the other scenarios start 4 m away
    let dir = scratch("diverged");
    let out_dir = dir.join("dv");
    let out = dnmpc(&[
        "compare",
        "--out",
        out_dir.to_str().unwrap(),
        "--configs",
        BASELINE,
        "--set",
        "sim.divergence_distance=4.5",
        "--duration-scale",
        SCALE,
    ]);
    ok(&out);
    assert!(out_dir.join("pid-step").join("trace.csv").is_file());
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out_dir.join("summary.json"))).unwrap();
    let step = summary["runs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["scenario"] == "step")
        .unwrap();
    assert_eq!(step["metrics"]["health"]["diverged"], true);
    let md = read(&out_dir.join("report.md"));
    let health = table_rows(&md, "Health of every run");
    let row = health.iter().find(|r| r[0].ends_with("/ step")).unwrap();
    assert!(row[2].contains("YES") && row[2].contains('†'), "{row:?}");
    let t3 = table_rows(&md, "Table 3");
    assert!(t3.iter().all(|r| r[1].ends_with('†')), "{t3:?}");
    assert!(md.contains("diverged in the step scenario at t = 0.00 s"));
    assert!(md.contains("Diverged, and kept in every table"));
    let _ = std::fs::remove_dir_all(&dir);
}

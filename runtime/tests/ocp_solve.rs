//! `dnmpc ocp solve` end to end on every instance file of
//! `shared/ocp-examples/`: each stored Ipopt optimum reached (relative cost
//! gap at most 1e-6; CNMPC-F is nonconvex, a lower cost is a better local
//! optimum) and every bound held to 1e-8.

use std::path::PathBuf;
use std::process::Command;

fn examples() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/ocp-examples");
    dir.is_dir().then_some(dir)
}

#[test]
fn every_instance_file_reaches_the_stored_optimum() {
    let Some(dir) = examples() else {
        eprintln!("shared/ocp-examples not found beside the checkout: skipped");
        return;
    };
    let out_dir = std::env::temp_dir().join(format!("dnmpc-ocp-solve-{}", std::process::id()));
    std::fs::create_dir_all(&out_dir).expect("temp dir");
    for name in ["Z", "X", "Y", "roll", "pitch", "CNMPC-R", "CNMPC-F"] {
        let out = out_dir.join(format!("{name}.result.json"));
        let status = Command::new(env!("CARGO_BIN_EXE_dnmpc"))
            .args(["ocp", "solve"])
            .arg(dir.join(format!("{name}.json")))
            .arg("--out")
            .arg(&out)
            .output()
            .expect("dnmpc runs");
        assert!(
            status.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&status.stderr)
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).expect("result")).expect("json");
        let instances = v["instances"].as_array().expect("instances");
        assert!(!instances.is_empty());
        for inst in instances {
            let gap = inst["relative_gap"].as_f64().expect("a stored optimum");
            let viol = inst["max_bound_violation"].as_f64().expect("violation");
            assert_eq!(inst["status"], "converged", "{name} {}", inst["id"]);
            assert!(gap <= 1e-6, "{name} {}: relative gap {gap:e}", inst["id"]);
            if name != "CNMPC-F" {
                assert!(
                    gap >= -1e-8,
                    "{name} {}: below the unique optimum by {gap:e}",
                    inst["id"]
                );
            }
            assert!(
                viol <= 1e-8,
                "{name} {}: bound violated by {viol:e}",
                inst["id"]
            );
            // The schema's fields are all there.
            for field in [
                "id",
                "cost",
                "u",
                "x",
                "status",
                "iterations",
                "solve_time_us",
            ] {
                assert!(!inst[field].is_null(), "{name}: missing {field}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&out_dir);
}

#[test]
fn a_malformed_instance_file_is_a_one_line_error() {
    let dir = std::env::temp_dir().join(format!("dnmpc-ocp-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"name\": \"Z\", \"schema_version\": 1}").expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_dnmpc"))
        .args(["ocp", "solve"])
        .arg(&bad)
        .output()
        .expect("dnmpc runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("bad.json"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_schema_version_2_file_is_a_one_line_error_naming_the_version() {
    // tests/ocp/*.json (schema version 2) declare their models in the DSL.
    let v2 = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/ocp/keep_out.json");
    let out = Command::new(env!("CARGO_BIN_EXE_dnmpc"))
        .args(["ocp", "solve", v2])
        .output()
        .expect("dnmpc runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("keep_out.json") && err.contains("schema_version 2"),
        "{err}"
    );
}

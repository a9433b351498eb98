//! README's and docs/benchmarks.md's tables of the solvers' memory state
//! each generated module's `SOLVER_BYTES`: the test fails when they drift.

use dnmpc_generated::{
    cnmpc_f, cnmpc_r, mpc_pid, pitch_agent, roll_agent, x_agent, y_agent, z_agent,
};

/// The bytes a table's row gives for `name` (a row `| `Name`, ... | n x m | 1,234 |`).
fn stated(text: &str, name: &str) -> Option<usize> {
    let key = format!("`{name}`");
    let row = text
        .lines()
        .find(|l| l.starts_with("| `") && l.split('|').nth(1).is_some_and(|c| c.contains(&key)))?;
    let cell = row.split('|').nth(3)?.trim().replace(',', "");
    cell.parse().ok()
}

#[test]
fn memory_tables_state_the_generated_sizes() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let sizes = [
        ("ZAgent", z_agent::SOLVER_BYTES),
        ("XAgent", x_agent::SOLVER_BYTES),
        ("YAgent", y_agent::SOLVER_BYTES),
        ("RollAgent", roll_agent::SOLVER_BYTES),
        ("PitchAgent", pitch_agent::SOLVER_BYTES),
        ("MpcPid", mpc_pid::SOLVER_BYTES),
        ("CnmpcR", cnmpc_r::SOLVER_BYTES),
        ("CnmpcF", cnmpc_f::SOLVER_BYTES),
    ];
    for file in ["README.md", "docs/benchmarks.md"] {
        let text = std::fs::read_to_string(root.join(file)).expect("read the document");
        for (name, bytes) in sizes {
            assert_eq!(
                stated(&text, name),
                Some(bytes),
                "{file}: the memory of `{name}` (run `cargo run --release -p dnmpc-generated --example solver_memory`)"
            );
        }
    }
}

//! The solvers' memory as it is stated: README's and docs/benchmarks.md's
//! tables and each generated module's header give its `SOLVER_BYTES`, and
//! the library's layout formula (`dnmpc_solver::solver_bytes`, which the
//! generator writes the header from) gives `size_of` of every solver, the
//! hand-written test models' included. The tests fail when they drift.

mod common;

use dnmpc_generated::{
    cnmpc_f, cnmpc_f_rk4, cnmpc_r, cnmpc_r_obstacles, cnmpc_r_rk4, mpc_pid, mpc_pid_rk4,
    pitch_agent, pitch_agent_rk4, roll_agent, roll_agent_rk4, x_agent, x_agent_rk4, y_agent,
    y_agent_rk4, z_agent, z_agent_rk4,
};
use dnmpc_solver::{solver_bytes, MemorySizes};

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
        ("CnmpcRObstacles", cnmpc_r_obstacles::SOLVER_BYTES),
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

/// A module's sizes as `solver_bytes` takes them, and its `size_of::<Solver>()`.
macro_rules! sizes_of {
    ($($m:ident)::+) => {
        sizes_of!($($m)::+; plain_bounds: true)
    };
    ($($m:ident)::+; plain_bounds: $plain:expr) => {{
        use $($m)::+ as m;
        let sizes = MemorySizes {
            nx: m::NX,
            nu: m::NU,
            ny: m::NY,
            nye: m::NY,
            nsp: m::NSP,
            nsb: m::NSB,
            nic: m::NIC,
            n: m::N,
            a_constant: m::A_CONSTANT,
            b_constant: m::B_CONSTANT,
            // The paper's models and the kit's track states, bound states and
            // weigh every stage alike; the `ocp!` models of the tests that do
            // not are checked by their own modules' compile-time assertion.
            state_outputs: true,
            plain_bounds: $plain,
            stage_weights: false,
            params_bytes: std::mem::size_of::<m::Params>(),
            params_align: std::mem::align_of::<m::Params>(),
        };
        (stringify!($($m)::+), sizes, std::mem::size_of::<m::Solver>())
    }};
}

#[test]
fn the_layout_formula_gives_every_solvers_size() {
    let all = [
        sizes_of!(z_agent),
        sizes_of!(x_agent),
        sizes_of!(y_agent),
        sizes_of!(roll_agent),
        sizes_of!(pitch_agent),
        sizes_of!(mpc_pid),
        sizes_of!(cnmpc_r),
        sizes_of!(cnmpc_f),
        sizes_of!(z_agent_rk4),
        sizes_of!(x_agent_rk4),
        sizes_of!(y_agent_rk4),
        sizes_of!(roll_agent_rk4),
        sizes_of!(pitch_agent_rk4),
        sizes_of!(mpc_pid_rk4),
        sizes_of!(cnmpc_r_rk4),
        sizes_of!(cnmpc_f_rk4),
        // its keep-out rows are path constraints
        sizes_of!(cnmpc_r_obstacles; plain_bounds: false),
        sizes_of!(common::z_agent),
        sizes_of!(common::x_agent),
        sizes_of!(common::roll_agent),
        sizes_of!(common::nl2),
        sizes_of!(common::cnmpc_r),
    ];
    for (name, sizes, bytes) in all {
        assert_eq!(
            solver_bytes(&sizes),
            bytes,
            "{name}: solver_bytes against size_of"
        );
    }
}

#[test]
fn generated_headers_state_the_solver_bytes() {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../generated/src");
    let modules = [
        ("z_agent", z_agent::SOLVER_BYTES),
        ("x_agent", x_agent::SOLVER_BYTES),
        ("y_agent", y_agent::SOLVER_BYTES),
        ("roll_agent", roll_agent::SOLVER_BYTES),
        ("pitch_agent", pitch_agent::SOLVER_BYTES),
        ("mpc_pid", mpc_pid::SOLVER_BYTES),
        ("cnmpc_r", cnmpc_r::SOLVER_BYTES),
        ("cnmpc_f", cnmpc_f::SOLVER_BYTES),
        ("z_agent_rk4", z_agent_rk4::SOLVER_BYTES),
        ("x_agent_rk4", x_agent_rk4::SOLVER_BYTES),
        ("y_agent_rk4", y_agent_rk4::SOLVER_BYTES),
        ("roll_agent_rk4", roll_agent_rk4::SOLVER_BYTES),
        ("pitch_agent_rk4", pitch_agent_rk4::SOLVER_BYTES),
        ("mpc_pid_rk4", mpc_pid_rk4::SOLVER_BYTES),
        ("cnmpc_r_rk4", cnmpc_r_rk4::SOLVER_BYTES),
        ("cnmpc_f_rk4", cnmpc_f_rk4::SOLVER_BYTES),
        ("cnmpc_r_obstacles", cnmpc_r_obstacles::SOLVER_BYTES),
    ];
    for (module, bytes) in modules {
        let text =
            std::fs::read_to_string(src.join(format!("{module}.rs"))).expect("read the module");
        // The header's line `//! memory        <bytes> bytes (SOLVER_BYTES, ...)`.
        let stated = text
            .lines()
            .take_while(|l| l.starts_with("//!"))
            .find_map(|l| l.strip_prefix("//! memory"))
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|n| n.parse::<usize>().ok());
        assert_eq!(
            stated,
            Some(bytes),
            "{module}.rs: the header's memory against SOLVER_BYTES"
        );
    }
}

//! Prints each generated solver's memory (`SOLVER_BYTES`: all of its
//! workspace, which it never grows) as a Markdown table.
//!
//! Run with `cargo run --release -p dnmpc-generated --example solver_memory`.

use dnmpc_generated::*;

fn main() {
    let rows: [(&str, usize, usize, usize); 17] = [
        ("ZAgent", z_agent::SOLVER_BYTES, z_agent::NX, z_agent::NU),
        ("XAgent", x_agent::SOLVER_BYTES, x_agent::NX, x_agent::NU),
        ("YAgent", y_agent::SOLVER_BYTES, y_agent::NX, y_agent::NU),
        (
            "RollAgent",
            roll_agent::SOLVER_BYTES,
            roll_agent::NX,
            roll_agent::NU,
        ),
        (
            "PitchAgent",
            pitch_agent::SOLVER_BYTES,
            pitch_agent::NX,
            pitch_agent::NU,
        ),
        ("CnmpcR", cnmpc_r::SOLVER_BYTES, cnmpc_r::NX, cnmpc_r::NU),
        ("CnmpcF", cnmpc_f::SOLVER_BYTES, cnmpc_f::NX, cnmpc_f::NU),
        ("MpcPid", mpc_pid::SOLVER_BYTES, mpc_pid::NX, mpc_pid::NU),
        (
            "CnmpcRObstacles",
            cnmpc_r_obstacles::SOLVER_BYTES,
            cnmpc_r_obstacles::NX,
            cnmpc_r_obstacles::NU,
        ),
        (
            "ZAgentRk4",
            z_agent_rk4::SOLVER_BYTES,
            z_agent_rk4::NX,
            z_agent_rk4::NU,
        ),
        (
            "XAgentRk4",
            x_agent_rk4::SOLVER_BYTES,
            x_agent_rk4::NX,
            x_agent_rk4::NU,
        ),
        (
            "YAgentRk4",
            y_agent_rk4::SOLVER_BYTES,
            y_agent_rk4::NX,
            y_agent_rk4::NU,
        ),
        (
            "RollAgentRk4",
            roll_agent_rk4::SOLVER_BYTES,
            roll_agent_rk4::NX,
            roll_agent_rk4::NU,
        ),
        (
            "PitchAgentRk4",
            pitch_agent_rk4::SOLVER_BYTES,
            pitch_agent_rk4::NX,
            pitch_agent_rk4::NU,
        ),
        (
            "CnmpcRRk4",
            cnmpc_r_rk4::SOLVER_BYTES,
            cnmpc_r_rk4::NX,
            cnmpc_r_rk4::NU,
        ),
        (
            "CnmpcFRk4",
            cnmpc_f_rk4::SOLVER_BYTES,
            cnmpc_f_rk4::NX,
            cnmpc_f_rk4::NU,
        ),
        (
            "MpcPidRk4",
            mpc_pid_rk4::SOLVER_BYTES,
            mpc_pid_rk4::NX,
            mpc_pid_rk4::NU,
        ),
    ];
    println!("| solver | states x inputs | memory (bytes) |");
    println!("| --- | --- | ---: |");
    for (name, bytes, nx, nu) in rows {
        println!("| `{name}` | {nx} x {nu} | {bytes} |");
    }
}

//! The `dnmpc` binary; everything lives in [`dnmpc_runtime::cli`].
fn main() -> std::process::ExitCode {
    dnmpc_runtime::cli::main()
}

//! Open-loop optimal control problems: the generated solvers behind one
//! interface ([`adapter`]), Clarabel as the reference QP solver
//! ([`clarabel_qp`]) and the `dnmpc ocp solve` command ([`solve`]).

pub mod adapter;
pub mod clarabel_qp;
pub mod solve;

use std::path::PathBuf;

/// Arguments of `dnmpc ocp`.
#[derive(Debug, clap::Args)]
pub struct OcpArgs {
    /// What to do with the instance file.
    #[command(subcommand)]
    pub command: OcpCommand,
}

/// Subcommands of `dnmpc ocp`.
#[derive(Debug, clap::Subcommand)]
pub enum OcpCommand {
    /// Solve every instance of an OCP instance file (schema of
    /// `shared/ocp-examples/README.md`) with the generated solver of its type.
    Solve {
        /// The instance file.
        file: PathBuf,
        /// Write the results as JSON here (default: standard output).
        #[arg(long, value_name = "RESULT.json")]
        out: Option<PathBuf>,
    },
}

/// `dnmpc ocp ...`.
pub fn run(args: OcpArgs) -> anyhow::Result<()> {
    match args.command {
        OcpCommand::Solve { file, out } => {
            let result = solve::solve_file(&file).map_err(|reason| {
                // the reason names the file already
                let named = format!("{}: ", file.display());
                crate::error::Error::Io {
                    file: file.clone(),
                    reason: reason.strip_prefix(&named).unwrap_or(&reason).to_string(),
                }
            })?;
            let json = serde_json::to_string_pretty(&result)?;
            match out {
                None => println!("{json}"),
                Some(path) => {
                    let tmp = path.with_extension("json.tmp");
                    std::fs::write(&tmp, json + "\n")
                        .map_err(|e| crate::error::Error::io(&tmp, &e))?;
                    std::fs::rename(&tmp, &path).map_err(|e| crate::error::Error::io(&path, &e))?;
                    println!(
                        "{:>8} {:>18} {:>12} {:>10} {:>12}",
                        "id", "status", "cost", "gap", "time (us)"
                    );
                    for r in &result.instances {
                        println!(
                            "{:>8} {:>18} {:>12.6} {:>10.2e} {:>12.1}",
                            r.id.to_string(),
                            format!("{:?}", r.status),
                            r.cost,
                            r.relative_gap.unwrap_or(f64::NAN),
                            r.solve_time_us
                        );
                    }
                    println!("wrote {}", path.display());
                }
            }
            Ok(())
        }
    }
}

//! The `dnmpc` command line.
//!
//! Subcommands are the variants of [`Commands`]; adding one means a variant,
//! its `Args` struct (in its own module) and one arm in [`dispatch`].
//!
//! Exit status: 0 on success, 2 on bad input (one line on stderr naming the
//! field or `file:line` and what is allowed; nothing written), 1 on any
//! other failure.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use crate::controllers;
use crate::error::Error;
use crate::output::write_run;
use crate::scenario::Scenario;
use crate::settings::Settings;
use crate::sim::{simulate, Run};

pub mod compare;
pub mod montecarlo;

pub use crate::settings::ConfigSource;
pub use compare::CompareArgs;
pub use montecarlo::MonteCarloArgs;

/// dnmpc: allocation-free nonlinear MPC solvers and the quadrotor they fly.
#[derive(Debug, Parser)]
#[command(
    name = "dnmpc",
    version,
    after_help = "Without a command, dnmpc runs the paper's comparison: dnmpc compare --out results."
)]
pub struct Cli {
    /// The subcommand; none runs `dnmpc compare --out results`.
    #[command(subcommand)]
    pub command: Option<Commands>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Commands {
    /// Fly one controller through one scenario and write a run folder.
    Run(RunArgs),
    /// Show the configuration.
    Config(ConfigArgs),
    /// Render `generated/` from its DSL declarations (what the `ocp!` macro expands to).
    Codegen(crate::codegen::CodegenArgs),
    /// Open-loop optimal control problems: `dnmpc ocp solve FILE.json`.
    Ocp(crate::ocp::OcpArgs),
    /// The paper's experiment: every configuration through every scenario, a results folder with report.md/html.
    Compare(CompareArgs),
    /// A Monte Carlo campaign: configurations x scenarios x draws of mass, inertia, wind, noise; resumable results folder.
    Montecarlo(MonteCarloArgs),
}

/// Arguments of `dnmpc run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Controller: cnmpc-f, cnmpc-r, dnmpc, mpc-pid or pid (the cascaded PID baseline).
    #[arg(long, value_name = "NAME")]
    pub controller: String,
    /// Scenario: step, infinity, rectangles, trajectory (with --trajectory) or obstacles (cnmpc-r avoids its cylinders).
    #[arg(long, value_name = "NAME")]
    pub scenario: String,
    /// Trajectory CSV (`t,x,y,z[,psi]`) for `--scenario trajectory`; same as --set scenario.trajectory.file=FILE.
    #[arg(long, value_name = "FILE")]
    pub trajectory: Option<PathBuf>,
    /// Run folder to write, new or an earlier run folder (replaced); default runs/CONTROLLER-SCENARIO.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Configuration.
    #[command(flatten)]
    pub source: ConfigSource,
}

/// Arguments of `dnmpc config`.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// Print the configuration as commented TOML (the defaults, or the
    /// effective settings with --config/--set).
    #[arg(long, required = true)]
    pub print: bool,
    /// Configuration.
    #[command(flatten)]
    pub source: ConfigSource,
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion)
                || e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            {
                let _ = e.print();
            } else {
                // a usage mistake is one line, as every bad input
                let text = e.render().to_string();
                let message: Vec<&str> = text
                    .lines()
                    .take_while(|l| !l.starts_with("Usage:"))
                    .map(str::trim)
                    .filter(|l| !l.is_empty())
                    .collect();
                eprintln!("{} (see dnmpc --help)", message.join(" "));
            }
            return ExitCode::from(e.exit_code().clamp(0, 255) as u8);
        }
    };
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(user) = e.downcast_ref::<Error>() {
                eprintln!("error: {user}");
                ExitCode::from(2)
            } else {
                eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
                ExitCode::from(1)
            }
        }
    }
}

/// Runs a parsed command line.
pub fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => compare::run(CompareArgs::default_run()),
        Some(Commands::Run(args)) => run(args),
        Some(Commands::Config(args)) => config(args),
        Some(Commands::Codegen(args)) => crate::codegen::run(args),
        Some(Commands::Ocp(args)) => crate::ocp::run(args),
        Some(Commands::Compare(args)) => compare::run(args),
        Some(Commands::Montecarlo(args)) => montecarlo::run(args),
    }
}

fn config(args: ConfigArgs) -> anyhow::Result<()> {
    let settings = args.source.load()?;
    if args.print {
        print!("{}", settings.to_commented_toml());
    }
    Ok(())
}

/// `dnmpc run`: validates everything before writing anything.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let mut source = args.source.clone();
    if let Some(t) = &args.trajectory {
        source.set.push(format!(
            "scenario.trajectory.file={}",
            toml_string(&t.to_string_lossy())
        ));
    }
    let settings = source.load()?;
    let scenario = Scenario::from_name(&args.scenario, &settings)?;
    let mut ctrl = controllers::build_for(&args.controller, &settings, &scenario)?;
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!("{}-{}", args.controller, args.scenario))
    });
    crate::output::check_out_dir(&out)?;
    let run = simulate(&settings, ctrl.as_mut(), &scenario);
    write_run(&out, &run, &settings)?;
    print_table(&run, &settings);
    println!("wrote {}", out.display());
    Ok(())
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// Prints the short result table of a run.
pub fn print_table(run: &Run, settings: &Settings) {
    let m = &run.metrics;
    let h = &m.health;
    println!(
        "dnmpc {} | controller {} | scenario {} | {:.2} s, {} steps of {} ms",
        crate::VERSION,
        run.controller,
        run.scenario,
        m.simulated_time,
        m.samples,
        run.period * 1e3
    );
    println!(
        "  RMSE x, y, z, 3-D (m)   {:.4}  {:.4}  {:.4}  {:.4}",
        m.rmse.x, m.rmse.y, m.rmse.z, m.rmse.xyz
    );
    let s = &m.solve_time;
    println!(
        "  solve time (ms)         mean {:.4}  median {:.4}  p99 {:.4}  max {:.4}  total {:.2} ({} solves)",
        s.mean_ms, s.median_ms, s.p99_ms, s.max_ms, s.total_ms, s.count
    );
    println!(
        "  max tilt (rad)          {:.4} (bound {}) {}",
        h.max_tilt,
        settings.constraints.max_tilt,
        if h.within_tilt_bound {
            "ok"
        } else {
            "EXCEEDED"
        }
    );
    println!("  max |psi| (rad)         {:.4}", h.max_abs_psi);
    println!("  rotor clipping (steps)  {}", h.rotor_clipped_steps);
    println!("  failed solves           {}", h.failed_solves);
    println!(
        "  diverged                {}",
        if h.diverged { "YES" } else { "no" }
    );
    if let Some(o) = &run.obstacles {
        for (i, c) in o.cylinders.iter().enumerate() {
            println!(
                "  cylinder {} (m)          centre ({}, {}), r {}: min clearance {:.4} at {:.2} s, {} samples inside",
                i + 1,
                c.cylinder.x,
                c.cylinder.y,
                c.cylinder.r,
                c.min_clearance,
                c.at,
                c.samples_inside
            );
        }
        println!(
            "  obstacles               min clearance {:.4} m, {} samples inside {}; {:.4} m from the goal at the end",
            o.min_clearance,
            o.samples_inside,
            if o.samples_inside == 0 { "(none entered)" } else { "(ENTERED)" },
            o.final_goal_distance
        );
    }
    if let Some(si) = &m.stepinfo {
        println!(
            "  stepinfo x: rise {:.4} s, settling {:.4} s, overshoot {:.4} %, peak {:.4} m at {:.4} s",
            si.rise_time, si.settling_time, si.overshoot, si.peak, si.peak_time
        );
    }
}

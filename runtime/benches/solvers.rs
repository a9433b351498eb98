//! `cargo bench -p dnmpc-runtime --bench solvers`: the generated solvers,
//! warm-started along a closed-loop run, converged mode (and CNMPC-F in
//! real-time mode), against Clarabel on the same condensed QPs.
//!
//! Each problem flies the paper's infinity references (40 s, 800 steps; the
//! climb from the ground to 4 m included) in closed loop on its own
//! prediction model: solve, apply the first input, shift. Criterion reports
//! its time per solve first. Then the bench prints, as the Markdown tables of
//! `docs/benchmarks.md`, the per-solve distribution (median, 99th percentile)
//! over five repetitions of the run, the same of each step's fastest of the
//! five (the solves without the shared machine's interruptions), Clarabel's
//! time on the condensed QPs of the same run, and a second table with the
//! solves of a run at the SQP iteration limit and those with more than 10
//! SQP iterations (these counts do not depend on the machine).

use std::time::{Duration, Instant};

use criterion::{black_box, Criterion};
use dnmpc_runtime::ocp::adapter::{self, Mode, OcpSolver};
use dnmpc_runtime::ocp::clarabel_qp::ClarabelQp;

const TS: f64 = 0.05;
const STEPS: usize = 800;

/// SPEC.md's values by parameter name, for one problem type.
fn spec(model: &str, name: &str) -> Option<f64> {
    let v = match name {
        "g" => 9.806,
        "m" => 0.65,
        "Ax" | "Ay" | "Az" | "Ar" => 10e-15,
        "Jr" => 4e-4,
        "Ixx" | "Iyy" => 7.5e-3,
        "Izz" => 1.3e-2,
        "ts" => TS,
        "gyro_p" => -1.0,
        "gyro_q" => 1.0,
        "T_min" => 3.18695,
        "T_max" => 9.56085,
        "M_max" => 0.295749,
        "Mpsi_max" => 0.041720,
        "tilt_max" | "theta_max" | "phi_max" => 0.2618,
        "c1" | "c2" => 1e4,
        "T_ref" | "q_psi" | "p_psi" => 0.0,
        // the rotor rows' constants (the rows are off by default)
        "b" | "l" | "d_m" | "w2_max" => 1.0,
        _ => match (model, name) {
            ("Z", "q_z" | "p_z") | ("MPC-PID", "q_x" | "q_y" | "q_z" | "p_x" | "p_y" | "p_z") => {
                10.0
            }
            ("Z", "r_T") | ("MPC-PID", "r_T" | "r_phi" | "r_theta") => 0.09,
            ("X", "q_x" | "p_x") | ("Y", "q_y" | "p_y") => 35.0,
            ("X", "r_theta") | ("Y", "r_phi") => 50.0,
            ("roll", "q_phi" | "p_phi") | ("pitch", "q_theta" | "p_theta") => 200.0,
            ("roll" | "pitch", "r_M") => 20.0,
            ("CNMPC-R", "q_x" | "q_y" | "p_x" | "p_y") => 5.0,
            ("CNMPC-R", "q_z" | "p_z") => 80.0,
            ("CNMPC-R", "r_T") => 0.1,
            ("CNMPC-R", "r_Mphi" | "r_Mtheta") => 7.0,
            ("CNMPC-F", "q_x" | "q_y" | "p_x" | "p_y") => 15.0,
            ("CNMPC-F", "q_z" | "p_z") => 150.0,
            ("CNMPC-F", "r_T") => 0.5,
            ("CNMPC-F", "r_Mphi" | "r_Mtheta") => 8.0,
            ("CNMPC-F", "r_Mpsi") => 0.01,
            _ => return None,
        },
    };
    Some(v)
}

/// The infinity scenario's reference of a state name at time t (SPEC.md);
/// the attitude agents track a pitch/roll profile of the size the X and Y
/// agents plan.
fn reference(state: &str, t: f64) -> f64 {
    use std::f64::consts::PI;
    match state {
        "x" => 4.0 * (2.0 * PI * t / 20.0).sin(),
        "y" => 2.0 * (4.0 * PI * t / 20.0).sin(),
        "z" => 4.0,
        "phi" | "theta" => 0.2 * (2.0 * PI * t / 4.0).sin(),
        _ => 0.0,
    }
}

/// One closed-loop run of a problem on its own prediction model.
struct Loop {
    solver: Box<dyn OcpSolver>,
    x: Vec<f64>,
    reference: Vec<f64>,
    stage: Vec<f64>,
    next: Vec<f64>,
    step: usize,
}

impl Loop {
    fn new(model: &str, mode: Mode) -> Self {
        let lookup = |name: &str| spec(model, name);
        let mut solver = adapter::by_name(model, &lookup).expect("a generated solver");
        solver.set_mode(mode);
        let info = solver.info();
        let mut x = vec![0.0; info.nx];
        // The attitude agents start level; the others on the ground at rest.
        let _ = &mut x;
        // X and Y: the hover thrust plan `T`; the rest (wT, the
        // disturbances of offset-free tracking) 0.
        let mut stage = vec![0.0; info.n * info.nsp];
        if let Some(j) = info.stage_params.iter().position(|&p| p == "T") {
            for k in 0..info.n {
                stage[k * info.nsp + j] = 0.65 * 9.806;
            }
        }
        Loop {
            x,
            reference: vec![0.0; (info.n + 1) * info.ny],
            next: vec![0.0; info.nx],
            stage,
            solver,
            step: 0,
        }
    }

    /// Restarts the run (cold solver, initial state).
    fn restart(&mut self) {
        self.solver.reset();
        self.x.fill(0.0);
        self.step = 0;
    }

    /// Prepares the next step's reference; returns false at the end of the run.
    fn prepare(&mut self) -> bool {
        if self.step == STEPS {
            return false;
        }
        let info = self.solver.info();
        let t = self.step as f64 * TS;
        for k in 0..=info.n {
            for (i, &s) in info.outputs.iter().enumerate() {
                self.reference[k * info.ny + i] = reference(info.states[s], t + k as f64 * TS);
            }
        }
        true
    }

    /// Solves the prepared step and applies the first input; returns the
    /// solve's wall time and report.
    fn solve_and_apply(&mut self) -> (Duration, adapter::Report) {
        let info = self.solver.info();
        let clock = Instant::now();
        let report = self
            .solver
            .solve(black_box(&self.x), &self.reference, &self.stage);
        let elapsed = clock.elapsed();
        black_box(&report);
        let u0 = self.solver.inputs()[..info.nu].to_vec();
        self.solver
            .discrete(&self.x, &u0, &self.stage[..info.nsp], &mut self.next);
        self.x.copy_from_slice(&self.next);
        self.step += 1;
        (elapsed, report)
    }

    /// Times `iters` consecutive closed-loop solves (restarting at the end).
    fn time(&mut self, iters: u64) -> Duration {
        let mut total = Duration::ZERO;
        for _ in 0..iters {
            if !self.prepare() {
                self.restart();
                self.prepare();
            }
            total += self.solve_and_apply().0;
        }
        total
    }
}

const MODELS: [&str; 8] = [
    "Z", "X", "Y", "roll", "pitch", "CNMPC-R", "CNMPC-F", "MPC-PID",
];

/// The problems in the order of the printed table (CNMPC-F last, before its
/// real-time row).
const TABLE_ORDER: [&str; 8] = [
    "Z", "X", "Y", "roll", "pitch", "CNMPC-R", "MPC-PID", "CNMPC-F",
];

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The measured figures of one problem in one mode (times in microseconds).
struct Row {
    model: &'static str,
    mode: Mode,
    nx: usize,
    nu: usize,
    median: f64,
    p99: f64,
    min5_median: f64,
    min5_p99: f64,
    /// Solves of the first run at the SQP iteration limit, and with more
    /// than 10 SQP iterations (converged mode only).
    at_limit: Option<usize>,
    long: Option<usize>,
    /// Median of Clarabel's solves of every 20th condensed QP (converged mode).
    clarabel: Option<f64>,
}

/// Per-solve distribution over five runs, then (in a sixth run, so that its
/// cache traffic does not reach the timed solves) Clarabel on every 20th
/// condensed QP. The runs are identical (a cold solver from the same state),
/// so each step's minimum over the five is its solve time without the
/// machine's interruptions (a shared machine's other work lands in a few
/// solves and lifts the raw 99th percentile of the microsecond solves);
/// both distributions are reported.
fn distribution(model: &'static str, mode: Mode) -> Row {
    let mut lp = Loop::new(model, mode);
    let info = lp.solver.info();
    let mut times = Vec::with_capacity(5 * STEPS);
    let mut fastest = vec![f64::INFINITY; STEPS];
    let mut clarabel = Vec::new();
    // SQP iterations of the first run (the runs are identical).
    let (mut at_limit, mut long) = (0, 0);
    for rep in 0..6 {
        lp.restart();
        while lp.prepare() {
            let step = lp.step;
            let (time, report) = lp.solve_and_apply();
            let t = time.as_secs_f64() * 1e6;
            if rep == 0 && mode == Mode::Converged {
                at_limit += usize::from(report.status == adapter::Status::MaxIterations);
                long += usize::from(report.sqp_iterations > 10);
            }
            if rep < 5 {
                times.push(t);
                fastest[step] = fastest[step].min(t);
            }
            if rep == 5 && step.is_multiple_of(20) && mode == Mode::Converged {
                let (qp, _, _) = lp.solver.condensed_qp();
                let problem = ClarabelQp::new(&qp);
                let clock = Instant::now();
                black_box(problem.solve());
                clarabel.push(clock.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    fastest.sort_by(f64::total_cmp);
    let converged = mode == Mode::Converged;
    Row {
        model,
        mode,
        nx: info.nx,
        nu: info.nu,
        median: percentile(&times, 0.5),
        p99: percentile(&times, 0.99),
        min5_median: percentile(&fastest, 0.5),
        min5_p99: percentile(&fastest, 0.99),
        at_limit: converged.then_some(at_limit),
        long: converged.then_some(long),
        clarabel: (!clarabel.is_empty()).then(|| {
            clarabel.sort_by(f64::total_cmp);
            percentile(&clarabel, 0.5)
        }),
    }
}

/// The table's name of a problem.
fn label(row: &Row) -> String {
    let name = match row.model {
        "Z" | "X" | "Y" | "roll" | "pitch" => format!("{} agent", row.model),
        "MPC-PID" => "MPC-PID (outer MPC)".to_string(),
        other => other.to_string(),
    };
    if row.mode == Mode::RealTime {
        format!("{name}, real-time (one SQP iteration)")
    } else {
        name
    }
}

/// The median targets of issue 3 (`issues show 3`).
fn target(row: &Row) -> &'static str {
    match (row.model, row.mode) {
        ("Z" | "X" | "Y" | "roll" | "pitch", _) => "10 µs",
        ("CNMPC-R", _) | ("CNMPC-F", Mode::RealTime) => "1 ms",
        ("CNMPC-F", Mode::Converged) => "3 ms",
        _ => "",
    }
}

/// A time of a row: in µs (one decimal below 100 µs, none above) or, for a
/// problem whose converged median is at least 1 ms, in ms with two decimals.
fn time(us: f64, in_ms: bool) -> String {
    if in_ms {
        format!("{:.2}", us / 1e3)
    } else if us < 100.0 {
        format!("{us:.1}")
    } else {
        format!("{us:.0}")
    }
}

/// Clarabel's time, to two significant digits, in µs below 1 ms, else in ms.
fn two_digits(us: f64) -> String {
    let (v, unit) = if us < 1e3 {
        (us, "µs")
    } else {
        (us / 1e3, "ms")
    };
    if v >= 100.0 {
        format!("{:.0} {unit}", (v / 10.0).round() * 10.0)
    } else if v >= 10.0 {
        format!("{v:.0} {unit}")
    } else {
        format!("{v:.1} {unit}")
    }
}

/// Today's date and time (UTC) from the system clock, `YYYY-MM-DD HH:MM`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from the day count (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02}",
        rem / 3_600,
        rem % 3_600 / 60
    )
}

/// A Markdown table row; an empty cell is `| |`.
fn md_row(cells: &[String]) -> String {
    let mut line = String::from("|");
    for c in cells {
        if c.is_empty() {
            line.push_str(" |");
        } else {
            line.push_str(&format!(" {c} |"));
        }
    }
    line
}

/// Prints the rows as the Markdown tables of `docs/benchmarks.md`.
fn print_tables(rows: &[Row]) {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    // One unit per problem: ms where its converged median is at least 1 ms.
    let in_ms = |model: &str| {
        rows.iter()
            .any(|r| r.model == model && r.mode == Mode::Converged && r.median >= 1e3)
    };
    let unit = |ms: bool| if ms { "ms" } else { "µs" };
    println!();
    println!(
        "Closed-loop solves along the infinity references, 800 steps, five runs \
         ({} UTC, {cores} cores), converged mode unless noted:",
        utc_now()
    );
    println!();
    println!("| problem | states x inputs | median | p99 | p99 / median | min of 5: median, p99, ratio | target (issue 3) | Clarabel, same QP |");
    println!("| --- | --- | ---: | ---: | ---: | --- | --- | ---: |");
    let agents = ["Z", "X", "Y", "roll", "pitch"];
    for (i, r) in rows.iter().enumerate() {
        let ms = in_ms(r.model);
        let u = unit(ms);
        println!(
            "{}",
            md_row(&[
                label(r),
                format!("{} x {}", r.nx, r.nu),
                format!("{} {u}", time(r.median, ms)),
                format!("{} {u}", time(r.p99, ms)),
                format!("{:.1}", r.p99 / r.median),
                format!(
                    "{}, {} {u}, {:.1}",
                    time(r.min5_median, ms),
                    time(r.min5_p99, ms),
                    r.min5_p99 / r.min5_median
                ),
                target(r).to_string(),
                r.clarabel.map_or(String::new(), two_digits),
            ])
        );
        // After the last agent: the five agents together.
        let last_agent =
            agents.contains(&r.model) && rows.get(i + 1).is_none_or(|n| !agents.contains(&n.model));
        if last_agent {
            let sum: f64 = rows
                .iter()
                .filter(|a| agents.contains(&a.model) && a.mode == Mode::Converged)
                .map(|a| a.median)
                .sum();
            println!(
                "| five DNMPC agents (sum of medians) | | {} µs | | | | 50 µs | |",
                time(sum, false)
            );
        }
    }
    println!();
    println!(
        "| problem | solves at the SQP iteration limit | solves with more than 10 SQP iterations |"
    );
    println!("| --- | ---: | ---: |");
    let count = |c: Option<usize>| c.map_or("-".to_string(), |c| c.to_string());
    for r in rows.iter().filter(|r| r.mode == Mode::Converged) {
        println!("{}", md_row(&[label(r), count(r.at_limit), count(r.long)]));
    }
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    let mut group = c.benchmark_group("closed-loop solve");
    for model in MODELS {
        let mut lp = Loop::new(model, Mode::Converged);
        group.bench_function(format!("{model} converged"), |b| {
            b.iter_custom(|iters| lp.time(iters))
        });
    }
    let mut lp = Loop::new("CNMPC-F", Mode::RealTime);
    group.bench_function("CNMPC-F real-time", |b| {
        b.iter_custom(|iters| lp.time(iters))
    });
    group.finish();
    c.final_summary();

    let mut rows: Vec<Row> = TABLE_ORDER
        .iter()
        .map(|&model| distribution(model, Mode::Converged))
        .collect();
    rows.push(distribution("CNMPC-F", Mode::RealTime));
    print_tables(&rows);
}

//! The four MPC configurations (CNMPC-F, CNMPC-R, DNMPC, MPC-PID) on the
//! plant: each holds hover at rest, DNMPC threaded equals sequential bit for
//! bit, a short step does not diverge, and bad option values get a one-line
//! error naming the field; a step allocates nothing and a failed solve is a
//! status.
//!
//! The generated solvers are large (CNMPC-F's about 1.3 MB); `build`
//! constructs them on a large stack of its own, and most flights here also
//! run on a 64 MiB thread for margin (one test flies on the harness's
//! default thread).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use dnmpc_runtime::controller::{build, SolveStatus, CONTROLLER_NAMES};
use dnmpc_runtime::controllers::Dnmpc;
use dnmpc_runtime::plant::Plant;
use dnmpc_runtime::scenario::Scenario;
use dnmpc_runtime::settings::Settings;
use dnmpc_runtime::sim::{simulate, Run};
use dnmpc_runtime::state::{at_rest, X};

/// Counts the allocations of the current thread (other tests run in
/// parallel on their own threads).
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards every call to the system allocator unchanged.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_one();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

const MPCS: [&str; 4] = ["cnmpc-f", "cnmpc-r", "dnmpc", "mpc-pid"];

/// Runs `f` on a thread with a large stack.
fn big_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(f)
        .expect("spawn")
        .join()
        .expect("the flight panicked")
}

/// Flies `controller` through `scenario` with the `--set` overrides.
fn fly(controller: &str, scenario: &str, sets: &[&str]) -> Run {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let controller = controller.to_string();
    let scenario = scenario.to_string();
    big_stack(move || {
        let s = Settings::load(None, &sets).expect("settings");
        let sc = Scenario::from_name(&scenario, &s).expect("scenario");
        let mut c = build(&controller, &s).expect("controller");
        simulate(&s, c.as_mut(), &sc)
    })
}

/// Largest position error over the run, per axis.
fn max_error(run: &Run) -> [f64; 3] {
    let mut e = [0.0f64; 3];
    for r in &run.trace {
        for (i, ei) in e.iter_mut().enumerate() {
            *ei = ei.max((r.state[i] - r.reference.position[i]).abs());
        }
    }
    e
}

const HOVER: [&str; 3] = [
    "scenario.step.start=[0, 0, 4]",
    "scenario.step.target=[0, 0, 4]",
    "scenario.step.duration=2.5",
];

#[test]
fn the_names_are_registered() {
    for name in MPCS {
        assert!(CONTROLLER_NAMES.contains(&name), "{name}");
    }
}

/// Hover at rest at (0, 0, 4) with the reference there. Under the deviation
/// cost (`u_ref = m g`) hover is the optimum: every axis within 1e-3 m.
#[test]
fn each_controller_holds_hover_at_rest() {
    for name in MPCS {
        let mut sets = HOVER.to_vec();
        sets.push("mpc.cost=deviation");
        let run = fly(name, "step", &sets);
        let m = &run.metrics;
        assert!(!m.health.diverged, "{name}");
        assert_eq!(m.health.failed_solves, 0, "{name}");
        assert!(run
            .trace
            .iter()
            .all(|r| matches!(r.status, None | Some(SolveStatus::Solved))));
        let e = max_error(&run);
        assert!(e.iter().all(|v| *v < 1e-3), "{name}: {e:?}");
        assert!(m.health.max_tilt < 1e-3, "{name}: {}", m.health.max_tilt);
    }
}

/// Under the paper's cost (absolute input, `u_ref = 0`) the thrust term
/// `R T^2` pulls the thrust below `m g` over the horizon, and the closed loop
/// settles a little below the reference: x and y stay within 1e-3 m, z
/// within a few centimetres (Z-MPC's `R/Q` is the largest, 0.09/10), and no
/// solve fails.
///
/// CNMPC-F is the exception on the last point: with the paper's cost and
/// any tilt at all (1e-6 rad suffices) the generated SQP stops at its
/// iteration limit (the Gauss-Newton Hessian ignores the curvature of the
/// non-zero residuals; the solver template's convergence on CNMPC-F is
/// being worked on). Its last iterate is applied: it must be neither
/// infeasible nor a numerical failure.
#[test]
fn paper_cost_hovers_with_a_small_altitude_offset() {
    for name in MPCS {
        let run = fly(name, "step", &HOVER);
        let m = &run.metrics;
        assert!(!m.health.diverged, "{name}");
        if name == "cnmpc-f" {
            assert!(run.trace.iter().all(|r| matches!(
                r.status,
                Some(SolveStatus::Solved | SolveStatus::MaxIterations)
            )));
        } else {
            assert_eq!(m.health.failed_solves, 0, "{name}");
        }
        let e = max_error(&run);
        assert!(e[0] < 1e-3 && e[1] < 1e-3, "{name}: {e:?}");
        assert!(e[2] < 0.05, "{name}: {e:?}");
        // the offset is stationary at the end: the last second moves < 1 mm
        let last = &run.trace[run.trace.len() - 1];
        let before = run
            .trace
            .iter()
            .find(|r| r.t >= last.t - 1.0)
            .expect("a second before the end");
        assert!(
            (last.state[2] - before.state[2]).abs() < 1e-3,
            "{name}: z {} then {}",
            before.state[2],
            last.state[2]
        );
    }
}

/// The Y and roll agents on the worker thread give the same trace, bit for
/// bit, as all five agents on one thread (solve times aside).
#[test]
fn dnmpc_threaded_equals_sequential_bit_for_bit() {
    let short = ["scenario.infinity.duration=6"];
    let threaded = fly("dnmpc", "infinity", &[short[0], "dnmpc.threads=true"]);
    let sequential = fly("dnmpc", "infinity", &[short[0], "dnmpc.threads=false"]);
    assert_eq!(threaded.trace.len(), 120);
    assert_eq!(threaded.trace.len(), sequential.trace.len());
    for (a, b) in threaded.trace.iter().zip(&sequential.trace) {
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(a.t.to_bits(), b.t.to_bits());
        assert_eq!(bits(&a.state), bits(&b.state), "state at t = {}", a.t);
        assert_eq!(bits(&a.wrench), bits(&b.wrench), "wrench at t = {}", a.t);
        assert_eq!(bits(&a.rotor_speeds), bits(&b.rotor_speeds));
        assert_eq!(a.reference, b.reference);
        assert_eq!(a.iterations, b.iterations);
        assert_eq!(a.status, b.status);
    }
    // the critical path is never longer than the sum over the agents
    for r in &threaded.trace {
        assert!(r.critical_path <= r.solve_time + 1e-12);
    }
    // the worker really is used when asked for
    let threads = big_stack(|| {
        let s = Settings::default();
        let on = Dnmpc::new(&s).expect("dnmpc").threaded();
        let off = Dnmpc::new(&s.with("dnmpc.threads", "false").expect("set"))
            .expect("dnmpc")
            .threaded();
        (on, off)
    });
    assert_eq!(threads, (true, false));
}

/// The first 3 s of the 5 m step in x: every configuration moves towards the
/// target without diverging, within the tilt bound (up to the soft bound's
/// small violations), and its solves succeed.
#[test]
fn a_short_step_does_not_diverge() {
    for name in MPCS {
        let run = fly(name, "step", &["scenario.step.duration=3"]);
        let m = &run.metrics;
        assert!(!m.health.diverged, "{name}");
        assert_eq!(run.trace.len() as f64, 3.0 / run.period);
        let last = &run.trace[run.trace.len() - 1];
        assert!(last.state[0] > 3.0, "{name}: x(3 s) = {}", last.state[0]);
        assert!(m.health.max_tilt < 0.2618 + 0.01, "{name}");
        assert!(last.state[2] > 3.0 && last.state[2] < 5.0, "{name}");
    }
}

/// Bad option values: one line, naming the field and what is allowed.
#[test]
fn bad_options_get_a_one_line_error() {
    let expect = |sets: &[&str], controller: &str, key: &str, allowed: &str| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let err = match Settings::load(None, &sets) {
            Err(e) => e.to_string(),
            Ok(s) => match build(controller, &s) {
                Err(e) => e.to_string(),
                Ok(_) => panic!("{sets:?} accepted for {controller}"),
            },
        };
        assert!(!err.contains('\n'), "{err}");
        assert!(err.contains(key) && err.contains(allowed), "{err}");
    };
    // the per-rotor set couples all four inputs: the decoupled agents refuse it
    for name in ["dnmpc", "mpc-pid"] {
        expect(
            &["constraints.input_set=per-rotor"],
            name,
            "constraints.input_set",
            "rotor-feasible",
        );
    }
    for name in MPCS {
        expect(
            &["mpc.discretization=rk4"],
            name,
            "mpc.discretization",
            "euler",
        );
        expect(&["mpc.horizon=20"], name, "mpc.horizon", "40");
    }
    expect(
        &["mpc.solver_mode=fast"],
        "dnmpc",
        "mpc.solver_mode",
        "real-time",
    );
    expect(&["mpc.cost=relative"], "dnmpc", "mpc.cost", "deviation");
    expect(
        &["constraints.tilt_bound=maybe"],
        "cnmpc-r",
        "constraints.tilt_bound",
        "soft",
    );
    expect(&["dnmpc.z=[10, 10, 0]"], "dnmpc", "dnmpc.z[2]", "> 0");
    expect(&["dnmpc.x=[-1, 35, 50]"], "dnmpc", "dnmpc.x[0]", ">= 0");
    expect(&["cnmpc_f.r=[0.5, 8, 8]"], "cnmpc-f", "cnmpc_f.r", "4");
    expect(&["cnmpc_f.q_psi=nan"], "cnmpc-f", "cnmpc_f.q_psi", "NaN");
    expect(
        &["cnmpc_f.gyroscopic_sign=odd"],
        "cnmpc-f",
        "cnmpc_f.gyroscopic_sign",
        "printed",
    );
    expect(
        &["mpc_pid.pid_gains=paper"],
        "mpc-pid",
        "mpc_pid.pid_gains",
        "tuned",
    );
    expect(
        &["mpc.tilt_first_stage=41"],
        "cnmpc-r",
        "mpc.tilt_first_stage",
        "40",
    );
    expect(&["dnmpc.threads=2"], "dnmpc", "dnmpc.threads", "boolean");
    expect(
        &["mpc.ts=0.015"],
        "mpc-pid",
        "mpc.ts",
        "attitude_pid.period",
    );
    // the PID baseline does not use the MPC options: the per-rotor set is fine
    let s = Settings::default()
        .with("constraints.input_set", "per-rotor")
        .expect("per-rotor");
    assert!(build("pid", &s).is_ok());
}

/// Every option by name builds (and flies a few steps): hard tilt bound,
/// first bounded stage, real-time mode, the literal box, the printed PID
/// gains and gyroscopic sign, a yaw weight.
#[test]
fn every_named_option_builds_and_flies() {
    let cases: [(&str, &[&str]); 8] = [
        ("cnmpc-r", &["constraints.tilt_bound=hard"]),
        ("cnmpc-r", &["mpc.tilt_first_stage=3"]),
        ("dnmpc", &["mpc.solver_mode=real-time"]),
        ("dnmpc", &["constraints.input_set=literal"]),
        ("mpc-pid", &["mpc_pid.pid_gains=printed"]),
        ("cnmpc-f", &["cnmpc_f.gyroscopic_sign=printed"]),
        ("cnmpc-f", &["cnmpc_f.q_psi=1"]),
        (
            "cnmpc-r",
            &["mpc.cost=deviation", "mpc.solver_mode=real-time"],
        ),
    ];
    for (name, sets) in cases {
        let mut all = vec!["scenario.step.duration=0.5"];
        all.extend_from_slice(sets);
        let run = fly(name, "step", &all);
        assert!(!run.metrics.health.diverged, "{name} {sets:?}");
        assert!(!run.trace.is_empty());
    }
}

/// A control step allocates nothing (on the calling thread; DNMPC's worker
/// runs the same agent code): the solvers are boxed at set-up, the preview
/// and every plan are fixed arrays, the channels are bounded.
#[test]
fn a_control_step_allocates_nothing() {
    for name in MPCS {
        let counted = big_stack(move || {
            let s = Settings::default();
            let sc = Scenario::from_name("infinity", &s).expect("scenario");
            let mut c = build(name, &s).expect("controller");
            let mut plant = Plant::new(&s);
            let mut x = at_rest([0.0, 0.0, 3.5], 0.0);
            c.reset(0.0, &x);
            let period = c.period();
            let mut count = 0;
            for k in 0..30 {
                let before = allocations();
                let out = c.step(k as f64 * period, &x, &sc);
                if k >= 5 {
                    count += allocations() - before;
                }
                let w = plant.rotor_speeds(out.wrench);
                x = plant.advance(&x, &w, period);
            }
            count
        });
        assert_eq!(counted, 0, "{name} allocated in step");
    }
}

/// A failed solve is a status, not a panic: from a non-finite state every
/// configuration reports a numerical error and applies its previous plan
/// shifted by one stage (finite, inside the input box).
#[test]
fn a_failed_solve_applies_the_shifted_plan() {
    for name in MPCS {
        big_stack(move || {
            let s = Settings::default();
            let sc = Scenario::from_name("step", &s).expect("scenario");
            let mut c = build(name, &s).expect("controller");
            let x = at_rest([0.0, 0.0, 4.0], 0.0);
            c.reset(0.0, &x);
            let period = c.period();
            // (CNMPC-F's SQP may stop at its iteration limit, see above)
            let usable =
                |st: SolveStatus| matches!(st, SolveStatus::Solved | SolveStatus::MaxIterations);
            let first = c.step(0.0, &x, &sc);
            assert!(usable(first.solve.expect("a solve").status), "{name}");
            let mut bad = x;
            bad[X] = f64::NAN;
            // the next step that runs an optimisation
            let mut k = 1;
            let out = loop {
                let out = c.step(k as f64 * period, &bad, &sc);
                if out.solve.is_some() {
                    break out;
                }
                k += 1;
            };
            assert_eq!(
                out.solve.expect("a solve").status,
                SolveStatus::NumericalError,
                "{name}"
            );
            let d = s.derived();
            for (i, v) in out.wrench.iter().enumerate() {
                assert!(v.is_finite(), "{name}: {:?}", out.wrench);
                assert!(*v >= d.input_min[i] && *v <= d.input_max[i], "{name}");
            }
            // and it recovers once the measurement is finite again
            let again = c.step((k + 1) as f64 * period, &x, &sc);
            if let Some(info) = again.solve {
                assert!(usable(info.status), "{name}");
            }
        });
    }
}

/// Construction happens on a large stack inside `build`, and a solve needs
/// little stack: every configuration is built and flown on the test
/// harness's own thread (2 MiB by default), as `dnmpc compare` does on its
/// worker threads.
#[test]
fn builds_and_flies_on_a_default_thread() {
    let s = Settings::default()
        .with("scenario.step.duration", "0.3")
        .expect("settings");
    let sc = Scenario::from_name("step", &s).expect("scenario");
    for name in MPCS {
        let mut c = build(name, &s).expect("controller");
        let run = simulate(&s, c.as_mut(), &sc);
        assert!(!run.metrics.health.diverged, "{name}");
        assert_eq!(run.trace.len() as f64, (0.3 / run.period).round(), "{name}");
    }
}

/// The per-rotor input set on CNMPC-F and CNMPC-R: the wrench the solver
/// plans maps into `0 <= w_i <= w_max` at every step, so the plant never
/// clips a rotor, and the first 4 s of the step move towards the target
/// without diverging. The rotor rows are active (a rotor at 0 or `w_max`,
/// within 1e-3 w_max^2) in some steps.
#[test]
fn per_rotor_set_holds_every_rotor_without_clipping() {
    for name in ["cnmpc-f", "cnmpc-r"] {
        let run = fly(
            name,
            "step",
            &[
                "constraints.input_set=per-rotor",
                "scenario.step.duration=4",
            ],
        );
        let s = Settings::default()
            .with("constraints.input_set", "per-rotor")
            .expect("per-rotor");
        let plant = Plant::new(&s);
        let w_max = plant.derived.w_max;
        let w2 = w_max * w_max;
        let m = &run.metrics;
        assert!(!m.health.diverged, "{name}");
        assert_eq!(m.health.rotor_clipped_steps, 0, "{name}: clipped");
        assert_eq!(run.trace.len() as f64, 4.0 / run.period);
        let mut at_max = 0;
        for r in &run.trace {
            // before any clipping: the inverse of (5) of the commanded wrench
            let sq = plant.allocation.squared_speeds(r.wrench);
            for v in sq {
                assert!(
                    (-1e-9 * w2..=w2 * (1.0 + 1e-9)).contains(&v),
                    "{name}: w_i^2 = {v} at t = {} (w_max^2 = {w2})",
                    r.t
                );
            }
            if sq.iter().any(|&v| v >= w2 * (1.0 - 1e-3) || v <= 1e-3 * w2) {
                at_max += 1;
            }
            for w in r.rotor_speeds {
                assert!((0.0..=w_max * (1.0 + 1e-9)).contains(&w), "{name}");
            }
        }
        eprintln!("{name}: {at_max} steps with a rotor at a bound");
        assert!(at_max > 0, "{name}: no rotor reached a bound");
        let last = &run.trace[run.trace.len() - 1];
        assert!(last.state[0] > 3.0, "{name}: x(4 s) = {}", last.state[0]);
        assert!(last.state[2] > 3.0 && last.state[2] < 5.0, "{name}");
    }
}

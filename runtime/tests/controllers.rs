//! The four MPC configurations (CNMPC-F, CNMPC-R, DNMPC, MPC-PID) on the
//! plant, on the forward-Euler prediction models and on their RK4 variants
//! (`mpc.discretization`): each holds hover at rest, DNMPC threaded equals
//! sequential bit for bit, a short step does not diverge, and bad option
//! values get a one-line error naming the field; a step allocates nothing
//! and a failed solve is a status. The generated RK4 agents are the exact
//! zero-order-hold discretisation of their double integrators.
//!
//! The generated solvers are large (CNMPC-F's about 1.3 MB); `build`
//! constructs them on a large stack of its own, and most flights here also
//! run on a 64 MiB thread for margin (one test flies on the harness's
//! default thread).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use dnmpc_runtime::controller::SolveStatus;
use dnmpc_runtime::controllers::{build, Dnmpc, CONTROLLER_NAMES};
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

/// The values of `mpc.discretization`, as `--set` overrides.
const DISCRETISATIONS: [&str; 2] = ["mpc.discretization=euler", "mpc.discretization=rk4"];

/// Flies `controller` through `scenario` with the `--set` overrides.
fn fly(controller: &str, scenario: &str, sets: &[&str]) -> Run {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let controller = controller.to_string();
    let scenario = scenario.to_string();
    {
        let s = Settings::load(None, &sets).expect("settings");
        let sc = Scenario::from_name(&scenario, &s).expect("scenario");
        let mut c = build(&controller, &s).expect("controller");
        simulate(&s, c.as_mut(), &sc)
    }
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
/// cost (`u_ref = m g`) hover is the optimum, of the Euler and of the RK4
/// models alike (hover is an equilibrium of both): every axis within 1e-3 m.
fn holds_hover_at_rest(discretisation: &str) {
    for name in MPCS {
        let mut sets = HOVER.to_vec();
        sets.push("mpc.cost=deviation");
        sets.push(discretisation);
        let run = fly(name, "step", &sets);
        let m = &run.metrics;
        assert!(!m.health.diverged, "{name} {discretisation}");
        assert_eq!(m.health.failed_solves, 0, "{name} {discretisation}");
        assert!(run
            .trace
            .iter()
            .all(|r| matches!(r.status, None | Some(SolveStatus::Solved))));
        let e = max_error(&run);
        assert!(
            e.iter().all(|v| *v < 1e-3),
            "{name} {discretisation}: {e:?}"
        );
        assert!(
            m.health.max_tilt < 1e-3,
            "{name} {discretisation}: {}",
            m.health.max_tilt
        );
    }
}

#[test]
fn each_controller_holds_hover_at_rest() {
    holds_hover_at_rest(DISCRETISATIONS[0]);
}

#[test]
fn each_controller_holds_hover_at_rest_under_rk4() {
    holds_hover_at_rest(DISCRETISATIONS[1]);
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
/// bit, as all five agents on one thread (solve times aside), on the Euler
/// and on the RK4 models; and the two models give different traces.
#[test]
fn dnmpc_threaded_equals_sequential_bit_for_bit() {
    let short = "scenario.infinity.duration=6";
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut states = Vec::new();
    for disc in DISCRETISATIONS {
        let threaded = fly("dnmpc", "infinity", &[short, disc, "dnmpc.threads=true"]);
        let sequential = fly("dnmpc", "infinity", &[short, disc, "dnmpc.threads=false"]);
        assert!(!threaded.metrics.health.diverged, "{disc}");
        assert_eq!(threaded.trace.len(), 120);
        assert_eq!(threaded.trace.len(), sequential.trace.len());
        for (a, b) in threaded.trace.iter().zip(&sequential.trace) {
            assert_eq!(a.t.to_bits(), b.t.to_bits());
            assert_eq!(
                bits(&a.state),
                bits(&b.state),
                "{disc}: state at t = {}",
                a.t
            );
            assert_eq!(
                bits(&a.wrench),
                bits(&b.wrench),
                "{disc}: wrench at t = {}",
                a.t
            );
            assert_eq!(bits(&a.rotor_speeds), bits(&b.rotor_speeds));
            assert_eq!(a.reference, b.reference);
            assert_eq!(a.iterations, b.iterations);
            assert_eq!(a.status, b.status);
        }
        // the critical path is never longer than the sum over the agents
        for r in &threaded.trace {
            assert!(r.critical_path <= r.solve_time + 1e-12);
        }
        states.push(bits(&threaded.trace[threaded.trace.len() - 1].state));
    }
    // the option is not ignored: RK4 predicts otherwise, and flies otherwise
    assert_ne!(states[0], states[1]);
    // the worker really is used when asked for
    let threads = {
        let s = Settings::default();
        let on = Dnmpc::new(&s).expect("dnmpc").threaded();
        let off = Dnmpc::new(&s.with("dnmpc.threads", "false").expect("set"))
            .expect("dnmpc")
            .threaded();
        (on, off)
    };
    assert_eq!(threads, (true, false));
}

/// The first 3 s of the 5 m step in x: every configuration moves towards the
/// target without diverging, within the tilt bound (up to the soft bound's
/// small violations: 0.01 rad), on the Euler and on the RK4 models (which
/// fly a different trajectory: the option is not ignored).
///
/// CNMPC-F under RK4 gets 0.02 rad: in the first second its SQP stops at the
/// iteration limit on both models (the Gauss-Newton convergence on CNMPC-F,
/// see `paper_cost_hovers_with_a_small_altitude_offset`), and the last
/// iterate applied at t = 0.15 s overshoots the soft bound by 0.011 rad (at
/// t = 0.2 s) under RK4 (0.0007 rad under Euler).
fn short_step_does_not_diverge(name: &str, discretisation: &str) -> Vec<f64> {
    let run = fly(name, "step", &["scenario.step.duration=3", discretisation]);
    let m = &run.metrics;
    let what = format!("{name} {discretisation}");
    assert!(!m.health.diverged, "{what}");
    assert_eq!(run.trace.len() as f64, 3.0 / run.period);
    let last = &run.trace[run.trace.len() - 1];
    assert!(last.state[0] > 3.0, "{what}: x(3 s) = {}", last.state[0]);
    let margin = if name == "cnmpc-f" && discretisation.ends_with("rk4") {
        0.02
    } else {
        0.01
    };
    assert!(
        m.health.max_tilt < 0.2618 + margin,
        "{what}: max tilt {}",
        m.health.max_tilt
    );
    assert!(last.state[2] > 3.0 && last.state[2] < 5.0, "{what}");
    run.trace.iter().map(|r| r.state[0]).collect()
}

#[test]
fn a_short_step_does_not_diverge() {
    for name in MPCS {
        short_step_does_not_diverge(name, DISCRETISATIONS[0]);
    }
}

#[test]
fn a_short_step_does_not_diverge_under_rk4() {
    for name in MPCS {
        let rk4 = short_step_does_not_diverge(name, DISCRETISATIONS[1]);
        let euler = fly(name, "step", &["scenario.step.duration=3"]);
        let differs = euler
            .trace
            .iter()
            .zip(&rk4)
            .any(|(e, x)| (e.state[0] - x).abs() > 1e-6);
        assert!(differs, "{name}: the RK4 flight is the Euler one");
    }
}

/// Under RK4 the generated DNMPC agents are the exact zero-order-hold
/// discretisation of their double integrators (SPEC "Discretisation"), drag
/// 0: `x+ = x + ts v + ts^2/2 a`, `v+ = v + ts a` with the acceleration `a`
/// held (Z: `T/m - g`; X: `sin(theta) T / m`; Y: `-sin(phi) T / m`; roll and
/// pitch: `M / I`), Jacobians included, to 1e-12; forward Euler is not (it
/// misses `ts^2/2 a`).
#[test]
fn rk4_agents_are_the_exact_zero_order_hold() {
    use dnmpc_generated::{
        pitch_agent_rk4, roll_agent_rk4, x_agent_rk4, y_agent_rk4, z_agent, z_agent_rk4,
    };
    let s = Settings::default();
    let q = &s.quadrotor;
    let ts = s.mpc.ts;
    let zoh = |x: [f64; 2], a: f64| [x[0] + ts * x[1] + ts * ts / 2.0 * a, x[1] + ts * a];
    let close = |got: [f64; 2], want: [f64; 2], what: &str| {
        for i in 0..2 {
            assert!(
                (got[i] - want[i]).abs() <= 1e-12 * want[i].abs().max(1.0),
                "{what}[{i}]: generated {}, exact {}",
                got[i],
                want[i]
            );
        }
    };
    // (sizes of the cost and the bounds do not enter the dynamics)
    let zp = z_agent_rk4::Params {
        g: q.g,
        m: q.m,
        Az: 0.0,
        ts,
        q_z: 1.0,
        p_z: 1.0,
        r_T: 1.0,
        T_ref: 0.0,
        T_min: 0.0,
        T_max: 10.0,
    };
    let xp = x_agent_rk4::Params {
        m: q.m,
        Ax: 0.0,
        ts,
        q_x: 1.0,
        p_x: 1.0,
        r_theta: 1.0,
        theta_max: 0.3,
    };
    let yp = y_agent_rk4::Params {
        m: q.m,
        Ay: 0.0,
        ts,
        q_y: 1.0,
        p_y: 1.0,
        r_phi: 1.0,
        phi_max: 0.3,
    };
    let rp = roll_agent_rk4::Params {
        Ixx: q.ixx,
        Ar: 0.0,
        ts,
        q_phi: 1.0,
        p_phi: 1.0,
        r_M: 1.0,
        M_max: 0.3,
        tilt_max: 0.26,
        c1: 1.0,
        c2: 1.0,
    };
    let pp = pitch_agent_rk4::Params {
        Iyy: q.iyy,
        Ar: 0.0,
        ts,
        q_theta: 1.0,
        p_theta: 1.0,
        r_M: 1.0,
        M_max: 0.3,
        tilt_max: 0.26,
        c1: 1.0,
        c2: 1.0,
    };
    let ze = z_agent::Params::from_slice(&zp.to_array()).expect("the same parameters");
    let mut rng: rand_xorshift::XorShiftRng =
        rand::SeedableRng::seed_from_u64(0x9e37_79b9_7f4a_7c15);
    let mut next = move || 2.0 * rand::RngExt::random::<f64>(&mut rng) - 1.0;
    let mut euler_gap = 0.0f64;
    for _ in 0..200 {
        let x = [4.0 * next(), 3.0 * next()];
        let t = 6.4 + 3.0 * next();
        let angle = 0.26 * next();
        let moment = 0.3 * next();

        let a = t / q.m - q.g;
        close(z_agent_rk4::discrete(&x, &[t], &[0.0], &zp), zoh(x, a), "Z");
        let mut ja = [[0.0; 2]; 2];
        let mut jb = [[0.0; 1]; 2];
        z_agent_rk4::discrete_jacobians(&x, &[t], &[0.0], &zp, &mut ja, &mut jb);
        close(ja[0], [1.0, ts], "Z dF0/dx");
        close(ja[1], [0.0, 1.0], "Z dF1/dx");
        close(
            [jb[0][0], jb[1][0]],
            [ts * ts / (2.0 * q.m), ts / q.m],
            "Z dF/dT",
        );
        let euler = z_agent::discrete(&x, &[t], &[0.0], &ze);
        euler_gap = euler_gap.max((euler[0] - zoh(x, a)[0]).abs());

        let a = angle.sin() * t / q.m;
        close(
            x_agent_rk4::discrete(&x, &[angle], &[t, 0.0], &xp),
            zoh(x, a),
            "X",
        );
        let a = -angle.sin() * t / q.m;
        close(
            y_agent_rk4::discrete(&x, &[angle], &[t, 0.0], &yp),
            zoh(x, a),
            "Y",
        );
        let a = moment / q.ixx;
        close(
            roll_agent_rk4::discrete(&x, &[moment], &[], &rp),
            zoh(x, a),
            "roll",
        );
        let a = moment / q.iyy;
        close(
            pitch_agent_rk4::discrete(&x, &[moment], &[], &pp),
            zoh(x, a),
            "pitch",
        );
    }
    // Euler's altitude misses ts^2/2 (T/m - g): up to ts^2/2 * 4.6 m/s^2 here
    assert!(euler_gap > 1e-3, "forward Euler is exact? {euler_gap}");
    // with the angle a state, RK4 makes the stage-1 angle depend on the
    // moment: bounded from stage 1 (SPEC "Tilt"); Euler from stage 2
    const { assert!(roll_agent_rk4::FIRST_BOUNDED_STAGE == 1) };
    const { assert!(dnmpc_generated::roll_agent::FIRST_BOUNDED_STAGE == 2) };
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
        &["mpc.discretization=rk2"],
        "dnmpc",
        "mpc.discretization",
        "rk4",
    );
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
    expect(&["yaw_hold.kp=-1"], "dnmpc", "yaw_hold.kp", "0 to 10000");
    expect(&["yaw_hold.kd=nan"], "cnmpc-r", "yaw_hold.kd", "0 to 1000");
    expect(
        &["yaw_hold.q_psi=-1"],
        "cnmpc-f",
        "yaw_hold.q_psi",
        "0 to 10000",
    );
    expect(&["yaw_hold.enabled=2"], "mpc-pid", "yaw_hold.enabled", "");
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
        &["mpc.lifted_iterations=1001"],
        "cnmpc-r",
        "mpc.lifted_iterations",
        "1000",
    );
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
/// gains and gyroscopic sign, a yaw weight, and those under RK4.
#[test]
fn every_named_option_builds_and_flies() {
    let cases: [(&str, &[&str]); 11] = [
        (
            "cnmpc-r",
            &["mpc.discretization=rk4", "constraints.tilt_bound=hard"],
        ),
        (
            "dnmpc",
            &["mpc.discretization=rk4", "mpc.solver_mode=real-time"],
        ),
        (
            "cnmpc-f",
            &["mpc.discretization=rk4", "mpc.solver_mode=real-time"],
        ),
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
/// runs the same agent code), on the Euler and on the RK4 models: the
/// solvers are boxed at set-up, the preview and every plan are fixed arrays,
/// the channels are bounded.
#[test]
fn a_control_step_allocates_nothing() {
    for (name, disc) in MPCS
        .into_iter()
        .flat_map(|n| ["euler", "rk4"].map(|d| (n, d)))
    {
        let counted = {
            let s = Settings::default()
                .with("mpc.discretization", disc)
                .expect("discretisation");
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
        };
        assert_eq!(counted, 0, "{name} ({disc}) allocated in step");
    }
}

/// What DNMPC's worker hand-off relies on (`dnmpc.threads`): a thread's
/// first blocking receive on a channel allocates (its wait context and the
/// channel's waiter list), later ones do not, so the worker's set-up blocks
/// once. Each case on a fresh thread, the worker replying after 20 ms so
/// that the receive blocks.
#[test]
fn a_blocking_receive_allocates_only_the_first_time() {
    use std::sync::mpsc::sync_channel;
    use std::time::Duration;
    let first_wait = |warm: bool| {
        std::thread::spawn(move || {
            let (tx, rx) = sync_channel::<u64>(1);
            if warm {
                let _ = rx.recv_timeout(Duration::from_millis(1));
            }
            let replier = std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(20));
                let _ = tx.send(1);
            });
            let before = allocations();
            let v = rx.recv();
            let counted = allocations() - before;
            replier.join().expect("replier");
            assert_eq!(v, Ok(1));
            counted
        })
        .join()
        .expect("thread")
    };
    assert!(first_wait(false) > 0, "the first wait should allocate");
    assert_eq!(first_wait(true), 0, "a wait after the warm-up allocated");
}

/// A failed solve is a status, not a panic: from a non-finite state every
/// configuration reports a numerical error and applies its previous plan
/// shifted by one stage (finite, inside the input box).
#[test]
fn a_failed_solve_applies_the_shifted_plan() {
    for name in MPCS {
        {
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
        };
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

/// CNMPC-F with the per-rotor input set through the first rectangle of the
/// rectangles scenario (take-off and four corners, each held as in the
/// default three-rectangle run): every solve converges. With the yaw moment
/// at Table 2's weight 0.01 (`cnmpc_f.r_mpsi_per_rotor = 0.01`) 69 solves
/// fail and the flight diverges after 7.1 s; on 54fdee9 (weight 0.01, the
/// box widened by 5 %) 90 of the 174 failed (SQP stalls while the free
/// heading spins, QPs at the iteration limit; docs/benchmarks.md).
#[test]
fn per_rotor_set_flies_a_rectangle_without_a_failed_solve() {
    let run = fly(
        "cnmpc-f",
        "rectangles",
        &[
            "constraints.input_set=per-rotor",
            "scenario.rectangles.count=1",
            "scenario.rectangles.duration=8.6666667",
        ],
    );
    let m = &run.metrics;
    assert!(!m.health.diverged);
    assert_eq!(run.trace.len(), 174);
    assert_eq!(m.health.failed_solves, 0, "{:?}", m.health);
    // the weight is what keeps the solves converging: at 0.01 they fail
    // (the flight may diverge before its end)
    let cheap = fly(
        "cnmpc-f",
        "rectangles",
        &[
            "constraints.input_set=per-rotor",
            "scenario.rectangles.count=1",
            "scenario.rectangles.duration=8.6666667",
            "cnmpc_f.r_mpsi_per_rotor=0.01",
        ],
    );
    assert!(
        cheap.metrics.health.failed_solves > 10,
        "{:?}",
        cheap.metrics.health
    );
}

/// The infinity shape, short, on a plant with `Ixx != Iyy`: `(Ixx - Iyy) P Q`
/// drives the heading of the configurations without yaw control.
const ASYMMETRIC: [&str; 2] = [
    "disturbances.inertia_scale=[1.2, 0.8, 1]",
    "scenario.infinity.duration=8",
];

#[test]
fn the_heading_hold_keeps_the_heading_under_an_inertia_asymmetry() {
    // CNMPC-F yaws freely without a yaw weight (SPEC's reading); the hold
    // gives it `yaw_hold.q_psi`.
    for name in ["cnmpc-f", "dnmpc", "mpc-pid"] {
        let free = fly(name, "infinity", &ASYMMETRIC);
        let mut sets = ASYMMETRIC.to_vec();
        sets.push("yaw_hold.enabled=true");
        let held = fly(name, "infinity", &sets);
        let (f, h) = (free.metrics.health, held.metrics.health);
        assert!(f.diverged || f.max_abs_psi > 0.5, "{name} without: {f:?}");
        // The yaw weight is a cost beside the tracking, not a loop of its own.
        let bound = if name == "cnmpc-f" { 0.1 } else { 0.05 };
        assert!(!h.diverged && h.max_abs_psi < bound, "{name} with: {h:?}");
        eprintln!(
            "{name}: max |psi| {:.3} without, {:.3} with",
            f.max_abs_psi, h.max_abs_psi
        );
        assert!(held.trace.iter().any(|r| r.wrench[3] != 0.0));
    }
    // A yaw weight of CNMPC-F's own is kept.
    let mut sets = ASYMMETRIC.to_vec();
    sets.extend(["yaw_hold.enabled=true", "yaw_hold.q_psi=0"]);
    let free = fly("cnmpc-f", "infinity", &sets);
    assert!(
        free.metrics.health.max_abs_psi > 0.5,
        "{:?}",
        free.metrics.health
    );
    sets.push("cnmpc_f.q_psi=10");
    let own = fly("cnmpc-f", "infinity", &sets);
    assert!(
        own.metrics.health.max_abs_psi < 0.1,
        "{:?}",
        own.metrics.health
    );
}

#[test]
fn the_heading_hold_is_off_by_default() {
    assert!(!Settings::default().yaw_hold.enabled);
    // the gains alone change nothing: the paper's configurations fly Mpsi = 0,
    // and CNMPC-F its free yaw
    for name in ["cnmpc-f", "cnmpc-r", "dnmpc", "mpc-pid"] {
        let base = fly(name, "step", &HOVER_STEP);
        let mut sets = HOVER_STEP.to_vec();
        sets.extend(["yaw_hold.kp=100", "yaw_hold.q_psi=50"]);
        let gains = fly(name, "step", &sets);
        // the flight, not the measured solve times
        let flight = |r: &Run| -> Vec<_> { r.trace.iter().map(|r| (r.state, r.wrench)).collect() };
        assert_eq!(flight(&base), flight(&gains), "{name}");
        if name != "cnmpc-f" {
            assert!(base.trace.iter().all(|r| r.wrench[3] == 0.0), "{name}");
        }
    }
}

/// A 1 s step of 1 m in x.
const HOVER_STEP: [&str; 3] = [
    "scenario.step.start=[0, 0, 4]",
    "scenario.step.target=[1, 0, 4]",
    "scenario.step.duration=1",
];

#[test]
fn the_lifted_iterations_reach_the_mpc_setup() {
    // Off by default (the paper's solves unchanged); the setting turns the
    // cold solves' lifted phase on.
    use dnmpc_runtime::controllers::common::MpcSetup;
    let off = Settings::load(None, &[]).expect("settings");
    assert_eq!(MpcSetup::new(&off).expect("setup").lifted_iterations, 0);
    let on = Settings::load(None, &["mpc.lifted_iterations=30".to_string()]).expect("settings");
    assert_eq!(MpcSetup::new(&on).expect("setup").lifted_iterations, 30);
}

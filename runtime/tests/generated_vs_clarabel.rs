//! The condensed QPs of the generated solvers (the paper's eight models and
//! their RK4 variants), solved by their generated dual active-set method,
//! against Clarabel:
//! the same optimum. After a real-time solve (one SQP iteration) the
//! solver's condensed QP is exactly the QP it solved, with its solution.

use dnmpc_runtime::ocp::adapter::{self, Mode};
use dnmpc_runtime::ocp::clarabel_qp::ClarabelQp;

fn spec(name: &str) -> Option<f64> {
    Some(match name {
        "g" => 9.806,
        "m" => 0.65,
        "Ax" | "Ay" | "Az" | "Ar" => 1e-14,
        "Jr" => 4e-4,
        "Ixx" | "Iyy" => 7.5e-3,
        "Izz" => 1.3e-2,
        "ts" => 0.05,
        "gyro_p" => -1.0,
        "gyro_q" => 1.0,
        "T_min" => 3.18695,
        "T_max" => 9.56085,
        "M_max" => 0.295749,
        "Mpsi_max" => 0.04172,
        "tilt_max" | "theta_max" | "phi_max" => 0.2618,
        "c1" | "c2" => 1e4,
        "T_ref" => 0.0,
        // the rotor rows' constants (the rows are off by default)
        "b" | "l" | "d_m" | "w2_max" => 1.0,
        n if n.starts_with("q_") || n.starts_with("p_") => 10.0,
        n if n.starts_with("r_") => 0.5,
        _ => return None,
    })
}

/// rand's `XorShiftRng`, seeded: draws uniform in [-1, 1).
struct Rng(rand_xorshift::XorShiftRng);
impl Rng {
    fn new(seed: u64) -> Self {
        Rng(rand::SeedableRng::seed_from_u64(seed))
    }
    fn next(&mut self) -> f64 {
        2.0 * rand::RngExt::random::<f64>(&mut self.0) - 1.0
    }
}

#[test]
fn generated_qps_match_clarabel() {
    let mut rng = Rng::new(42);
    for model in [
        "Z",
        "X",
        "Y",
        "roll",
        "pitch",
        "CNMPC-R",
        "CNMPC-F",
        "MPC-PID",
        "Z-rk4",
        "X-rk4",
        "Y-rk4",
        "roll-rk4",
        "pitch-rk4",
        "CNMPC-R-rk4",
        "CNMPC-F-rk4",
        "MPC-PID-rk4",
    ] {
        let handle = std::thread::Builder::new()
            .spawn({
                let seeds: Vec<f64> = (0..400).map(|_| rng.next()).collect();
                move || {
                    let mut solver = adapter::by_name(model, &spec).expect("solver");
                    solver.set_mode(Mode::RealTime);
                    let info = solver.info();
                    let mut s = seeds.into_iter().cycle();
                    let mut compared = 0;
                    for _ in 0..4 {
                        solver.reset();
                        // A state away from the reference, angles near the tilt bound,
                        // so that bounds become active.
                        let x0: Vec<f64> = (0..info.nx)
                            .map(|i| {
                                let v = s.next().unwrap();
                                match info.states[i] {
                                    "phi" | "theta" => 0.2 * v,
                                    "P" | "Q" | "R" => 0.5 * v,
                                    _ => 3.0 * v,
                                }
                            })
                            .collect();
                        let reference: Vec<f64> = (0..(info.n + 1) * info.ny)
                            .map(|_| 2.0 * s.next().unwrap())
                            .collect();
                        let stage = vec![6.0; info.n * info.nsp];
                        let report = solver.solve(&x0, &reference, &stage);
                        let (qp, du, objective) = solver.condensed_qp();
                        let cl = ClarabelQp::new(&qp).solve();
                        assert!(cl.solved, "{model}: Clarabel did not solve the QP");
                        let rel = (objective - cl.objective).abs() / cl.objective.abs().max(1.0);
                        assert!(
                            rel <= 1e-9,
                            "{model}: QP objective {objective} vs Clarabel {} ({report:?})",
                            cl.objective
                        );
                        let scale = du.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                        let dmax = du
                            .iter()
                            .zip(&cl.du)
                            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                        eprintln!("{model}: objective rel. gap {rel:.1e}, max |du - du_clarabel| {dmax:.1e} (scale {scale:.1e})");
                        // The centralised problems are ill-conditioned along the
                        // moment inputs (their effect on position is integrated
                        // three times): the optimum agrees to 1e-3 there.
                        assert!(dmax <= 1e-3 * scale, "{model}: |du - du_clarabel| = {dmax}");
                        compared += 1;
                    }
                    compared
                }
            })
            .expect("thread");
        assert_eq!(handle.join().expect("no panic"), 4);
    }
}

/// The RK4 solvers by their instance-file names (`Z-rk4`, ...) and by their
/// declared names (`ZAgentRk4`, ...); the Euler names still give the Euler
/// solvers. Under RK4 the angle states are bounded from stage 1.
#[test]
fn the_rk4_solvers_by_name() {
    let pairs = [
        ("Z", "ZAgent"),
        ("X", "XAgent"),
        ("Y", "YAgent"),
        ("roll", "RollAgent"),
        ("pitch", "PitchAgent"),
        ("CNMPC-R", "CnmpcR"),
        ("CNMPC-F", "CnmpcF"),
        ("MPC-PID", "MpcPid"),
    ];
    std::thread::Builder::new()
        .spawn(move || {
            for (short, declared) in pairs {
                let rk4 = format!("{declared}Rk4");
                for name in [short, declared] {
                    assert_eq!(
                        adapter::by_name(name, &spec).expect(name).info().name,
                        declared
                    );
                }
                for name in [format!("{short}-rk4"), rk4.clone()] {
                    let info = adapter::by_name(&name, &spec).expect("rk4").info();
                    assert_eq!(info.name, rk4);
                    assert_eq!(info.first_bounded_stage, 1, "{name}");
                    let euler = adapter::by_name(short, &spec).expect(short).info();
                    assert_eq!(
                        (info.nx, info.nu, info.params),
                        (euler.nx, euler.nu, euler.params)
                    );
                }
            }
            let roll = adapter::by_name("roll", &spec).expect("roll").info();
            assert_eq!(roll.first_bounded_stage, 2);
            let err = adapter::by_name("Z-rk2", &spec).err().expect("unknown");
            assert!(err.contains("-rk4"), "{err}");
        })
        .expect("spawn")
        .join()
        .expect("the test panicked");
}

/// CNMPC-R and CNMPC-F with their per-rotor input constraints on
/// (`0 <= w_i^2 <= w_max^2`, the literal box widened around them): the
/// condensed QP, rotor rows included, has Clarabel's optimum, and some
/// rotor rows are active at it.
#[test]
fn per_rotor_qps_match_clarabel() {
    let d = dnmpc_runtime::settings::Settings::default().derived();
    let l = dnmpc_runtime::settings::Settings::default().quadrotor.l;
    let w2 = d.w_max * d.w_max;
    let mut rng = Rng::new(7);
    for model in ["CNMPC-R", "CNMPC-F"] {
        let seeds: Vec<f64> = (0..400).map(|_| rng.next()).collect();
        let handle = std::thread::Builder::new()
            .spawn(move || {
                let lookup = move |name: &str| -> Option<f64> {
                    Some(match name {
                        "b" => d.b,
                        "l" => l,
                        "d_m" => d.d,
                        "w2_max" => w2,
                        "T_min" => -0.5,
                        "T_max" => 13.5,
                        "M_max" => 0.8,
                        "Mpsi_max" => 0.45,
                        other => return spec(other),
                    })
                };
                let mut solver = adapter::by_name(model, &lookup).expect("solver");
                let mut data = solver.data();
                assert_eq!(data.ic_lb.len(), 4, "{model}: four rotor rows");
                assert!(
                    data.ic_lb.iter().chain(&data.ic_ub).all(|v| v.is_infinite()),
                    "{model}: the rotor rows are off by default"
                );
                data.ic_lb = vec![0.0; 4];
                data.ic_ub = vec![w2; 4];
                if model == "CNMPC-R" {
                    // CNMPC-R's rows are dependent (Mpsi = 0): split the
                    // degenerate vertices as the controller does.
                    data.ic_lb[3] += 1e-6 * w2;
                    data.ic_ub[3] -= 1e-6 * w2;
                }
                solver.set_data(&data).expect("data");
                solver.set_mode(Mode::RealTime);
                let info = solver.info();
                let nrb = info.nsb * (info.n + 1);
                let mut s = seeds.into_iter().cycle();
                let mut active_total = 0;
                for _ in 0..4 {
                    solver.reset();
                    let x0: Vec<f64> = (0..info.nx)
                        .map(|i| {
                            let v = s.next().unwrap();
                            match info.states[i] {
                                "phi" | "theta" => 0.2 * v,
                                "P" | "Q" | "R" => 0.5 * v,
                                _ => 3.0 * v,
                            }
                        })
                        .collect();
                    let reference: Vec<f64> = (0..(info.n + 1) * info.ny)
                        .map(|_| 4.0 * s.next().unwrap())
                        .collect();
                    let stage = vec![6.0; info.n * info.nsp];
                    let report = solver.solve(&x0, &reference, &stage);
                    let (qp, du, objective) = solver.condensed_qp();
                    assert_eq!(qp.rows.len(), nrb + 4 * info.n, "{model}: rotor rows in the QP");
                    let cl = ClarabelQp::new(&qp).solve();
                    assert!(cl.solved, "{model}: Clarabel did not solve the QP");
                    let rel = (objective - cl.objective).abs() / cl.objective.abs().max(1.0);
                    assert!(
                        rel <= 1e-9,
                        "{model}: QP objective {objective} vs Clarabel {} ({report:?})",
                        cl.objective
                    );
                    let scale = du.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                    let dmax = du
                        .iter()
                        .zip(&cl.du)
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    assert!(dmax <= 1e-3 * scale, "{model}: |du - du_clarabel| = {dmax}");
                    // Rotor rows at a bound (w_i^2 in units of w_max^2), and none violated.
                    let mut active = 0;
                    for r in nrb..qp.rows.len() {
                        let v: f64 = qp.rows[r].iter().zip(&du).map(|(a, b)| a * b).sum();
                        assert!(qp.row_enabled[r]);
                        assert!(
                            v >= qp.row_lb[r] - 1e-9 * w2 && v <= qp.row_ub[r] + 1e-9 * w2,
                            "{model}: rotor row {r} violated"
                        );
                        if (v - qp.row_lb[r]).abs() <= 1e-7 * w2
                            || (v - qp.row_ub[r]).abs() <= 1e-7 * w2
                        {
                            active += 1;
                        }
                    }
                    eprintln!("{model} per-rotor: rel. gap {rel:.1e}, |du - du_cl| {dmax:.1e}, {active} rotor rows active");
                    active_total += active;
                }
                active_total
            })
            .expect("thread");
        let active = handle.join().expect("no panic");
        assert!(active > 0, "{model}: no rotor row active in any QP");
    }
}

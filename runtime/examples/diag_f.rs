//! temporary diagnostic
use dnmpc_generated::cnmpc_f as f;
use std::time::Instant;

fn val(name: &str) -> f64 {
    match name {
        "g" => 9.806,
        "m" => 0.65,
        "Ax" | "Ay" | "Az" | "Ar" => 10e-15,
        "Jr" => 4e-4,
        "Ixx" | "Iyy" => 7.5e-3,
        "Izz" => 1.3e-2,
        "ts" => 0.05,
        "gyro_p" => -1.0,
        "gyro_q" => 1.0,
        "T_min" => 3.18695,
        "T_max" => 9.56085,
        "M_max" => 0.295749,
        "Mpsi_max" => 0.041720,
        "tilt_max" => 0.2618,
        "c1" | "c2" => 1e4,
        "T_ref" => 0.0,
        "q_psi" | "p_psi" => std::env::var("QPSI")
            .map(|v| v.parse().unwrap())
            .unwrap_or(0.0),
        "q_x" | "q_y" | "p_x" | "p_y" => 15.0,
        "q_z" | "p_z" => 150.0,
        "r_T" => 0.5,
        "r_Mphi" | "r_Mtheta" => 8.0,
        "r_Mpsi" => 0.01,
        "b" | "l" | "d_m" | "w2_max" => 1.0,
        _ => panic!("{name}"),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let after: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(10);
    let rt = args.get(2).map(|s| s == "rt").unwrap_or(false);
    let scen = args.get(3).cloned().unwrap_or("inf".into());
    let vals: Vec<f64> = f::PARAM_NAMES.iter().map(|n| val(n)).collect();
    let p = f::Params::from_slice(&vals).unwrap();
    let mut o = f::Options::default();
    o.exact_hessian_after = after;
    if let Ok(v) = std::env::var("AA") {
        o.anderson_depth = v.parse().unwrap();
    }
    if rt {
        o.mode = f::Mode::RealTime;
    }
    let mut s = f::Solver::new(p, o);
    let mut x = [0.0; f::NX];
    if scen == "step" {
        x[2] = 4.0;
    }
    let stage = [[0.0; f::NSP]; f::N];
    let mut r = [[0.0; f::NY]; f::N + 1];
    let steps = if scen == "step" { 200 } else { 800 };
    let (mut sqp, mut qpi, mut fails, mut tt) = (0, 0, 0, 0.0);
    let mut hist = [0usize; 52];
    let mut times = vec![];
    for step in 0..steps {
        let t = step as f64 * 0.05;
        for k in 0..=f::N {
            let tk = t + k as f64 * 0.05;
            use std::f64::consts::PI;
            r[k] = if scen == "step" {
                [5.0, 0.0, 4.0, 0.0]
            } else {
                [
                    4.0 * (2.0 * PI * tk / 20.0).sin(),
                    2.0 * (4.0 * PI * tk / 20.0).sin(),
                    4.0,
                    0.0,
                ]
            };
        }
        let c = Instant::now();
        let rep = s.solve(&x, &r, &stage);
        let e = c.elapsed().as_secs_f64() * 1e3;
        tt += e;
        times.push(e);
        sqp += rep.sqp_iterations;
        qpi += rep.qp_iterations;
        hist[rep.sqp_iterations.min(51)] += 1;
        if rep.status != f::Status::Converged {
            fails += 1;
        }
        let u0 = s.inputs()[0];
        x = f::discrete(&x, &u0, &stage[0], &p);
    }
    times.sort_by(f64::total_cmp);
    println!("after={after} rt={rt} {scen}: mean {:.2} ms median {:.2} p99 {:.2}, sqp/solve {:.2}, qp/solve {:.1}, fails {fails}", tt / steps as f64, times[steps/2], times[steps*99/100], sqp as f64 / steps as f64, qpi as f64 / steps as f64);
    println!("hist {:?}", hist);
}

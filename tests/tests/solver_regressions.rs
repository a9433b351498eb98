//! Regressions of the generated solvers, on the generated modules themselves.

use dnmpc_generated::cnmpc_r as g;

/// Three warm-started CNMPC-R solves from the first steps of a closed-loop
/// step run: the third used to end `Infeasible` although the tilt bounds are
/// soft (a soft row of the working set in hard mode had to switch to soft
/// mode where the dual active-set method met a dependent constraint).
#[test]
fn soft_bounds_are_never_infeasible_after_a_hot_start() {
    let states: [[f64; g::NX]; 3] = [
        [0.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [
            5.034108942830318e-05,
            0.00402678769977481,
            4.758497329400658e-07,
            4.758396777397087e-05,
            3.9938707537089684,
            -0.24520955092246266,
            -0.0007763768886668273,
            -0.04657914558619734,
            0.049282320592031754,
            1.9709259413427014,
        ],
        [
            0.000758256114183023,
            0.02845212721453464,
            1.1314339712451744e-05,
            0.0004388444814543987,
            3.9754587837051423,
            -0.4916873816716112,
            -0.0020708494180939766,
            -0.005205022811993167,
            0.15169389384255266,
            2.125538398180685,
        ],
    ];
    let handle = std::thread::Builder::new()
        .spawn(move || {
            let p = g::Params {
                g: 9.806,
                m: 0.65,
                Ax: 10e-15,
                Ay: 10e-15,
                Az: 10e-15,
                Ar: 10e-15,
                Ixx: 7.5e-3,
                Iyy: 7.5e-3,
                ts: 0.05,
                q_x: 5.0,
                q_y: 5.0,
                q_z: 80.0,
                p_x: 5.0,
                p_y: 5.0,
                p_z: 80.0,
                r_T: 0.1,
                r_Mphi: 7.0,
                r_Mtheta: 7.0,
                T_ref: 0.0,
                T_min: 3.18695,
                T_max: 9.56085,
                M_max: 0.295749,
                tilt_max: 0.2618,
                c1: 1e4,
                c2: 1e4,
                // the rotor rows (off here)
                b: 1.0,
                l: 1.0,
                w2_max: 1.0,
            };
            let mut solver = g::Solver::boxed(p, g::default_options());
            let reference = [[5.0, 0.0, 4.0]; g::N + 1];
            states
                .iter()
                .map(|x0| solver.solve(x0, &reference, &[[0.0; g::NSP]; g::N]))
                .collect::<Vec<_>>()
        })
        .expect("thread");
    for (k, report) in handle.join().expect("no panic").iter().enumerate() {
        assert_eq!(report.status, g::Status::Converged, "solve {k}: {report:?}");
        assert!(report.stationarity <= 1e-8, "solve {k}: {report:?}");
    }
}

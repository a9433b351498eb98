//! The hand-written solvers reach Ipopt's optima stored in
//! `shared/ocp-examples` (Z, X, roll, CNMPC-R): relative cost gap <= 1e-6,
//! every bound held to 1e-8.
#![allow(clippy::needless_range_loop, clippy::reversed_empty_ranges)]
mod common;

use common::{cnmpc_r, roll_agent, x_agent, z_agent, Ocp};
use dnmpc_solver::Status;
use serde_json::Value;
use std::marker::PhantomData;
use std::path::PathBuf;

fn load(name: &str) -> Option<Value> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/ocp-examples");
    let path = dir.join(format!("{name}.json"));
    if !path.exists() {
        println!("skipping: {} not found", path.display());
        return None;
    }
    let text = std::fs::read_to_string(&path).expect("read instance file");
    Some(serde_json::from_str(&text).expect("parse instance file"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(f).collect()
}

/// Bounds, weights and first bounded stage of a file (one input, one output;
/// state bounds hard, on `index`).
struct FileOcp {
    q: Vec<f64>,
    p: Vec<f64>,
    r: Vec<f64>,
    u_ref: Vec<f64>,
    u_lb: Vec<f64>,
    u_ub: Vec<f64>,
    x_lb: f64,
    x_ub: f64,
    ts: f64,
    params: Value,
}

fn file_ocp(doc: &Value) -> FileOcp {
    let m = &doc["model"];
    assert_eq!(m["N"].as_u64(), Some(40));
    assert_eq!(
        m["state_bounds"]["stages"]
            .as_str()
            .map(|s| s.starts_with("k = 1..N")),
        Some(true)
    );
    FileOcp {
        q: vecf(&m["Q"]),
        p: vecf(&m["P"]),
        r: vecf(&m["R"]),
        u_ref: vecf(&m["u_ref"]),
        u_lb: vecf(&m["u_lb"]),
        u_ub: vecf(&m["u_ub"]),
        x_lb: f(&m["state_bounds"]["lb"]),
        x_ub: f(&m["state_bounds"]["ub"]),
        ts: f(&m["Ts"]),
        params: m["params"].clone(),
    }
}

/// Solves every instance of the file `name` with the solver `S`, its
/// parameters from `params` and its stage parameters from `stage`, from a
/// cold start: each reaches the stored optimum and holds every bound.
fn check_file<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    _solver: PhantomData<S>,
    name: &str,
    params: impl Fn(&FileOcp) -> S::Params,
    stage: impl Fn(&Value) -> [[f64; NSP]; N],
) {
    let Some(doc) = load(name) else { return };
    let fo = file_ocp(&doc);
    let params = params(&fo);
    let mut data = S::ocp_data(&params);
    data.q.copy_from_slice(&fo.q);
    data.p_term.copy_from_slice(&fo.p);
    data.r.copy_from_slice(&fo.r);
    data.u_ref.copy_from_slice(&fo.u_ref);
    data.u_lb.copy_from_slice(&fo.u_lb);
    data.u_ub.copy_from_slice(&fo.u_ub);
    let idx: Vec<usize> = doc["model"]["state_bounds"]["index"]
        .as_array()
        .expect("index")
        .iter()
        .map(|v| v.as_u64().expect("index") as usize)
        .collect();
    assert_eq!(idx, S::BOUNDED_STATES.to_vec());
    for i in 0..NSB {
        data.x_lb[i] = fo.x_lb;
        data.x_ub[i] = fo.x_ub;
        data.soft[i] = false;
    }
    data.first_bounded_stage = 1;
    let mut solver = S::boxed_with_data(params, data, S::default_options());
    // Each instance by the defaults and with a lifted phase (used by the
    // nonlinear models only, `Options::lifted_iterations`).
    let mut lifted = S::default_options();
    lifted.lifted_iterations = 30;
    for (inst, options) in doc["instances"]
        .as_array()
        .expect("instances")
        .iter()
        .flat_map(|inst| [(inst, S::default_options()), (inst, lifted)])
    {
        solver.set_options(options);
        let id = inst["id"].as_u64().unwrap_or(0);
        let x0v = vecf(&inst["x0"]);
        let mut x0 = [0.0; NX];
        x0.copy_from_slice(&x0v);
        let mut reference = [[0.0; NY]; N1];
        for (k, r) in inst["ref"].as_array().expect("ref").iter().enumerate() {
            reference[k].copy_from_slice(&vecf(r));
        }
        let stage: [[f64; NSP]; N] = stage(inst);
        let j_star = f(&inst["solution"]["cost"]);
        solver.reset();
        let rep = solver.solve(&x0, &reference, &stage);
        assert_eq!(rep.status, Status::Converged, "{} #{id}: {rep:?}", name);
        let gap = (rep.cost - j_star) / j_star;
        let mut worst: f64 = 0.0;
        for u in solver.inputs() {
            for i in 0..NU {
                worst = worst.max(u[i] - fo.u_ub[i]).max(fo.u_lb[i] - u[i]);
            }
        }
        for x in &solver.states()[1..] {
            for &b in S::BOUNDED_STATES.iter() {
                worst = worst.max(x[b] - fo.x_ub).max(fo.x_lb - x[b]);
            }
        }
        println!(
            "{} #{id}: J = {:.12}, J* = {:.12}, gap {gap:+.3e}, worst bound violation {worst:.1e}, \
             {} SQP / {} QP iterations (cold start{})",
            name,
            rep.cost,
            j_star,
            rep.sqp_iterations,
            rep.qp_iterations,
            if options.lifted_iterations > 0 { ", lifted" } else { "" }
        );
        assert!(gap <= 1e-6, "{} #{id}: gap {gap:e}", name);
        assert!(worst <= 1e-8, "{} #{id}: bound violation {worst:e}", name);
    }
}

#[test]
fn z_instances_reach_ipopt_optimum() {
    {
        check_file(
            PhantomData::<z_agent::Solver>,
            "Z",
            |fo: &FileOcp| z_agent::Params {
                g: f(&fo.params["g"]),
                m: f(&fo.params["m"]),
                az: f(&fo.params["Az"]),
                ts: fo.ts,
            },
            |_inst: &Value| [[]; z_agent::N],
        );
    }
}

#[test]
fn x_instances_reach_ipopt_optimum() {
    {
        check_file(
            PhantomData::<x_agent::Solver>,
            "X",
            |fo: &FileOcp| x_agent::Params {
                m: f(&fo.params["m"]),
                ax: f(&fo.params["Ax"]),
                ts: fo.ts,
            },
            |inst: &Value| {
                let t = vecf(&inst["thrust"]);
                let mut sp = [[0.0; 1]; x_agent::N];
                for (k, s) in sp.iter_mut().enumerate() {
                    s[0] = t[k];
                }
                sp
            },
        );
    }
}

#[test]
fn roll_instances_reach_ipopt_optimum() {
    {
        check_file(
            PhantomData::<roll_agent::Solver>,
            "roll",
            |fo: &FileOcp| roll_agent::Params {
                ixx: f(&fo.params["Ixx"]),
                ar: f(&fo.params["Ar"]),
                ts: fo.ts,
            },
            |_inst: &Value| [[]; roll_agent::N],
        );
    }
}

#[test]
fn cnmpc_r_instances_reach_ipopt_optimum() {
    {
        check_file(
            PhantomData::<cnmpc_r::Solver>,
            "CNMPC-R",
            |fo: &FileOcp| cnmpc_r::Params {
                g: f(&fo.params["g"]),
                m: f(&fo.params["m"]),
                ax: f(&fo.params["Ax"]),
                ay: f(&fo.params["Ay"]),
                az: f(&fo.params["Az"]),
                ar: f(&fo.params["Ar"]),
                ixx: f(&fo.params["Ixx"]),
                iyy: f(&fo.params["Iyy"]),
                ts: fo.ts,
            },
            |_inst: &Value| [[]; cnmpc_r::N],
        );
    }
}

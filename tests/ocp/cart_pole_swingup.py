#!/usr/bin/env python3
"""Ipopt's reference for the cart-pole swing-up of tests/tests/cart_pole_swingup.rs.

States the same discrete OCP as the test's `ocp!` declaration (RK4 with the
input held, the cost on all four states, the hard force box, the soft cart
bound with slack cost c1 s + c2 s^2 from stage 1 on) as a multiple-shooting
NLP in CasADi, solves it with Ipopt from the cold start the dnmpc solver
takes (zero force; the states simulated forward from x0, which for the
hanging pole at rest is x0 at every stage; zero slacks), and writes
cart_pole_swingup.json next to this file (schema of ../../shared/ocp-examples,
version 1, plus the soft bound's penalties and the initial guess).

Install and run (the Rust tests read the committed JSON and need no Python):

    pip install casadi          # 3.8.2 made the committed file (Ipopt 3.14.19, MUMPS)
    python3 tests/ocp/cart_pole_swingup.py
    python3 tests/ocp/cart_pole_swingup.py --sweep   # prints Ipopt's costs of the
        # bench's sweep (tests/benches/cold_start.rs, docs/benchmarks.md); writes nothing

`PARAMS` below is the test's `params()` (the test compares them); each
instance stores the parameters it was solved with.
"""
import json
import math
import os
import re
import tempfile
import time

import casadi as ca
import numpy as np

N = 50
PARAMS = dict(mc=1.0, mp=0.1, l=0.5, g=9.81, ts=0.03,
              q_s=0.1, q_theta=0.1, q_v=0.01, q_omega=0.01,
              p_s=100.0, p_theta=1000.0, p_v=100.0, p_omega=100.0,
              r_F=0.01, F_max=10.0, s_max=0.5, c1=100.0, c2=100.0)
# The instances: PARAMS with these changes. 0: 1.5 s of horizon, the cart
# bound active; 1: one second, a stronger force, the cart bound slack.
INSTANCES = [
    ("swing-up from hanging at rest, 1.5 s (ts = 0.03), |F| <= 10, |s| <= 0.5 soft", {}),
    ("swing-up from hanging at rest, 1 s (ts = 0.02), |F| <= 20, |s| <= 1 soft",
     dict(ts=0.02, F_max=20.0, s_max=1.0)),
]
X0 = [0.0, math.pi, 0.0, 0.0]          # hanging at rest; theta = 0 is upright
FIRST_BOUNDED_STAGE = 1                # RK4: s_1 depends on F_0
IPOPT = {"ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-12, "ipopt.max_iter": 3000,
         "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}


def rhs(x, F, p, sin, cos):
    """The declaration's d(x)/dt, for CasADi symbols or floats."""
    s, th, v, om = x[0], x[1], x[2], x[3]
    st, ct = sin(th), cos(th)
    den = p["mc"] + p["mp"] * st ** 2
    acc = (F + p["mp"] * st * (p["l"] * om ** 2 - p["g"] * ct)) / den
    alpha = (-F * ct - p["mp"] * p["l"] * om ** 2 * ct * st
             + (p["mc"] + p["mp"]) * p["g"] * st) / (p["l"] * den)
    return [v, om, acc, alpha]


def rk4(x, F, p, sin, cos, vec):
    h = p["ts"]
    f = lambda z: vec(rhs(z, F, p, sin, cos))
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def weights(p):
    q = [p["q_s"], p["q_theta"], p["q_v"], p["q_omega"]]
    pt = [p["p_s"], p["p_theta"], p["p_v"], p["p_omega"]]
    return q, pt


def cost_of(u, p):
    """J of the inputs u along their float RK4 rollout from X0, slacks at
    their optimum s = violation: the objective the dnmpc solver reports."""
    q, pt = weights(p)
    x = np.array(X0)
    xs = [x]
    for k in range(N):
        x = rk4(x, u[k], p, math.sin, math.cos, np.array)
        xs.append(x)
    j = 0.0
    for k in range(N + 1):
        w = q if k < N else pt
        j += sum(w[i] * xs[k][i] ** 2 for i in range(4))
        if k < N:
            j += p["r_F"] * u[k] ** 2
        if k >= FIRST_BOUNDED_STAGE:
            v = max(abs(xs[k][0]) - p["s_max"], 0.0)
            j += p["c1"] * v + p["c2"] * v * v
    return j, np.array(xs)


def solve(p):
    q, pt = weights(p)
    xs = ca.MX.sym("x", 4)
    us = ca.MX.sym("u")
    step = ca.Function("F", [xs, us], [rk4(xs, us, p, ca.sin, ca.cos, lambda l: ca.vertcat(*l))])
    opti = ca.Opti()
    u = opti.variable(N)
    x = opti.variable(4, N + 1)
    sl = opti.variable(N + 1)
    opti.subject_to(x[:, 0] == X0)
    j = 0
    for k in range(N):
        opti.subject_to(x[:, k + 1] == step(x[:, k], u[k]))
        j += sum(q[i] * x[i, k] ** 2 for i in range(4)) + p["r_F"] * u[k] ** 2
    j += sum(pt[i] * x[i, N] ** 2 for i in range(4))
    for k in range(FIRST_BOUNDED_STAGE, N + 1):
        j += p["c1"] * sl[k] + p["c2"] * sl[k] ** 2
        opti.subject_to(x[0, k] <= p["s_max"] + sl[k])
        opti.subject_to(x[0, k] >= -p["s_max"] - sl[k])
    opti.subject_to(sl >= 0)
    opti.subject_to(opti.bounded(-p["F_max"], u, p["F_max"]))
    opti.minimize(j)
    # The cold start: zero force, its rollout (x0 at rest stays), zero slacks.
    opti.set_initial(u, 0.0)
    opti.set_initial(x, np.tile(np.array(X0), (N + 1, 1)).T)
    opti.set_initial(sl, 0.0)
    opti.solver("ipopt", {k: v for k, v in IPOPT.items() if not k.startswith("ipopt.")},
                {k[6:]: v for k, v in IPOPT.items() if k.startswith("ipopt.")})
    t = time.time()
    sol = opti.solve()
    seconds = time.time() - t
    st = opti.stats()
    uu = np.array(sol.value(u)).ravel()
    return uu, float(sol.value(j)), st, seconds, np.array(sol.value(x))


def ipopt_version():
    """Ipopt's version and linear solver, from the banner of a tiny solve."""
    x = ca.MX.sym("x")
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "ipopt.out")
        s = ca.nlpsol("v", "ipopt", {"x": x, "f": (x - 1) ** 2},
                      {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                       "ipopt.output_file": out, "ipopt.file_print_level": 5})
        s(x0=0)
        m = re.search(r"Ipopt version ([0-9.]+), running with linear solver (\S+ [0-9]+(?:\.[0-9]+)*)",
                      open(out).read())
    return (m.group(1), m.group(2)) if m else ("unknown", "unknown")


def instance(i, kind, changes):
    p = dict(PARAMS, **changes)
    uu, j_ipopt, st, seconds, x_nlp = solve(p)
    j, xs = cost_of(uu, p)
    print(f"instance {i}: {st['return_status']} after {st['iter_count']} iterations, cost {j:.12g}")
    return {
        "id": i, "kind": kind,
        "params": p,
        "x0": X0,
        "ref": [[0.0] * 4 for _ in range(N + 1)],
        "solution": {
            "cost": j,
            "cost_ipopt": j_ipopt,
            "u": [[float(v)] for v in uu],
            "x": xs.tolist(),
            "max_abs_x_nlp_minus_rollout": float(np.max(np.abs(x_nlp.T - xs))),
            "status": st["return_status"],
            "iterations": st["iter_count"],
            "seconds": seconds,
            "active": {
                "input_lower": int(np.sum(uu <= -p["F_max"] + 1e-8)),
                "input_upper": int(np.sum(uu >= p["F_max"] - 1e-8)),
                "state_bound": int(np.sum(np.abs(xs[FIRST_BOUNDED_STAGE:, 0]) >= p["s_max"] - 1e-8)),
            },
        },
    }


def main():
    p = PARAMS
    q, pt = weights(p)
    version, linear = ipopt_version()
    doc = {
        "name": "cart_pole_swingup",
        "schema_version": 1,
        "generator": {
            "script": "tests/ocp/cart_pole_swingup.py",
            "casadi": ca.__version__,
            "ipopt": version,
            "linear_solver": linear,
            "ipopt_options": IPOPT,
            "transcription": "multiple shooting (x_0 .. x_N, u, slacks as NLP variables)",
            "initial_guess": "u = 0, x_k = x0 (the zero-force rollout of the hanging pole), slacks 0",
        },
        "model": {
            "states": ["s", "theta", "v", "omega"], "inputs": ["F"],
            "outputs": ["s", "theta", "v", "omega"], "output_index": [0, 1, 2, 3],
            "N": N, "Ts": p["ts"],
            "discretisation": "RK4, input held: x_{k+1} = x_k + Ts/6 (k1 + 2 k2 + 2 k3 + k4)",
            "rhs": "cart-pole, theta = 0 upright: see cart_pole.rs and rhs() in the script",
            "params": p,
            "Q": q, "P": pt, "R": [p["r_F"]], "u_ref": [0.0],
            "u_lb": [-p["F_max"]], "u_ub": [p["F_max"]],
            "state_bounds": {"index": [0], "names": ["s"], "lb": -p["s_max"], "ub": p["s_max"],
                             "stages": "k = 1..N", "soft": True,
                             "penalty": {"c1": p["c1"], "c2": p["c2"]}},
            "stage_parameter": None, "global_parameter": None,
            "cost": "J = sum_{k=0}^{N-1} [ y_k' Q y_k + u_k' R u_k ] + y_N' P y_N"
                    " + sum_{k=1}^{N} (c1 s_k + c2 s_k^2), y = x, reference 0",
            "instance_params": "each instance's `params` (Ts, bounds and weights as there)",
        },
        "instances": [instance(i, kind, ch) for i, (kind, ch) in enumerate(INSTANCES)],
    }
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "cart_pole_swingup.json")
    with open(out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"wrote {out}")


# The bench's sweep of horizons and bounds: (ts, F_max, s_max).
SWEEP = [(0.02, 15.0, 1.0), (0.02, 20.0, 1.0), (0.025, 15.0, 0.5), (0.03, 10.0, 0.5),
         (0.03, 10.0, 1.0), (0.03, 20.0, 0.5), (0.04, 10.0, 0.5), (0.04, 10.0, 1.0),
         (0.04, 20.0, 1.0)]


def sweep():
    print("| ts | F_max | s_max | Ipopt status | iterations | cost |")
    print("| --- | --- | --- | --- | --- | --- |")
    for ts, f, sm in SWEEP:
        p = dict(PARAMS, ts=ts, F_max=f, s_max=sm)
        uu, _, st, _, _ = solve(p)
        j, _ = cost_of(uu, p)
        print(f"| {ts} | {f} | {sm} | {st['return_status']} | {st['iter_count']} | {j:.9f} |")


if __name__ == "__main__":
    import sys
    if sys.argv[1:] == ["--sweep"]:
        sweep()
    else:
        main()

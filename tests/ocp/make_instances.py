#!/usr/bin/env python3
"""Ipopt's references for the schema version 2 OCP instances (tests/ocp/README.md).

Each model is a DSL declaration `tests/ocp/models/<name>.ocp`, the one place
its dynamics, outputs and constraints are written: the Rust tests compile
the same files into solvers (tests/build.rs), and this script reads them,
evaluates their expressions with CasADi's symbols, states the discrete OCP
the generated solver solves (the declared Euler or RK4 step, the outputs'
least-squares cost, the bounds, the path constraints on their stages, hard
or with slacks) as a multiple-shooting NLP, solves it with Ipopt from the
generated solver's cold start (u_k = u_ref in the input box, the states its
rollout, slacks 0) and writes `tests/ocp/<name>.json`.

Install and run (the Rust tests read the committed JSON and need no Python):

    pip install casadi          # 3.8.2 made the committed files (Ipopt 3.14.19, MUMPS)
    python3 tests/ocp/make_instances.py            # writes every tests/ocp/<name>.json
    python3 tests/ocp/make_instances.py keep_out   # one of them
"""
import json
import math
import os
import re
import sys
import tempfile
import time

import casadi as ca
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
IPOPT = {"ipopt.tol": 1e-12, "ipopt.constr_viol_tol": 1e-12, "ipopt.max_iter": 3000,
         "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}

# The instances of each model: (kind, parameter values, x0, the reference
# r_k of every stage k = 0..N as a function of the parameters[, other
# initial guesses of the inputs by name, whose local optima are stored too]).
CART_POLE = dict(mc=1.0, mp=0.1, l=0.5, g=9.81, ts=0.03, q_tip=10.0, q_v=0.01, q_omega=0.01,
                 p_tip=100.0, p_v=100.0, p_omega=100.0, r_F=0.01, F_max=10.0, s_max=0.5,
                 c1=100.0, c2=100.0, cos_end=math.cos(0.2))
KEEP_OUT = dict(ts=0.1, xa=1.5, ya=0.1, ra=0.6, xb=3.0, yb=-0.2, rb=0.5, q=1.0, qv=0.01,
                rw=0.01, p_end=10.0, a_max=2.0, v_max=1.6, big=1e6, c1=100.0, c2=1000.0)
QUAD = dict(g=9.81, m=1.0, J=0.02, ts=0.05, q_p=1.0, q_v=0.1, q_tilt=10.0, r_T=0.01, r_M=1.0,
            p_p=50.0, p_v=10.0, p_tilt=1.0, T_hover=9.81, T_max=20.0, M_max=0.3,
            v_max=1.5, cos_max=math.cos(0.35), c1=100.0, c2=1000.0, y_goal=2.0, y_tol=0.005)
CART_POLE_END = dict(mc=1.0, mp=0.1, l=0.5, g=9.81, ts=0.03, q_tip=10.0, r_F=0.01, p_s=100.0,
                     p_theta=1000.0, p_v=100.0, p_omega=100.0, F_max=10.0, s_max=0.4, c1=100.0, c2=100.0)
# An initial guess that starts a detour to one side (y) of the x axis.
DETOUR = lambda n, side: [[0.0, side if k < 3 else (-side if k < 6 else 0.0)] for k in range(n)]
MODELS = {
    "cart_pole_tip": [
        ("swing-up from hanging 0.1 rad off, at rest, 1.5 s (ts = 0.03), |F| <= 10, the tip to (0, l)",
         CART_POLE, [0.0, math.pi - 0.1, 0.0, 0.0], lambda p: [0.0, p["l"], 0.0, 0.0]),
        ("the same, the rail twice as long (|s| <= 1), the pole within 0.05 rad of upright from stage 46",
         dict(CART_POLE, s_max=1.0, cos_end=math.cos(0.05)), [0.0, math.pi - 0.1, 0.0, 0.0], lambda p: [0.0, p["l"], 0.0, 0.0]),
    ],
    "keep_out": [
        ("from rest at the origin to (4, 0): past the soft disc, around the hard one",
         KEEP_OUT, [0.0, 0.0, 0.0, 0.0], lambda p: [4.0, 0.0, 0.0, 0.0],
         # Two routes: above the soft disc (Ipopt from the cold start) and below it.
         {"below the soft disc: ay = -1 for 3 stages, +1 for 3": lambda n: DETOUR(n, -1.0),
          "above the soft disc: ay = +1 for 3 stages, -1 for 3": lambda n: DETOUR(n, 1.0)}),
        ("moving at (0, 0.5) to (4, -0.5), the soft disc cut into (c1 = 1, c2 = 10)",
         dict(KEEP_OUT, c1=1.0, c2=10.0), [0.0, 0.5, 0.5, 0.0], lambda p: [4.0, -0.5, 0.0, 0.0]),
    ],
    # Terminal outputs apart (NYE = 4 != NY = 2): `ref_of` gives (r_k, r_N).
    "cart_pole_end": [
        ("swing-up from hanging 0.1 rad off, the tip to (0, l) along the path, (s, theta, v, omega) to 0 at the end",
         dict(CART_POLE_END), [0.0, math.pi - 0.1, 0.0, 0.0],
         lambda p: ([0.0, p["l"]], [0.0, 0.0, 0.0, 0.0])),
        ("the same, the cart to end at s = 0.2 (the path's tip reference still at 0)",
         dict(CART_POLE_END), [0.0, math.pi - 0.1, 0.0, 0.0],
         lambda p: ([0.0, p["l"]], [0.2, 0.0, 0.0, 0.0])),
    ],
    "planar_quadrotor": [
        ("hover at the origin to (y_goal, 0.5): the speed and tilt bounds active",
         QUAD, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], lambda p: [p["y_goal"], 0.5, 0.0, 0.0, 0.0]),
    ],
}


# --- reading a declaration -------------------------------------------------

def split_top(text, sep):
    """`text` split at `sep` outside brackets, the pieces stripped, empty ones dropped."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        if ch == sep and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    parts.append(cur.strip())
    return [p for p in parts if p]


def inner(text, open_, close):
    text = text.strip()
    if not (text.startswith(open_) and text.endswith(close)):
        raise ValueError(f"expected {open_} ... {close}: {text[:60]}")
    return text[1:-1]


def fields(text):
    """`key: value, ...` as an ordered dict of strings."""
    out = {}
    for part in split_top(text, ","):
        key, value = part.split(":", 1)
        out[key.strip()] = value.strip()
    return out


def bound_spec(text):
    """`[soft] [lo, hi] [penalty(c1, c2)]` -> dict of expression strings."""
    soft = text.startswith("soft")
    if soft:
        text = text[4:].strip()
    end = text.index("]")
    lo, hi = split_top(text[1:end], ",")
    rest = text[end + 1:].strip()
    spec = {"lb": lo, "ub": hi, "soft": soft}
    if rest.startswith("penalty"):
        start = rest.index("(")
        depth, end = 0, start
        for end, ch in enumerate(rest[start:], start):
            depth += (ch == "(") - (ch == ")")
            if depth == 0:
                break
        spec["c1"], spec["c2"] = split_top(rest[start + 1:end], ",")
        rest = rest[end + 1:].strip()
    return spec, rest


def parse_ocp(path):
    """The subset of the DSL (docs/dsl.md) the instances use, as strings."""
    text = open(path).read()
    src = re.sub(r"//[^\n]*", "", text)
    f = fields(src)
    names = lambda key: split_top(inner(f[key], "[", "]"), ",") if key in f else []
    model = {"name": f["name"], "states": names("states"), "inputs": names("inputs"),
             "params": names("params"), "stage_params": names("stage_params")}
    dyn = {}
    for eq in split_top(inner(f["dynamics"], "{", "}"), ";"):
        lhs, rhs = eq.split("=", 1)
        dyn[re.fullmatch(r"\s*d\((\w+)\)/dt\s*", lhs).group(1)] = " ".join(rhs.split())
    model["dynamics"] = [{"state": s, "rhs": dyn[s]} for s in model["states"]]
    m = re.fullmatch(r"(euler|rk4)\((.*)\)", f["discretization"])
    model["discretisation"] = {"method": m.group(1), "step": m.group(2).strip()}
    model["N"] = int(f["horizon"])

    def output_list(body):
        out = []
        for o in split_top(inner(body, "[", "]"), ","):
            name, _, expr = o.partition("=")
            out.append({"name": name.strip(), "expr": " ".join((expr or name).split())})
        return out
    model["outputs"] = output_list(f["outputs"])
    term = fields(inner(f["terminal"], "{", "}")) if "terminal" in f else {}
    model["terminal_outputs"] = output_list(term["outputs"]) if "outputs" in term else model["outputs"]
    cost = fields(inner(f["cost"], "{", "}"))
    weights = lambda body: split_top(inner(body, "[", "]"), ",")
    model["Q"] = weights(cost["q"])
    model["R"] = weights(cost["r"])
    model["P"] = weights(term["p"]) if "p" in term else weights(cost.get("p", cost["q"]))
    model["u_ref"] = weights(cost["u_ref"]) if "u_ref" in cost else ["0.0"] * len(model["inputs"])
    model["input_bounds"], model["state_bounds"] = [], []
    bounded_from = None
    for name, value in fields(inner(f.get("bounds", "{}"), "{", "}")).items():
        spec, rest = bound_spec(value)
        if rest.startswith("from"):
            bounded_from = int(rest[4:])
        if name in model["inputs"]:
            model["input_bounds"].append(dict(input=name, **spec))
        else:
            model["state_bounds"].append(dict(state=name, **spec))
    model["bounded_from"] = bounded_from
    model["path_constraints"] = []
    for name, value in fields(inner(f.get("constraints", "{}"), "{", "}")).items():
        spec, rest = bound_spec(value)
        expr = rest[1:].strip()            # after "="
        stages = [1, "N"]
        m = re.search(r"\s+at\s+(\w+)(?:\.\.=(\w+))?$", expr)
        if m:
            expr = expr[:m.start()]
            lo = m.group(1)
            hi = m.group(2) or lo
            stages = [int(lo) if lo != "N" else "N", int(hi) if hi != "N" else "N"]
        model["path_constraints"].append(dict(name=name, expr=" ".join(expr.split()),
                                              stages=stages, **spec))
    return model, text


# --- the model in CasADi -----------------------------------------------------

FUNCS = {"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "sqrt": ca.sqrt, "exp": ca.exp,
         "powi": lambda a, n: a ** n}
FLOAT_FUNCS = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "sqrt": math.sqrt,
               "exp": math.exp, "powi": lambda a, n: a ** n}


def value(expr, params):
    """A set-up expression (weight, bound, step) at the parameters' values."""
    return float(eval(expr, {"__builtins__": {}}, dict(FLOAT_FUNCS, **params)))


class Model:
    """The declaration's functions for one set of parameter values."""

    def __init__(self, model, params):
        self.m, self.p = model, params
        nx, nu, nsp = len(model["states"]), len(model["inputs"]), len(model["stage_params"])
        self.nx, self.nu, self.nsp, self.N = nx, nu, nsp, model["N"]
        x, u, sp = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("sp", nsp)
        scope = dict(FUNCS, **params)
        scope.update({n: x[i] for i, n in enumerate(model["states"])})
        scope.update({n: u[i] for i, n in enumerate(model["inputs"])})
        scope.update({n: sp[i] for i, n in enumerate(model["stage_params"])})
        ev = lambda e: eval(e, {"__builtins__": {}}, scope) * ca.SX(1)
        f = ca.vertcat(*[ev(d["rhs"]) for d in model["dynamics"]])
        h = value(model["discretisation"]["step"], params)
        fc = ca.Function("f", [x, u, sp], [f])
        if model["discretisation"]["method"] == "euler":
            xn = x + h * f
        else:
            k1 = fc(x, u, sp)
            k2 = fc(x + h / 2 * k1, u, sp)
            k3 = fc(x + h / 2 * k2, u, sp)
            k4 = fc(x + h * k3, u, sp)
            xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.step = ca.Function("F", [x, u, sp], [xn])
        self.y = ca.Function("h", [x, u, sp], [ca.vertcat(*[ev(o["expr"]) for o in model["outputs"]])])
        yn = ca.vertcat(*[ev(o["expr"]) for o in model["terminal_outputs"]])
        if ca.depends_on(yn, ca.vertcat(u, sp)):
            raise ValueError("terminal outputs depend on x_N and the parameters only")
        self.yN = ca.Function("hN", [x], [yn])
        # The bounded rows, in the solver's order: state bounds, then path constraints.
        rows = [dict(name=b["state"], expr=b["state"], stages=[1, "N"], **{k: b[k] for k in b if k != "state"})
                for b in model["state_bounds"]] + model["path_constraints"]
        cexpr = [ev(r["expr"]) for r in rows]
        for r, c in zip(rows, cexpr):
            if ca.depends_on(c, ca.vertcat(u, sp)):
                raise ValueError(f"constraint {r['name']}: only constraints of states and "
                                 "parameters are in schema version 2")
        self.c = ca.Function("c", [x], [ca.vertcat(*cexpr)])
        first = model["bounded_from"] or self.first_bounded_stage(x, u, xn, cexpr)
        self.first_bounded_stage = first
        self.rows = []
        for r in rows:
            lo, hi = (self.N if s == "N" else s for s in r["stages"])
            self.rows.append({
                "name": r["name"], "lb": value(r["lb"], params), "ub": value(r["ub"], params),
                "soft": r["soft"],
                "c1": value(r["c1"], params) if r["soft"] else 0.0,
                "c2": value(r["c2"], params) if r["soft"] else 0.0,
                "first": max(lo, first), "last": hi})
        ev_p = lambda l: [value(e, params) for e in l]
        self.Q, self.R, self.P, self.u_ref = ev_p(model["Q"]), ev_p(model["R"]), ev_p(model["P"]), ev_p(model["u_ref"])
        self.u_lb, self.u_ub = [-math.inf] * nu, [math.inf] * nu
        for b in model["input_bounds"]:
            i = model["inputs"].index(b["input"])
            self.u_lb[i], self.u_ub[i] = value(b["lb"], params), value(b["ub"], params)

    def first_bounded_stage(self, x, u, xn, cexpr):
        """dsl/src/emit.rs's `relative_stage`: the first stage at which every
        bounded row depends on an input (structurally)."""
        ju = ca.jacobian(xn, u).sparsity()
        jx = ca.jacobian(xn, x).sparsity()
        nz = lambda sp_, i, j: sp_.has_nz(i, j)
        reach = [any(nz(ju, i, j) for j in range(self.nu)) for i in range(self.nx)]
        first = [None] * self.nx
        for k in range(1, self.N + 1):
            for i in range(self.nx):
                if reach[i] and first[i] is None:
                    first[i] = k
            reach = [any(reach[j] and nz(jx, i, j) for j in range(self.nx)) for i in range(self.nx)]
        stages = []
        for r, c in enumerate(cexpr):
            jc = ca.jacobian(c, x).sparsity()
            deps = [first[i] for i in range(self.nx) if jc.has_nz(0, i) and first[i] is not None]
            stages.append(min(deps) if deps else 1)
        return max(stages) if stages else 1

    def rollout(self, x0, u, stage):
        xs = [np.array(x0, dtype=float)]
        for k in range(self.N):
            xs.append(np.array(self.step(xs[-1], u[k], stage[k])).ravel())
        return np.array(xs)

    def cost(self, x0, u, ref, stage):
        """J of the inputs along their rollout, slacks at their optimum (the
        violation): the objective the dnmpc solver reports."""
        xs = self.rollout(x0, u, stage)
        j = 0.0
        for k in range(self.N):
            e = np.array(self.y(xs[k], u[k], stage[k])).ravel() - ref[k]
            j += float(np.dot(self.Q, e * e))
            du = np.array(u[k]) - self.u_ref
            j += float(np.dot(self.R, du * du))
        e = np.array(self.yN(xs[self.N])).ravel() - ref[self.N]
        j += float(np.dot(self.P, e * e))
        worst_hard = 0.0
        for k in range(self.N + 1):
            c = np.array(self.c(xs[k])).ravel()
            for r, row in enumerate(self.rows):
                if row["first"] <= k <= row["last"]:
                    v = max(row["lb"] - c[r], c[r] - row["ub"], 0.0)
                    if row["soft"]:
                        j += row["c1"] * v + row["c2"] * v * v
                    else:
                        worst_hard = max(worst_hard, v)
        return j, xs, worst_hard

    def solve(self, x0, ref, stage, u_guess):
        """Multiple shooting: x_0 .. x_N, u, one slack per soft row and stage."""
        N, nx, nu = self.N, self.nx, self.nu
        opti = ca.Opti()
        x, u = opti.variable(nx, N + 1), opti.variable(nu, N)
        soft = [(k, r) for k in range(N + 1) for r, row in enumerate(self.rows)
                if row["soft"] and row["first"] <= k <= row["last"]]
        sl = opti.variable(len(soft)) if soft else None
        opti.subject_to(x[:, 0] == x0)
        j = 0
        for k in range(N):
            opti.subject_to(x[:, k + 1] == self.step(x[:, k], u[:, k], stage[k]))
            e = self.y(x[:, k], u[:, k], stage[k]) - ref[k]
            du = u[:, k] - self.u_ref
            j += ca.dot(ca.DM(self.Q), e * e) + ca.dot(ca.DM(self.R), du * du)
            for i in range(nu):
                if math.isfinite(self.u_lb[i]):
                    opti.subject_to(u[i, k] >= self.u_lb[i])
                if math.isfinite(self.u_ub[i]):
                    opti.subject_to(u[i, k] <= self.u_ub[i])
        e = self.yN(x[:, N]) - ref[N]
        j += ca.dot(ca.DM(self.P), e * e)
        hard_g, soft_g = {}, {}
        for k in range(N + 1):
            c = self.c(x[:, k])
            for r, row in enumerate(self.rows):
                if not row["first"] <= k <= row["last"]:
                    continue
                if row["soft"]:
                    s = sl[soft.index((k, r))]
                    j += row["c1"] * s + row["c2"] * s ** 2
                    lo, hi = c[r] + s - row["lb"] >= 0, row["ub"] + s - c[r] >= 0
                    opti.subject_to(lo)
                    opti.subject_to(hi)
                    soft_g[(k, r)] = (lo, hi)
                else:
                    g = opti.bounded(row["lb"], c[r], row["ub"])
                    opti.subject_to(g)
                    hard_g[(k, r)] = g
        if soft:
            opti.subject_to(sl >= 0)
        opti.minimize(j)
        xs = self.rollout(x0, u_guess, stage)
        opti.set_initial(u, np.array(u_guess).T)
        opti.set_initial(x, xs.T)
        if soft:
            opti.set_initial(sl, 0.0)
        opti.solver("ipopt", {k: v for k, v in IPOPT.items() if not k.startswith("ipopt.")},
                    {k[6:]: v for k, v in IPOPT.items() if k.startswith("ipopt.")})
        t = time.time()
        sol = opti.solve()
        seconds = time.time() - t
        # Signed multipliers of the bounded rows per stage, CasADi's
        # convention (positive: upper bound active, negative: lower).
        lam = np.zeros((N + 1, len(self.rows)))
        for (k, r), g in hard_g.items():
            # Opti keeps lb <= g <= ub as two rows, each with a dual >= 0.
            d = np.array(sol.value(opti.dual(g))).ravel()
            lam[k, r] = d[-1] - d[0] if d.size == 2 else d[0]
        for (k, r), (lo, hi) in soft_g.items():
            lam[k, r] = float(sol.value(opti.dual(hi))) - float(sol.value(opti.dual(lo)))
        return sol, opti, x, u, j, seconds, lam


# --- writing the files ---------------------------------------------------------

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


def finite(v):
    """JSON has no infinity: an unbounded side is null."""
    if isinstance(v, list):
        return [finite(x) for x in v]
    return v if math.isfinite(v) else None


def references(row, N):
    """r_0 .. r_N: one row at every stage, or, for terminal outputs apart,
    `row = (r_k, r_N)`, r_N of their own count (the schema's last row)."""
    if isinstance(row, tuple):
        stage_row, terminal_row = row
        return [np.array(stage_row, dtype=float)] * N + [np.array(terminal_row, dtype=float)]
    return np.array([row] * (N + 1), dtype=float)


def instance(i, model, kind, params, x0, ref_of, starts=None):
    mo = Model(model, params)
    N = mo.N
    ref = references(ref_of(params), N)
    stage = [[] for _ in range(N)]
    # The generated solver's cold start: u_ref projected into the input box.
    guess = [[min(max(mo.u_ref[i], mo.u_lb[i]), mo.u_ub[i]) for i in range(mo.nu)] for _ in range(N)]
    sol, opti, x, u, j_sym, seconds, lam = mo.solve(x0, ref, stage, guess)
    st = opti.stats()
    uu = np.array(sol.value(u)).reshape(mo.nu, N).T
    j, xs, worst_hard = mo.cost(x0, uu, ref, stage)
    x_nlp = np.array(sol.value(x)).reshape(mo.nx, N + 1).T
    cs = np.array([np.array(mo.c(xs[k])).ravel() for k in range(N + 1)])
    active = {}
    for r, row in enumerate(mo.rows):
        ks = range(row["first"], row["last"] + 1)
        active[row["name"]] = {
            "lower": int(sum(cs[k, r] <= row["lb"] + 1e-7 for k in ks)),
            "upper": int(sum(cs[k, r] >= row["ub"] - 1e-7 for k in ks)),
            "violated": int(sum(max(row["lb"] - cs[k, r], cs[k, r] - row["ub"]) > 1e-9 for k in ks)),
        }
    print(f"{model['name']} {i}: {st['return_status']} after {st['iter_count']} iterations, "
          f"cost {j:.12g}")
    optima = []
    for start, guess_of in (starts or {}).items():
        s_, o_, _, u_, _, _, _ = mo.solve(x0, ref, stage, guess_of(N))
        u_ = np.array(s_.value(u_)).reshape(mo.nu, N).T
        j_, x_, _ = mo.cost(x0, u_, ref, stage)
        optima.append({"start": start, "status": o_.stats()["return_status"],
                       "iterations": o_.stats()["iter_count"], "cost": j_,
                       "u": u_.tolist(), "x": x_.tolist()})
        print(f"  from {start}: {optima[-1]['status']}, cost {j_:.12g}")
    return {
        "id": i, "kind": kind,
        "params": params,
        "x0": list(map(float, x0)),
        "ref": [list(map(float, r)) for r in ref],
        "stage": stage,
        "initial_guess": {"kind": "cold", "u": guess, "x": mo.rollout(x0, guess, stage).tolist()},
        "values": {
            "Q": mo.Q, "R": mo.R, "P": mo.P, "u_ref": mo.u_ref,
            "u_lb": finite(mo.u_lb), "u_ub": finite(mo.u_ub),
            "rows": [dict(r, lb=finite(r["lb"]), ub=finite(r["ub"])) for r in mo.rows],
        },
        "solution": {
            "cost": j,
            "cost_ipopt": float(sol.value(j_sym)),
            "u": uu.tolist(),
            "x": xs.tolist(),
            "max_abs_x_nlp_minus_rollout": float(np.max(np.abs(x_nlp - xs))),
            "max_hard_violation": worst_hard,
            "rows": cs.tolist(),
            "status": st["return_status"],
            "iterations": st["iter_count"],
            "seconds": seconds,
            "active": active,
            "multipliers": {"rows": lam.tolist()},
        },
        "local_optima": optima,
    }


def write(name, version):
    path = os.path.join(HERE, "models", f"{name}.ocp")
    model, text = parse_ocp(path)
    doc = {
        "name": name,
        "schema_version": 2,
        "generator": {
            "script": "tests/ocp/make_instances.py",
            "casadi": ca.__version__,
            "ipopt": version[0],
            "linear_solver": version[1],
            "ipopt_options": IPOPT,
            "transcription": "multiple shooting (x_0 .. x_N, u, a slack per soft row and stage as NLP variables)",
            "initial_guess": "the generated solver's cold start: u_k = u_ref projected into the input box, "
                             "x its rollout from x0, slacks 0",
        },
        "model": dict(model, declaration=f"tests/ocp/models/{name}.ocp", declaration_text=text,
                      cost="J = sum_{k=0}^{N-1} [ (y_k - r_k)' Q (y_k - r_k) + (u_k - u_ref)' R (u_k - u_ref) ]"
                           " + (y_N - r_N)' P (y_N - r_N) + sum over soft rows and their stages (c1 s + c2 s^2),"
                           " y_k = h(x_k, u_k, sp_k), y_N = h_N(x_N)"),
        "instances": [instance(i, model, *spec) for i, spec in enumerate(MODELS[name])],
    }
    doc["model"]["first_bounded_stage"] = Model(model, MODELS[name][0][1]).first_bounded_stage
    out = os.path.join(HERE, f"{name}.json")
    with open(out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"wrote {out}")


def main():
    names = sys.argv[1:] or list(MODELS)
    version = ipopt_version()
    for name in names:
        if name not in MODELS:
            sys.exit(f"unknown model {name}; expected one of {', '.join(MODELS)}")
        write(name, version)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Ipopt's references for the schema version 2 OCP instances (tests/ocp/README.md).

Each model is a DSL declaration `tests/ocp/models/<name>.ocp`, the one place
its dynamics, outputs and constraints are written: the Rust tests compile
the same files into solvers (tests/build.rs), and this script reads them,
evaluates their expressions with CasADi's symbols, states the discrete OCP
the generated solver solves (the declared Euler or RK4 step, the outputs'
least-squares cost, the input boxes and affine input rows, the path
constraints of the states, inputs and stage parameters on their stages,
hard or with slacks) as a multiple-shooting NLP, solves it with Ipopt from the
generated solver's cold start (u_k = u_ref in the input box, the states its
rollout, slacks 0) and writes `tests/ocp/<name>.json`.

Install and run (the Rust tests read the committed JSON and need no Python):

    pip install casadi          # 3.8.2 made the committed files (Ipopt 3.14.19, MUMPS)
    python3 tests/ocp/make_instances.py            # writes every tests/ocp/<name>.json
    python3 tests/ocp/make_instances.py keep_out   # one of them
    python3 tests/ocp/make_instances.py --sweep    # Ipopt's costs of the cold-start bench's
        # sweep of the swing-up (tests/benches/cold_start.rs, docs/benchmarks.md); writes nothing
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
# tests/src/lib.rs's `params()` (tests/tests/cart_pole_swingup.rs compares them).
SWING_UP = dict(mc=1.0, mp=0.1, l=0.5, g=9.81, ts=0.03, q_s=0.1, q_theta=0.1, q_v=0.01, q_omega=0.01,
                p_s=100.0, p_theta=1000.0, p_v=100.0, p_omega=100.0, r_F=0.01, F_max=10.0, s_max=0.5,
                c1=100.0, c2=100.0)
HANGING = [0.0, math.pi, 0.0, 0.0]     # at rest; theta = 0 is upright
POWER = dict(ts=0.1, kd=0.1, q=1.0, qv=0.01, rw=0.01, p_end=10.0, a_max=2.0, a_sum=2.5,
             thrust_max=5.0, kv=0.5, p_max=2.0, big=1e6, c1=10.0, c2=100.0)
# A ceiling rising from y0 by dy per stage.
CEILING = lambda y0, dy: lambda p, n: [[y0 + dy * k] for k in range(n)]
# An initial guess that starts a detour to one side (y) of the x axis.
DETOUR = lambda n, side: [[0.0, side if k < 3 else (-side if k < 6 else 0.0)] for k in range(n)]
MODELS = {
    "cart_pole_tip": [
        ("swing-up from hanging 0.1 rad off, at rest, 1.5 s (ts = 0.03), |F| <= 10, the tip to (0, l)",
         CART_POLE, [0.0, math.pi - 0.1, 0.0, 0.0], lambda p: [0.0, p["l"], 0.0, 0.0]),
        ("the same, the rail twice as long (|s| <= 1), the pole within 0.05 rad of upright from stage 46",
         dict(CART_POLE, s_max=1.0, cos_end=math.cos(0.05)), [0.0, math.pi - 0.1, 0.0, 0.0], lambda p: [0.0, p["l"], 0.0, 0.0]),
    ],
    "cart_pole_swing_up": [
        ("swing-up from hanging at rest, 1.5 s (ts = 0.03), |F| <= 10, |s| <= 0.5 soft",
         SWING_UP, HANGING, lambda p: [0.0] * 4),
        ("swing-up from hanging at rest, 1 s (ts = 0.02), |F| <= 20, |s| <= 1 soft",
         dict(SWING_UP, ts=0.02, F_max=20.0, s_max=1.0), HANGING, lambda p: [0.0] * 4),
    ],
    "keep_out": [
        ("from rest at the origin to (4, 0): past the soft disc, around the hard one",
         KEEP_OUT, [0.0, 0.0, 0.0, 0.0], lambda p: [4.0, 0.0, 0.0, 0.0],
         # Two routes: above the soft disc (Ipopt from the cold start) and below it.
         {"below the soft disc: ay = -1 for 3 stages, +1 for 3": lambda n: DETOUR(n, -1.0),
          "above the soft disc: ay = +1 for 3 stages, -1 for 3": lambda n: DETOUR(n, 1.0)},
         # From the same cold start Ipopt's route depends on its barrier: with
         # a small initial barrier or a quasi-Newton Hessian it goes below.
         {"same_start": {"mu_init = 1e-6": {"ipopt.mu_init": 1e-6},
                         "limited-memory Hessian": {"ipopt.hessian_approximation": "limited-memory"}},
          "iterates": True}),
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
    "power_limited": [
        # With p_max = 2 this start has several local optima (README.md); at
        # p_max = 3 the power bounds only the acceleration.
        ("from rest at the origin to (3, 1) under a rising ceiling, the power up to 3: the input box, "
         "the sum row, the power and the ceiling active",
         dict(POWER, p_max=3.0), [0.0, 0.0, 0.0, 0.0], lambda p: [3.0, 1.0, 0.0, 0.0], None,
         {"stage": CEILING(0.05, 0.04)}),
        ("moving at (1.5, 0) to (2, 0.5) under a low ceiling, braking; the thrust's soft bound cheaper "
         "(c1 = 1, c2 = 10) and lower",
         dict(POWER, c1=1.0, c2=10.0, thrust_max=3.0), [0.0, 0.0, 1.5, 0.0], lambda p: [2.0, 0.5, 0.0, 0.0],
         None, {"stage": CEILING(0.1, 0.02)}),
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
    """`[soft | off] [lo, hi] [penalty(c1, c2)]` -> dict of expression strings."""
    soft = text.startswith("soft")
    if soft:
        text = text[4:].strip()
    off = text.startswith("off")
    if off:
        text = text[3:].strip()
    end = text.index("]")
    lo, hi = split_top(text[1:end], ",")
    rest = text[end + 1:].strip()
    spec = {"lb": lo, "ub": hi, "soft": soft}
    if off:
        spec["off"] = True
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


def constraint_kind(model, expr):
    """How dsl/src/parse.rs sorts a `constraints` entry: "input" (affine in the
    inputs, of nothing else but set-up parameters), "mixed" (of an input),
    "stage" (of a stage parameter, no input) or "states"."""
    sym = {n: ca.SX.sym(n) for n in model["states"] + model["inputs"] + model["params"] + model["stage_params"]}
    e = eval(expr, {"__builtins__": {}}, dict(FUNCS, **sym)) * ca.SX(1)
    dep = lambda names: any(ca.depends_on(e, sym[n]) for n in names)
    u = ca.vertcat(*[sym[n] for n in model["inputs"]]) if model["inputs"] else None
    if dep(model["inputs"]):
        curved = ca.depends_on(ca.jacobian(e, u), u)
        if not curved and not dep(model["states"]) and not dep(model["stage_params"]):
            return "input"
        return "mixed"
    return "stage" if dep(model["stage_params"]) else "states"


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
    model["path_constraints"], model["input_constraints"] = [], []
    for name, value in fields(inner(f.get("constraints", "{}"), "{", "}")).items():
        spec, rest = bound_spec(value)
        expr = rest[1:].strip()            # after "="
        at = None
        m = re.search(r"\s+at\s+(\w+)(?:\.\.=(\w+))?$", expr)
        if m:
            expr = expr[:m.start()]
            at = [m.group(1), m.group(2) or m.group(1)]
        expr = " ".join(expr.split())
        kind = constraint_kind(model, expr)
        if kind == "input" and not spec["soft"] and at is None:
            # dsl/src/parse.rs: an affine row of the inputs, hard, every stage 0..N-1.
            model["input_constraints"].append(dict(name=name, expr=expr, lb=spec["lb"], ub=spec["ub"],
                                                   off=spec.get("off", False)))
            continue
        # A path constraint: of the states alone on 1..=N by default; of an
        # input (a mixed row) or a stage parameter on 0..=N-1.
        data = kind != "states"
        stage_of = lambda t: model["N"] if t == "N" else int(t)
        lo, hi = [stage_of(t) for t in at] if at else ([0, model["N"] - 1] if data else [1, model["N"]])
        spec.pop("off", None)
        model["path_constraints"].append(dict(name=name, expr=expr, stages=[lo, "N" if hi == model["N"] else hi],
                                              mixed=kind in ("input", "mixed"), **spec))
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
        self.c = ca.Function("c", [x, u, sp], [ca.vertcat(*cexpr)])
        plain = [c for r, c in zip(rows, cexpr) if not r.get("mixed")]
        first = model["bounded_from"] or self.first_bounded_stage(x, u, xn, plain)
        self.first_bounded_stage = first
        self.rows = []
        for r in rows:
            lo, hi = (self.N if s == "N" else s for s in r["stages"])
            self.rows.append({
                "name": r["name"], "lb": value(r["lb"], params), "ub": value(r["ub"], params),
                "soft": r["soft"],
                "c1": value(r["c1"], params) if r["soft"] else 0.0,
                "c2": value(r["c2"], params) if r["soft"] else 0.0,
                # solver.rs's `bound_on`: a mixed row on its stages alone.
                "mixed": bool(r.get("mixed")),
                "first": lo if r.get("mixed") else max(lo, first), "last": hi})
        # The affine input rows D u + e (stages 0..N-1, hard; `off`: unbounded).
        ics = model.get("input_constraints", [])
        icexpr = ca.vertcat(*[ev(r["expr"]) for r in ics]) if ics else ca.SX(0, 1)
        self.ic = ca.Function("ic", [u], [icexpr])
        d_ = ca.Function("D", [u], [ca.jacobian(icexpr, u)])(np.zeros(nu)) if ics else ca.DM(0, nu)
        e_ = self.ic(np.zeros(nu))
        self.input_rows = [{
            "name": r["name"],
            "lb": -math.inf if r["off"] else value(r["lb"], params),
            "ub": math.inf if r["off"] else value(r["ub"], params),
            "d": [float(d_[j, i]) for i in range(nu)], "e": float(e_[j])} for j, r in enumerate(ics)]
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
        for k in range(self.N):
            g = np.array(self.ic(u[k])).ravel()
            for r, row in enumerate(self.input_rows):
                worst_hard = max(worst_hard, row["lb"] - g[r], g[r] - row["ub"])
        for k in range(self.N + 1):
            kk = min(k, self.N - 1)     # at N the solver passes u_{N-1}, sp_{N-1}
            c = np.array(self.c(xs[k], u[kk], stage[kk])).ravel()
            for r, row in enumerate(self.rows):
                if row["first"] <= k <= row["last"]:
                    v = max(row["lb"] - c[r], c[r] - row["ub"], 0.0)
                    if row["soft"]:
                        j += row["c1"] * v + row["c2"] * v * v
                    else:
                        worst_hard = max(worst_hard, v)
        return j, xs, worst_hard

    def solve(self, x0, ref, stage, u_guess, options=None, record=None):
        """Multiple shooting: x_0 .. x_N, u, one slack per soft row and stage;
        `options` added to IPOPT's, Ipopt's inputs at every iteration appended
        to the list `record`."""
        N, nx, nu = self.N, self.nx, self.nu
        opti = ca.Opti()
        x, u = opti.variable(nx, N + 1), opti.variable(nu, N)
        soft = [(k, r) for k in range(N + 1) for r, row in enumerate(self.rows)
                if row["soft"] and row["first"] <= k <= row["last"]]
        sl = opti.variable(len(soft)) if soft else None
        opti.subject_to(x[:, 0] == x0)
        j = 0
        box_g, ic_g = {}, {}
        for k in range(N):
            opti.subject_to(x[:, k + 1] == self.step(x[:, k], u[:, k], stage[k]))
            e = self.y(x[:, k], u[:, k], stage[k]) - ref[k]
            du = u[:, k] - self.u_ref
            j += ca.dot(ca.DM(self.Q), e * e) + ca.dot(ca.DM(self.R), du * du)
            for i in range(nu):
                if math.isfinite(self.u_lb[i]):
                    g = u[i, k] >= self.u_lb[i]
                    opti.subject_to(g)
                    box_g[(k, i, -1)] = g
                if math.isfinite(self.u_ub[i]):
                    g = u[i, k] <= self.u_ub[i]
                    opti.subject_to(g)
                    box_g[(k, i, 1)] = g
            g_ic = self.ic(u[:, k])
            for i, row in enumerate(self.input_rows):
                if math.isfinite(row["lb"]) or math.isfinite(row["ub"]):
                    g = opti.bounded(row["lb"], g_ic[i], row["ub"])
                    opti.subject_to(g)
                    ic_g[(k, i)] = g
        e = self.yN(x[:, N]) - ref[N]
        j += ca.dot(ca.DM(self.P), e * e)
        hard_g, soft_g = {}, {}
        for k in range(N + 1):
            kk = min(k, N - 1)
            c = self.c(x[:, k], u[:, kk], stage[kk])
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
        opts = dict(IPOPT, **(options or {}))
        opti.solver("ipopt", {k: v for k, v in opts.items() if not k.startswith("ipopt.")},
                    {k[6:]: v for k, v in opts.items() if k.startswith("ipopt.")})
        if record is not None:
            opti.callback(lambda _: record.append(np.array(opti.debug.value(u)).reshape(nu, N).T.tolist()))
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
        lam_u = np.zeros((N, nu))
        for (k, i, sign), g in box_g.items():
            lam_u[k, i] += sign * float(sol.value(opti.dual(g)))
        lam_ic = np.zeros((N, len(self.input_rows)))
        for (k, i), g in ic_g.items():
            d = np.array(sol.value(opti.dual(g))).ravel()
            lam_ic[k, i] = d[-1] - d[0] if d.size == 2 else d[0]
        return sol, opti, x, u, j, seconds, {"rows": lam, "inputs": lam_u, "input_rows": lam_ic}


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


def instance(i, model, kind, params, x0, ref_of, starts=None, more=None):
    """One instance; `more` may hold "stage" (the stage parameters sp_0 ..
    sp_{N-1} as a function of the parameters and N), "same_start" (other
    Ipopt options, by name, run from the same cold start: where Ipopt's own
    route depends on them) and "iterates" (store Ipopt's inputs at every
    iteration of the cold-start solve)."""
    more = more or {}
    mo = Model(model, params)
    N = mo.N
    ref = references(ref_of(params), N)
    stage = more["stage"](params, N) if "stage" in more else [[] for _ in range(N)]
    # The generated solver's cold start: u_ref projected into the input box.
    guess = [[min(max(mo.u_ref[i], mo.u_lb[i]), mo.u_ub[i]) for i in range(mo.nu)] for _ in range(N)]
    iterates = [] if more.get("iterates") else None
    sol, opti, x, u, j_sym, seconds, lam = mo.solve(x0, ref, stage, guess, record=iterates)
    st = opti.stats()
    uu = np.array(sol.value(u)).reshape(mo.nu, N).T
    j, xs, worst_hard = mo.cost(x0, uu, ref, stage)
    x_nlp = np.array(sol.value(x)).reshape(mo.nx, N + 1).T
    cs = np.array([np.array(mo.c(xs[k], uu[min(k, N - 1)], stage[min(k, N - 1)])).ravel() for k in range(N + 1)])
    gs = np.array([np.array(mo.ic(uu[k])).ravel() for k in range(N)]).reshape(N, len(mo.input_rows))
    active = {}
    near = lambda v, lb, ub: {"lower": int(sum(x <= lb + 1e-7 for x in v)),
                              "upper": int(sum(x >= ub - 1e-7 for x in v)),
                              "violated": int(sum(max(lb - x, x - ub) > 1e-9 for x in v))}
    for r, row in enumerate(mo.rows):
        active[row["name"]] = near([cs[k, r] for k in range(row["first"], row["last"] + 1)], row["lb"], row["ub"])
    for r, row in enumerate(mo.input_rows):
        active[row["name"]] = near(gs[:, r], row["lb"], row["ub"])
    for c, name in enumerate(model["inputs"]):
        active[name] = near(uu[:, c], mo.u_lb[c], mo.u_ub[c])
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
    same_start = []
    for name, options in more.get("same_start", {}).items():
        s_, o_, _, u_, _, _, _ = mo.solve(x0, ref, stage, guess, options=options)
        u_ = np.array(s_.value(u_)).reshape(mo.nu, N).T
        j_, x_, _ = mo.cost(x0, u_, ref, stage)
        same_start.append({"name": name, "ipopt_options": options, "status": o_.stats()["return_status"],
                           "iterations": o_.stats()["iter_count"], "cost": j_,
                           "u": u_.tolist(), "x": x_.tolist()})
        print(f"  from the cold start, {name}: {same_start[-1]['status']}, cost {j_:.12g}")
    out = {
        "id": i, "kind": kind,
        "params": params,
        "x0": list(map(float, x0)),
        "ref": [list(map(float, r)) for r in ref],
        "stage": [list(map(float, s_)) for s_ in stage],
        "initial_guess": {"kind": "cold", "u": guess, "x": mo.rollout(x0, guess, stage).tolist()},
        "values": {
            "Q": mo.Q, "R": mo.R, "P": mo.P, "u_ref": mo.u_ref,
            "u_lb": finite(mo.u_lb), "u_ub": finite(mo.u_ub),
            "rows": [dict(r, lb=finite(r["lb"]), ub=finite(r["ub"])) for r in mo.rows],
            "input_rows": [dict(r, lb=finite(r["lb"]), ub=finite(r["ub"])) for r in mo.input_rows],
        },
        "solution": {
            "cost": j,
            "cost_ipopt": float(sol.value(j_sym)),
            "u": uu.tolist(),
            "x": xs.tolist(),
            "max_abs_x_nlp_minus_rollout": float(np.max(np.abs(x_nlp - xs))),
            "max_hard_violation": worst_hard,
            "rows": cs.tolist(),
            "input_rows": gs.tolist(),
            "status": st["return_status"],
            "iterations": st["iter_count"],
            "seconds": seconds,
            "active": active,
            "multipliers": {k: v.tolist() for k, v in lam.items()},
        },
        "local_optima": optima,
    }
    if same_start:
        out["same_start"] = same_start
    if iterates is not None:
        out["solution"]["iterates_u"] = iterates
    return out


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


# The cold-start bench's sweep of the swing-up (tests/benches/cold_start.rs,
# docs/benchmarks.md): (ts, F_max, s_max).
SWEEP = [(0.02, 15.0, 1.0), (0.02, 20.0, 1.0), (0.025, 15.0, 0.5), (0.03, 10.0, 0.5),
         (0.03, 10.0, 1.0), (0.03, 20.0, 0.5), (0.04, 10.0, 0.5), (0.04, 10.0, 1.0),
         (0.04, 20.0, 1.0)]


def sweep():
    """Prints Ipopt's costs of the sweep from the cold start (a Markdown table); writes nothing."""
    model, _ = parse_ocp(os.path.join(HERE, "models", "cart_pole_swing_up.ocp"))
    print("| ts | F_max | s_max | Ipopt status | iterations | cost |")
    print("| --- | --- | --- | --- | --- | --- |")
    for ts, f, sm in SWEEP:
        mo = Model(model, dict(SWING_UP, ts=ts, F_max=f, s_max=sm))
        ref, stage = np.zeros((mo.N + 1, 4)), [[] for _ in range(mo.N)]
        sol, opti, _, u, _, _, _ = mo.solve(HANGING, ref, stage, [[0.0]] * mo.N)
        j, _, _ = mo.cost(HANGING, np.array(sol.value(u)).reshape(1, mo.N).T, ref, stage)
        st = opti.stats()
        print(f"| {ts} | {f} | {sm} | {st['return_status']} | {st['iter_count']} | {j:.9f} |")


def main():
    if sys.argv[1:] == ["--sweep"]:
        return sweep()
    names = sys.argv[1:] or list(MODELS)
    version = ipopt_version()
    for name in names:
        if name not in MODELS:
            sys.exit(f"unknown model {name}; expected one of {', '.join(MODELS)}")
        write(name, version)


if __name__ == "__main__":
    main()

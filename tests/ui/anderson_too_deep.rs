// An Anderson acceleration deeper than the solver keeps (at most 4).
dnmpc_codegen_macro::ocp! {
    name: ZAgent,
    states: [z, W],
    inputs: [T],
    params: [g, m, Az, ts, q_z, p_z, r_T, T_min, T_max],
    dynamics: {
        d(z)/dt = W;
        d(W)/dt = -g + (T - Az * W) / m;
    },
    discretization: euler(ts),
    horizon: 40,
    anderson: 5,
    outputs: [z],
    cost: { q: [q_z], r: [r_T], p: [p_z] },
    bounds: { T: [T_min, T_max] },
}

fn main() {}

// `soft` on a constraint of the inputs only.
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
    outputs: [z],
    cost: { q: [q_z], r: [r_T], p: [p_z] },
    constraints: { thrust: soft [T_min, T_max] penalty(1.0, 1.0) = T / m },
}

fn main() {}

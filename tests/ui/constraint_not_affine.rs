// A constraint not affine in the inputs (`T * T`) is a path constraint: `off` is not for it.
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
    constraints: { power: off [T_min, T_max] = T * T / m },
}

fn main() {}

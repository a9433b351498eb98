// A cold start with its soft rows off for no QPs (1 to 1000; leave it out for none).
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
    soft_rows_after: 0,
    outputs: [z],
    cost: { q: [q_z], r: [r_T], p: [p_z] },
    bounds: { T: [T_min, T_max], z: soft [T_min, T_max] penalty(q_z, p_z) },
}

fn main() {}

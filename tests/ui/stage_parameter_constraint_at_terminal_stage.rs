// A constraint of a state and a stage parameter at the terminal stage, where there is none.
dnmpc_codegen_macro::ocp! {
    name: ZAgent,
    states: [z, W],
    inputs: [T],
    params: [g, m, Az, ts, q_z, p_z, r_T, T_min, T_max],
    stage_params: [w_ref],
    dynamics: {
        d(z)/dt = W;
        d(W)/dt = -g + (T - Az * W) / m;
    },
    discretization: euler(ts),
    horizon: 40,
    outputs: [z],
    cost: { q: [q_z], r: [r_T], p: [p_z] },
    constraints: { climb: [0.0, 1.0] = W - w_ref at N },
}

fn main() {}

//! `generated/` is what the generator renders from `generated/models/*.ocp`,
//! byte for byte. Run `cargo run --release -- codegen` after changing a
//! declaration or a template.

use std::path::PathBuf;

#[test]
fn generated_crate_matches_the_generator() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../generated");
    let files = dnmpc_dsl::render_tree(&dir).expect("the declarations render");
    let mut drifted = Vec::new();
    for (rel, text) in &files {
        let committed = std::fs::read_to_string(dir.join(rel)).unwrap_or_default();
        if &committed != text {
            drifted.push(rel.display().to_string());
        }
    }
    assert!(
        drifted.is_empty(),
        "generated/ differs from the generator in {drifted:?}: run `cargo run --release -- codegen`"
    );
    // One module per declaration, plus lib.rs.
    assert_eq!(files.len(), 9);
}

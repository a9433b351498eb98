//! Wraps each declaration `ocp/models/*.ocp` (the models of the schema
//! version 2 instances, `ocp/README.md`) in an `ocp!` call, all of them in
//! `OUT_DIR/ocp_models.rs`: the Rust tests include that file and
//! `ocp/make_instances.py` reads the same declarations. A mistake in one is
//! the macro's compile error, at its line in the copy.
use std::path::Path;

fn main() {
    // Read at run time: a build script compiled in another checkout (a
    // copied `target/`) must still read this one's declarations.
    let Ok(manifest) = std::env::var("CARGO_MANIFEST_DIR") else {
        fail("CARGO_MANIFEST_DIR is not set (run through cargo)")
    };
    let dir = Path::new(&manifest).join("ocp/models");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<_> = match std::fs::read_dir(&dir) {
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "ocp"))
            .collect(),
        Err(e) => fail(&format!("{}: {e}", dir.display())),
    };
    files.sort();
    let mut out = String::new();
    for path in files {
        println!("cargo:rerun-if-changed={}", path.display());
        match std::fs::read_to_string(&path) {
            Ok(source) => out.push_str(&format!(
                "// {}\ndnmpc_codegen_macro::ocp! {{\n{source}\n}}\n",
                path.display()
            )),
            Err(e) => fail(&format!("{}: {e}", path.display())),
        }
    }
    let Ok(out_dir) = std::env::var("OUT_DIR") else {
        fail("OUT_DIR is not set (run through cargo)")
    };
    let target = Path::new(&out_dir).join("ocp_models.rs");
    if let Err(e) = std::fs::write(&target, out) {
        fail(&format!("{}: {e}", target.display()));
    }
}

/// Stops the build with a one-line message.
fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1)
}

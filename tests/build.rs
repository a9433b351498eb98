//! Renders the declarations `ocp/models/*.ocp` (the models of the schema
//! version 2 instances, `ocp/README.md`) into `OUT_DIR/ocp_models.rs`, each as
//! the `ocp!` macro would expand it: the Rust tests and
//! `ocp/make_instances.py` read the same files.
use std::path::Path;

fn main() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("ocp/models");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| fail(&format!("{}: {e}", dir.display())))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ocp"))
        .collect();
    files.sort();
    let mut out = String::new();
    for path in files {
        println!("cargo:rerun-if-changed={}", path.display());
        let source = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| fail(&format!("{}: {e}", path.display())));
        let ocp = dnmpc_dsl::parse_str(&source).unwrap_or_else(|e| {
            let at = e.span().start();
            fail(&format!(
                "{}:{}:{}: {e}",
                path.display(),
                at.line,
                at.column + 1
            ))
        });
        let text =
            dnmpc_dsl::render(&ocp).unwrap_or_else(|e| fail(&format!("{}: {e}", path.display())));
        out.push_str(&format!(
            "/// The model of `ocp/models/{}`.\npub mod {} {{\n{text}\n}}\npub use {}::{};\n",
            path.file_name().unwrap_or_default().to_string_lossy(),
            ocp.module,
            ocp.module,
            ocp.name
        ));
    }
    let target = Path::new(&std::env::var("OUT_DIR").unwrap_or_else(|_| fail("OUT_DIR unset")))
        .join("ocp_models.rs");
    std::fs::write(&target, out).unwrap_or_else(|e| fail(&format!("{}: {e}", target.display())));
}

/// Stops the build with a one-line message.
fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1)
}

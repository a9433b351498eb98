//! `dnmpc codegen`: renders `generated/` from its declarations.
//!
//! The text written is exactly what the `ocp!` macro expands to (both call
//! [`dnmpc_dsl::render`]), formatted with rustfmt.

use std::path::Path;

/// What a `codegen` run found.
#[derive(Debug, Default)]
pub struct CodegenReport {
    /// Files rewritten because they differed (or were missing).
    pub changed: Vec<String>,
    /// Files already up to date.
    pub unchanged: Vec<String>,
}

/// Renders every declaration of `generated_dir/models` into
/// `generated_dir/src`. With `check`, writes nothing and reports the files
/// that would change. Each file is written under a temporary name and
/// renamed, so a failure never leaves half a file.
pub fn codegen(generated_dir: &Path, check: bool) -> Result<CodegenReport, String> {
    let files = dnmpc_dsl::render_tree(generated_dir)?;
    let mut report = CodegenReport::default();
    for (rel, text) in files {
        let path = generated_dir.join(&rel);
        let name = rel.display().to_string();
        let current = std::fs::read_to_string(&path).ok();
        if current.as_deref() == Some(text.as_str()) {
            report.unchanged.push(name);
            continue;
        }
        report.changed.push(name);
        if !check {
            let tmp = path.with_extension("rs.tmp");
            std::fs::write(&tmp, &text).map_err(|e| format!("{}: {e}", tmp.display()))?;
            std::fs::rename(&tmp, &path).map_err(|e| format!("{}: {e}", path.display()))?;
        }
    }
    Ok(report)
}

/// Arguments of `dnmpc codegen`.
#[derive(Debug, clap::Args)]
pub struct CodegenArgs {
    /// The `generated/` folder (its `models/*.ocp` are read, its `src/` written);
    /// default: `generated` in the current folder, else the one of this source tree.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<std::path::PathBuf>,
    /// Write nothing; exit with status 1 if a file would change.
    #[arg(long)]
    pub check: bool,
}

/// `dnmpc codegen`.
pub fn run(args: CodegenArgs) -> anyhow::Result<()> {
    let dir = args.dir.unwrap_or_else(|| {
        let here = std::path::PathBuf::from("generated");
        if here.join("models").is_dir() {
            here
        } else {
            std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../generated"))
        }
    });
    let report = codegen(&dir, args.check).map_err(|reason| crate::error::Error::Io {
        file: dir.clone(),
        reason,
    })?;
    for f in &report.changed {
        println!(
            "{} {}",
            if args.check { "would rewrite" } else { "wrote" },
            dir.join(f).display()
        );
    }
    println!(
        "{} file(s) up to date, {} {}",
        report.unchanged.len(),
        report.changed.len(),
        if args.check {
            "out of date"
        } else {
            "rewritten"
        }
    );
    if args.check && !report.changed.is_empty() {
        anyhow::bail!("generated/ is out of date: run `cargo run --release -- codegen`");
    }
    Ok(())
}

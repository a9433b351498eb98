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

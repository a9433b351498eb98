//! The runtime's module map: no import cycle between the modules of
//! `runtime/src` (one module per file), and every top-level module imports
//! only modules of the layers below its own, as ARCHITECTURE.md's section
//! "Inside the runtime" lists them.
//!
//! An import is a `use crate::...`, `use super::...` or `use self::...`
//! (braces expanded) or any `crate::...` / `super::...` path in the code
//! (comments and the `#[cfg(test)] mod tests` block left out), resolved to
//! the longest module path that names a file. A module declaring or
//! re-exporting its own children is not an import of them. These are the
//! rules of `shared/tools/modcycles.py`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

fn name(m: &[String]) -> String {
    if m.is_empty() {
        "(crate root)".into()
    } else {
        m.join("::")
    }
}

/// Every `.rs` file under `src`, by module path.
fn modules(src: &Path) -> BTreeMap<Module, PathBuf> {
    fn walk(dir: &Path, src: &Path, out: &mut BTreeMap<Module, PathBuf>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, src, out);
            } else if p.extension().is_some_and(|e| e == "rs") {
                let rel = p.strip_prefix(src).unwrap().with_extension("");
                let mut m: Module = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if matches!(m.last().map(String::as_str), Some("mod" | "lib" | "main")) {
                    m.pop();
                }
                out.insert(m, p);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(src, src, &mut out);
    out
}

/// The text without `//` comments and without the unit-test module.
fn code(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        out.push_str(line.find("//").map_or(line, |i| &line[..i]));
        out.push('\n');
    }
    let mut search = 0;
    while let Some(i) = out[search..].find("#[cfg(test)]") {
        let at = search + i;
        let rest = out[at + "#[cfg(test)]".len()..].trim_start();
        if rest.starts_with("mod tests") {
            out.truncate(at);
            break;
        }
        search = at + 1;
    }
    out
}

fn is_word(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// `a::{b, c::{d, e}}` as `a::b`, `a::c::d`, `a::c::e` (whitespace removed).
fn expand(tree: &str) -> Vec<String> {
    let Some(open) = tree.find('{') else {
        return vec![tree.to_string()];
    };
    let prefix = &tree[..open];
    let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[start..]);
    parts
        .into_iter()
        .filter(|p| !p.is_empty())
        .flat_map(|p| expand(p).into_iter().map(move |e| format!("{prefix}{e}")))
        .collect()
}

/// The paths a file names: its `use` trees and its `crate::`/`super::` paths.
fn paths(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let chars: Vec<(usize, char)> = code.char_indices().collect();
    for (k, &(i, _)) in chars.iter().enumerate() {
        let boundary = k == 0 || !is_word(chars[k - 1].1);
        if !boundary {
            continue;
        }
        let rest = &code[i..];
        if rest.starts_with("use") && rest[3..].starts_with(char::is_whitespace) {
            if let Some(end) = rest.find(';') {
                let tree: String = rest[3..end]
                    .chars()
                    .filter(|c| !c.is_whitespace())
                    .collect();
                out.extend(expand(&tree));
            }
        } else if rest.starts_with("crate::") || rest.starts_with("super::") {
            let len = rest
                .find(|c: char| !(is_word(c) || c == ':'))
                .unwrap_or(rest.len());
            let chain = rest[..len].trim_end_matches(':');
            if chain.contains("::") {
                out.push(chain.to_string());
            }
        }
    }
    out
}

/// The modules each module imports.
fn graph(src: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let mods = modules(src);
    let mut g = BTreeMap::new();
    for (m, file) in &mods {
        let text = std::fs::read_to_string(file).unwrap();
        let mut targets = BTreeSet::new();
        for p in paths(&code(&text)) {
            let segs: Vec<&str> = p.split("::").filter(|s| !s.is_empty()).collect();
            let mut path: Module = match segs.first() {
                Some(&"crate") => segs[1..].iter().map(|s| s.to_string()).collect(),
                Some(&"super") => {
                    let ups = segs.iter().take_while(|s| **s == "super").count();
                    let mut base = m[..m.len().saturating_sub(ups)].to_vec();
                    base.extend(segs[ups..].iter().map(|s| s.to_string()));
                    base
                }
                Some(&"self") => {
                    let mut base = m.clone();
                    base.extend(segs[1..].iter().map(|s| s.to_string()));
                    base
                }
                _ => continue,
            };
            while !path.is_empty() && !mods.contains_key(&path) {
                path.pop();
            }
            if path.is_empty() || path == *m || path.starts_with(m) {
                continue;
            }
            targets.insert(path);
        }
        g.insert(m.clone(), targets);
    }
    g
}

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// A cycle through the graph, if any, as the modules along it.
fn find_cycle(g: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    fn visit(
        v: &Module,
        g: &BTreeMap<Module, BTreeSet<Module>>,
        state: &mut BTreeMap<Module, u8>,
        stack: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
        state.insert(v.clone(), 1);
        stack.push(v.clone());
        for w in g.get(v).into_iter().flatten() {
            match state.get(w).copied().unwrap_or(0) {
                0 => {
                    if let Some(c) = visit(w, g, state, stack) {
                        return Some(c);
                    }
                }
                1 => {
                    let from = stack.iter().position(|x| x == w).unwrap();
                    let mut c = stack[from..].to_vec();
                    c.push(w.clone());
                    return Some(c);
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(v.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for v in g.keys() {
        if state.get(v).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(v, g, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// The layers of ARCHITECTURE.md's "Inside the runtime", bottom first: the
/// first `text` block of that section, one layer per line, top layer first.
fn layers() -> Vec<Vec<String>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../ARCHITECTURE.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let section = text
        .split("\n## ")
        .find(|s| s.starts_with("Inside the runtime"))
        .expect("ARCHITECTURE.md has a section \"Inside the runtime\"");
    let block = section
        .split("```text\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("the section \"Inside the runtime\" has a ```text block of layers");
    let mut layers: Vec<Vec<String>> = block
        .lines()
        .map(|l| l.split_whitespace().map(String::from).collect::<Vec<_>>())
        .filter(|l| !l.is_empty())
        .collect();
    layers.reverse();
    layers
}

#[test]
fn no_import_cycle_between_runtime_modules() {
    let g = graph(&src_dir());
    assert!(g.len() > 20, "found only {} modules", g.len());
    if let Some(c) = find_cycle(&g) {
        let names: Vec<String> = c.iter().map(|m| name(m)).collect();
        panic!("import cycle in runtime/src: {}", names.join(" -> "));
    }
}

#[test]
fn every_module_imports_only_lower_layers() {
    let layers = layers();
    let layer_of = |top: &str| layers.iter().position(|l| l.iter().any(|m| m == top));
    let g = graph(&src_dir());
    let mut wrong = Vec::new();
    for (m, targets) in &g {
        let Some(top) = m.first() else { continue };
        let Some(lm) = layer_of(top) else {
            wrong.push(format!("{top} is not in ARCHITECTURE.md's module map"));
            continue;
        };
        for t in targets {
            let tt = &t[0];
            if tt == top {
                continue;
            }
            match layer_of(tt) {
                Some(lt) if lt < lm => {}
                _ => wrong.push(format!(
                    "{} imports {}, which is not in a layer below {top}'s",
                    name(m),
                    name(t)
                )),
            }
        }
    }
    wrong.dedup();
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_parser_sees_imports_and_cycles() {
    assert_eq!(
        expand("crate::a::{b,c::{d,e}}"),
        ["crate::a::b", "crate::a::c::d", "crate::a::c::e"]
    );
    let p = paths(&code(
        "use super::{x, y::Z};\n// crate::ignored\nfn f() { $crate::m::n!(); crate::k::f() }\n#[cfg(test)]\nmod tests { use crate::t; }\n",
    ));
    assert_eq!(p, ["super::x", "super::y::Z", "crate::m::n", "crate::k::f"]);
    let m = |s: &str| -> Module { s.split("::").map(String::from).collect() };
    let mut g = BTreeMap::new();
    g.insert(m("a"), BTreeSet::from([m("b")]));
    g.insert(m("b"), BTreeSet::from([m("c")]));
    g.insert(m("c"), BTreeSet::from([m("a")]));
    assert_eq!(find_cycle(&g).map(|c| c.len()), Some(4));
    g.insert(m("c"), BTreeSet::new());
    assert_eq!(find_cycle(&g), None);
}

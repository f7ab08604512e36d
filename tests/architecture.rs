//! Issue 9: the library's module graph has no cycles (no module imports a module that imports
//! it back, directly or through others), and the library proper uses no CLI crate.
//!
//! The graph is read from the sources: every `crate::a::b` path (and `super::` in a
//! submodule) outside `#[cfg(test)] mod tests` and comments is an edge to the longest module
//! it names. A parent and its own submodules are one unit (a `mod` declaration is not an
//! import).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module path (`plant::motor`, `sim`) → source without its test module and comments.
fn modules() -> BTreeMap<String, String> {
    fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    walk(&root, &mut files);
    let mut mods = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&root).unwrap().with_extension("");
        let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
        if parts == ["main"] || parts == ["lib"] {
            continue;
        }
        if parts.last().is_some_and(|p| p == "mod") {
            parts.pop();
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let code = text.split("#[cfg(test)]\nmod tests").next().unwrap();
        let code = code.split("#[cfg(test)]\npub(crate) mod test_support").next().unwrap();
        let code: String = code
            .lines()
            .map(|l| l.split("//").next().unwrap())
            .collect::<Vec<_>>()
            .join("\n");
        mods.insert(parts.join("::"), code);
    }
    mods
}

/// Identifier paths after `prefix` in `code` (e.g. `crate::` → `plant::motor::Motor`).
fn paths_after<'a>(code: &'a str, prefix: &str) -> Vec<&'a str> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before_ok = rest[..i]
            .chars()
            .next_back()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
        let tail = &rest[i + prefix.len()..];
        let end = tail
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == ':'))
            .unwrap_or(tail.len());
        if before_ok {
            out.push(tail[..end].trim_end_matches(':'));
        }
        rest = &tail[end..];
    }
    out
}

/// The top-level module of a module path.
fn top(m: &str) -> &str {
    m.split("::").next().unwrap()
}

/// Top-level module → the top-level modules it imports.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let mods = modules();
    let names: BTreeSet<&str> = mods.keys().map(|k| k.as_str()).collect();
    let resolve = |path: &str| -> Option<String> {
        let segs: Vec<&str> = path.split("::").collect();
        (1..=segs.len())
            .rev()
            .map(|k| segs[..k].join("::"))
            .find(|c| names.contains(c.as_str()))
    };
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, code) in &mods {
        let mut targets: Vec<String> = paths_after(code, "crate::").into_iter().filter_map(&resolve).collect();
        let parent = m.rsplit_once("::").map(|(p, _)| p.to_string());
        if let Some(parent) = &parent {
            for p in paths_after(code, "super::") {
                targets.push(resolve(&format!("{parent}::{p}")).unwrap_or_else(|| parent.clone()));
            }
        }
        let entry = g.entry(top(m).to_string()).or_default();
        for t in targets {
            if top(&t) != top(m) {
                entry.insert(top(&t).to_string());
            }
        }
    }
    g
}

#[test]
fn the_module_graph_has_no_cycles() {
    let g = graph();
    assert!(g.len() > 15, "found only {} modules: {:?}", g.len(), g.keys());
    assert!(
        g["sim"].contains("plant") && g["strategy"].contains("vehicle_model"),
        "{g:?}"
    );
    // Depth-first search for a back edge; report the cycle.
    fn visit<'a>(
        n: &'a str,
        g: &'a BTreeMap<String, BTreeSet<String>>,
        stack: &mut Vec<&'a str>,
        done: &mut BTreeSet<&'a str>,
    ) -> Option<Vec<String>> {
        if let Some(i) = stack.iter().position(|s| *s == n) {
            return Some(
                stack[i..]
                    .iter()
                    .map(|s| s.to_string())
                    .chain([n.to_string()])
                    .collect(),
            );
        }
        if !done.insert(n) {
            return None;
        }
        stack.push(n);
        for m in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, g, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        None
    }
    let mut done = BTreeSet::new();
    for n in g.keys() {
        if let Some(cycle) = visit(n, &g, &mut Vec::new(), &mut done) {
            panic!("import cycle: {}", cycle.join(" → "));
        }
    }
}

#[test]
fn the_plant_knows_nothing_of_strategies_or_the_loop() {
    let g = graph();
    for forbidden in ["strategy", "sim", "ecu", "supervisor", "optimizer", "metrics", "report"] {
        assert!(
            !g["plant"].contains(forbidden),
            "plant imports {forbidden}: {:?}",
            g["plant"]
        );
    }
    let mods = modules();
    for forbidden in ["plant", "sim"] {
        let uses: Vec<&str> = mods
            .iter()
            .filter(|(m, _)| top(m) == "strategy")
            .flat_map(|(_, code)| paths_after(code, "crate::"))
            .filter(|p| top(p) == forbidden && !p.starts_with("plant::tire"))
            .collect();
        assert!(uses.is_empty(), "strategies use {forbidden}: {uses:?}");
    }
}

#[test]
fn the_library_uses_no_cli_crate_outside_the_cli_feature() {
    // The command-line module itself exists only with the feature.
    let lib = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/src/lib.rs")).unwrap();
    assert!(
        lib.contains("#[cfg(feature = \"cli\")]\npub mod cli;"),
        "src/lib.rs must declare `pub mod cli;` under #[cfg(feature = \"cli\")]"
    );
    for (m, code) in modules() {
        if top(&m) == "cli" {
            continue;
        }
        for (i, line) in code.lines().enumerate() {
            for krate in ["clap::", "indicatif::"] {
                if line.contains(krate) {
                    assert!(
                        line.contains("cfg_attr(feature = \"cli\""),
                        "src/{m}: line {} uses {krate} outside the cli feature: {line}",
                        i + 1
                    );
                }
            }
        }
    }
}

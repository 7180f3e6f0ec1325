//! No import cycles among the Rust modules of the core crate and of the binding
//! (docs/architecture.md, "Layers"). The test reads the sources: every path of a `use`
//! statement and every `crate::`/`super::`/`self::` path in the code (tests excluded) is an
//! edge from the file it is written in to the file that defines the item, with re-exports
//! (`pub use child::Item` in a `mod.rs`) followed to the defining file. A file reading its
//! own parent module's items is the module tree, not an import, and is not an edge.
//! Two graphs must be acyclic: the files, and the top-level modules of each crate (a
//! folder such as `planning/` counted as one).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type ModPath = Vec<String>;

struct Module {
    file: PathBuf,
    /// The code without comments, strings and `#[cfg(test)]` modules.
    code: String,
}

/// Remove comments and the contents of string and char literals (kept as `""`), so that
/// paths in documentation or messages are not read as imports.
fn strip(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            i += 2;
            while i < b.len() && !b[i..].starts_with(b"*/") {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'r' && (b[i..].starts_with(b"r\"") || b[i..].starts_with(b"r#")) {
            let hashes = b[i + 1..].iter().take_while(|&&c| c == b'#').count();
            if b.get(i + 1 + hashes) != Some(&b'"') {
                out.push('r');
                i += 1;
                continue;
            }
            i += 2 + hashes;
            let end: Vec<u8> = std::iter::once(b'"')
                .chain(std::iter::repeat_n(b'#', hashes))
                .collect();
            while i < b.len() && !b[i..].starts_with(&end) {
                i += 1;
            }
            i += end.len();
            out.push_str("\"\"");
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && i + 2 < b.len() && (b[i + 2] == b'\'' || b[i + 1] == b'\\') {
            // A char literal ('x', '\n'), not a lifetime.
            i += 1;
            while i < b.len() && b[i] != b'\'' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("' '");
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// Drop every `#[cfg(test)]` item (a `mod tests { ... }` block or a `mod tests;` line).
fn drop_tests(code: &str) -> String {
    let mut out = String::new();
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let after = &rest[at + "#[cfg(test)]".len()..];
        let semi = after.find(';').unwrap_or(after.len());
        let brace = after.find('{').unwrap_or(after.len());
        if semi < brace {
            rest = &after[(semi + 1).min(after.len())..];
            continue;
        }
        let mut depth = 0usize;
        let mut end = after.len();
        for (k, c) in after.char_indices().skip(brace) {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = k + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        rest = &after[end..];
    }
    out.push_str(rest);
    out
}

/// The crate's modules by path (`lib.rs`: the empty path; `a/mod.rs` and `a.rs`: `[a]`).
/// Test modules (files named `tests.rs`, modules declared under `#[cfg(test)]`) are left
/// out.
fn modules(src: &Path) -> BTreeMap<ModPath, Module> {
    fn walk(
        dir: &Path,
        prefix: &ModPath,
        out: &mut BTreeMap<ModPath, Module>,
        tests: &mut BTreeSet<ModPath>,
    ) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            if p.is_dir() {
                let mut sub = prefix.clone();
                sub.push(name);
                walk(&p, &sub, out, tests);
            } else if let Some(stem) = name.strip_suffix(".rs") {
                if stem == "tests" {
                    continue;
                }
                let mut path = prefix.clone();
                if stem != "mod" && stem != "lib" {
                    path.push(stem.to_string());
                }
                let text = strip(&std::fs::read_to_string(&p).unwrap());
                for name in test_modules(&text) {
                    let mut t = path.clone();
                    t.push(name);
                    tests.insert(t);
                }
                let code = drop_tests(&text);
                out.insert(path, Module { file: p, code });
            }
        }
    }
    let mut out = BTreeMap::new();
    let mut tests = BTreeSet::new();
    walk(src, &Vec::new(), &mut out, &mut tests);
    out.retain(|m, _| !tests.iter().any(|t| m.starts_with(t)));
    out
}

/// The modules a file declares under `#[cfg(test)]` (`#[cfg(test)] pub(crate) mod x;`).
fn test_modules(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (at, _) in code.match_indices("#[cfg(test)]") {
        let rest = code[at + "#[cfg(test)]".len()..].trim_start();
        let rest = rest.strip_prefix("pub").map_or(rest, |r| {
            let r = r.trim_start();
            match r.strip_prefix('(') {
                Some(r) => r.split_once(')').map_or(r, |x| x.1),
                None => r,
            }
        });
        if let Some(r) = rest.trim_start().strip_prefix("mod ") {
            let name: String = r
                .trim_start()
                .chars()
                .take_while(|&c| is_ident(c))
                .collect();
            out.push(name);
        }
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Expand a use tree (`a::{b, c::{d as e, self}}`) into its paths.
fn expand_use(tree: &str) -> Vec<Vec<String>> {
    // One space between words (`a as b`), none around `::`, braces and commas.
    let words: Vec<&str> = tree.split_whitespace().collect();
    let mut tree = words.join(" ");
    for sep in ["::", "{", "}", ","] {
        tree = tree
            .replace(&format!(" {sep}"), sep)
            .replace(&format!("{sep} "), sep);
    }
    let mut out = Vec::new();
    fn go(prefix: &[String], s: &str, out: &mut Vec<Vec<String>>) {
        // Split `s` at top-level commas.
        let mut parts = Vec::new();
        let (mut depth, mut start) = (0, 0);
        for (i, c) in s.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    parts.push(&s[start..i]);
                    start = i + 1;
                }
                _ => {}
            }
        }
        parts.push(&s[start..]);
        for part in parts.into_iter().filter(|p| !p.is_empty()) {
            let mut path = prefix.to_vec();
            let mut rest = part;
            loop {
                if let Some(inner) = rest.strip_prefix('{') {
                    go(&path, inner.strip_suffix('}').unwrap_or(inner), out);
                    break;
                }
                let (seg, tail) = match rest.find("::") {
                    Some(k) => (&rest[..k], Some(&rest[k + 2..])),
                    None => (rest, None),
                };
                // `name as alias`: the name.
                let seg = seg
                    .split(|c: char| !is_ident(c) && c != '*')
                    .next()
                    .unwrap_or("");
                if seg != "self" && !seg.is_empty() {
                    path.push(seg.to_string());
                }
                match tail {
                    Some(t) => rest = t,
                    None => {
                        out.push(path);
                        break;
                    }
                }
            }
        }
    }
    go(&[], &tree, &mut out);
    out
}

/// Every path the code names from `crate`, `super` or `self`: the use trees and the paths
/// written inline. Each as (is a `pub use`, the path's segments).
fn paths(code: &str) -> Vec<(bool, Vec<String>)> {
    let mut out = Vec::new();
    let mut rest = code;
    // `use` statements (their trees may span lines).
    while let Some(k) = rest.find("use ") {
        let before = &rest[..k];
        let word_start = before.chars().last().is_none_or(|c| !is_ident(c));
        let after = &rest[k + 4..];
        let end = after.find(';').unwrap_or(after.len());
        if word_start {
            let public = before.trim_end().ends_with("pub") || before.trim_end().ends_with(')');
            for p in expand_use(&after[..end]) {
                out.push((public, p));
            }
            rest = &after[end..];
        } else {
            rest = after;
        }
    }
    // Inline paths: `crate::a::b`, `super::x`.
    for start in ["crate::", "super::", "self::"] {
        let mut from = 0;
        while let Some(k) = code[from..].find(start) {
            let at = from + k;
            from = at + start.len();
            if code[..at].chars().last().is_some_and(is_ident) {
                continue;
            }
            let line_start = code[..at].rfind(['\n', ';']).map_or(0, |x| x + 1);
            if code[line_start..at].trim_start().starts_with("use ")
                || code[line_start..at].contains("use ")
            {
                continue; // read with the use statements
            }
            let mut segs = Vec::new();
            let mut s = &code[at..];
            loop {
                let n = s.chars().take_while(|&c| is_ident(c)).count();
                if n == 0 {
                    break;
                }
                segs.push(s[..n].to_string());
                s = &s[n..];
                match s.strip_prefix("::") {
                    Some(t) => s = t,
                    None => break,
                }
            }
            out.push((false, segs));
        }
    }
    out
}

struct Graph {
    mods: BTreeMap<ModPath, Module>,
}

impl Graph {
    /// The module defining what `path` (written in module `at`) names.
    fn resolve(&self, at: &ModPath, path: &[String], seen: usize) -> Option<ModPath> {
        let mut cur: ModPath = match path.first().map(String::as_str) {
            Some("crate") => Vec::new(),
            Some("super") => at[..at.len().checked_sub(1)?].to_vec(),
            Some("self") => at.clone(),
            _ => {
                // A relative path: a child module of `at` (`use search::best_action`).
                let mut p = at.clone();
                p.push(path.first()?.clone());
                if !self.mods.contains_key(&p) {
                    return None;
                }
                at.clone()
            }
        };
        let mut segs = &path[if matches!(path[0].as_str(), "crate" | "super" | "self") {
            1
        } else {
            0
        }..];
        while segs.first().map(String::as_str) == Some("super") {
            cur.pop();
            segs = &segs[1..];
        }
        for seg in segs {
            let mut child = cur.clone();
            child.push(seg.clone());
            if self.mods.contains_key(&child) {
                cur = child;
                continue;
            }
            // An item of `cur`: follow a re-export of it to its defining module.
            if seen < 8 && seg != "*" {
                for (public, p) in paths(&self.mods[&cur].code) {
                    if public && p.last() == Some(seg) && p.len() > 1 {
                        if let Some(m) = self.resolve(&cur, &p, seen + 1) {
                            return Some(m);
                        }
                    }
                }
            }
            return Some(cur);
        }
        Some(cur)
    }

    /// Edges between files: from each module to the modules it imports from, less its own
    /// ancestors.
    fn edges(&self) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
        let mut out: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
        for (m, module) in &self.mods {
            let entry = out.entry(m.clone()).or_default();
            for (_, p) in paths(&module.code) {
                if p.is_empty() {
                    continue;
                }
                if let Some(t) = self.resolve(m, &p, 0) {
                    if &t != m && !m.starts_with(&t) {
                        entry.insert(t);
                    }
                }
            }
        }
        out
    }
}

/// The groups of nodes that reach each other (the strongly connected components with more
/// than one node), each sorted: every one holds at least one cycle.
fn cycles<N: Ord + Clone>(edges: &BTreeMap<N, BTreeSet<N>>) -> Vec<Vec<N>> {
    let reach = |from: &N| {
        let mut seen = BTreeSet::new();
        let mut todo = vec![from.clone()];
        while let Some(n) = todo.pop() {
            for m in edges.get(&n).into_iter().flatten() {
                if seen.insert(m.clone()) {
                    todo.push(m.clone());
                }
            }
        }
        seen
    };
    let reached: BTreeMap<N, BTreeSet<N>> = edges.keys().map(|n| (n.clone(), reach(n))).collect();
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for n in edges.keys() {
        if done.contains(n) || !reached[n].contains(n) {
            continue;
        }
        let group: Vec<N> = reached[n]
            .iter()
            .filter(|m| reached.get(*m).is_some_and(|r| r.contains(n)))
            .cloned()
            .collect();
        done.extend(group.iter().cloned());
        out.push(group);
    }
    out
}

fn show(m: &ModPath) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

/// The cycles of one crate's file graph and top-level graph, as messages.
fn cycles_of(src: &Path) -> Vec<String> {
    let g = Graph { mods: modules(src) };
    let edges = g.edges();
    let mut problems = Vec::new();
    for group in cycles(&edges) {
        let files: Vec<String> = group
            .iter()
            .map(|m| {
                let f = &g.mods[m].file;
                let inside: Vec<String> = edges[m]
                    .iter()
                    .filter(|t| group.contains(t))
                    .map(show)
                    .collect();
                format!(
                    "{} ({}) imports {}",
                    show(m),
                    f.strip_prefix(src).unwrap_or(f).display(),
                    inside.join(", ")
                )
            })
            .collect();
        problems.push(format!("modules in a cycle: {}", files.join("; ")));
    }
    let mut top: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, ts) in &edges {
        let from = m.first().cloned().unwrap_or_else(|| "crate".into());
        let entry = top.entry(from.clone()).or_default();
        for t in ts {
            let to = t.first().cloned().unwrap_or_else(|| "crate".into());
            if to != from && to != "crate" {
                entry.insert(to);
            }
        }
    }
    for group in cycles(&top) {
        let parts: Vec<String> = group
            .iter()
            .map(|m| {
                let inside: Vec<&String> = top[m].iter().filter(|t| group.contains(t)).collect();
                format!("{m} imports {inside:?}")
            })
            .collect();
        problems.push(format!(
            "top-level modules in a cycle: {}",
            parts.join("; ")
        ));
    }
    problems
}

fn crate_src(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(name)
        .join("src")
}

#[test]
fn the_core_and_the_binding_have_no_module_cycles() {
    let mut problems = Vec::new();
    for name in ["core", "py"] {
        let src = crate_src(name);
        problems.extend(
            cycles_of(&src)
                .into_iter()
                .map(|p| format!("crates/{name}: {p}")),
        );
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

/// The reader finds a cycle it is shown, through a re-export and a `super::` path, and
/// passes the same files once the cycle is broken.
#[test]
fn a_cycle_through_a_reexport_is_found() {
    let dir = std::env::temp_dir().join(format!("adacorl-cycles-{}", std::process::id()));
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("a")).unwrap();
    let write = |p: &str, s: &str| std::fs::write(src.join(p), s).unwrap();
    write(
        "lib.rs",
        "mod a;\nmod b;\n#[cfg(test)]\npub(crate) mod fixture;\n",
    );
    write("fixture.rs", "use crate::a::Thing;\nuse crate::b::f;\n");
    write("a/mod.rs", "mod x;\nmod y;\npub use x::{Thing, Other};\n");
    write(
        "a/x.rs",
        "// use crate::b::Gone; (a comment)\npub struct Thing;\npub struct Other;\n",
    );
    write(
        "a/y.rs",
        "use super::x::Thing;\nfn f() -> Thing { Thing }\n",
    );
    write(
        "b.rs",
        "use crate::a::Thing;\n#[cfg(test)]\nmod tests {\n    use crate::a::Other;\n}\n",
    );
    assert!(cycles_of(&src).is_empty(), "{:?}", cycles_of(&src));
    // x now reads b, which reads x's Thing through a's re-export: a cycle of files (and
    // of the top-level modules a and b).
    write(
        "a/x.rs",
        "pub struct Thing;\npub struct Other;\nfn g() { let _ = crate::b::f; }\n",
    );
    write("b.rs", "use crate::a::{Thing};\npub fn f() {}\n");
    let found = cycles_of(&src);
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(
        found[0].contains("a::x (a/x.rs) imports b; b (b.rs) imports a::x"),
        "{found:?}"
    );
    assert!(
        found[1].contains(r#"a imports ["b"]; b imports ["a"]"#),
        "{found:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

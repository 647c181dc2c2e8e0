//! The module structure: no import loops. Within every folder of `src/`
//! (the crate root included), the modules that sit side by side must use
//! each other without a cycle, so that each can be read, tested and changed
//! starting from the leaves (`io`, `record`, `physics`, `spheres`, `error`
//! at the top). The edges come from the source itself: every `crate::…` and
//! `super::…` path outside `#[cfg(test)]` code, resolved to the modules it
//! names; a cycle fails with the files that make each of its edges.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module's path from the crate root, e.g. ["engine", "gpu", "buffers"].
type ModulePath = Vec<String>;

fn source_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            source_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn module_of(src: &Path, file: &Path) -> ModulePath {
    let relative = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: ModulePath = relative
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

fn is_module(src: &Path, path: &[String]) -> bool {
    let joined: PathBuf = path.iter().collect();
    src.join(&joined).with_extension("rs").is_file() || src.join(&joined).join("mod.rs").is_file()
}

/// The longest prefix of `path` that names a module.
fn module_prefix(src: &Path, path: &[String]) -> ModulePath {
    let mut longest = Vec::new();
    for n in 1..=path.len() {
        if is_module(src, &path[..n]) {
            longest = path[..n].to_vec();
        } else {
            break;
        }
    }
    longest
}

/// The source without comments, which may mention paths they do not use,
/// and without its `#[cfg(test)]` items (each skipped to its closing brace,
/// so that code after one is still read).
fn code_of(text: &str) -> String {
    let code: String = text
        .lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut kept = String::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("#[cfg(test)]") {
        kept.push_str(&rest[..i]);
        rest = &rest[i..];
        // The item ends at the brace closing its first `{`, or at a `;`
        // before any brace (a `use` or a `mod x;`).
        let open = rest.find('{');
        let semicolon = rest.find(';');
        let end = match (open, semicolon) {
            (Some(o), Some(sc)) if sc < o => sc + 1,
            (Some(o), _) => {
                let mut depth = 0usize;
                let mut end = rest.len();
                for (k, c) in rest[o..].char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = o + k + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                end
            }
            (None, Some(sc)) => sc + 1,
            (None, None) => rest.len(),
        };
        rest = &rest[end..];
    }
    kept.push_str(rest);
    kept
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The paths after each `start` ("crate::" or "super::"), with one level
/// of `{a, b::c}` groups expanded.
fn paths_after(code: &str, start: &str) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find(start) {
        let preceded_by_ident = rest[..i].chars().next_back().is_some_and(is_ident);
        rest = &rest[i + start.len()..];
        if preceded_by_ident {
            continue;
        }
        let mut path = Vec::new();
        let mut s = rest;
        loop {
            let ident: String = s.chars().take_while(|&c| is_ident(c)).collect();
            if ident.is_empty() {
                break;
            }
            s = &s[ident.len()..];
            path.push(ident);
            if let Some(next) = s.strip_prefix("::") {
                s = next;
            } else {
                break;
            }
        }
        if let Some(group) = s.strip_prefix('{') {
            let inside = &group[..group.find('}').unwrap_or(group.len())];
            for item in inside.split(',') {
                let mut p = path.clone();
                p.extend(
                    item.trim()
                        .split("::")
                        .map(|x| x.trim().to_string())
                        .filter(|x| !x.is_empty() && x.chars().all(is_ident)),
                );
                found.push(p);
            }
        } else {
            found.push(path);
        }
    }
    found
}

/// For every folder (its module path), the edges between its children:
/// (from, to) → the files that make the edge.
type SiblingEdges = BTreeMap<ModulePath, BTreeMap<(String, String), BTreeSet<String>>>;

fn sibling_edges(src: &Path) -> SiblingEdges {
    let mut files = Vec::new();
    source_files(src, &mut files);
    let mut edges: SiblingEdges = BTreeMap::new();
    for file in files {
        let from = module_of(src, &file);
        if from.is_empty() {
            // lib.rs and main.rs: the root uses every module.
            continue;
        }
        let code = code_of(&std::fs::read_to_string(&file).unwrap());
        let mut targets = paths_after(&code, "crate::");
        // `super::` names a sibling of this module (of a mod.rs's folder
        // for a mod.rs: its module path already dropped "mod").
        let parent: ModulePath = from[..from.len() - 1].to_vec();
        targets.extend(paths_after(&code, "super::").into_iter().map(|p| {
            let mut full = parent.clone();
            full.extend(p);
            full
        }));
        for target in targets {
            let to = module_prefix(src, &target);
            let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
            if common == from.len() || common == to.len() {
                // A module using its own descendant or ancestor.
                continue;
            }
            edges
                .entry(from[..common].to_vec())
                .or_default()
                .entry((from[common].clone(), to[common].clone()))
                .or_default()
                .insert(file.strip_prefix(src).unwrap().display().to_string());
        }
    }
    edges
}

/// A cycle through `start` in the graph, if any (depth-first).
fn cycle_through(graph: &BTreeMap<String, BTreeSet<String>>, start: &str) -> Option<Vec<String>> {
    fn walk(
        graph: &BTreeMap<String, BTreeSet<String>>,
        node: &str,
        start: &str,
        path: &mut Vec<String>,
        seen: &mut BTreeSet<String>,
    ) -> bool {
        for next in graph.get(node).into_iter().flatten() {
            if next == start {
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(graph, next, start, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![start.to_string()];
    walk(graph, start, start, &mut path, &mut BTreeSet::new()).then_some(path)
}

fn cycles(src: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for (folder, edges) in sibling_edges(src) {
        let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (a, b) in edges.keys() {
            graph.entry(a.clone()).or_default().insert(b.clone());
        }
        let mut reported: BTreeSet<BTreeSet<String>> = BTreeSet::new();
        for node in graph.keys() {
            let Some(cycle) = cycle_through(&graph, node) else {
                continue;
            };
            if !reported.insert(cycle.iter().cloned().collect()) {
                continue;
            }
            let mut text = format!(
                "in {}: {} -> {}",
                if folder.is_empty() {
                    "src".to_string()
                } else {
                    format!("src/{}", folder.join("/"))
                },
                cycle.join(" -> "),
                cycle[0]
            );
            for (i, a) in cycle.iter().enumerate() {
                let b = &cycle[(i + 1) % cycle.len()];
                let files = &edges[&(a.clone(), b.clone())];
                text += &format!(
                    "\n    {a} -> {b} in {}",
                    files.iter().cloned().collect::<Vec<_>>().join(", ")
                );
            }
            found.push(text);
        }
    }
    found
}

#[test]
fn no_module_imports_a_module_that_imports_it_back() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let found = cycles(&src);
    assert!(
        found.is_empty(),
        "import loops (move what both sides use into a leaf module):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_loop_check_finds_a_loop_it_is_shown() {
    // A two-module crate whose modules use each other, and a third that
    // only uses them: one cycle, named with its files.
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    std::fs::write(src.join("lib.rs"), "pub mod a;\npub mod b;\npub mod c;\n").unwrap();
    std::fs::write(src.join("a.rs"), "use crate::b::Thing;\n").unwrap();
    std::fs::create_dir(src.join("b")).unwrap();
    std::fs::write(src.join("b/mod.rs"), "pub mod inner;\npub struct Thing;\n").unwrap();
    std::fs::write(
        src.join("b/inner.rs"),
        "// crate::c::Mentioned in a comment only\n#[cfg(test)]\nmod tests { use crate::c::X; }\nfn f() { crate::a::g(); }\n",
    )
    .unwrap();
    std::fs::write(src.join("c.rs"), "use crate::{a, b::Thing};\n").unwrap();
    let found = cycles(src);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(found[0].contains("a -> b -> a"), "{}", found[0]);
    assert!(found[0].contains("b -> a in b/inner.rs"), "{}", found[0]);
}

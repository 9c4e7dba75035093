//! The import graph of each crate's top-level modules has no cycle: no module imports one that
//! imports it back (through any chain). A module is a file `src/<m>.rs` or a folder `src/<m>/`;
//! an arrow `a -> b` is any `crate::b` path in code of `a` (comments and doc links are not
//! imports). `lib.rs` only declares and re-exports, and is left out. Inside a folder module the
//! files share its `mod.rs` (`super::`), which is Rust's way and not counted.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules of a crate's `src/` and the files of each.
fn modules(src: &Path) -> BTreeMap<String, Vec<PathBuf>> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(src).expect("src/ lists") {
        let path = entry.expect("entry").path();
        let name = path
            .file_stem()
            .expect("a name")
            .to_string_lossy()
            .into_owned();
        if path.is_dir() {
            let mut files = Vec::new();
            let mut stack = vec![path];
            while let Some(dir) = stack.pop() {
                for e in std::fs::read_dir(&dir).expect("lists") {
                    let p = e.expect("entry").path();
                    if p.is_dir() {
                        stack.push(p);
                    } else if p.extension().is_some_and(|x| x == "rs") {
                        files.push(p);
                    }
                }
            }
            // `name.rs` beside a `name/` folder of its submodules is one module.
            out.entry(name).or_insert_with(Vec::new).extend(files);
        } else if path.extension().is_some_and(|x| x == "rs") && name != "lib" && name != "main" {
            out.entry(name).or_insert_with(Vec::new).push(path);
        }
    }
    out
}

/// The modules `file` names through `crate::<m>`, outside comments, with the line of the first.
fn imports(file: &Path, names: &BTreeSet<String>) -> BTreeMap<String, usize> {
    let text = std::fs::read_to_string(file).expect("reads");
    let mut out = BTreeMap::new();
    for (k, line) in text.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(at) = rest.find("crate::") {
            let tail = &rest[at + "crate::".len()..];
            let ident: String = tail
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if names.contains(&ident) {
                out.entry(ident).or_insert(k + 1);
            }
            rest = tail;
        }
        // `use crate::{a::X, b::Y}`: the names at the start of each item of the group.
        if let Some(group) = code
            .trim_start()
            .strip_prefix("use crate::{")
            .or_else(|| code.trim_start().strip_prefix("pub use crate::{"))
        {
            for item in group.split(',') {
                let ident: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if names.contains(&ident) {
                    out.entry(ident).or_insert(k + 1);
                }
            }
        }
    }
    out
}

/// A cycle of the graph, if any (depth-first search).
fn find_cycle(graph: &BTreeMap<String, BTreeMap<String, String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeMap<String, String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_owned(), 1);
        stack.push(node.to_owned());
        for next in graph.get(node).into_iter().flat_map(|e| e.keys()) {
            match state.get(next.as_str()).copied().unwrap_or(0) {
                1 => {
                    let from = stack.iter().position(|n| n == next).expect("on the stack");
                    let mut cycle = stack[from..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(next, graph, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(node.to_owned(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for node in graph.keys() {
        if state.get(node.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(node, graph, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

/// Each module's arrows, with where each is made (`file:line`).
fn graph(src: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let mods = modules(src);
    let names: BTreeSet<String> = mods.keys().cloned().collect();
    let mut g = BTreeMap::new();
    for (m, files) in &mods {
        let edges: &mut BTreeMap<String, String> = g.entry(m.clone()).or_default();
        for f in files {
            for (to, line) in imports(f, &names) {
                if &to != m {
                    edges
                        .entry(to)
                        .or_insert_with(|| format!("{}:{line}", f.display()));
                }
            }
        }
    }
    g
}

fn crates() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../crates");
    let mut out: Vec<PathBuf> = std::fs::read_dir(root)
        .expect("crates/ lists")
        .map(|e| e.expect("entry").path().join("src"))
        .filter(|p| p.is_dir())
        .collect();
    out.sort();
    out
}

#[test]
fn no_crate_has_an_import_cycle_between_its_modules() {
    let all = crates();
    assert!(all.len() >= 6, "the workspace's crates: {all:?}");
    for src in all {
        let g = graph(&src);
        if let Some(cycle) = find_cycle(&g) {
            let arrows: Vec<String> = cycle
                .windows(2)
                .map(|w| format!("{} -> {} ({})", w[0], w[1], g[&w[0]][&w[1]]))
                .collect();
            panic!("{}: an import cycle: {}", src.display(), arrows.join(", "));
        }
    }
}

#[test]
fn the_cycle_finder_finds_a_cycle_it_is_given() {
    // A fixture tree: a -> b -> c -> a, and d alone.
    let dir = tempfile::tempdir().expect("temp dir");
    let src = dir.path();
    std::fs::write(src.join("a.rs"), "use crate::b::X;\n").expect("writes");
    std::fs::create_dir(src.join("b")).expect("mkdir");
    std::fs::write(src.join("b/mod.rs"), "mod inner;\n").expect("writes");
    std::fs::write(
        src.join("b/inner.rs"),
        "// crate::d in a comment is not an import\nuse crate::{c::Y, d};\n",
    )
    .expect("writes");
    std::fs::write(src.join("c.rs"), "fn f() { crate::a::g() }\n").expect("writes");
    std::fs::write(src.join("d.rs"), "").expect("writes");
    std::fs::write(src.join("lib.rs"), "use crate::a::X;\n").expect("writes");
    let g = graph(src);
    assert_eq!(g["b"].keys().collect::<Vec<_>>(), ["c", "d"]);
    let cycle = find_cycle(&g).expect("a -> b -> c -> a");
    assert_eq!(cycle, ["a", "b", "c", "a"]);
    std::fs::write(src.join("c.rs"), "").expect("writes");
    assert_eq!(find_cycle(&graph(src)), None);
}

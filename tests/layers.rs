//! The layering of docs/architecture.md, checked on the source: every `crate::` import of a
//! top-level module is one its row allows, and the files of one folder import each other
//! without a circle. Unit tests (`#[cfg(test)] mod tests`) are left out, as the document
//! says.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The table of docs/architecture.md: module → the modules it may import.
fn allowed() -> BTreeMap<String, BTreeSet<String>> {
    let doc = std::fs::read_to_string(Path::new(ROOT).join("docs/architecture.md"))
        .expect("docs/architecture.md");
    let table = doc
        .split("| module | may import |")
        .nth(1)
        .expect("the layer table");
    let mut out = BTreeMap::new();
    for line in table.lines().skip(2) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 3 {
            break;
        }
        let module = cells[1].trim_matches('`').to_owned();
        let deps = cells[2]
            .split(',')
            .map(str::trim)
            .filter(|d| !d.is_empty())
            .map(str::to_owned)
            .collect();
        out.insert(module, deps);
    }
    assert!(out.len() >= 10, "layer table not read: {out:?}");
    out
}

/// Every `.rs` file under `path` (or `path` itself).
fn files(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_owned()];
    }
    let mut out = Vec::new();
    for entry in std::fs::read_dir(path).expect("a source folder") {
        let p = entry.expect("a folder entry").path();
        if p.is_dir() {
            out.extend(files(&p));
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// The file's text up to its unit tests.
fn library_text(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("a source file");
    match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => text[..i].to_owned(),
        None => text,
    }
}

/// The first path segment after each `prefix::` (and each name in `prefix::{a, b}`).
fn segments_after(text: &str, prefix: &str) -> BTreeSet<String> {
    let word = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = BTreeSet::new();
    let pat = format!("{prefix}::");
    for (i, _) in text.match_indices(&pat) {
        let before = text[..i].chars().next_back();
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
            continue;
        }
        let rest = &text[i + pat.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let w = word(item.trim());
                if !w.is_empty() && w != "self" {
                    out.insert(w);
                }
            }
        } else {
            let w = word(rest);
            if !w.is_empty() {
                out.insert(w);
            }
        }
    }
    out
}

#[test]
fn every_import_is_one_the_layer_table_allows() {
    let allowed = allowed();
    let src = Path::new(ROOT).join("src");
    let mut wrong = Vec::new();
    for (module, may) in &allowed {
        let dir = src.join(module);
        let path = if dir.is_dir() {
            dir
        } else {
            src.join(format!("{module}.rs"))
        };
        assert!(path.exists(), "{module} in the table but not in src/");
        for file in files(&path) {
            for dep in segments_after(&library_text(&file), "crate") {
                if &dep != module && allowed.contains_key(&dep) && !may.contains(&dep) {
                    wrong.push(format!("{} imports {dep}", file.display()));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "imports docs/architecture.md does not allow:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_files_of_a_folder_import_each_other_without_a_circle() {
    let src = Path::new(ROOT).join("src");
    let mut folders = vec![src.clone()];
    folders.extend(
        std::fs::read_dir(&src)
            .expect("src")
            .map(|e| e.expect("entry").path())
            .filter(|p| p.is_dir()),
    );
    for folder in folders {
        let module = folder.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let siblings: BTreeMap<String, PathBuf> = std::fs::read_dir(&folder)
            .expect("a folder")
            .map(|e| e.expect("entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == "rs"))
            .filter_map(|p| Some((p.file_stem()?.to_str()?.to_owned(), p)))
            .filter(|(n, _)| n != "mod" && n != "lib" && n != "main")
            .collect();
        let mut edges: BTreeMap<&str, BTreeSet<String>> = BTreeMap::new();
        for (name, path) in &siblings {
            let text = library_text(path);
            let mut deps = segments_after(&text, "super");
            if folder != src {
                deps.extend(segments_after(&text, &format!("crate::{module}")));
            } else {
                deps = segments_after(&text, "crate");
            }
            deps.retain(|d| d != name && siblings.contains_key(d));
            edges.insert(name, deps);
        }
        // A circle is a path back to where it started.
        for start in edges.keys() {
            let mut stack = vec![(start.to_string(), vec![start.to_string()])];
            let mut seen = BTreeSet::new();
            while let Some((at, path)) = stack.pop() {
                for next in edges.get(at.as_str()).into_iter().flatten() {
                    assert!(
                        next != start,
                        "{}: {} → {start}",
                        folder.display(),
                        path.join(" → ")
                    );
                    if seen.insert(next.clone()) {
                        let mut p = path.clone();
                        p.push(next.clone());
                        stack.push((next.clone(), p));
                    }
                }
            }
        }
    }
}

//! ARCHITECTURE.md maps every module: a module under `src/` missing from it
//! fails this test, so the map cannot silently fall behind the code.

use crate::util;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    util::root()
}

fn entries(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

/// The names ARCHITECTURE.md must mention: a `### \`src/<module>\`` heading
/// for every top-level module, and the file name of every second-level
/// module (`gains.rs` or `gains`).
fn missing_from(doc: &str) -> Vec<String> {
    let mut missing = Vec::new();
    for e in entries(&root().join("src")) {
        let name = e.file_name().unwrap().to_str().unwrap().to_owned();
        if name == "lib.rs" || name == "main.rs" {
            continue;
        }
        let heading = if e.is_dir() {
            format!("### `src/{name}/`")
        } else {
            format!("### `src/{name}`")
        };
        if !doc.contains(&heading) {
            missing.push(heading);
        }
        if e.is_dir() {
            for f in entries(&e) {
                let file = f.file_name().unwrap().to_str().unwrap().to_owned();
                let stem = file.trim_end_matches(".rs");
                if file == "mod.rs" || f.is_dir() {
                    continue;
                }
                let mentioned = doc.contains(&format!("`{file}`"))
                    || doc.contains(&format!("`{stem}`"))
                    || doc.contains(&format!("`{stem}::"))
                    || doc.contains(&format!("{name}::{stem}"));
                if !mentioned {
                    missing.push(format!("src/{name}/{file}"));
                }
            }
        }
    }
    missing
}

#[test]
fn every_module_under_src_is_in_architecture_md() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let missing = missing_from(&doc);
    assert!(
        missing.is_empty(),
        "ARCHITECTURE.md does not mention: {missing:?}"
    );
}

#[test]
fn a_module_left_out_is_noticed() {
    let doc = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let without = doc
        .replace("`gains.rs`", "")
        .replace("### `src/budget.rs`", "");
    let missing = missing_from(&without);
    assert!(
        missing.contains(&"### `src/budget.rs`".to_owned()),
        "{missing:?}"
    );
    assert!(
        missing.contains(&"src/control/gains.rs".to_owned()),
        "{missing:?}"
    );
}

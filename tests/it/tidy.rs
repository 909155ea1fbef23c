//! Tidy checks that hold the workspace's conventions mechanically: every
//! module opens with a `//!` header; the crates above `contact` keep their
//! files under 500 lines before the tests; scene trees are edited by
//! dotted keys only inside the scene module; library strings name no
//! command-line flag; the RK45 reference has no interior mutability; the
//! CLI's main.rs only dispatches.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// Every `.rs` file under `dir`, relative to the workspace root, sorted.
fn sources(dir: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut stack = vec![root().join(dir)];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                if p.file_name().is_some_and(|n| n != "target") {
                    stack.push(p);
                }
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(root()).unwrap().to_string_lossy().replace('\\', "/");
                out.push((rel, std::fs::read_to_string(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// Lines before the file's test module (`#[cfg(test)]`).
fn lines_before_tests(text: &str) -> usize {
    text.lines()
        .position(|l| l.trim_start().starts_with("#[cfg(test)]"))
        .unwrap_or_else(|| text.lines().count())
}

const CODE: [&str; 3] = ["crates", "xtask", "tests"];

#[test]
fn every_module_opens_with_a_header() {
    let missing: Vec<String> = CODE
        .iter()
        .flat_map(|d| sources(d))
        .filter(|(_, text)| !text.starts_with("//!"))
        .map(|(p, _)| p)
        .collect();
    assert!(
        missing.is_empty(),
        "modules without a `//!` header:\n  {}",
        missing.join("\n  ")
    );
}

#[test]
fn files_stay_under_500_lines_before_their_tests() {
    let over: Vec<String> = ["crates/integrate", "crates/study", "crates/design", "crates/cli"]
        .iter()
        .flat_map(|d| sources(&format!("{d}/src")))
        .filter_map(|(p, t)| {
            let n = lines_before_tests(&t);
            (n > 500).then(|| format!("{p}: {n} lines before its tests"))
        })
        .collect();
    assert!(
        over.is_empty(),
        "files over 500 lines (split them by concern):\n  {}",
        over.join("\n  ")
    );
}

#[test]
fn the_cli_main_only_dispatches() {
    // Each subcommand lives in its own file; main.rs parses and dispatches.
    let text = std::fs::read_to_string(root().join("crates/cli/src/main.rs")).unwrap();
    let n = lines_before_tests(&text);
    assert!(
        n <= 250,
        "crates/cli/src/main.rs has {n} lines (at most 250: dispatch only)"
    );
}

#[test]
fn scene_trees_are_edited_only_in_the_scene_module() {
    // Outside `crates/study/src/scene/`, a scene is edited through its
    // document and typed keys (`SceneDoc`, `Key`), not value trees.
    let found: Vec<String> = CODE
        .iter()
        .flat_map(|d| sources(d))
        .filter(|(p, _)| !p.starts_with("crates/study/src/scene/") && !p.ends_with("tests/it/tidy.rs"))
        .filter(|(_, t)| {
            ["set_key(", "get_key(", "parse_tree(", "from_tree("]
                .iter()
                .any(|pat| t.lines().any(|l| !l.trim_start().starts_with("//") && l.contains(pat)))
        })
        .map(|(p, _)| p)
        .collect();
    assert!(
        found.is_empty(),
        "scene value trees edited outside the scene module:\n  {}",
        found.join("\n  ")
    );
}

/// Command-line flags (`--name`) on code lines (comments aside): in the
/// library crates they can only be inside strings.
fn flag_mentions(text: &str) -> usize {
    text.lines()
        .map(str::trim_start)
        .filter(|l| !l.starts_with("//"))
        .map(|l| {
            l.match_indices("--")
                .filter(|(i, _)| l[i + 2..].starts_with(|c: char| c.is_ascii_lowercase()))
                .count()
        })
        .sum()
}

#[test]
fn library_strings_name_no_command_line_flag() {
    // Library messages name scene keys and options in backticks
    // (`run.rtol`, `resume`); the front ends translate them into their
    // flags (crates/cli/src/keys.rs) or keyword arguments.
    let found: Vec<String> = [
        "core",
        "contact",
        "integrate",
        "study",
        "design",
        "calibrate",
        "fit",
        "hardsphere",
    ]
    .iter()
    .flat_map(|c| sources(&format!("crates/{c}/src")))
    .filter(|(_, t)| flag_mentions(&t[..t.find("#[cfg(test)]").unwrap_or(t.len())]) > 0)
    .map(|(p, _)| p)
    .collect();
    assert!(
        found.is_empty(),
        "command-line flags in library code:\n  {}",
        found.join("\n  ")
    );
}

#[test]
fn the_rk45_reference_has_no_interior_mutability() {
    let found: Vec<String> = sources("crates/integrate/src/rk45")
        .into_iter()
        .filter(|(_, t)| t.contains("Cell<") || t.contains("RefCell") || t.contains("cell::"))
        .map(|(p, _)| p)
        .collect();
    assert!(
        found.is_empty(),
        "interior mutability in the RK45 reference:\n  {}",
        found.join("\n  ")
    );
}

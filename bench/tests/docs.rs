//! The documentation against the code: the README stays a first read, every link of
//! the README and the docs resolves, and docs/configuration.md names every flag of
//! `run` and `sim` and every key of the scenario.

mod support;
use std::path::{Path, PathBuf};
use std::process::Command;
use support::HILBENCH;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(repo().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The markdown pages a user reads.
fn pages() -> Vec<PathBuf> {
    let mut v = vec![repo().join("README.md"), repo().join("BENCHMARKS.md")];
    for e in std::fs::read_dir(repo().join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            v.push(p.clone());
        }
        if p.is_dir() {
            v.extend(
                std::fs::read_dir(&p)
                    .unwrap()
                    .map(|e| e.unwrap().path())
                    .filter(|p| p.extension().is_some_and(|x| x == "md")),
            );
        }
    }
    v
}

/// The targets of `[text](target)` links in `md`.
fn links(md: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = md;
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        if let Some(j) = rest.find(')') {
            out.push(rest[..j].to_owned());
            rest = &rest[j..];
        }
    }
    out
}

#[test]
fn the_readme_is_a_first_read() {
    let readme = read("README.md");
    let lines = readme.lines().count();
    assert!(lines <= 200, "README.md has {lines} lines: move detail into docs/");
    for must in ["## Prerequisites", "## Two commands", "## Glossary", "cargo test --release --workspace"] {
        assert!(readme.contains(must), "README.md lacks `{must}`");
    }
    // the code map names paths that exist
    for row in readme.lines().filter(|l| l.starts_with("| `")) {
        let path = row.trim_start_matches("| `").split('`').next().unwrap();
        for p in path.split(", ") {
            let p = p.trim_matches('`');
            assert!(repo().join(p).exists(), "README.md names `{p}`, which does not exist");
        }
    }
}

#[test]
fn every_link_of_the_docs_resolves() {
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        for target in links(&text) {
            if target.starts_with("http") || target.starts_with('#') || target.starts_with("mailto:") {
                continue;
            }
            let file = target.split('#').next().unwrap();
            let at: &Path = page.parent().unwrap();
            assert!(at.join(file).exists(), "{}: the link `{target}` leads nowhere", page.display());
            checked += 1;
        }
    }
    assert!(checked > 10, "only {checked} links found: is the link reader broken?");
}

/// The long flags `hilbench CMD --help` lists.
fn flags_of(cmd: &str) -> Vec<String> {
    let out = Command::new(HILBENCH).args([cmd, "--help"]).output().unwrap();
    assert!(out.status.success());
    let help = String::from_utf8(out.stdout).unwrap();
    let mut v: Vec<String> = help
        .split(|c: char| c.is_whitespace() || c == ',' || c == '[' || c == '=' || c == '<')
        .filter(|w| w.starts_with("--") && w.len() > 2)
        .map(|w| w.trim_end_matches([']', '.', ':']).to_owned())
        .filter(|w| w != "--help" && w != "--version")
        .collect();
    v.sort();
    v.dedup();
    v
}

#[test]
fn the_configuration_page_names_every_flag_and_scenario_key() {
    let page = read("docs/configuration.md");
    let mut missing = Vec::new();
    for cmd in ["run", "sim", "analyze"] {
        let flags = flags_of(cmd);
        assert!(flags.len() > 10, "{cmd}: {flags:?}");
        missing.extend(flags.into_iter().filter(|f| !names(&page, f)).map(|f| format!("{cmd} {f}")));
    }
    // every key of the scenario, as `section.key` or the key in its section's table
    let toml: toml::Table = toml::from_str(&hil_common::scenario::Scenario::default().to_toml()).unwrap();
    let mut keys = Vec::new();
    collect_keys(&toml, "", &mut keys);
    assert!(keys.len() > 20, "{keys:?}");
    missing.extend(keys.into_iter().filter(|k| !page.contains(&format!("`{k}`"))));
    assert!(missing.is_empty(), "docs/configuration.md does not name: {missing:?}");
}

/// `page` names `flag` as a whole word (not as the start of a longer flag).
fn names(page: &str, flag: &str) -> bool {
    page.match_indices(flag).any(|(i, _)| {
        let next = page[i + flag.len()..].chars().next();
        !next.is_some_and(|c| c.is_ascii_alphanumeric() || c == '-')
    })
}

fn collect_keys(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(inner) => collect_keys(inner, &key, out),
            _ => out.push(key),
        }
    }
}

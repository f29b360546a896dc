//! The structure of the sources: no import cycle between the modules of
//! any crate. A module is a file under a crate's src/ (a folder's files
//! belong to the module the folder is named after); module A imports B
//! when A's text names `crate::B` (in a path or a `use crate::{...}`
//! group). The library and the binary of a package are separate crates
//! (main.rs and what it declares; lib.rs and what it declares).

use crate::common::repo_root;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The first path segments after each `crate::` in `text`.
fn crate_refs(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    for (i, _) in text.match_indices("crate::") {
        // `cosim::` names the library from the binary, not `crate::`; a
        // preceding identifier character means another path (`foo_crate::`).
        if i > 0 && text[..i].chars().last().is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let rest = &text[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let (mut depth, mut item) = (0, String::new());
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.insert(ident(item.trim()));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                if depth == 0 {
                    item.push(c);
                }
            }
            out.insert(ident(item.trim()));
        } else {
            out.insert(ident(rest));
        }
    }
    out.remove("");
    out
}

/// The module graph of one crate: its root file and the modules it declares.
fn graph(src: &Path, root: &str) -> BTreeMap<String, BTreeSet<String>> {
    let root_text = std::fs::read_to_string(src.join(root)).unwrap();
    let mut modules = BTreeSet::new();
    for line in root_text.lines() {
        let l = line.trim_start().trim_start_matches("pub ").trim_start_matches("pub(crate) ");
        if let Some(name) = l.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')) {
            modules.insert(name.trim().to_string());
        }
    }
    let mut g = BTreeMap::new();
    for m in &modules {
        let mut text = std::fs::read_to_string(src.join(format!("{m}.rs"))).unwrap_or_default();
        let dir = src.join(m);
        if dir.is_dir() {
            let mut stack = vec![dir];
            while let Some(d) = stack.pop() {
                for e in std::fs::read_dir(&d).unwrap().flatten() {
                    let p = e.path();
                    if p.is_dir() {
                        stack.push(p);
                    } else if p.extension().is_some_and(|x| x == "rs") {
                        text.push_str(&std::fs::read_to_string(&p).unwrap());
                    }
                }
            }
        }
        let refs: BTreeSet<String> = crate_refs(&text).into_iter().filter(|r| r != m && modules.contains(r)).collect();
        g.insert(m.clone(), refs);
    }
    g
}

/// A cycle of `g`, if it has one, as the modules in order.
fn cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        path.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = path.iter().position(|p| p == m).unwrap();
                    let mut c = path[at..].to_vec();
                    c.push(m.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(m, g, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in g.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0
            && let Some(c) = visit(n, g, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_import_cycle_between_modules() {
    let root = repo_root();
    let mut checked = 0;
    for krate in ["engine", "cosim", "plant-sim", "controllers", "comm-emulator", "shared-types", "edge"] {
        let src = root.join(krate).join("src");
        for top in ["lib.rs", "main.rs"] {
            if !src.join(top).exists() {
                continue;
            }
            let g = graph(&src, top);
            checked += g.len();
            if let Some(c) = cycle(&g) {
                panic!("{krate} ({top}): modules import each other in a circle: {}", c.join(" -> "));
            }
        }
    }
    assert!(checked > 30, "only {checked} modules found: the scan is not reading the crates");
}

/// The scanner sees the forms of import the sources use, so the test above
/// can fail.
#[test]
fn the_cycle_scan_sees_every_import_form() {
    let refs =
        crate_refs("use crate::a::B;\nlet x = crate::b::f();\nuse crate::{c, d::E, e::{F, G}};\nuse my_crate::z;");
    assert_eq!(refs.into_iter().collect::<Vec<_>>(), ["a", "b", "c", "d", "e"]);
    let g: BTreeMap<String, BTreeSet<String>> = [
        ("a".to_string(), ["b".to_string()].into()),
        ("b".to_string(), ["c".to_string()].into()),
        ("c".to_string(), ["a".to_string()].into()),
    ]
    .into();
    assert_eq!(cycle(&g), Some(vec!["a".into(), "b".into(), "c".into(), "a".into()]));
}

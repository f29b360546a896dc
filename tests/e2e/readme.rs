//! The README's examples are programs this test runs: every line of a
//! ```console block that starts with `cargo run --release -p cosim --` is run
//! with the cosim binary under test, its results (and paths under out/, an
//! earlier example's results) in a scratch folder.

use crate::common::{cosim, repo_root, run_ok, scratch};

fn readme_commands() -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(repo_root().join("README.md")).unwrap();
    let mut out = Vec::new();
    let mut in_block = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_block = line.trim() == "```console";
            continue;
        }
        if let Some(rest) = line.trim().strip_prefix("cargo run --release -p cosim -- ").filter(|_| in_block) {
            out.push(rest.split_whitespace().map(str::to_string).collect());
        }
    }
    out
}

/// The README's commands are `cargo run -p cosim -- ...`: the package has
/// several programs, so `cargo run` needs cosim to be the default one.
#[test]
fn cargo_run_picks_cosim() {
    let manifest = std::fs::read_to_string(repo_root().join("cosim/Cargo.toml")).unwrap();
    assert!(
        manifest.lines().any(|l| l.trim() == "default-run = \"cosim\""),
        "cosim/Cargo.toml lacks default-run = \"cosim\""
    );
}

#[test]
fn readme_examples_run() {
    let cmds = readme_commands();
    assert!(cmds.len() >= 3, "README has too few examples: {cmds:?}");
    let dir = scratch("readme");
    for args in cmds {
        // Results go to the scratch folder; input paths are repository
        // paths, except paths under out/, which are an earlier example's
        // results (`sweep merge out/shard1 ...`).
        let mut cmd = cosim();
        cmd.current_dir(repo_root());
        let mut it = args.iter();
        while let Some(a) = it.next() {
            if a.starts_with("out/") {
                cmd.arg(dir.join(a));
                continue;
            }
            cmd.arg(a);
            if a == "--out" {
                let v = it.next().unwrap();
                cmd.arg(dir.join(v));
            }
        }
        run_ok(&mut cmd);
    }
}

/// docs/controllers.md shows examples/rust-participant/src/main.rs whole:
/// the page's copy is the program.
#[test]
fn the_rust_participant_on_the_page_is_the_program() {
    let page = std::fs::read_to_string(repo_root().join("docs/controllers.md")).unwrap();
    let program = std::fs::read_to_string(repo_root().join("examples/rust-participant/src/main.rs")).unwrap();
    let start = page.find("```rust\n").expect("docs/controllers.md shows the program in a ```rust block") + 8;
    let end = start + page[start..].find("```").unwrap();
    assert_eq!(&page[start..end], program, "docs/controllers.md's copy differs from the program");
}

//! Records the git commit the program is built from (provenance in every
//! results folder); "unknown" outside a git checkout.
fn main() {
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    let dirty = std::process::Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .ok()
        .is_some_and(|o| o.status.success() && !o.stdout.is_empty());
    println!("cargo:rustc-env=COSIM_GIT_COMMIT={commit}{}", if dirty { "-modified" } else { "" });
    println!("cargo:rerun-if-changed=../.git/HEAD");
    // The Python external-controller test needs Python with iceoryx2; where
    // it is missing the test is marked ignored, so `cargo test` lists it as
    // "ignored" with the reason instead of passing silently.
    println!("cargo::rustc-check-cfg=cfg(no_python_iceoryx2)");
    println!("cargo:rerun-if-env-changed=COSIM_PYTHON");
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let have =
        std::process::Command::new(&python).args(["-c", "import iceoryx2"]).output().is_ok_and(|o| o.status.success());
    if !have {
        println!("cargo:rustc-cfg=no_python_iceoryx2");
        println!(
            "cargo:warning={python} has no iceoryx2 module: the Python external-controller test is ignored (pip install iceoryx2==0.10.0)"
        );
    }
    // The same for the Python controller over zenoh (eclipse-zenoh and
    // the SDK from python/).
    println!("cargo::rustc-check-cfg=cfg(no_python_zenoh)");
    let have = std::process::Command::new(&python)
        .args(["-c", "import zenoh, cosim_sdk"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        println!("cargo:rustc-cfg=no_python_zenoh");
        println!(
            "cargo:warning={python} lacks eclipse-zenoh or cosim_sdk: the Python-over-zenoh test is ignored (pip install ./python[zenoh])"
        );
    }
    // The user-participant example is its own crate (examples/rust-participant,
    // not a workspace member): its test runs the program `.ci/run` builds,
    // and is marked ignored, saying how to build it, where it is not built.
    println!("cargo::rustc-check-cfg=cfg(no_rust_participant)");
    let exe = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/release/rust-participant");
    println!("cargo:rerun-if-changed={}", exe.display());
    if !exe.is_file() {
        println!("cargo:rustc-cfg=no_rust_participant");
        println!(
            "cargo:warning=examples/rust-participant is not built: its test is ignored (cargo build --release --manifest-path examples/rust-participant/Cargo.toml --target-dir target)"
        );
    }
    println!("cargo:rerun-if-changed=../.git/index");
}

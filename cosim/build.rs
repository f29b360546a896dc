//! The test binaries' conditions: the Python controller tests and the
//! user-participant example's test are marked ignored, saying why, where
//! what they need is missing. (The engine records the git commit.)
fn main() {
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
    // The Modbus device test needs pymodbus.
    println!("cargo::rustc-check-cfg=cfg(no_python_pymodbus)");
    let have =
        std::process::Command::new(&python).args(["-c", "import pymodbus"]).output().is_ok_and(|o| o.status.success());
    if !have {
        println!("cargo:rustc-cfg=no_python_pymodbus");
        println!("cargo:warning={python} has no pymodbus: the Modbus device test is ignored (pip install pymodbus)");
    }
    // The PMU stream tests need pyPMU (PyPI: synchrophasor).
    println!("cargo::rustc-check-cfg=cfg(no_python_synchrophasor)");
    let have = std::process::Command::new(&python)
        .args(["-c", "import collections, collections.abc; collections.Sequence = collections.abc.Sequence; import synchrophasor.pdc"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        println!("cargo:rustc-cfg=no_python_synchrophasor");
        println!(
            "cargo:warning={python} has no synchrophasor (pyPMU): the PMU stream tests are ignored (pip install synchrophasor)"
        );
    }
    // `cosim bench lockstep --helics` runs HELICS's loop from Python.
    println!("cargo::rustc-check-cfg=cfg(no_python_helics)");
    let have =
        std::process::Command::new(&python).args(["-c", "import helics"]).output().is_ok_and(|o| o.status.success());
    if !have {
        println!("cargo:rustc-cfg=no_python_helics");
        println!(
            "cargo:warning={python} has no helics: the bench's HELICS comparison test is ignored (pip install helics)"
        );
    }
    // The CFG-3 check reads the stream's CFG-3 with Wireshark's dissector.
    println!("cargo::rustc-check-cfg=cfg(no_tshark)");
    if !std::process::Command::new("tshark").arg("-v").output().is_ok_and(|o| o.status.success()) {
        println!("cargo:rustc-cfg=no_tshark");
        println!("cargo:warning=no tshark: the PMU stream's CFG-3 check is left out (apt-get install tshark)");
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
}

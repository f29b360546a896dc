//! The pyPMU decoding test needs Python with synchrophasor (PyPI), the
//! Modbus client test pymodbus; where one is missing its test is marked
//! ignored, saying so, instead of passing silently (CI installs both and
//! fails if it cannot).
fn main() {
    println!("cargo::rustc-check-cfg=cfg(no_python_synchrophasor)");
    println!("cargo:rerun-if-env-changed=COSIM_PYTHON");
    let python = std::env::var("COSIM_PYTHON").unwrap_or_else(|_| "python3".into());
    let have = std::process::Command::new(&python)
        .args(["-c", "import synchrophasor"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        println!("cargo:rustc-cfg=no_python_synchrophasor");
        println!(
            "cargo:warning={python} has no synchrophasor module: the pyPMU decoding test is ignored (pip install synchrophasor)"
        );
    }
    println!("cargo::rustc-check-cfg=cfg(no_python_pymodbus)");
    let have =
        std::process::Command::new(&python).args(["-c", "import pymodbus"]).output().is_ok_and(|o| o.status.success());
    if !have {
        println!("cargo:rustc-cfg=no_python_pymodbus");
        println!(
            "cargo:warning={python} has no pymodbus module: the Modbus client test is ignored (pip install pymodbus)"
        );
    }
    // The CFG-3 test needs Wireshark's dissector (tshark).
    println!("cargo::rustc-check-cfg=cfg(no_tshark)");
    let have = std::process::Command::new("tshark").arg("-v").output().is_ok_and(|o| o.status.success());
    if !have {
        println!("cargo:rustc-cfg=no_tshark");
        println!(
            "cargo:warning=no tshark: the CFG-3 test against Wireshark's dissector is ignored (apt-get install tshark)"
        );
    }
}

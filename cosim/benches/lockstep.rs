//! Multi-process lockstep speed, measured side by side in one run:
//! the default scenario in one process and across processes (plant,
//! emulator, one controller per area), their ratio, the IPC overhead per
//! step, and the floor: a bare iceoryx2 ping-pong between two processes
//! with the same services, QoS and blocking waits.
//!
//!     cargo bench -p cosim --bench lockstep
//!
//! Not a test: nothing here passes or fails.

use cosim::runner::run_in_process;
use cosim::scenario::Scenario;
use std::process::Command;
use std::time::Instant;

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    let exe = env!("CARGO_BIN_EXE_cosim");
    let tmp = std::env::temp_dir().join(format!("cosim-bench-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&tmp);
    let case = plant_sim::Case::ne39();
    let mut rows: Vec<(String, f64, f64)> = Vec::new(); // (what, steps/s, us/step)
    for (label, body) in [
        ("adaptive PFL (central controller)", ""),
        ("DiPFL scenario A (no central controller)", "[control]\nkind = \"distributed\"\n"),
    ] {
        let sc = tmp.join("s.toml");
        std::fs::write(&sc, format!("name = \"bench\"\nt_end_s = 10.0\n{body}")).unwrap();
        let s = Scenario::from_toml(&std::fs::read_to_string(&sc).unwrap(), "s.toml").unwrap();
        let ticks = s.t_end_s / (s.tick_ms * 1e-3);
        let in_proc = (0..5)
            .map(|_| {
                let t = Instant::now();
                run_in_process(&s, &case).unwrap();
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        let mut best_loop = f64::INFINITY;
        for _ in 0..3 {
            let out = tmp.join("mp");
            let _ = std::fs::remove_dir_all(&out);
            let st = Command::new(exe).arg("run").arg(&sc).arg("--out").arg(&out).output().unwrap();
            assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
            best_loop = best_loop.min(v["runner"]["loop_wall_time_s"].as_f64().unwrap());
        }
        println!("{label}, NE-39 two-axis, 10 s at 1 ms:");
        println!("  in one process        {:>8.1} ms  {:>8.0} steps/s", in_proc * 1e3, ticks / in_proc);
        println!(
            "  6 processes (iceoryx2){:>8.1} ms  {:>8.0} steps/s   ({:.1}x slower)",
            best_loop * 1e3,
            ticks / best_loop,
            best_loop / in_proc
        );
        println!("  IPC overhead per step {:>8.1} us", (best_loop - in_proc) / ticks * 1e6);
        rows.push((label.to_string(), ticks / best_loop, (best_loop - in_proc) / ticks * 1e6));
    }
    // The floor: bare ping-pong between two processes.
    let run = format!("pp{}", std::process::id());
    let pong = Command::new(exe)
        .args(["participant", "--role", "pong", "--run", &run, "--rounds", "20000", "--out"])
        .arg(&tmp)
        .spawn()
        .unwrap();
    let ping = Command::new(exe)
        .args(["participant", "--role", "ping", "--run", &run, "--rounds", "20000", "--out"])
        .arg(&tmp)
        .output()
        .unwrap();
    let _ = pong.wait_with_output();
    let text = String::from_utf8_lossy(&ping.stdout);
    let v: Vec<f64> = text.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    if v.len() >= 3 {
        println!("bare iceoryx2 ping-pong, 2 processes, blocking waits, 20,000 round trips:");
        println!("  round trip p50 {:.1} us, p99 {:.1} us, mean {:.1} us", v[0], v[1], v[2]);
        for (label, _, us) in &rows {
            println!("  {label}: IPC per step = {:.1} round trips", us / v[2]);
        }
    } else {
        println!("ping-pong failed: {}", String::from_utf8_lossy(&ping.stderr));
    }
    println!(
        "(a HELICS 3.6 lockstep across processes does about 2-3 thousand steps/s on this machine: ../shared/notes/peers.md)"
    );
    for f in std::fs::read_dir("/dev/shm").into_iter().flatten().flatten() {
        if f.file_name().to_string_lossy().starts_with(&format!("cosim_{run}_")) {
            let _ = std::fs::remove_file(f.path());
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

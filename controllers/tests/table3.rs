//! Table III of the paper: maximum communication delays of NE-39 by EM-wave
//! propagation, s, 4 decimals (G1..G10 in Pai's numbering). These numbers
//! are the test's reference only; the code computes its own from the
//! network (DESIGN section 4 procedure, docs/coupling.md).

use controllers::coupling::{PhysicalCoupling, delay_bounds, ne39_table_iii_case, smallest_bound};
use controllers::em_wave::EmParams;

#[rustfmt::skip]
#[allow(clippy::approx_constant)] // published delays, not pi/8
const TABLE_III: [[f64; 10]; 10] = [
    [0.0,    0.2226, 0.2512, 0.2927, 0.4693, 0.3383, 0.3192, 0.2213, 0.3270, 0.2112],
    [0.2226, 0.0,    0.2804, 0.4258, 0.6828, 0.4593, 0.4644, 0.4494, 0.5392, 0.3771],
    [0.2512, 0.2804, 0.0,    0.3892, 0.6242, 0.4499, 0.4245, 0.4285, 0.5404, 0.3926],
    [0.2927, 0.4258, 0.3892, 0.0,    0.2624, 0.2883, 0.3000, 0.4022, 0.4096, 0.3436],
    [0.4693, 0.6828, 0.6242, 0.2624, 0.0,    0.4623, 0.5007, 0.6764, 0.6568, 0.5510],
    [0.3383, 0.4593, 0.4499, 0.2883, 0.4623, 0.0,    0.2063, 0.4215, 0.4714, 0.3972],
    [0.3192, 0.4644, 0.4245, 0.3000, 0.5007, 0.2063, 0.0,    0.4566, 0.4467, 0.3748],
    [0.2213, 0.4494, 0.4285, 0.4022, 0.6764, 0.4215, 0.4566, 0.0,    0.3104, 0.2101],
    [0.3270, 0.5392, 0.5404, 0.4096, 0.6568, 0.4714, 0.4467, 0.3104, 0.0,    0.3312],
    [0.2112, 0.3771, 0.3926, 0.3436, 0.5510, 0.3972, 0.3748, 0.2101, 0.3312, 0.0   ],
];

/// Tolerance 0.05 %: the paper prints 4 decimals (up to 0.024 % rounding on
/// its smallest entry, 0.2063 s); the documented interpretation reproduces
/// the table to about 0.03 %.
#[test]
fn all_45_entries_match_the_paper() {
    let pc = PhysicalCoupling::of_case(&ne39_table_iii_case()).unwrap();
    let bounds = delay_bounds(&pc, &EmParams::paper(60.0));
    assert_eq!(bounds.len(), 45);
    let mut worst = 0.0_f64;
    for b in &bounds {
        let want = TABLE_III[b.i][b.j];
        let rel = (b.t_max_s - want).abs() / want;
        worst = worst.max(rel);
        assert!(rel < 5e-4, "G{}-G{}: {:.5} s vs paper {want} s ({:.3} %)", b.i + 1, b.j + 1, b.t_max_s, rel * 100.0);
    }
    eprintln!("Table III: largest relative difference {:.4} %", worst * 100.0);
    let min = smallest_bound(&bounds).unwrap();
    assert_eq!((min.i, min.j), (5, 6), "t^max* pair");
    assert!((min.t_max_s - 0.2063).abs() < 0.2063 * 5e-4);
}

/// The power-flow data set (MATPOWER: tap 1.07, b = 0.531) is a different
/// network and does not give Table III: the interpretation matters.
#[test]
fn power_flow_data_does_not_reproduce_table_iii() {
    let pc = PhysicalCoupling::of_case(&plant_sim::Case::ne39()).unwrap();
    let bounds = delay_bounds(&pc, &EmParams::paper(60.0));
    let worst =
        bounds.iter().map(|b| (b.t_max_s - TABLE_III[b.i][b.j]).abs() / TABLE_III[b.i][b.j]).fold(0.0, f64::max);
    assert!(worst > 1e-3, "{worst}");
}

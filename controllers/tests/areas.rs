use controllers::areas::{Scenario, spectral_areas};
use controllers::coupling::{PhysicalCoupling, ne39_table_iii_case};
use nalgebra::DMatrix;

fn ne39_weights() -> (DMatrix<f64>, Vec<f64>) {
    let pc = PhysicalCoupling::of_case(&ne39_table_iii_case()).unwrap();
    let w = DMatrix::from_fn(pc.len(), pc.len(), |i, j| if i == j { 0.0 } else { pc.y_pu(i, j) });
    (w, pc.h_s)
}

#[test]
fn two_obvious_clusters_are_found() {
    // Two triangles joined by one weak edge.
    let mut w = DMatrix::zeros(6, 6);
    for (a, b, v) in [(0, 1, 5.0), (1, 2, 5.0), (0, 2, 5.0), (3, 4, 5.0), (4, 5, 5.0), (3, 5, 5.0), (2, 3, 0.1)] {
        w[(a, b)] = v;
        w[(b, a)] = v;
    }
    let h = [1.0, 3.0, 2.0, 1.0, 1.0, 4.0];
    let areas = spectral_areas(&w, &h, 2).unwrap();
    assert_eq!(areas.area_of, vec![0, 0, 0, 1, 1, 1]);
    assert_eq!(areas.heads, vec![1, 5]);
}

#[test]
fn ne39_four_areas_are_deterministic_and_complete() {
    let (w, h) = ne39_weights();
    let a = spectral_areas(&w, &h, 4).unwrap();
    // Scaling all weights or repeating the run changes nothing.
    assert_eq!(spectral_areas(&w, &h, 4).unwrap(), a);
    assert_eq!(spectral_areas(&(w.clone() * 3.7), &h, 4).unwrap(), a);
    assert_eq!(a.members.len(), 4);
    assert_eq!(a.members.iter().map(|m| m.len()).sum::<usize>(), 10);
    for (m, &head) in a.members.iter().zip(&a.heads) {
        assert!(m.iter().all(|&g| h[g] <= h[head]), "head has the largest inertia");
    }
    // G1 (H = 500 s) heads its area.
    assert!(a.heads.contains(&0));
}

#[test]
fn scenario_links() {
    let (w, h) = ne39_weights();
    let a = spectral_areas(&w, &h, 4).unwrap();
    let pairs = |n: usize| n * n.saturating_sub(1) / 2;
    let la = Scenario::A.links(&a);
    let lb = Scenario::B.links(&a);
    let lc = Scenario::C.links(&a);
    assert_eq!(la.len(), a.members.iter().map(|m| pairs(m.len())).sum::<usize>());
    assert_eq!(lb.len(), a.members.iter().map(|m| m.len() - 1).sum::<usize>());
    assert_eq!(lc.len(), la.len() + pairs(4));
    assert!(lb.iter().all(|(x, y)| a.heads.contains(x) || a.heads.contains(y)));
}

#[test]
fn k_out_of_range_is_refused() {
    let (w, h) = ne39_weights();
    assert!(spectral_areas(&w, &h, 11).unwrap_err().to_string().contains("k = 11"));
    assert!(spectral_areas(&w, &h, 0).is_err());
}

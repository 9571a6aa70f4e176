//! NSGA-II with the paper's settings (population 100, 200 generations, crossover 0.9, mutation
//! 0.2) on the paper's fitted retention curves (`docs/method.md`, Eq. 2), checked against a dense scan
//! of the retention rate r, which is the exact front of a one-variable problem.

use treadgauge::calib::nsga2::{Nsga2Params, dominates, nsga2};

type Terms = [(f64, f64, f64)];

fn gauss(r: f64, terms: &Terms) -> f64 {
    terms
        .iter()
        .map(|(a, b, c)| a * (-((r - b) / c).powi(2)).exp())
        .sum()
}

const F_RGB: [(f64, f64, f64); 2] = [(0.7068, 1.005, 0.01232), (4.198e8, 29.37, 6.075)];
const F_IR: [(f64, f64, f64); 2] = [(0.8965, 1.1277, 0.8064), (1.043e13, 5.019, 0.07239)];
const F_STEREO: [(f64, f64, f64); 4] = [
    (0.2803, 0.8035, 0.01324),
    (0.3408, 0.6365, 0.1393),
    (0.3869, 0.9696, 0.2891),
    (0.2434, 0.5015, 0.06993),
];

#[test]
fn the_paper_curves_front_agrees_with_a_dense_scan() {
    // Eq. 2 at r = 0.78, as Table 4 reports it.
    for (terms, expected) in [
        (&F_RGB[..], 0.101),
        (&F_IR[..], 0.744),
        (&F_STEREO[..], 0.382),
    ] {
        let v = gauss(0.78, terms);
        assert!((v / expected - 1.0).abs() < 0.01, "{v} vs {expected}");
    }
    let objectives = |x: &[f64]| vec![gauss(x[0], &F_IR), gauss(x[0], &F_STEREO)];
    let front = nsga2(&[(0.5, 1.0)], objectives, &Nsga2Params::default());
    // The dense scan: every r on a fine grid, and its non-dominated subset.
    let scan: Vec<(f64, Vec<f64>)> = (0..=5000)
        .map(|i| 0.5 + 0.5 * f64::from(i) / 5000.0)
        .map(|r| (r, objectives(&[r])))
        .collect();
    let exact: Vec<&(f64, Vec<f64>)> = scan
        .iter()
        .filter(|(_, f)| !scan.iter().any(|(_, g)| dominates(g, f)))
        .collect();
    let (scan_lo, scan_hi) = (
        exact.first().map_or(0.0, |p| p.0),
        exact.last().map_or(0.0, |p| p.0),
    );
    let (lo, hi) = (
        front.first().map_or(0.0, |s| s.x[0]),
        front.last().map_or(0.0, |s| s.x[0]),
    );
    println!(
        "NSGA-II front: {} points, r {lo:.4} … {hi:.4}; dense scan front r {scan_lo:.4} … {scan_hi:.4}",
        front.len()
    );
    assert!(
        (lo - 0.50).abs() < 0.01 && (hi - 0.84).abs() < 0.01,
        "front spans {lo} … {hi}"
    );
    assert!((lo - scan_lo).abs() < 0.005 && (hi - scan_hi).abs() < 0.005);
    // Every NSGA-II point is (within the scan's resolution) on the exact front.
    for s in &front {
        let dominated = exact
            .iter()
            .any(|(_, g)| g[0] < s.f[0] - 1e-4 && g[1] < s.f[1] - 1e-4);
        assert!(!dominated, "r = {} is dominated by the scan", s.x[0]);
    }
    // The paper's pick: the lowest stereo error.
    let best = front
        .iter()
        .min_by(|a, b| a.f[1].total_cmp(&b.f[1]))
        .expect("front");
    println!(
        "lowest stereo error {:.4} at r = {:.4} (IR {:.4})",
        best.f[1], best.x[0], best.f[0]
    );
    assert!((best.x[0] - 0.84).abs() < 0.01 && (best.f[1] - 0.357).abs() < 0.002);
}

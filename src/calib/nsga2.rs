//! NSGA-II (Deb et al. 2002) for real variables in bounds, usable on any objective functions:
//! fast non-dominated sorting, crowding distance, binary tournament on (rank, crowding),
//! simulated binary crossover and polynomial mutation, elitist (μ + λ) survival. Seeded: one
//! seed, one front.

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// Settings; the defaults are the paper's (Table 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nsga2Params {
    /// Population size.
    pub population: usize,
    pub generations: usize,
    /// Probability that a pair of parents is crossed.
    pub crossover_prob: f64,
    /// Probability that a variable of a child is mutated.
    pub mutation_prob: f64,
    /// Distribution index of the crossover (larger: children nearer their parents).
    pub eta_crossover: f64,
    /// Distribution index of the mutation.
    pub eta_mutation: f64,
    pub seed: u64,
}

impl Default for Nsga2Params {
    fn default() -> Self {
        Self {
            population: 100,
            generations: 200,
            crossover_prob: 0.9,
            mutation_prob: 0.2,
            eta_crossover: 15.0,
            eta_mutation: 20.0,
            seed: 1,
        }
    }
}

/// A solution with its objective values.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The variables.
    pub x: Vec<f64>,
    /// The objectives (all minimised).
    pub f: Vec<f64>,
}

/// Whether `a` dominates `b`: no worse in every objective, better in one.
pub fn dominates(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| x <= y) && a.iter().zip(b).any(|(x, y)| x < y)
}

/// Fast non-dominated sort: the indices of `f`, front by front.
pub fn non_dominated_fronts(f: &[Vec<f64>]) -> Vec<Vec<usize>> {
    let n = f.len();
    let mut dominated_by: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut count = vec![0usize; n];
    for p in 0..n {
        for q in 0..n {
            if dominates(&f[p], &f[q]) {
                dominated_by[p].push(q);
            } else if dominates(&f[q], &f[p]) {
                count[p] += 1;
            }
        }
    }
    let mut fronts = vec![(0..n).filter(|&p| count[p] == 0).collect::<Vec<_>>()];
    loop {
        let mut next = Vec::new();
        for &p in fronts.last().map(Vec::as_slice).unwrap_or(&[]) {
            for &q in &dominated_by[p] {
                count[q] -= 1;
                if count[q] == 0 {
                    next.push(q);
                }
            }
        }
        if next.is_empty() {
            break;
        }
        fronts.push(next);
    }
    fronts
}

/// Crowding distance of each member of a front (infinite at the ends of every objective).
#[allow(clippy::needless_range_loop)] // m indexes the objective inside every solution
pub fn crowding_distance(front: &[usize], f: &[Vec<f64>]) -> Vec<f64> {
    let mut distance = vec![0.0; front.len()];
    let objectives = f.first().map_or(0, Vec::len);
    for m in 0..objectives {
        let mut order: Vec<usize> = (0..front.len()).collect();
        order.sort_by(|&a, &b| f[front[a]][m].total_cmp(&f[front[b]][m]));
        let (lo, hi) = (f[front[order[0]]][m], f[front[order[order.len() - 1]]][m]);
        distance[order[0]] = f64::INFINITY;
        distance[order[order.len() - 1]] = f64::INFINITY;
        if hi > lo {
            for k in 1..order.len().saturating_sub(1) {
                distance[order[k]] +=
                    (f[front[order[k + 1]]][m] - f[front[order[k - 1]]][m]) / (hi - lo);
            }
        }
    }
    distance
}

fn sbx(a: f64, b: f64, (lo, hi): (f64, f64), eta: f64, rng: &mut ChaCha8Rng) -> (f64, f64) {
    if (a - b).abs() < 1e-14 {
        return (a, b);
    }
    let (y1, y2) = (a.min(b), a.max(b));
    let u: f64 = rng.random_range(0.0..1.0);
    let child = |beta: f64| {
        let alpha = 2.0 - beta.powf(-(eta + 1.0));
        if u <= 1.0 / alpha {
            (u * alpha).powf(1.0 / (eta + 1.0))
        } else {
            (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
        }
    };
    let bq1 = child(1.0 + 2.0 * (y1 - lo) / (y2 - y1));
    let bq2 = child(1.0 + 2.0 * (hi - y2) / (y2 - y1));
    let c1 = (0.5 * ((y1 + y2) - bq1 * (y2 - y1))).clamp(lo, hi);
    let c2 = (0.5 * ((y1 + y2) + bq2 * (y2 - y1))).clamp(lo, hi);
    if rng.random_bool(0.5) {
        (c2, c1)
    } else {
        (c1, c2)
    }
}

fn polynomial_mutation(x: f64, (lo, hi): (f64, f64), eta: f64, rng: &mut ChaCha8Rng) -> f64 {
    let span = hi - lo;
    if span <= 0.0 {
        return x;
    }
    let (d1, d2) = ((x - lo) / span, (hi - x) / span);
    let u: f64 = rng.random_range(0.0..1.0);
    let power = 1.0 / (eta + 1.0);
    let dq = if u < 0.5 {
        (2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0)).powf(power) - 1.0
    } else {
        1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0)).powf(power)
    };
    (x + dq * span).clamp(lo, hi)
}

/// Runs NSGA-II; returns the final population's first front, sorted by the first variable.
pub fn nsga2(
    bounds: &[(f64, f64)],
    objectives: impl Fn(&[f64]) -> Vec<f64>,
    params: &Nsga2Params,
) -> Vec<Solution> {
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let n = params.population.max(4);
    let evaluate = |x: Vec<f64>| Solution {
        f: objectives(&x),
        x,
    };
    let mut population: Vec<Solution> = (0..n)
        .map(|_| {
            evaluate(
                bounds
                    .iter()
                    .map(|&(lo, hi)| rng.random_range(lo..=hi))
                    .collect(),
            )
        })
        .collect();
    for _ in 0..params.generations {
        let f: Vec<Vec<f64>> = population.iter().map(|s| s.f.clone()).collect();
        let (rank, crowd) = rank_and_crowding(&f);
        let pick = |rng: &mut ChaCha8Rng| {
            let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
            if rank[a] < rank[b] || (rank[a] == rank[b] && crowd[a] > crowd[b]) {
                a
            } else {
                b
            }
        };
        let mut children = Vec::with_capacity(n);
        while children.len() < n {
            let (p1, p2) = (pick(&mut rng), pick(&mut rng));
            let (mut c1, mut c2) = (population[p1].x.clone(), population[p2].x.clone());
            if rng.random_bool(params.crossover_prob.clamp(0.0, 1.0)) {
                for (k, &b) in bounds.iter().enumerate() {
                    (c1[k], c2[k]) = sbx(c1[k], c2[k], b, params.eta_crossover, &mut rng);
                }
            }
            for child in [&mut c1, &mut c2] {
                for (k, &b) in bounds.iter().enumerate() {
                    if rng.random_bool(params.mutation_prob.clamp(0.0, 1.0)) {
                        child[k] = polynomial_mutation(child[k], b, params.eta_mutation, &mut rng);
                    }
                }
            }
            children.push(evaluate(c1));
            if children.len() < n {
                children.push(evaluate(c2));
            }
        }
        population.extend(children);
        population = survivors(population, n);
    }
    let f: Vec<Vec<f64>> = population.iter().map(|s| s.f.clone()).collect();
    let first = non_dominated_fronts(&f)
        .into_iter()
        .next()
        .unwrap_or_default();
    let mut front: Vec<Solution> = first.into_iter().map(|i| population[i].clone()).collect();
    front.sort_by(|a, b| a.x[0].total_cmp(&b.x[0]));
    front
}

fn rank_and_crowding(f: &[Vec<f64>]) -> (Vec<usize>, Vec<f64>) {
    let mut rank = vec![0; f.len()];
    let mut crowd = vec![0.0; f.len()];
    for (r, front) in non_dominated_fronts(f).iter().enumerate() {
        for (i, d) in front.iter().zip(crowding_distance(front, f)) {
            rank[*i] = r;
            crowd[*i] = d;
        }
    }
    (rank, crowd)
}

/// Elitist survival: whole fronts while they fit, then the most spread-out of the next.
fn survivors(combined: Vec<Solution>, n: usize) -> Vec<Solution> {
    let f: Vec<Vec<f64>> = combined.iter().map(|s| s.f.clone()).collect();
    let mut keep = Vec::with_capacity(n);
    for front in non_dominated_fronts(&f) {
        if keep.len() + front.len() <= n {
            keep.extend(front);
        } else {
            let d = crowding_distance(&front, &f);
            let mut order: Vec<usize> = (0..front.len()).collect();
            order.sort_by(|&a, &b| d[b].total_cmp(&d[a]));
            keep.extend(order.into_iter().take(n - keep.len()).map(|k| front[k]));
            break;
        }
    }
    keep.into_iter().map(|i| combined[i].clone()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorting_and_crowding_by_hand() {
        let f = vec![
            vec![1.0, 4.0],
            vec![2.0, 2.0],
            vec![4.0, 1.0],
            vec![3.0, 3.0],
            vec![5.0, 5.0],
        ];
        assert_eq!(
            non_dominated_fronts(&f),
            vec![vec![0, 1, 2], vec![3], vec![4]]
        );
        let d = crowding_distance(&[0, 1, 2], &f);
        assert!(d[0].is_infinite() && d[2].is_infinite());
        // (4 − 1)/3 + (4 − 1)/3 = 2 for the middle point.
        assert!((d[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn finds_the_schaffer_front() {
        // Schaffer's problem: minimise x² and (x − 2)²; the front is x in [0, 2].
        let front = nsga2(
            &[(-10.0, 10.0)],
            |x| vec![x[0] * x[0], (x[0] - 2.0).powi(2)],
            &Nsga2Params {
                generations: 60,
                ..Default::default()
            },
        );
        assert!(front.len() > 50);
        assert!(
            front.iter().all(|s| (-0.01..=2.01).contains(&s.x[0])),
            "{:?}",
            front.iter().map(|s| s.x[0]).collect::<Vec<_>>()
        );
        assert!(
            front.first().is_some_and(|s| s.x[0] < 0.1)
                && front.last().is_some_and(|s| s.x[0] > 1.9)
        );
    }
}

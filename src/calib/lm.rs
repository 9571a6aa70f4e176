//! Levenberg–Marquardt for bundle-shaped least squares: a few global parameters (a camera's
//! intrinsics, or a stereo pair's rotation and translation) shared by many blocks (one pose
//! per view), each block's residuals depending only on the globals and its own parameters.
//!
//! The Jacobian is taken by central differences, block by block, so one iteration costs
//! `2·(globals + block size)` evaluations of each block rather than of the whole problem; the
//! normal equations are small (≤ 100 unknowns here) and solved densely by Cholesky. A general LM
//! crate (`levenberg-marquardt`) pins an older nalgebra and knows nothing of the block shape.

use nalgebra::{DMatrix, DVector};

/// A least-squares problem of globals and per-block parameters.
pub trait BlockProblem {
    /// Parameters in each block.
    fn block_len(&self) -> usize;
    /// Appends block `block`'s residuals, for globals `global` and block parameters `params`, to
    /// `out`. The count must not depend on the parameters.
    fn residuals(&self, global: &[f64], block: usize, params: &[f64], out: &mut Vec<f64>);
}

/// When to stop.
#[derive(Clone, Copy, Debug)]
pub struct LmParams {
    /// Iterations (accepted or not) at most.
    pub max_iterations: u32,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub relative_tolerance: f64,
}

impl Default for LmParams {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            relative_tolerance: 1e-10,
        }
    }
}

/// What [`minimise`] found.
#[derive(Clone, Debug)]
pub struct LmSolution {
    /// The globals at the minimum.
    pub global: Vec<f64>,
    /// Each block's parameters at the minimum.
    pub blocks: Vec<Vec<f64>>,
    /// Σ r² at the minimum.
    pub sum_squares: f64,
    /// Iterations taken.
    pub iterations: u32,
}

fn step_for(x: f64) -> f64 {
    1e-6 * x.abs().max(1e-2)
}

fn block_sum_squares(
    problem: &impl BlockProblem,
    global: &[f64],
    blocks: &[Vec<f64>],
    scratch: &mut Vec<f64>,
) -> f64 {
    blocks
        .iter()
        .enumerate()
        .map(|(b, params)| {
            scratch.clear();
            problem.residuals(global, b, params, scratch);
            scratch.iter().map(|r| r * r).sum::<f64>()
        })
        .sum()
}

/// Minimises Σ r² from the starting point. Blocks with no residuals are left as they are.
pub fn minimise(
    problem: &impl BlockProblem,
    global: Vec<f64>,
    blocks: Vec<Vec<f64>>,
    params: &LmParams,
) -> LmSolution {
    let (n_global, n_block) = (global.len(), problem.block_len());
    let n = n_global + n_block * blocks.len();
    let (mut global, mut blocks) = (global, blocks);
    let mut scratch = Vec::new();
    let mut cost = block_sum_squares(problem, &global, &blocks, &mut scratch);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let (mut plus, mut minus, mut base) = (Vec::new(), Vec::new(), Vec::new());
    while iterations < params.max_iterations {
        // Normal equations JᵀJ δ = −Jᵀr, assembled block by block.
        let mut normal = DMatrix::<f64>::zeros(n, n);
        let mut gradient = DVector::<f64>::zeros(n);
        for (b, block_params) in blocks.iter().enumerate() {
            base.clear();
            problem.residuals(&global, b, block_params, &mut base);
            let m = base.len();
            if m == 0 {
                continue;
            }
            let mut jac = DMatrix::<f64>::zeros(m, n_global + n_block);
            let mut g = global.clone();
            for k in 0..n_global {
                let h = step_for(g[k]);
                g[k] = global[k] + h;
                plus.clear();
                problem.residuals(&g, b, block_params, &mut plus);
                g[k] = global[k] - h;
                minus.clear();
                problem.residuals(&g, b, block_params, &mut minus);
                g[k] = global[k];
                for i in 0..m {
                    jac[(i, k)] = (plus[i] - minus[i]) / (2.0 * h);
                }
            }
            let mut p = block_params.clone();
            for k in 0..n_block {
                let h = step_for(p[k]);
                p[k] = block_params[k] + h;
                plus.clear();
                problem.residuals(&global, b, &p, &mut plus);
                p[k] = block_params[k] - h;
                minus.clear();
                problem.residuals(&global, b, &p, &mut minus);
                p[k] = block_params[k];
                for i in 0..m {
                    jac[(i, n_global + k)] = (plus[i] - minus[i]) / (2.0 * h);
                }
            }
            let jtj = jac.tr_mul(&jac);
            let jtr = jac.tr_mul(&DVector::from_column_slice(&base));
            let index = |k: usize| {
                if k < n_global {
                    k
                } else {
                    n_global + b * n_block + (k - n_global)
                }
            };
            for r in 0..(n_global + n_block) {
                gradient[index(r)] += jtr[r];
                for c in 0..(n_global + n_block) {
                    normal[(index(r), index(c))] += jtj[(r, c)];
                }
            }
        }
        // Parameters nothing depends on (blocks without residuals) are held still.
        for k in 0..n {
            if normal[(k, k)] == 0.0 {
                normal[(k, k)] = 1.0;
            }
        }
        let mut improved = false;
        while iterations < params.max_iterations {
            iterations += 1;
            let mut damped = normal.clone();
            for k in 0..n {
                damped[(k, k)] *= 1.0 + lambda;
            }
            let Some(cholesky) = damped.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let delta = cholesky.solve(&(-&gradient));
            let trial_global: Vec<f64> = (0..n_global).map(|k| global[k] + delta[k]).collect();
            let trial_blocks: Vec<Vec<f64>> = blocks
                .iter()
                .enumerate()
                .map(|(b, p)| {
                    p.iter()
                        .enumerate()
                        .map(|(k, v)| v + delta[n_global + b * n_block + k])
                        .collect()
                })
                .collect();
            let trial = block_sum_squares(problem, &trial_global, &trial_blocks, &mut scratch);
            if trial.is_finite() && trial <= cost {
                let gain = (cost - trial) / cost.max(f64::MIN_POSITIVE);
                global = trial_global;
                blocks = trial_blocks;
                cost = trial;
                lambda = (lambda / 10.0).max(1e-12);
                improved = gain > params.relative_tolerance;
                break;
            }
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
        if !improved {
            break;
        }
    }
    LmSolution {
        global,
        blocks,
        sum_squares: cost,
        iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Circles sharing one radius (global), each with its own centre (block), fitted to points.
    struct Circles {
        points: Vec<Vec<[f64; 2]>>,
    }

    impl BlockProblem for Circles {
        fn block_len(&self) -> usize {
            2
        }

        fn residuals(&self, global: &[f64], block: usize, params: &[f64], out: &mut Vec<f64>) {
            for p in &self.points[block] {
                out.push(
                    ((p[0] - params[0]).powi(2) + (p[1] - params[1]).powi(2)).sqrt() - global[0],
                );
            }
        }
    }

    #[test]
    fn fits_a_shared_radius_and_separate_centres() {
        let centres = [[1.0, 2.0], [-3.0, 0.5], [10.0, -4.0]];
        let points = centres
            .iter()
            .map(|c| {
                (0..12)
                    .map(|k| {
                        let a = f64::from(k) * 0.5;
                        [c[0] + 2.5 * a.cos(), c[1] + 2.5 * a.sin()]
                    })
                    .collect()
            })
            .collect();
        let solution = minimise(
            &Circles { points },
            vec![1.0],
            vec![vec![0.0, 0.0], vec![-2.0, 1.0], vec![9.0, -3.0]],
            &LmParams::default(),
        );
        assert!(
            (solution.global[0] - 2.5).abs() < 1e-8,
            "{:?}",
            solution.global
        );
        for (found, truth) in solution.blocks.iter().zip(centres) {
            assert!((found[0] - truth[0]).abs() < 1e-8 && (found[1] - truth[1]).abs() < 1e-8);
        }
        assert!(solution.sum_squares < 1e-16);
    }
}

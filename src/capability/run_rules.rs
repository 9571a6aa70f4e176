//! The Western Electric run rules on an individuals chart: the four classic tests for a
//! process that is not in statistical control although few points leave the 3σ limits (Western
//! Electric's *Statistical Quality Control Handbook*, 1956; Montgomery, *Introduction to
//! Statistical Quality Control*, ch. 5). σ is the chart's own, MR̄ / d2 (d2 = 1.128), so rule 1
//! is exactly "beyond UCL/LCL". Pure arithmetic on values in production order.
//!
//! A point is flagged when it ends a window that breaks a rule **and** is itself one of the
//! window's points on the breaking side (rules 1–3) or in the run (rule 4): a pattern is then
//! flagged at the point that completes it (a window at the start of the series may be shorter:
//! two far points first break rule 2 at the second), and a normal point that merely follows two far
//! points is not flagged. Limits are strict: a value exactly on a zone boundary is inside it; a
//! value exactly on the centre line breaks a run.

use serde::Serialize;

/// One of the four rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum RunRule {
    /// 1 point beyond 3σ.
    OneBeyond3,
    /// 2 of 3 successive points beyond 2σ on the same side.
    TwoOfThreeBeyond2,
    /// 4 of 5 successive points beyond 1σ on the same side.
    FourOfFiveBeyond1,
    /// 8 successive points on the same side of the centre line.
    EightOnOneSide,
}

impl RunRule {
    /// The rules in their classic order.
    pub const ALL: [RunRule; 4] = [
        RunRule::OneBeyond3,
        RunRule::TwoOfThreeBeyond2,
        RunRule::FourOfFiveBeyond1,
        RunRule::EightOnOneSide,
    ];

    /// The rule's number, 1–4.
    pub fn number(self) -> u8 {
        match self {
            RunRule::OneBeyond3 => 1,
            RunRule::TwoOfThreeBeyond2 => 2,
            RunRule::FourOfFiveBeyond1 => 3,
            RunRule::EightOnOneSide => 4,
        }
    }

    /// What the rule tests, for people (ASCII: tables and chart legends).
    pub fn describe(self) -> &'static str {
        match self {
            RunRule::OneBeyond3 => "1 point beyond 3 sigma",
            RunRule::TwoOfThreeBeyond2 => "2 of 3 beyond 2 sigma, same side",
            RunRule::FourOfFiveBeyond1 => "4 of 5 beyond 1 sigma, same side",
            RunRule::EightOnOneSide => "8 in a row on one side",
        }
    }

    /// (window length, points needed on one side, distance from the centre in σ).
    fn window(self) -> (usize, usize, f64) {
        match self {
            RunRule::OneBeyond3 => (1, 1, 3.0),
            RunRule::TwoOfThreeBeyond2 => (3, 2, 2.0),
            RunRule::FourOfFiveBeyond1 => (5, 4, 1.0),
            RunRule::EightOnOneSide => (8, 8, 0.0),
        }
    }
}

/// The points each rule flags, as indices into the values (ascending).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct RunRuleFindings {
    /// Indices flagged by rules 1, 2, 3, 4 (in [`RunRule::ALL`]'s order).
    pub flagged: [Vec<usize>; 4],
}

impl RunRuleFindings {
    /// The indices `rule` flags.
    pub fn of(&self, rule: RunRule) -> &[usize] {
        &self.flagged[usize::from(rule.number() - 1)]
    }

    /// The rules (numbers) that flag index `i`, ascending.
    pub fn rules_at(&self, i: usize) -> Vec<u8> {
        RunRule::ALL
            .into_iter()
            .filter(|&r| self.of(r).binary_search(&i).is_ok())
            .map(RunRule::number)
            .collect()
    }

    /// Every flagged index, once, ascending.
    pub fn any(&self) -> Vec<usize> {
        let mut all: Vec<usize> = self.flagged.iter().flatten().copied().collect();
        all.sort_unstable();
        all.dedup();
        all
    }
}

/// The indices of `values` that `rule` flags, with the centre line `center` and σ `sigma`.
/// Nothing is flagged when σ is not a positive finite number.
pub fn run_rule(values: &[f64], center: f64, sigma: f64, rule: RunRule) -> Vec<usize> {
    if !(sigma > 0.0 && sigma.is_finite()) {
        return Vec::new();
    }
    let (length, needed, k) = rule.window();
    let limit = k * sigma;
    // +1 above the zone, −1 below it, 0 inside (for rule 4 the zone is the centre line itself).
    let side = |v: f64| {
        if v - center > limit {
            1
        } else if center - v > limit {
            -1
        } else {
            0
        }
    };
    let sides: Vec<i8> = values.iter().map(|&v| side(v)).collect();
    // A window at the start of the series is shorter: 2 far points first are 2 of 3 already.
    (0..values.len())
        .filter(|&i| {
            let last = sides[i];
            let window = &sides[(i + 1).saturating_sub(length)..=i];
            last != 0 && window.iter().filter(|&&s| s == last).count() >= needed
        })
        .collect()
}

/// All four rules on `values` with the centre line `center` and σ `sigma` (the individuals
/// chart's: mean and MR̄ / 1.128).
pub fn western_electric(values: &[f64], center: f64, sigma: f64) -> RunRuleFindings {
    RunRuleFindings {
        flagged: RunRule::ALL.map(|rule| run_rule(values, center, sigma, rule)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values at `center + k·σ` for centre 10, σ 0.5.
    fn at(sigmas: &[f64]) -> Vec<f64> {
        sigmas.iter().map(|k| 10.0 + 0.5 * k).collect()
    }

    fn flags(sigmas: &[f64], rule: RunRule) -> Vec<usize> {
        run_rule(&at(sigmas), 10.0, 0.5, rule)
    }

    #[test]
    fn rule1_flags_points_beyond_three_sigma_either_side() {
        assert_eq!(
            flags(&[0.0, 3.1, 2.9, -3.2, 3.0, 0.0], RunRule::OneBeyond3),
            vec![1, 3],
            "3.0 exactly is on the limit, not beyond"
        );
    }

    #[test]
    fn rule2_needs_two_of_three_beyond_two_sigma_on_one_side() {
        // 2.5, 0, 2.5: two of three above 2σ, flagged at the second (index 3).
        assert_eq!(
            flags(&[0.0, 2.5, 0.0, 2.5, 0.0], RunRule::TwoOfThreeBeyond2),
            vec![3]
        );
        // Opposite sides do not count together.
        assert!(flags(&[2.5, -2.5, 0.0, 0.0], RunRule::TwoOfThreeBeyond2).is_empty());
        // Two far points then a normal one: the normal one is not flagged; the second is.
        assert_eq!(
            flags(&[-2.1, -2.2, 0.0, 0.0], RunRule::TwoOfThreeBeyond2),
            vec![1]
        );
        // Three apart (2.5, 0, 0, 2.5) is not 2 of 3.
        assert!(flags(&[2.5, 0.0, 0.0, 2.5], RunRule::TwoOfThreeBeyond2).is_empty());
    }

    #[test]
    fn rule3_needs_four_of_five_beyond_one_sigma_on_one_side() {
        assert_eq!(
            flags(&[1.5, 1.2, 0.0, 1.1, 1.9, 0.0], RunRule::FourOfFiveBeyond1),
            vec![4]
        );
        // Three of five is not enough.
        assert!(flags(&[1.5, 1.2, 0.0, 0.0, 1.9], RunRule::FourOfFiveBeyond1).is_empty());
        // Below the centre, four in a row from the start: 4 of 5 at the fourth already, and
        // each further one.
        assert_eq!(
            flags(&[-1.5, -1.5, -1.5, -1.5], RunRule::FourOfFiveBeyond1),
            vec![3]
        );
        assert_eq!(
            flags(
                &[-1.5, -1.5, -1.5, -1.5, -1.5, -1.5],
                RunRule::FourOfFiveBeyond1
            ),
            vec![3, 4, 5]
        );
        // 1σ exactly is not beyond.
        assert!(flags(&[1.0, 1.0, 1.0, 1.0, 1.0], RunRule::FourOfFiveBeyond1).is_empty());
    }

    #[test]
    fn rule4_needs_eight_in_a_row_on_one_side() {
        let seven = [0.1; 7];
        assert!(flags(&seven, RunRule::EightOnOneSide).is_empty());
        let mut nine = vec![0.1; 9];
        assert_eq!(flags(&nine, RunRule::EightOnOneSide), vec![7, 8]);
        // A point on the centre line breaks the run.
        nine[4] = 0.0;
        assert!(flags(&nine, RunRule::EightOnOneSide).is_empty());
        let below = [-0.2; 8];
        assert_eq!(flags(&below, RunRule::EightOnOneSide), vec![7]);
    }

    #[test]
    fn no_sigma_flags_nothing_and_the_findings_index_by_rule() {
        assert!(run_rule(&[1.0, 5.0], 3.0, 0.0, RunRule::OneBeyond3).is_empty());
        // A run of 8 at +2.5σ: rules 2, 3 and 4 all fire at its end.
        let values = at(&[2.5; 8]);
        let found = western_electric(&values, 10.0, 0.5);
        assert!(found.of(RunRule::OneBeyond3).is_empty());
        assert_eq!(found.of(RunRule::TwoOfThreeBeyond2), &[1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(found.of(RunRule::FourOfFiveBeyond1), &[3, 4, 5, 6, 7]);
        assert_eq!(found.of(RunRule::EightOnOneSide), &[7]);
        assert_eq!(found.rules_at(7), vec![2, 3, 4]);
        assert_eq!(found.rules_at(0), Vec::<u8>::new());
        assert_eq!(found.any(), vec![1, 2, 3, 4, 5, 6, 7]);
    }
}

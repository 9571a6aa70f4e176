//! Statistical process control of the measured pieces: process capability (Cp, Cpk, Pp, Ppk)
//! against the limits pass/fail uses (the recipe's required grade, or its absolute limits:
//! [`spec_limits_mm`]), the pieces outside them, the individuals / moving-range (I-MR)
//! control chart, and the share of pieces in each grade. Pure arithmetic on values the caller has read; the
//! command that reads the history and prints or plots these is `treadgauge stats`.
//!
//! Conventions (as in every SPC text, e.g. Montgomery's): the within-subgroup sigma of
//! individuals is the average moving range of span 2 divided by d2 = 1.128; the overall sigma
//! is the sample standard deviation (n − 1). Cp/Cpk use the within sigma, Pp/Ppk the overall.

use serde::Serialize;

use crate::capability::run_rules::{RunRuleFindings, western_electric};
use crate::measurand::Measurand;
use crate::verdict::Recipe;

/// d2 for moving ranges of span 2: the expected range of two normal values, in sigmas.
pub const D2: f64 = 1.128;

/// The individuals chart's limits are the centre ± this many average moving ranges (3 / d2).
pub const E2: f64 = 2.66;

/// The moving-range chart's upper limit is this many average moving ranges (D4 for span 2).
pub const D4: f64 = 3.267;

/// Process capability of one dimension against its specification limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Capability {
    /// Values.
    pub n: usize,
    /// Their mean, mm.
    pub mean: f64,
    /// Within sigma: average moving range / d2, mm.
    pub sd_within: f64,
    /// Overall sigma: the sample standard deviation (n − 1), mm.
    pub sd_overall: f64,
    /// (U − L) / 6·σ_within; `None` when σ_within is 0.
    pub cp: Option<f64>,
    /// min(U − μ, μ − L) / 3·σ_within; `None` when σ_within is 0.
    pub cpk: Option<f64>,
    /// (U − L) / 6·σ_overall; `None` when σ_overall is 0.
    pub pp: Option<f64>,
    /// min(U − μ, μ − L) / 3·σ_overall; `None` when σ_overall is 0.
    pub ppk: Option<f64>,
    /// The lower specification limit L used, mm.
    pub lower: f64,
    /// The upper specification limit U used, mm.
    pub upper: f64,
}

impl Capability {
    /// The figures in one line for people, as the charts carry it (`n/a` where σ is 0).
    pub fn summary(&self) -> String {
        let index = |v: Option<f64>| v.map_or("n/a".to_owned(), |v| format!("{v:.2}"));
        format!(
            "n {}  mean {:.3}  s within {:.4}  s overall {:.4}  Cp {}  Cpk {}  Pp {}  Ppk {}",
            self.n,
            self.mean,
            self.sd_within,
            self.sd_overall,
            index(self.cp),
            index(self.cpk),
            index(self.pp),
            index(self.ppk)
        )
    }
}

/// The absolute differences of neighbouring values (one fewer than the values).
pub fn moving_ranges(values: &[f64]) -> Vec<f64> {
    values.windows(2).map(|w| (w[1] - w[0]).abs()).collect()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Capability of `values` (mm, in production order: the moving ranges follow it) against the
/// limits `lower`..`upper` (mm; an infinite one makes the specification one-sided: Cp and Pp
/// are then `None`, Cpk and Ppk come from the finite side). `None` for fewer than 2 values or a value that is not finite.
pub fn capability(values: &[f64], lower: f64, upper: f64) -> Option<Capability> {
    if values.len() < 2 || !values.iter().all(|v| v.is_finite()) {
        return None;
    }
    let n = values.len();
    let mean = mean(values);
    let squares: f64 = values.iter().map(|v| (v - mean).powi(2)).sum();
    let sd_overall = (squares / (n as f64 - 1.0)).sqrt();
    let sd_within = self::mean(&moving_ranges(values)) / D2;
    // A one-sided specification (an infinite limit) has a Cpk from its one side and no Cp.
    let two_sided = lower.is_finite() && upper.is_finite();
    let indices = |sigma: f64| {
        let usable = sigma > 0.0 && sigma.is_finite();
        (
            (usable && two_sided).then(|| (upper - lower) / (6.0 * sigma)),
            usable.then(|| (upper - mean).min(mean - lower) / (3.0 * sigma)),
        )
    };
    let (cp, cpk) = indices(sd_within);
    let (pp, ppk) = indices(sd_overall);
    Some(Capability {
        n,
        mean,
        sd_within,
        sd_overall,
        cp,
        cpk,
        pp,
        ppk,
        lower,
        upper,
    })
}

/// The individuals / moving-range control chart of one dimension.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IndividualsChart {
    /// Centre line: the mean of the individuals, mm.
    pub center: f64,
    /// Upper control limit: centre + 2.66·MR̄, mm.
    pub ucl: f64,
    /// Lower control limit: centre − 2.66·MR̄, mm.
    pub lcl: f64,
    /// The average moving range MR̄, mm (the moving-range chart's centre line).
    pub mr_center: f64,
    /// The moving-range chart's upper limit 3.267·MR̄, mm (its lower limit is 0).
    pub mr_ucl: f64,
    /// Indices of the individuals strictly outside LCL..UCL, ascending.
    pub beyond: Vec<usize>,
    /// Indices `i` (≥ 1) whose moving range |x[i] − x[i−1]| is strictly above the MR UCL.
    pub mr_beyond: Vec<usize>,
    /// The Western Electric run rules on the individuals, σ = MR̄ / d2
    /// ([`crate::capability::run_rules`]).
    pub run_rules: RunRuleFindings,
}

/// The I-MR chart of `values` (mm, in production order). `None` for fewer than 2 values or a
/// value that is not finite.
pub fn individuals_chart(values: &[f64]) -> Option<IndividualsChart> {
    if values.len() < 2 || !values.iter().all(|v| v.is_finite()) {
        return None;
    }
    let center = mean(values);
    let ranges = moving_ranges(values);
    let mr_center = mean(&ranges);
    let (ucl, lcl, mr_ucl) = (
        center + E2 * mr_center,
        center - E2 * mr_center,
        D4 * mr_center,
    );
    let beyond = (0..values.len())
        .filter(|&i| values[i] > ucl || values[i] < lcl)
        .collect();
    let mr_beyond = (0..ranges.len())
        .filter(|&i| ranges[i] > mr_ucl)
        .map(|i| i + 1)
        .collect();
    Some(IndividualsChart {
        center,
        ucl,
        lcl,
        mr_center,
        mr_ucl,
        beyond,
        mr_beyond,
        run_rules: western_electric(values, center, mr_center / D2),
    })
}

/// How many pieces fell in each grade of one dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct GradeShares {
    /// Pieces counted.
    pub pieces: usize,
    /// Pieces per grade: index 0 invalid (grade 0 or not measured), 1–3 the tightest grade met,
    /// 4 outside grade 3.
    pub counts: [usize; 5],
}

impl GradeShares {
    /// Counts `grades` (0 invalid, 1–4; anything else counts as invalid).
    pub fn of(grades: impl IntoIterator<Item = u8>) -> Self {
        let mut shares = Self::default();
        for grade in grades {
            shares.add(grade);
        }
        shares
    }

    /// Counts one more piece of `grade` (0 invalid, 1–4; anything else counts as invalid).
    pub fn add(&mut self, grade: u8) {
        let index = if (1..=4).contains(&grade) {
            usize::from(grade)
        } else {
            0
        };
        self.counts[index] += 1;
        self.pieces += 1;
    }

    /// The share (0–1) of the pieces in `grade` (0 for invalid); `None` when no piece was
    /// counted or the grade is beyond 4.
    pub fn share(&self, grade: u8) -> Option<f64> {
        let count = *self.counts.get(usize::from(grade))?;
        (self.pieces > 0).then(|| count as f64 / self.pieces as f64)
    }

    /// The share of invalid pieces (see [`Self::share`]).
    pub fn invalid_share(&self) -> Option<f64> {
        self.share(0)
    }
}

/// Where a dimension's specification limits come from: as pass/fail takes them
/// ([`crate::verdict::judge`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitBasis {
    /// The recipe's required grade: nominal ± this many tenths of a percent.
    Grade {
        /// The required grade, 1–3.
        grade: u8,
        /// Its half-width, tenths of a percent of nominal (SW2: 25 = ±2.5 %).
        tenths_pct: i64,
    },
    /// The recipe's own `lower_mm`/`upper_mm` (deviations from nominal); a side not given is
    /// open.
    Absolute,
}

/// A dimension's specification limits, mm, and where they come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecLimits {
    /// Lower limit L, mm; `-inf` when the recipe gives only an upper limit.
    pub lower: f64,
    /// Upper limit U, mm; `+inf` when the recipe gives only a lower limit.
    pub upper: f64,
    /// Where they come from.
    pub basis: LimitBasis,
}

impl SpecLimits {
    /// What the limits are, for people and for `--json`: `grade 2 (+-2.5 %)` or `recipe
    /// limits (-0.800 / +1.200 mm)`.
    pub fn describe(&self) -> String {
        match self.basis {
            LimitBasis::Grade { grade, tenths_pct } => format!(
                "grade {grade} (+-{}.{} %)",
                tenths_pct / 10,
                tenths_pct % 10
            ),
            LimitBasis::Absolute => "recipe limits".to_owned(),
        }
    }

    /// The short name of the basis: `grade 2` or `recipe limits` (a chart's line labels).
    pub fn short(&self) -> String {
        match self.basis {
            LimitBasis::Grade { grade, .. } => format!("grade {grade}"),
            LimitBasis::Absolute => "recipe limits".to_owned(),
        }
    }
}

/// The limits `recipe` passes `dimension` within, mm, as [`crate::verdict::judge`] applies
/// them: with `lower_mm` or `upper_mm` given, nominal + those deviations (a side not given is
/// open, ∓inf); else nominal ∓ the required grade's band (SW1/2/3 ±2.0/2.5/3.0 % for length
/// and width, ST1/2/3 ±3.5/5.0/7.0 % for thickness). Judging rounds to whole micrometres, so a
/// value within 0.5 µm of a limit may be judged either side of it.
pub fn spec_limits_mm(recipe: &Recipe, dimension: Measurand) -> SpecLimits {
    let spec = recipe.spec(dimension);
    let nominal = spec.nominal_mm;
    if spec.lower_mm.is_some() || spec.upper_mm.is_some() {
        return SpecLimits {
            lower: spec.lower_mm.map_or(f64::NEG_INFINITY, |l| nominal + l),
            upper: spec.upper_mm.map_or(f64::INFINITY, |u| nominal + u),
            basis: LimitBasis::Absolute,
        };
    }
    let bands = dimension.scale().grade_tenths_pct();
    let grade = spec.grade.clamp(1, 3);
    let tenths_pct = bands[usize::from(grade) - 1];
    let half = tenths_pct as f64 / 1000.0 * nominal.abs();
    SpecLimits {
        lower: nominal - half,
        upper: nominal + half,
        basis: LimitBasis::Grade { grade, tenths_pct },
    }
}

/// Indices of `values` strictly outside `lower`..`upper` (out of specification), ascending.
pub fn out_of_spec(values: &[f64], lower: f64, upper: f64) -> Vec<usize> {
    (0..values.len())
        .filter(|&i| values[i] < lower || values[i] > upper)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    fn close_some(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| close(a, b))
    }

    #[test]
    fn five_values_worked_by_hand() {
        // 100.0, 100.4, 99.8, 100.2, 100.6 against 98..102:
        // mean = 501.0 / 5 = 100.2; deviations −0.2, +0.2, −0.4, 0, +0.4; squares
        // 0.04 + 0.04 + 0.16 + 0 + 0.16 = 0.40; s² = 0.40 / 4 = 0.1, σ_overall = √0.1.
        // Moving ranges 0.4, 0.6, 0.4, 0.4: MR̄ = 1.8 / 4 = 0.45; σ_within = 0.45 / 1.128.
        // Cp = 4 / (6 × 0.45 / 1.128) = 4 × 1.128 / 2.7 = 1.671111…;
        // Cpk = min(102 − 100.2, 100.2 − 98) / (3 × 0.45 / 1.128) = 1.8 × 1.128 / 1.35 = 1.504;
        // Pp = 4 / (6√0.1) = 2.108185…; Ppk = 1.8 / (3√0.1) = 1.897366….
        let values = [100.0, 100.4, 99.8, 100.2, 100.6];
        let c = capability(&values, 98.0, 102.0).expect("5 values");
        assert_eq!(c.n, 5);
        assert!(close(c.mean, 100.2), "{c:?}");
        assert!(close(c.sd_overall, 0.1f64.sqrt()), "{c:?}");
        assert!(close(c.sd_within, 0.45 / 1.128), "{c:?}");
        assert!(close_some(c.cp, 4.0 * 1.128 / 2.7), "{c:?}");
        assert!(close_some(c.cpk, 1.504), "{c:?}");
        assert!(close_some(c.pp, 4.0 / (6.0 * 0.1f64.sqrt())), "{c:?}");
        assert!(close_some(c.ppk, 1.8 / (3.0 * 0.1f64.sqrt())), "{c:?}");
        assert!(close(4.0 / (6.0 * 0.1f64.sqrt()), 2.108_185_106_778_92));
        assert_eq!(
            c.summary(),
            "n 5  mean 100.200  s within 0.3989  s overall 0.3162  Cp 1.67  Cpk 1.50  Pp 2.11  \
             Ppk 1.90"
        );
        // I-MR: centre 100.2, limits 100.2 ± 2.66 × 0.45 = 100.2 ± 1.197: 99.003..101.397;
        // MR UCL = 3.267 × 0.45 = 1.47015. Nothing beyond.
        let chart = individuals_chart(&values).expect("5 values");
        assert!(close(chart.center, 100.2), "{chart:?}");
        assert!(close(chart.ucl, 101.397), "{chart:?}");
        assert!(close(chart.lcl, 99.003), "{chart:?}");
        assert!(close(chart.mr_center, 0.45), "{chart:?}");
        assert!(close(chart.mr_ucl, 1.47015), "{chart:?}");
        assert!(chart.beyond.is_empty() && chart.mr_beyond.is_empty());
    }

    #[test]
    fn a_spike_is_beyond_both_charts() {
        // Nine 10.0 then 12.0: mean 102 / 10 = 10.2; moving ranges eight 0 and one 2:
        // MR̄ = 2 / 9; UCL = 10.2 + 2.66 × 2/9 = 10.791111…, LCL = 9.608888…: only 12.0 (index 9)
        // is beyond; MR UCL = 3.267 × 2/9 = 0.726: the range 2 ending at index 9 is beyond.
        let mut values = vec![10.0; 9];
        values.push(12.0);
        let chart = individuals_chart(&values).expect("10 values");
        assert!(close(chart.ucl, 10.2 + 2.66 * 2.0 / 9.0), "{chart:?}");
        assert!(close(chart.lcl, 10.2 - 2.66 * 2.0 / 9.0), "{chart:?}");
        assert!(close(chart.mr_ucl, 0.726), "{chart:?}");
        assert_eq!(chart.beyond, vec![9]);
        assert_eq!(chart.mr_beyond, vec![9]);
        // Capability off-centre: Cpk from the nearer limit (upper, 11 − 10.2 = 0.8) over
        // 3σ_within = 3 × (2/9) / 1.128.
        let c = capability(&values, 9.0, 11.0).expect("10 values");
        assert!(close_some(c.cpk, 0.8 / (3.0 * 2.0 / 9.0 / 1.128)), "{c:?}");
        // A mean outside the limits gives a negative Cpk.
        let c = capability(&values, 8.0, 9.5).expect("10 values");
        assert!(c.cpk.is_some_and(|k| k < 0.0), "{c:?}");
    }

    #[test]
    fn too_few_or_constant_values_give_no_index() {
        assert_eq!(capability(&[], 0.0, 1.0), None);
        assert_eq!(capability(&[1.0], 0.0, 1.0), None);
        assert_eq!(individuals_chart(&[1.0]), None);
        assert_eq!(capability(&[1.0, f64::NAN], 0.0, 1.0), None);
        let c = capability(&[0.5; 4], 0.0, 1.0).expect("4 values");
        assert_eq!((c.cp, c.cpk, c.pp, c.ppk), (None, None, None, None));
        assert!(close(c.mean, 0.5) && c.sd_within == 0.0 && c.sd_overall == 0.0);
        // Two values: one moving range; s = |a − b| / √2.
        let c = capability(&[1.0, 1.2], 0.0, 2.0).expect("2 values");
        assert!(close(c.sd_within, 0.2 / 1.128), "{c:?}");
        assert!(close(c.sd_overall, 0.2 / 2f64.sqrt()), "{c:?}");
        let chart = individuals_chart(&[0.5; 3]).expect("3 values");
        assert!(chart.beyond.is_empty() && chart.ucl == chart.lcl);
    }

    #[test]
    fn grade_shares_count_invalid_and_out_of_range_grades() {
        // Grades 1, 1, 2, 4, 0, 7 (7 is not a grade: invalid): 6 pieces; grade 1 2/6, grade 2
        // 1/6, grade 3 0, grade 4 1/6, invalid 2/6.
        let shares = GradeShares::of([1, 1, 2, 4, 0, 7]);
        assert_eq!(shares.pieces, 6);
        assert_eq!(shares.counts, [2, 2, 1, 0, 1]);
        assert!(close_some(shares.share(1), 2.0 / 6.0));
        assert!(close_some(shares.share(3), 0.0));
        assert!(close_some(shares.invalid_share(), 2.0 / 6.0));
        assert_eq!(shares.share(5), None);
        assert_eq!(GradeShares::default().share(1), None);
    }

    #[test]
    fn limits_follow_the_required_grade_or_the_absolute_limits() {
        // Grade 2 (Recipe::nominal): length 150 ±2.5 % = ±3.75 → 146.25..153.75; width 37
        // ±0.925 → 36.075..37.925; thickness 26 ST2 ±5.0 % = ±1.3 → 24.7..27.3.
        let mut recipe = Recipe::nominal(150.0, 37.0, 26.0);
        let l = spec_limits_mm(&recipe, Measurand::Length);
        assert!(close(l.lower, 146.25) && close(l.upper, 153.75), "{l:?}");
        assert_eq!(l.describe(), "grade 2 (+-2.5 %)");
        let w = spec_limits_mm(&recipe, Measurand::Width);
        assert!(close(w.lower, 36.075) && close(w.upper, 37.925), "{w:?}");
        let t = spec_limits_mm(&recipe, Measurand::Thickness);
        assert!(close(t.lower, 24.7) && close(t.upper, 27.3), "{t:?}");
        assert_eq!(t.short(), "grade 2");
        // Grade 1 and 3: ±2.0 % (147..153) and ST3 ±7.0 % (24.18..27.82).
        recipe.specs[Measurand::Length].grade = 1;
        recipe.specs[Measurand::Thickness].grade = 3;
        let l = spec_limits_mm(&recipe, Measurand::Length);
        assert!(close(l.lower, 147.0) && close(l.upper, 153.0), "{l:?}");
        let t = spec_limits_mm(&recipe, Measurand::Thickness);
        assert!(close(t.lower, 24.18) && close(t.upper, 27.82), "{t:?}");
        // Explicit limits win over the grade, as in judging; a side not given is open.
        recipe.specs[Measurand::Thickness].lower_mm = Some(-0.8);
        recipe.specs[Measurand::Thickness].upper_mm = Some(1.2);
        let t = spec_limits_mm(&recipe, Measurand::Thickness);
        assert!(close(t.lower, 25.2) && close(t.upper, 27.2), "{t:?}");
        assert_eq!(t.basis, LimitBasis::Absolute);
        recipe.specs[Measurand::Thickness].upper_mm = None;
        let t = spec_limits_mm(&recipe, Measurand::Thickness);
        assert!(close(t.lower, 25.2) && t.upper == f64::INFINITY, "{t:?}");
    }

    #[test]
    fn the_limits_agree_with_judging_at_the_boundary() {
        // A value on the grade-2 limit passes, one micrometre beyond fails; out_of_spec marks
        // exactly the failing ones.
        let recipe = Recipe::nominal(150.0, 37.0, 26.0);
        let l = spec_limits_mm(&recipe, Measurand::Length);
        let values = [l.upper, l.upper + 0.001, l.lower, l.lower - 0.001, 150.0];
        let judged: Vec<bool> = values
            .iter()
            .map(|&v| {
                crate::verdict::judge(Measurand::Length, Some(v), recipe.spec(Measurand::Length))
                    .pass
            })
            .collect();
        assert_eq!(judged, [true, false, true, false, true]);
        assert_eq!(out_of_spec(&values, l.lower, l.upper), vec![1, 3]);
    }

    #[test]
    fn a_one_sided_spec_has_cpk_but_no_cp() {
        let values = [100.0, 100.4, 99.8, 100.2, 100.6];
        let c = capability(&values, f64::NEG_INFINITY, 102.0).expect("5 values");
        assert_eq!((c.cp, c.pp), (None, None));
        assert!(close_some(c.cpk, 1.8 / (3.0 * 0.45 / 1.128)), "{c:?}");
    }
}

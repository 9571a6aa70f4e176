//! The type-1 gauge study: repeated measurements of one master against its known size, the
//! gauge's spread and bias set against the feature's tolerance (Cg, Cgk), as a quality
//! engineer asks for before trusting a gauge. Pure arithmetic; the command that measures the
//! master and prints or plots the study is `treadgauge gauge-study`.

use crate::measurand::Measurand;

/// A type-1 study needs at least this many measurements of the master.
pub const MIN_MEASUREMENTS: usize = 25;

/// Cg and Cgk both at least this: the gauge is capable.
pub const CAPABLE_INDEX: f64 = 1.33;

/// One dimension's type-1 study.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Type1 {
    /// Measurements.
    pub n: usize,
    /// Their mean, mm.
    pub mean: f64,
    /// Their sample standard deviation (n − 1), mm.
    pub s: f64,
    /// Mean − the master's reference value, mm.
    pub bias: f64,
    /// Potential capability 0.2·T / (6·s); infinite (JSON `null`) when s is 0.
    pub cg: f64,
    /// Critical capability (0.1·T − |bias|) / (3·s); ±infinite (JSON `null`) when s is 0.
    pub cgk: f64,
    /// Cg ≥ 1.33 and Cgk ≥ 1.33.
    pub capable: bool,
}

/// Why a study cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StudyError {
    /// Fewer measurements than [`MIN_MEASUREMENTS`].
    #[error("{n} measurements of the master; a type-1 study needs at least {MIN_MEASUREMENTS}")]
    TooFew {
        /// The measurements there were.
        n: usize,
    },
    /// The tolerance width is not a positive number of millimetres.
    #[error("tolerance width {tolerance_mm} mm: must be positive")]
    Tolerance {
        /// What was given.
        tolerance_mm: f64,
    },
}

/// The grade-1 tolerance width T of a dimension at its nominal value, mm: twice the grade-1
/// band (SW1 ±2.0 % for length and width, ST1 ±3.5 % for thickness).
pub fn grade1_tolerance_mm(dimension: Measurand, nominal_mm: f64) -> f64 {
    let tenths_pct = dimension.scale().grade_tenths_pct()[0] as f64;
    2.0 * tenths_pct / 1000.0 * nominal_mm.abs()
}

/// The statistics of a type-1 study without the count check (for two or more values; one
/// value gives s = NaN).
pub fn type1_statistics(values: &[f64], reference_mm: f64, tolerance_mm: f64) -> Type1 {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let squares: f64 = values.iter().map(|v| (v - mean).powi(2)).sum();
    let s = (squares / (n as f64 - 1.0)).sqrt();
    let bias = mean - reference_mm;
    let cg = 0.2 * tolerance_mm / (6.0 * s);
    let cgk = (0.1 * tolerance_mm - bias.abs()) / (3.0 * s);
    Type1 {
        n,
        mean,
        s,
        bias,
        cg,
        cgk,
        capable: cg >= CAPABLE_INDEX && cgk >= CAPABLE_INDEX,
    }
}

/// A type-1 study of `values` (measurements of a master of size `reference_mm`) against the
/// tolerance width `tolerance_mm`; refused below [`MIN_MEASUREMENTS`], naming the count.
pub fn type1_study(
    values: &[f64],
    reference_mm: f64,
    tolerance_mm: f64,
) -> Result<Type1, StudyError> {
    if values.len() < MIN_MEASUREMENTS {
        return Err(StudyError::TooFew { n: values.len() });
    }
    if !(tolerance_mm.is_finite() && tolerance_mm > 0.0) {
        return Err(StudyError::Tolerance { tolerance_mm });
    }
    Ok(type1_statistics(values, reference_mm, tolerance_mm))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn five_values_worked_by_hand() {
        // Master 10.00 mm, readings 10.02, 9.98, 10.04, 10.00, 10.06:
        // mean = 50.10 / 5 = 10.02; deviations 0, −0.04, +0.02, −0.02, +0.04;
        // squares sum 0 + 0.0016 + 0.0004 + 0.0004 + 0.0016 = 0.0040; s² = 0.0040 / 4 = 0.001,
        // s = 0.0316228; bias = +0.02.
        // T = 1 mm: Cg = 0.2 / (6 × 0.0316228) = 0.2 / 0.1897367 = 1.054093;
        // Cgk = (0.1 − 0.02) / (3 × 0.0316228) = 0.08 / 0.0948683 = 0.843274: not capable.
        let values = [10.02, 9.98, 10.04, 10.00, 10.06];
        let study = type1_statistics(&values, 10.0, 1.0);
        assert_eq!(study.n, 5);
        assert!(close(study.mean, 10.02), "{study:?}");
        assert!(close(study.s, 0.0316228), "{study:?}");
        assert!(close(study.bias, 0.02), "{study:?}");
        assert!(close(study.cg, 1.054093), "{study:?}");
        assert!(close(study.cgk, 0.843274), "{study:?}");
        assert!(!study.capable);
        // T = 2 mm: Cg = 0.4 / 0.1897367 = 2.108185; Cgk = (0.2 − 0.02) / 0.0948683 = 1.897367.
        let wide = type1_statistics(&values, 10.0, 2.0);
        assert!(
            close(wide.cg, 2.108185) && close(wide.cgk, 1.897367),
            "{wide:?}"
        );
        assert!(wide.capable);
    }

    #[test]
    fn a_bias_beyond_a_tenth_of_the_tolerance_gives_a_negative_cgk() {
        // Readings 1.1, 1.3 of a 1.0 master: mean 1.2, s = √(2 × 0.01 / 1) = 0.141421,
        // bias 0.2; T = 1: Cgk = (0.1 − 0.2) / (3 × 0.141421) = −0.235702.
        let study = type1_statistics(&[1.1, 1.3], 1.0, 1.0);
        assert!(close(study.cgk, -0.235702), "{study:?}");
        assert!(!study.capable);
    }

    #[test]
    fn fewer_than_25_measurements_are_refused_naming_the_count() {
        let err = type1_study(&[1.0; 24], 1.0, 1.0).expect_err("24 < 25");
        assert_eq!(err, StudyError::TooFew { n: 24 });
        assert!(err.to_string().contains("24 measurements"), "{err}");
        assert!(type1_study(&[1.0, 1.1].repeat(13), 1.0, 1.0).is_ok());
        assert!(type1_study(&[1.0; 30], 1.0, 0.0).is_err());
    }

    #[test]
    fn grade1_tolerance_is_twice_sw1_or_st1_of_nominal() {
        // 2 × 2.0 % × 200 mm = 8 mm; 2 × 3.5 % × 26 mm = 1.82 mm.
        assert!(close(grade1_tolerance_mm(Measurand::Length, 200.0), 8.0));
        assert!(close(grade1_tolerance_mm(Measurand::Width, 150.0), 6.0));
        assert!(close(grade1_tolerance_mm(Measurand::Thickness, 26.0), 1.82));
    }
}

//! Recipes and verdicts: nominal dimensions, tolerance grades (paper Table 7, as fixed by the PLC
//! interface), optional absolute and asymmetric limits, and pass/fail. Pure and exhaustively
//! tested; integer micrometres make the inclusive grade boundaries exact.

use serde::{Deserialize, Serialize};

/// The three measured dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Dimension {
    /// Along the belt's running direction.
    Length,
    /// Across the belt.
    Width,
    /// Height above the belt.
    Thickness,
}

impl Dimension {
    /// Grade tolerances in tenths of a percent: SW (length, width) 2.0/2.5/3.0 %, ST
    /// (thickness) 3.5/5.0/7.0 %.
    pub fn grade_tenths_pct(self) -> [i64; 3] {
        match self {
            Dimension::Length | Dimension::Width => [20, 25, 30],
            Dimension::Thickness => [35, 50, 70],
        }
    }
}

/// What one dimension must meet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DimensionSpec {
    /// Nominal value, mm.
    pub nominal_mm: f64,
    /// Required grade, 1–3 (the piece passes this dimension at this grade or tighter).
    #[serde(default = "default_grade")]
    pub grade: u8,
    /// Optional absolute limit below nominal, mm (negative, e.g. −1.5). When either limit is
    /// given, pass/fail follows the limits instead of the grade.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower_mm: Option<f64>,
    /// Optional absolute limit above nominal, mm (positive).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper_mm: Option<f64>,
}

fn default_grade() -> u8 {
    2
}

/// A recipe: what the current product must measure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recipe {
    /// Recipe number, reported to the PLC with every verdict.
    #[serde(default = "default_recipe_id")]
    pub id: u16,
    /// A name for people.
    #[serde(default)]
    pub name: String,
    /// Length requirement.
    pub length: DimensionSpec,
    /// Width requirement.
    pub width: DimensionSpec,
    /// Thickness requirement.
    pub thickness: DimensionSpec,
}

fn default_recipe_id() -> u16 {
    1
}

/// A recipe that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("recipe field `{field}`: {reason}")]
pub struct RecipeError {
    /// Dotted field name, e.g. `length.grade`.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl Recipe {
    /// A recipe with the given nominals (mm) and grade 2 everywhere.
    pub fn nominal(length_mm: f64, width_mm: f64, thickness_mm: f64) -> Self {
        let spec = |nominal_mm| DimensionSpec {
            nominal_mm,
            grade: 2,
            lower_mm: None,
            upper_mm: None,
        };
        Self {
            id: 1,
            name: String::new(),
            length: spec(length_mm),
            width: spec(width_mm),
            thickness: spec(thickness_mm),
        }
    }

    /// The spec of one dimension.
    pub fn spec(&self, dimension: Dimension) -> &DimensionSpec {
        match dimension {
            Dimension::Length => &self.length,
            Dimension::Width => &self.width,
            Dimension::Thickness => &self.thickness,
        }
    }

    /// Checks every value.
    pub fn validate(&self) -> Result<(), RecipeError> {
        for (name, spec) in [
            ("length", &self.length),
            ("width", &self.width),
            ("thickness", &self.thickness),
        ] {
            let err = |field: &str, reason: String| RecipeError {
                field: format!("{name}.{field}"),
                reason,
            };
            if !(spec.nominal_mm.is_finite()
                && spec.nominal_mm > 0.0
                && spec.nominal_mm < 2_000_000.0)
            {
                return Err(err(
                    "nominal_mm",
                    format!("must be a positive length in mm, got {}", spec.nominal_mm),
                ));
            }
            if !(1..=3).contains(&spec.grade) {
                return Err(err(
                    "grade",
                    format!("must be 1, 2 or 3, got {}", spec.grade),
                ));
            }
            if let Some(lower) = spec.lower_mm
                && !(lower.is_finite() && lower <= 0.0)
            {
                return Err(err(
                    "lower_mm",
                    format!("must be ≤ 0 (a deviation below nominal), got {lower}"),
                ));
            }
            if let Some(upper) = spec.upper_mm
                && !(upper.is_finite() && upper >= 0.0)
            {
                return Err(err(
                    "upper_mm",
                    format!("must be ≥ 0 (a deviation above nominal), got {upper}"),
                ));
            }
        }
        Ok(())
    }
}

/// The judgement of one dimension (also what the PLC map shows of it; the default is invalid).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DimensionVerdict {
    /// Measured value, µm; `None` when not measured.
    pub value_um: Option<i32>,
    /// Measured − nominal, µm.
    pub deviation_um: Option<i32>,
    /// Deviation in 0.01 % of nominal.
    pub deviation_cpct: Option<i16>,
    /// 1–3: the tightest grade met; 4: outside grade 3; 0: invalid.
    pub grade: u8,
    /// Valid and within the requirement.
    pub pass: bool,
    /// Below the lower bound of the requirement.
    pub too_small: bool,
    /// Above the upper bound of the requirement.
    pub too_large: bool,
}

/// Judges one measured value (mm; `None` when invalid) against its spec.
pub fn judge(
    dimension: Dimension,
    value_mm: Option<f64>,
    spec: &DimensionSpec,
) -> DimensionVerdict {
    let invalid = DimensionVerdict {
        value_um: None,
        deviation_um: None,
        deviation_cpct: None,
        grade: 0,
        pass: false,
        too_small: false,
        too_large: false,
    };
    let Some(value_mm) = value_mm.filter(|v| v.is_finite() && v.abs() < 2_000_000.0) else {
        return invalid;
    };
    let value_um = (value_mm * 1000.0).round() as i64;
    let nominal_um = (spec.nominal_mm * 1000.0).round() as i64;
    let dev = value_um - nominal_um;
    let grade = dimension
        .grade_tenths_pct()
        .iter()
        .position(|&tenths| dev.abs() * 1000 <= nominal_um * tenths)
        .map_or(4, |g| g as u8 + 1);
    let (too_small, too_large) = if spec.lower_mm.is_some() || spec.upper_mm.is_some() {
        let lower = spec
            .lower_mm
            .map_or(i64::MIN, |l| (l * 1000.0).round() as i64);
        let upper = spec
            .upper_mm
            .map_or(i64::MAX, |u| (u * 1000.0).round() as i64);
        (dev < lower, dev > upper)
    } else {
        let outside = grade > spec.grade;
        (outside && dev < 0, outside && dev > 0)
    };
    let cpct = (dev as f64 * 10_000.0 / nominal_um as f64).round();
    DimensionVerdict {
        value_um: i32::try_from(value_um).ok(),
        deviation_um: i32::try_from(dev).ok(),
        deviation_cpct: (cpct.abs() <= f64::from(i16::MAX)).then_some(cpct as i16),
        grade,
        pass: !too_small && !too_large,
        too_small,
        too_large,
    }
}

/// The judgement of a piece.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Verdict {
    /// Recipe judged against.
    pub recipe_id: u16,
    pub length: DimensionVerdict,
    pub width: DimensionVerdict,
    pub thickness: DimensionVerdict,
    /// All three pass.
    pub pass: bool,
    /// Worst of the three grades; 0 if any is invalid.
    pub overall_grade: u8,
}

/// Judges a piece (values in mm, `None` when invalid).
pub fn judge_piece(
    recipe: &Recipe,
    length: Option<f64>,
    width: Option<f64>,
    thickness: Option<f64>,
) -> Verdict {
    let length = judge(Dimension::Length, length, &recipe.length);
    let width = judge(Dimension::Width, width, &recipe.width);
    let thickness = judge(Dimension::Thickness, thickness, &recipe.thickness);
    let grades = [length.grade, width.grade, thickness.grade];
    Verdict {
        recipe_id: recipe.id,
        pass: length.pass && width.pass && thickness.pass,
        overall_grade: if grades.contains(&0) {
            0
        } else {
            grades.into_iter().max().unwrap_or(0)
        },
        length,
        width,
        thickness,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(nominal_mm: f64, grade: u8) -> DimensionSpec {
        DimensionSpec {
            nominal_mm,
            grade,
            lower_mm: None,
            upper_mm: None,
        }
    }

    #[test]
    fn grade_boundaries_are_inclusive() {
        let s = spec(100.0, 1);
        // SW1 is ±2.0 %: 102.000 is grade 1, 102.001 grade 2.
        assert_eq!(judge(Dimension::Length, Some(102.0), &s).grade, 1);
        assert_eq!(judge(Dimension::Length, Some(102.001), &s).grade, 2);
        assert_eq!(judge(Dimension::Length, Some(97.5), &s).grade, 2);
        assert_eq!(judge(Dimension::Length, Some(97.0), &s).grade, 3);
        assert_eq!(judge(Dimension::Length, Some(96.999), &s).grade, 4);
        // ST is ±3.5/5/7 %.
        let t = spec(26.0, 2);
        assert_eq!(judge(Dimension::Thickness, Some(26.91), &t).grade, 1);
        assert_eq!(judge(Dimension::Thickness, Some(27.3), &t).grade, 2);
        assert_eq!(judge(Dimension::Thickness, Some(27.82), &t).grade, 3);
        assert_eq!(judge(Dimension::Thickness, Some(27.83), &t).grade, 4);
    }

    #[test]
    fn pass_follows_required_grade_and_direction() {
        let s = spec(150.0, 2);
        let v = judge(Dimension::Length, Some(153.75), &s); // +2.5 %: grade 2
        assert!(v.pass && v.grade == 2);
        let v = judge(Dimension::Length, Some(153.76), &s);
        assert!(!v.pass && v.too_large && !v.too_small && v.grade == 3);
        let v = judge(Dimension::Length, Some(146.0), &s);
        assert!(!v.pass && v.too_small);
        assert_eq!(v.deviation_um, Some(-4000));
        assert_eq!(v.deviation_cpct, Some(-267));
        assert_eq!(v.value_um, Some(146_000));
    }

    #[test]
    fn absolute_asymmetric_limits() {
        let s = DimensionSpec {
            nominal_mm: 150.0,
            grade: 1,
            lower_mm: Some(-1.0),
            upper_mm: Some(4.0),
        };
        assert!(
            judge(Dimension::Length, Some(154.0), &s).pass,
            "limits override the grade"
        );
        assert!(judge(Dimension::Length, Some(149.0), &s).pass, "inclusive");
        assert!(judge(Dimension::Length, Some(148.999), &s).too_small);
        assert!(judge(Dimension::Length, Some(154.001), &s).too_large);
    }

    #[test]
    fn invalid_never_passes() {
        let recipe = Recipe::nominal(150.0, 37.0, 26.0);
        let v = judge_piece(&recipe, Some(150.0), None, Some(26.0));
        assert!(!v.pass && v.overall_grade == 0 && v.width.grade == 0);
        assert!(!judge(Dimension::Length, Some(f64::NAN), &recipe.length).pass);
        let v = judge_piece(&recipe, Some(150.5), Some(37.5), Some(27.0));
        assert!(v.pass && v.overall_grade == 2);
    }

    #[test]
    fn recipe_validation_names_the_field() {
        let mut recipe = Recipe::nominal(150.0, 37.0, 26.0);
        recipe.width.grade = 4;
        assert_eq!(
            recipe.validate().map_err(|e| e.field),
            Err("width.grade".to_owned())
        );
        recipe.width.grade = 1;
        recipe.thickness.nominal_mm = -3.0;
        assert_eq!(
            recipe.validate().map_err(|e| e.field),
            Err("thickness.nominal_mm".to_owned())
        );
        recipe.thickness.nominal_mm = 26.0;
        recipe.length.upper_mm = Some(-1.0);
        assert_eq!(
            recipe.validate().map_err(|e| e.field),
            Err("length.upper_mm".to_owned())
        );
    }
}

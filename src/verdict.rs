//! Recipes and verdicts: a nominal per measurand, tolerance grades (paper Table 7, as fixed by
//! the PLC interface), optional absolute and asymmetric limits, and pass/fail. Pure and
//! exhaustively tested; integer micrometres make the inclusive grade boundaries exact.

use std::fmt;

use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

pub use crate::measurand::{Measurand, Scale};
use crate::measurand::{MeasurandEntries, NAMES, PerMeasurand};

/// What one measurand must meet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurandSpec {
    /// Nominal value, mm.
    pub nominal_mm: f64,
    /// Required grade, 1–3 (the piece passes this measurand at this grade or tighter).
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

/// A recipe: what the current product must measure. In a file it is a table with `id`, `name`
/// and one sub-table per measurand (`[recipe.length]`, …), every measurand required.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    /// Recipe number, reported to the PLC with every verdict.
    pub id: u16,
    /// A name for people.
    pub name: String,
    /// What each measurand must meet.
    pub specs: PerMeasurand<MeasurandSpec>,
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
        let spec = |nominal_mm| MeasurandSpec {
            nominal_mm,
            grade: 2,
            lower_mm: None,
            upper_mm: None,
        };
        Self {
            id: default_recipe_id(),
            name: String::new(),
            specs: PerMeasurand::from_fn(|m| {
                spec(match m {
                    Measurand::Length => length_mm,
                    Measurand::Width => width_mm,
                    Measurand::Thickness => thickness_mm,
                })
            }),
        }
    }

    /// The spec of one measurand.
    pub fn spec(&self, measurand: Measurand) -> &MeasurandSpec {
        &self.specs[measurand]
    }

    /// The spec of one measurand, to change.
    pub fn spec_mut(&mut self, measurand: Measurand) -> &mut MeasurandSpec {
        &mut self.specs[measurand]
    }

    /// Checks every value.
    pub fn validate(&self) -> Result<(), RecipeError> {
        for (measurand, spec) in self.specs.iter() {
            let name = measurand.name();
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

/// The judgement of one measurand (also what the PLC map shows of it; the default is invalid).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct MeasurandVerdict {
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
    measurand: Measurand,
    value_mm: Option<f64>,
    spec: &MeasurandSpec,
) -> MeasurandVerdict {
    let invalid = MeasurandVerdict {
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
    let grade = measurand
        .scale()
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
    MeasurandVerdict {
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
    pub measurands: PerMeasurand<MeasurandVerdict>,
    /// Every measurand passes.
    pub pass: bool,
    /// Worst of the grades; 0 if any is invalid.
    pub overall_grade: u8,
}

/// Judges a piece (values in mm, `None` when invalid).
pub fn judge_piece(recipe: &Recipe, values_mm: PerMeasurand<Option<f64>>) -> Verdict {
    let measurands = PerMeasurand::from_fn(|m| judge(m, values_mm[m], recipe.spec(m)));
    let grades = || measurands.values().map(|v| v.grade);
    Verdict {
        recipe_id: recipe.id,
        pass: measurands.values().all(|v| v.pass),
        overall_grade: if grades().any(|g| g == 0) {
            0
        } else {
            grades().max().unwrap_or(0)
        },
        measurands,
    }
}

/// The keys of a recipe table besides the measurands'.
const RECIPE_KEYS: [&str; 2] = ["id", "name"];

impl Serialize for Recipe {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(RECIPE_KEYS.len() + Measurand::COUNT))?;
        map.serialize_entry("id", &self.id)?;
        map.serialize_entry("name", &self.name)?;
        for (m, spec) in self.specs.iter() {
            map.serialize_entry(m.name(), spec)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for Recipe {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_map(RecipeVisitor)
    }
}

struct RecipeVisitor;

impl<'de> Visitor<'de> for RecipeVisitor {
    type Value = Recipe;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a recipe table (id, name and one table per measurand)")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Recipe, A::Error> {
        const EXPECTED: [&str; RECIPE_KEYS.len() + NAMES.len()] = {
            let mut keys = [""; RECIPE_KEYS.len() + NAMES.len()];
            let mut i = 0;
            while i < keys.len() {
                keys[i] = if i < RECIPE_KEYS.len() {
                    RECIPE_KEYS[i]
                } else {
                    NAMES[i - RECIPE_KEYS.len()]
                };
                i += 1;
            }
            keys
        };
        let mut id = None;
        let mut name = None;
        let mut specs = MeasurandEntries::default();
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "id" if id.is_some() => return Err(de::Error::duplicate_field("id")),
                "id" => id = Some(map.next_value()?),
                "name" if name.is_some() => return Err(de::Error::duplicate_field("name")),
                "name" => name = Some(map.next_value()?),
                other => match Measurand::from_name(other) {
                    Some(m) => specs.put(m, map.next_value()?)?,
                    None => return Err(de::Error::unknown_field(other, &EXPECTED)),
                },
            }
        }
        Ok(Recipe {
            id: id.unwrap_or_else(default_recipe_id),
            name: name.unwrap_or_default(),
            specs: specs.finish()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(l: Option<f64>, w: Option<f64>, t: Option<f64>) -> PerMeasurand<Option<f64>> {
        PerMeasurand::from_fn(|m| match m {
            Measurand::Length => l,
            Measurand::Width => w,
            Measurand::Thickness => t,
        })
    }

    fn spec(nominal_mm: f64, grade: u8) -> MeasurandSpec {
        MeasurandSpec {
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
        assert_eq!(judge(Measurand::Length, Some(102.0), &s).grade, 1);
        assert_eq!(judge(Measurand::Length, Some(102.001), &s).grade, 2);
        assert_eq!(judge(Measurand::Length, Some(97.5), &s).grade, 2);
        assert_eq!(judge(Measurand::Length, Some(97.0), &s).grade, 3);
        assert_eq!(judge(Measurand::Length, Some(96.999), &s).grade, 4);
        // ST is ±3.5/5/7 %.
        let t = spec(26.0, 2);
        assert_eq!(judge(Measurand::Thickness, Some(26.91), &t).grade, 1);
        assert_eq!(judge(Measurand::Thickness, Some(27.3), &t).grade, 2);
        assert_eq!(judge(Measurand::Thickness, Some(27.82), &t).grade, 3);
        assert_eq!(judge(Measurand::Thickness, Some(27.83), &t).grade, 4);
    }

    #[test]
    fn pass_follows_required_grade_and_direction() {
        let s = spec(150.0, 2);
        let v = judge(Measurand::Length, Some(153.75), &s); // +2.5 %: grade 2
        assert!(v.pass && v.grade == 2);
        let v = judge(Measurand::Length, Some(153.76), &s);
        assert!(!v.pass && v.too_large && !v.too_small && v.grade == 3);
        let v = judge(Measurand::Length, Some(146.0), &s);
        assert!(!v.pass && v.too_small);
        assert_eq!(v.deviation_um, Some(-4000));
        assert_eq!(v.deviation_cpct, Some(-267));
        assert_eq!(v.value_um, Some(146_000));
    }

    #[test]
    fn absolute_asymmetric_limits() {
        let s = MeasurandSpec {
            nominal_mm: 150.0,
            grade: 1,
            lower_mm: Some(-1.0),
            upper_mm: Some(4.0),
        };
        assert!(
            judge(Measurand::Length, Some(154.0), &s).pass,
            "limits override the grade"
        );
        assert!(judge(Measurand::Length, Some(149.0), &s).pass, "inclusive");
        assert!(judge(Measurand::Length, Some(148.999), &s).too_small);
        assert!(judge(Measurand::Length, Some(154.001), &s).too_large);
    }

    #[test]
    fn invalid_never_passes() {
        let recipe = Recipe::nominal(150.0, 37.0, 26.0);
        let v = judge_piece(&recipe, values(Some(150.0), None, Some(26.0)));
        assert!(!v.pass && v.overall_grade == 0 && v.measurands[Measurand::Width].grade == 0);
        assert!(
            !judge(
                Measurand::Length,
                Some(f64::NAN),
                recipe.spec(Measurand::Length)
            )
            .pass
        );
        let v = judge_piece(&recipe, values(Some(150.5), Some(37.5), Some(27.0)));
        assert!(v.pass && v.overall_grade == 2);
    }

    #[test]
    fn recipe_validation_names_the_field() {
        let mut recipe = Recipe::nominal(150.0, 37.0, 26.0);
        recipe.spec_mut(Measurand::Width).grade = 4;
        assert_eq!(
            recipe.validate().map_err(|e| e.field),
            Err("width.grade".to_owned())
        );
        recipe.spec_mut(Measurand::Width).grade = 1;
        recipe.spec_mut(Measurand::Thickness).nominal_mm = -3.0;
        assert_eq!(
            recipe.validate().map_err(|e| e.field),
            Err("thickness.nominal_mm".to_owned())
        );
        recipe.spec_mut(Measurand::Thickness).nominal_mm = 26.0;
        recipe.spec_mut(Measurand::Length).upper_mm = Some(-1.0);
        assert_eq!(
            recipe.validate().map_err(|e| e.field),
            Err("length.upper_mm".to_owned())
        );
    }

    #[test]
    fn a_recipe_file_has_one_table_per_measurand_and_round_trips() {
        let text = "id = 4\nname = \"tread\"\n[length]\nnominal_mm = 1900.0\ngrade = 1\n\
                    [width]\nnominal_mm = 233.0\nlower_mm = -1.5\n[thickness]\nnominal_mm = 12.0\n";
        let recipe: Recipe = toml::from_str(text).expect("parse");
        assert_eq!((recipe.id, recipe.name.as_str()), (4, "tread"));
        assert_eq!(recipe.spec(Measurand::Length).grade, 1);
        assert_eq!(recipe.spec(Measurand::Width).lower_mm, Some(-1.5));
        assert_eq!(
            recipe.spec(Measurand::Thickness).grade,
            2,
            "the default grade"
        );
        let json = serde_json::to_string(&recipe).expect("serialise");
        assert!(
            json.starts_with(r#"{"id":4,"name":"tread","length":{"#),
            "{json}"
        );
        assert_eq!(
            serde_json::from_str::<Recipe>(&json).expect("parse"),
            recipe
        );
        let defaults: Recipe = toml::from_str(
            "[length]\nnominal_mm = 1\n[width]\nnominal_mm = 1\n[thickness]\nnominal_mm = 1\n",
        )
        .expect("parse");
        assert_eq!((defaults.id, defaults.name.as_str()), (1, ""));
    }

    #[test]
    fn a_recipe_without_a_measurand_or_with_an_unknown_key_names_it() {
        let missing =
            toml::from_str::<Recipe>("[length]\nnominal_mm = 1\n[width]\nnominal_mm = 1\n");
        let err = missing.expect_err("no thickness").to_string();
        assert!(err.contains("`thickness`"), "{err}");
        let unknown = toml::from_str::<Recipe>(
            "[length]\nnominal_mm = 1\n[width]\nnominal_mm = 1\n[thickness]\nnominal_mm = 1\n\
             [girth]\nnominal_mm = 1\n",
        );
        let err = unknown.expect_err("girth").to_string();
        assert!(
            err.contains("`girth`") && err.contains("thickness"),
            "{err}"
        );
        let inner = toml::from_str::<Recipe>(
            "[length]\nnominal_mm = 1\nnominal = 2\n[width]\nnominal_mm = 1\n[thickness]\nnominal_mm = 1\n",
        );
        let err = inner.expect_err("unknown inner key").to_string();
        assert!(err.contains("`nominal`"), "{err}");
    }
}

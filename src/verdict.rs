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
    /// A profiled tread's cross-section, stations, skive and density (the `[profile]` table);
    /// `None`: a slab, measured as length × width × thickness alone.
    /// Boxed: a recipe travels in the line's events, which stay small.
    pub profile: Option<Box<ProfileSpec>>,
}

/// Most stations a `[profile]` may list: what the register map's profile block, the line's
/// report and so every output hold (issue 28: the issue's passenger tread has 7).
pub const MAX_STATIONS: usize = 12;

/// A recipe's `[profile]`: the nominal cross-section as (offset from the centre line,
/// thickness) points with an optional parabolic crown over the plateau, the stations whose
/// thickness is judged, their tolerance, the nominal skive angle and the density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileSpec {
    /// (offset from the centre line, nominal thickness) points, mm; offsets increasing.
    pub points_mm: Vec<[f64; 2]>,
    /// Extra thickness at the plateau's middle, parabolic over the plateau, mm.
    #[serde(default)]
    pub crown_mm: f64,
    /// Offsets from the centre line whose thickness is judged, mm, increasing, on the base.
    #[serde(default)]
    pub stations_mm: Vec<f64>,
    /// ± tolerance per station, mm: one for all, or one per station.
    #[serde(default = "default_station_tolerance")]
    pub tolerance_mm: StationTolerance,
    /// Nominal end angle from the belt, degrees; `None`: a square cut (90°).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skive_deg: Option<f64>,
    /// ± tolerance of the end angles, degrees.
    #[serde(default = "default_skive_tolerance")]
    pub skive_tolerance_deg: f64,
    /// Density, g/cm³, for the mass; `None`: no mass.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density_g_cm3: Option<f64>,
}

/// A station tolerance: one for every station or a list, one per station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum StationTolerance {
    /// ± mm at every station.
    All(f64),
    /// ± mm per station, in the stations' order.
    Each(Vec<f64>),
}

fn default_station_tolerance() -> StationTolerance {
    StationTolerance::All(0.5)
}

fn default_skive_tolerance() -> f64 {
    3.0
}

impl ProfileSpec {
    /// Checks every value, naming the field (`profile.<key>`).
    pub fn validate(&self) -> Result<(), RecipeError> {
        let err = |field: &str, reason: String| {
            Err(RecipeError {
                field: format!("profile.{field}"),
                reason,
            })
        };
        if self.points_mm.len() < 2 {
            return err(
                "points_mm",
                format!("needs at least two points, got {}", self.points_mm.len()),
            );
        }
        for (k, p) in self.points_mm.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return err("points_mm", format!("point {k} is not a number"));
            }
            if p[1] < 0.0 {
                return err(
                    "points_mm",
                    format!(
                        "point {k} has a negative thickness ({} mm at {} mm)",
                        p[1], p[0]
                    ),
                );
            }
        }
        if let Some(k) = self.points_mm.windows(2).position(|w| w[1][0] <= w[0][0]) {
            return err(
                "points_mm",
                format!(
                    "offsets must increase: point {} ({} mm) follows {} mm",
                    k + 1,
                    self.points_mm[k + 1][0],
                    self.points_mm[k][0]
                ),
            );
        }
        if self.points_mm.iter().all(|p| p[1] <= 0.0) {
            return err("points_mm", "every thickness is 0".to_owned());
        }
        if !(self.crown_mm.is_finite() && self.crown_mm >= 0.0) {
            return err("crown_mm", format!("must be ≥ 0, got {}", self.crown_mm));
        }
        if self.stations_mm.len() > MAX_STATIONS {
            return err(
                "stations_mm",
                format!(
                    "at most {MAX_STATIONS} stations (the PLC's profile block holds {MAX_STATIONS}), got {}",
                    self.stations_mm.len()
                ),
            );
        }
        if let Some(k) = self
            .stations_mm
            .windows(2)
            .position(|w| w[1].is_nan() || w[1] <= w[0])
        {
            return err(
                "stations_mm",
                format!(
                    "must be sorted, increasing: {} follows {}",
                    self.stations_mm[k + 1],
                    self.stations_mm[k]
                ),
            );
        }
        let (first, last) = (
            self.points_mm[0][0],
            self.points_mm[self.points_mm.len() - 1][0],
        );
        if let Some(s) = self
            .stations_mm
            .iter()
            .find(|s| !(s.is_finite() && **s > first && **s < last))
        {
            return err(
                "stations_mm",
                format!("station {s} mm lies outside the base ({first} … {last} mm)"),
            );
        }
        match &self.tolerance_mm {
            StationTolerance::All(t) if !(t.is_finite() && *t > 0.0) => {
                return err("tolerance_mm", format!("must be positive, got {t}"));
            }
            StationTolerance::Each(list) if list.len() != self.stations_mm.len() => {
                return err(
                    "tolerance_mm",
                    format!(
                        "gives {} values for {} stations (give one, or one per station)",
                        list.len(),
                        self.stations_mm.len()
                    ),
                );
            }
            StationTolerance::Each(list) => {
                if let Some(t) = list.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
                    return err("tolerance_mm", format!("must be positive, got {t}"));
                }
            }
            StationTolerance::All(_) => {}
        }
        if let Some(a) = self.skive_deg
            && !(a > 0.0 && a <= 90.0)
        {
            return err(
                "skive_deg",
                format!("must lie in (0, 90] degrees from the belt, got {a}"),
            );
        }
        if !(self.skive_tolerance_deg.is_finite() && self.skive_tolerance_deg > 0.0) {
            return err(
                "skive_tolerance_deg",
                format!("must be positive, got {}", self.skive_tolerance_deg),
            );
        }
        if let Some(d) = self.density_g_cm3
            && !(d.is_finite() && d > 0.0 && d < 25.0)
        {
            return err(
                "density_g_cm3",
                format!("must be a density in g/cm³ (0 < d < 25), got {d}"),
            );
        }
        Ok(())
    }

    /// The ± tolerance of station `k`, mm.
    pub fn tolerance_of(&self, k: usize) -> f64 {
        match &self.tolerance_mm {
            StationTolerance::All(t) => *t,
            StationTolerance::Each(list) => list.get(k).copied().unwrap_or(0.0),
        }
    }

    /// The nominal end angle, degrees (90 for a square cut).
    pub fn nominal_skive_deg(&self) -> f64 {
        self.skive_deg.unwrap_or(90.0)
    }
}

/// The judgement of one station's thickness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StationVerdict {
    /// Offset from the centre line, mm.
    pub offset_mm: f64,
    /// Measured thickness, mm; `None` when not measured.
    pub thickness_mm: Option<f64>,
    /// Measured − nominal, mm.
    pub deviation_mm: Option<f64>,
    /// Measured and within ± the tolerance.
    pub pass: bool,
}

/// The judgement of a profiled piece beyond length, width and thickness.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProfileVerdict {
    /// Per station.
    pub stations: Vec<StationVerdict>,
    /// Per end, [leading, trailing]: within the skive tolerance.
    pub skive_pass: [bool; 2],
    /// Every station and both ends pass.
    pub pass: bool,
}

/// Judges a profiled piece's stations (`thickness_mm[k]` at `spec.stations_mm[k]`, `None`
/// when not measured) against the nominal thickness there (nominal deviations computed by
/// the caller, `deviation_mm[k]`) and its end angles (`skive_deg`, `None` when not measured).
/// Anything not measured fails.
pub fn judge_profile(
    spec: &ProfileSpec,
    stations: &[(Option<f64>, Option<f64>)],
    skive_deg: [Option<f64>; 2],
) -> ProfileVerdict {
    let stations: Vec<StationVerdict> = spec
        .stations_mm
        .iter()
        .enumerate()
        .map(|(k, &offset_mm)| {
            let (thickness_mm, deviation_mm) =
                stations.get(k).copied().map_or((None, None), |(t, d)| {
                    (t.filter(|v| v.is_finite()), d.filter(|v| v.is_finite()))
                });
            StationVerdict {
                offset_mm,
                thickness_mm,
                deviation_mm,
                pass: thickness_mm.is_some()
                    && deviation_mm.is_some_and(|d| d.abs() <= spec.tolerance_of(k)),
            }
        })
        .collect();
    let nominal = spec.nominal_skive_deg();
    let skive_pass = skive_deg.map(|a| {
        a.is_some_and(|a| a.is_finite() && (a - nominal).abs() <= spec.skive_tolerance_deg)
    });
    ProfileVerdict {
        pass: stations.iter().all(|s| s.pass) && skive_pass.iter().all(|p| *p),
        stations,
        skive_pass,
    }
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
            profile: None,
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
        if let Some(profile) = &self.profile {
            profile.validate()?;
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
const RECIPE_KEYS: [&str; 3] = ["id", "name", "profile"];

impl Serialize for Recipe {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let entries = 2 + Measurand::COUNT + usize::from(self.profile.is_some());
        let mut map = serializer.serialize_map(Some(entries))?;
        map.serialize_entry("id", &self.id)?;
        map.serialize_entry("name", &self.name)?;
        for (m, spec) in self.specs.iter() {
            map.serialize_entry(m.name(), spec)?;
        }
        if let Some(profile) = &self.profile {
            map.serialize_entry("profile", profile)?;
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
        let mut profile = None;
        let mut specs = MeasurandEntries::default();
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "id" if id.is_some() => return Err(de::Error::duplicate_field("id")),
                "id" => id = Some(map.next_value()?),
                "name" if name.is_some() => return Err(de::Error::duplicate_field("name")),
                "name" => name = Some(map.next_value()?),
                "profile" if profile.is_some() => {
                    return Err(de::Error::duplicate_field("profile"));
                }
                "profile" => profile = Some(map.next_value()?),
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
            profile,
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

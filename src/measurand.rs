//! The measurands: the one declaration of what a piece is measured for (length, width,
//! thickness today), with what each is judged on, and [`PerMeasurand`], one value per
//! measurand. Tracker fusion, verdicts, the PLC's registers, the store's columns, the history
//! record, MQTT, the page, `history` and `stats` all follow [`Measurand::ALL`]; the places that
//! must say something new for a new measurand are exhaustive `match`es, so the compiler lists
//! them (`docs/architecture.md`, "Adding a measurand").

use std::fmt;
use std::marker::PhantomData;
use std::ops::{Index, IndexMut};

use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// What a piece is measured for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measurand {
    /// Along the belt's running direction.
    Length,
    /// Across the belt.
    Width,
    /// Height above the belt.
    Thickness,
}

/// The tolerance scale a measurand is graded on (paper Table 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// SW, for lengths in the belt's plane: 2.0/2.5/3.0 % for grades 1/2/3.
    Sw,
    /// ST, for heights: 3.5/5.0/7.0 %.
    St,
}

impl Scale {
    /// Grade tolerances in tenths of a percent, grades 1, 2, 3.
    pub fn grade_tenths_pct(self) -> [i64; 3] {
        match self {
            Scale::Sw => [20, 25, 30],
            Scale::St => [35, 50, 70],
        }
    }
}

impl Measurand {
    /// How many there are.
    pub const COUNT: usize = 3;

    /// Every measurand, in the order they are listed everywhere (registers, columns, tables).
    pub const ALL: [Measurand; Self::COUNT] =
        [Measurand::Length, Measurand::Width, Measurand::Thickness];

    /// Its position in [`Self::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Its name in files, columns and JSON keys (`length`, …).
    pub const fn name(self) -> &'static str {
        match self {
            Measurand::Length => "length",
            Measurand::Width => "width",
            Measurand::Thickness => "thickness",
        }
    }

    /// A one-letter abbreviation for narrow tables (`L`, `W`, `T`).
    pub const fn letter(self) -> &'static str {
        match self {
            Measurand::Length => "L",
            Measurand::Width => "W",
            Measurand::Thickness => "T",
        }
    }

    /// The tolerance scale it is graded on.
    pub const fn scale(self) -> Scale {
        match self {
            Measurand::Length | Measurand::Width => Scale::Sw,
            Measurand::Thickness => Scale::St,
        }
    }

    /// The word for a piece below its lower limit (`too_short`, …).
    pub const fn too_small_word(self) -> &'static str {
        match self {
            Measurand::Length => "too_short",
            Measurand::Width => "too_narrow",
            Measurand::Thickness => "too_thin",
        }
    }

    /// The word for a piece above its upper limit (`too_long`, …).
    pub const fn too_large_word(self) -> &'static str {
        match self {
            Measurand::Length => "too_long",
            Measurand::Width => "too_wide",
            Measurand::Thickness => "too_thick",
        }
    }

    /// The name of its pass flag (`length_pass`, …).
    pub const fn pass_word(self) -> &'static str {
        match self {
            Measurand::Length => "length_pass",
            Measurand::Width => "width_pass",
            Measurand::Thickness => "thickness_pass",
        }
    }

    /// The name of its flag for "not measured" (`length_invalid`, …).
    pub const fn invalid_word(self) -> &'static str {
        match self {
            Measurand::Length => "length_invalid",
            Measurand::Width => "width_invalid",
            Measurand::Thickness => "thickness_invalid",
        }
    }

    /// The measurand named `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }
}

impl fmt::Display for Measurand {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One value per measurand, indexed by [`Measurand`]. In JSON and TOML it is a table keyed by
/// the measurands' names (`{"length": …, "width": …, "thickness": …}`), every one required.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct PerMeasurand<T>([T; Measurand::COUNT]);

impl<T> PerMeasurand<T> {
    /// The values given in [`Measurand::ALL`]'s order.
    pub const fn from_array(values: [T; Measurand::COUNT]) -> Self {
        Self(values)
    }

    /// The values in [`Measurand::ALL`]'s order.
    pub fn into_array(self) -> [T; Measurand::COUNT] {
        self.0
    }

    /// Each measurand's value from `f`.
    pub fn from_fn(mut f: impl FnMut(Measurand) -> T) -> Self {
        Self(Measurand::ALL.map(&mut f))
    }

    /// Applies `f` to each value.
    pub fn map<U>(self, f: impl FnMut(T) -> U) -> PerMeasurand<U> {
        PerMeasurand(self.0.map(f))
    }

    /// Each measurand with its value, in [`Measurand::ALL`]'s order.
    pub fn iter(&self) -> impl Iterator<Item = (Measurand, &T)> {
        Measurand::ALL.into_iter().zip(self.0.iter())
    }

    /// The values, in [`Measurand::ALL`]'s order.
    pub fn values(&self) -> impl Iterator<Item = &T> {
        self.0.iter()
    }

    /// References to the values.
    pub fn as_ref(&self) -> PerMeasurand<&T> {
        PerMeasurand::from_fn(|m| &self.0[m.index()])
    }
}

impl<T> PerMeasurand<Option<T>> {
    /// Every value when all are present.
    pub fn all(self) -> Option<PerMeasurand<T>> {
        if self.0.iter().any(Option::is_none) {
            return None;
        }
        Some(self.map(|v| v.expect("checked above")))
    }
}

impl<T> Index<Measurand> for PerMeasurand<T> {
    type Output = T;
    fn index(&self, m: Measurand) -> &T {
        &self.0[m.index()]
    }
}

impl<T> IndexMut<Measurand> for PerMeasurand<T> {
    fn index_mut(&mut self, m: Measurand) -> &mut T {
        &mut self.0[m.index()]
    }
}

impl<T: Serialize> Serialize for PerMeasurand<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(Measurand::COUNT))?;
        for (m, value) in self.iter() {
            map.serialize_entry(m.name(), value)?;
        }
        map.end()
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for PerMeasurand<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_map(PerMeasurandVisitor(PhantomData))
    }
}

struct PerMeasurandVisitor<T>(PhantomData<T>);

impl<'de, T: Deserialize<'de>> Visitor<'de> for PerMeasurandVisitor<T> {
    type Value = PerMeasurand<T>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a table with one entry per measurand (length, width, thickness)")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut found = MeasurandEntries::default();
        while let Some(key) = map.next_key::<String>()? {
            match Measurand::from_name(&key) {
                Some(m) => found.put(m, map.next_value()?)?,
                None => return Err(de::Error::unknown_field(&key, &NAMES)),
            }
        }
        found.finish()
    }
}

/// The measurands' names, for "expected one of" messages.
pub const NAMES: [&str; Measurand::COUNT] = {
    let mut names = [""; Measurand::COUNT];
    let mut i = 0;
    while i < Measurand::COUNT {
        names[i] = Measurand::ALL[i].name();
        i += 1;
    }
    names
};

/// One value per measurand as a deserialiser finds them, each at most once, all required.
#[derive(Debug)]
pub struct MeasurandEntries<T>([Option<T>; Measurand::COUNT]);

impl<T> Default for MeasurandEntries<T> {
    fn default() -> Self {
        Self(std::array::from_fn(|_| None))
    }
}

impl<T> MeasurandEntries<T> {
    /// Records `m`'s value; a second one is an error naming it.
    pub fn put<E: de::Error>(&mut self, m: Measurand, value: T) -> Result<(), E> {
        let slot = &mut self.0[m.index()];
        if slot.is_some() {
            return Err(E::duplicate_field(m.name()));
        }
        *slot = Some(value);
        Ok(())
    }

    /// Every value; a missing one is an error naming it.
    pub fn finish<E: de::Error>(self) -> Result<PerMeasurand<T>, E> {
        let values = PerMeasurand(self.0);
        if let Some((m, _)) = values.iter().find(|(_, v)| v.is_none()) {
            return Err(E::missing_field(m.name()));
        }
        Ok(values.all().expect("checked above"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_lists_each_measurand_at_its_index_with_a_unique_name() {
        for (i, m) in Measurand::ALL.into_iter().enumerate() {
            assert_eq!(m.index(), i);
            assert_eq!(Measurand::from_name(m.name()), Some(m));
            assert_eq!(NAMES[i], m.name());
        }
        let mut names = NAMES.to_vec();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Measurand::COUNT);
    }

    #[test]
    fn a_table_keyed_by_name_round_trips() {
        let values = PerMeasurand::from_fn(|m| m.index() as f64 + 0.5);
        let json = serde_json::to_string(&values).expect("serialise");
        assert_eq!(json, r#"{"length":0.5,"width":1.5,"thickness":2.5}"#);
        let back: PerMeasurand<f64> = serde_json::from_str(&json).expect("parse");
        assert_eq!(back, values);
    }

    #[test]
    fn a_missing_unknown_or_repeated_measurand_is_refused_by_name() {
        let missing = serde_json::from_str::<PerMeasurand<f64>>(r#"{"length":1,"width":2}"#);
        assert!(
            missing
                .expect_err("missing")
                .to_string()
                .contains("`thickness`")
        );
        let unknown = serde_json::from_str::<PerMeasurand<f64>>(
            r#"{"length":1,"width":2,"thickness":3,"girth":4}"#,
        );
        assert!(
            unknown
                .expect_err("unknown")
                .to_string()
                .contains("`girth`")
        );
        let twice = serde_json::from_str::<PerMeasurand<f64>>(
            r#"{"length":1,"length":2,"width":2,"thickness":3}"#,
        );
        assert!(twice.expect_err("twice").to_string().contains("`length`"));
    }

    #[test]
    fn all_is_some_only_when_every_value_is() {
        let mut values = PerMeasurand::from_fn(|m| Some(m.index()));
        assert_eq!(values.all().map(|v| v[Measurand::Thickness]), Some(2));
        values[Measurand::Width] = None;
        assert_eq!(values.all(), None);
    }
}

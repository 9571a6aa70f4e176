//! The top-level `recipe` key: the recipe file, read and checked.

use std::path::Path;

use super::origin::Origin;
use crate::toml_file::{ConfigError, InputKind, load_toml_as};
use crate::verdict::Recipe;

/// Reads a recipe file (a regular file of at most [`InputKind::Recipe`]'s cap) and checks
/// its values.
pub fn load_recipe(path: &Path) -> Result<Recipe, ConfigError> {
    let recipe: Recipe = load_toml_as(path, InputKind::Recipe)?;
    recipe.validate().map_err(|err| ConfigError::Invalid {
        path: path.to_owned(),
        message: err.to_string(),
    })?;
    Ok(recipe)
}

/// `recipe = "FILE"` as the daemon needs it: given, relative to the configuration file.
pub fn resolve_recipe(written: Option<&Path>, origin: &Origin) -> Result<Recipe, ConfigError> {
    match written {
        Some(path) => load_recipe(&origin.path("recipe", path)?).map_err(origin.named("recipe")),
        None => {
            Err(origin
                .invalid("missing field `recipe`: name the recipe file (relative to this file)"))
        }
    }
}

/// The nominal profile the measuring stage needs from a recipe's `[profile]`.
pub fn nominal_profile(
    spec: &crate::verdict::ProfileSpec,
) -> crate::measure::profile::NominalProfile {
    crate::measure::profile::NominalProfile {
        points_mm: spec.points_mm.clone(),
        crown_mm: spec.crown_mm,
        stations_mm: spec.stations_mm.clone(),
    }
}

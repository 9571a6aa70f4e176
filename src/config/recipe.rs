//! The top-level `recipe` key: the recipe file, read and checked.

use std::path::Path;

use super::origin::Origin;
use crate::toml_file::{ConfigError, load_toml};
use crate::verdict::Recipe;

/// Reads a recipe file and checks its values.
pub fn load_recipe(path: &Path) -> Result<Recipe, ConfigError> {
    let recipe: Recipe = load_toml(path)?;
    recipe.validate().map_err(|err| ConfigError::Invalid {
        path: path.to_owned(),
        message: err.to_string(),
    })?;
    Ok(recipe)
}

/// `recipe = "FILE"` as the daemon needs it: given, relative to the configuration file.
pub fn resolve_recipe(written: Option<&Path>, origin: &Origin) -> Result<Recipe, ConfigError> {
    match written {
        Some(path) => load_recipe(&origin.resolve(path)),
        None => {
            Err(origin
                .invalid("missing field `recipe`: name the recipe file (relative to this file)"))
        }
    }
}

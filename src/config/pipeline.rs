//! `[pipeline]`: the channel from acquisition to measurement; its own resolved type once
//! [`check_pipeline`] has checked it.

use super::origin::Origin;
use crate::toml_file::ConfigError;

/// `[pipeline]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// Frames waiting for the worker at most; when full the oldest is dropped and counted.
    #[serde(default = "default_channel_capacity")]
    pub channel_capacity: usize,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            channel_capacity: default_channel_capacity(),
        }
    }
}

fn default_channel_capacity() -> usize {
    4
}

/// `[pipeline]`'s range.
pub fn check_pipeline(
    pipeline: &PipelineConfig,
    origin: &Origin,
) -> Result<PipelineConfig, ConfigError> {
    if pipeline.channel_capacity == 0 {
        return Err(origin.invalid("pipeline.channel_capacity: must be at least 1"));
    }
    Ok(*pipeline)
}

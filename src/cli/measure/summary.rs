//! What `measure` concludes over a recording: pass counts and the errors against ground
//! truth, and how the summary reads.

/// Running error statistics of one dimension.
#[derive(Debug, Clone, Default)]
pub struct ErrorStats {
    /// Errors (measured − true), mm.
    pub errors: Vec<f64>,
}

impl ErrorStats {
    /// Mean error, mm.
    pub fn mean(&self) -> f64 {
        self.errors.iter().sum::<f64>() / self.errors.len().max(1) as f64
    }
    /// Sample standard deviation, mm.
    pub fn sd(&self) -> f64 {
        let n = self.errors.len();
        if n < 2 {
            return 0.0;
        }
        let m = self.mean();
        (self.errors.iter().map(|e| (e - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    }
    /// Largest absolute error, mm.
    pub fn max_abs(&self) -> f64 {
        self.errors.iter().fold(0.0, |a, e| a.max(e.abs()))
    }
}

/// What `measure` found over the whole recording.
#[derive(Debug, Clone, Default)]
pub struct MeasureSummary {
    /// Frames measured.
    pub frames: usize,
    /// Frames with a valid measurement.
    pub valid: usize,
    /// Valid frames that passed / failed the recipe.
    pub passed: usize,
    /// Valid frames that failed the recipe.
    pub failed: usize,
    /// Counts of flags over invalid frames.
    pub invalid_reasons: Vec<(&'static str, usize)>,
    /// Frames with ground truth, and of those the ones measured valid.
    pub truth_frames: usize,
    /// Errors against truth per dimension.
    pub length: ErrorStats,
    /// Width errors.
    pub width: ErrorStats,
    /// Thickness errors.
    pub thickness: ErrorStats,
    /// Measuring time per frame, µs.
    pub times_us: Vec<u64>,
    /// Frames that could not be read.
    pub damaged: usize,
}

impl std::fmt::Display for MeasureSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f)?;
        write!(
            f,
            "{} frames: {} valid, {} invalid",
            self.frames,
            self.valid,
            self.frames - self.valid
        )?;
        if !self.invalid_reasons.is_empty() {
            let reasons: Vec<String> = self
                .invalid_reasons
                .iter()
                .map(|(n, c)| format!("{n} {c}"))
                .collect();
            write!(f, " ({})", reasons.join(", "))?;
        }
        writeln!(f)?;
        if self.passed + self.failed > 0 {
            writeln!(f, "verdicts: {} pass, {} fail", self.passed, self.failed)?;
        }
        if self.truth_frames > 0 {
            writeln!(
                f,
                "against truth: {} frames with a whole piece, {} measured",
                self.truth_frames,
                self.length.errors.len()
            )?;
            for (name, stats) in [
                ("length", &self.length),
                ("width", &self.width),
                ("thickness", &self.thickness),
            ] {
                if !stats.errors.is_empty() {
                    writeln!(
                        f,
                        "  {name:<9} mean {:+.3} mm, sd {:.3} mm, max |error| {:.3} mm",
                        stats.mean(),
                        stats.sd(),
                        stats.max_abs()
                    )?;
                }
            }
        }
        if !self.times_us.is_empty() {
            let mean = self.times_us.iter().sum::<u64>() as f64 / self.times_us.len() as f64;
            let max = self.times_us.iter().max().copied().unwrap_or(0);
            writeln!(
                f,
                "measuring time per frame: mean {:.2} ms, max {:.2} ms",
                mean / 1e3,
                max as f64 / 1e3
            )?;
        }
        if self.damaged > 0 {
            writeln!(f, "{} frames could not be read", self.damaged)?;
        }
        Ok(())
    }
}

//! Peak signal-to-noise ratio (paper Eq. 7–8) and its quality bands (Table 5), for scoring how
//! well a filter restores an image.

/// PSNR in dB of `test` against `reference`: 10 · log10(MAX² / MSE), MAX being the image's
/// maximum possible value (255 for 8-bit, 65 535 for 16-bit). Infinite for identical images;
/// `None` when the sizes differ or the images are empty.
pub fn psnr(reference: &[f64], test: &[f64], max_value: f64) -> Option<f64> {
    if reference.len() != test.len() || reference.is_empty() {
        return None;
    }
    let mse = reference
        .iter()
        .zip(test)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        / reference.len() as f64;
    Some(if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (max_value * max_value / mse).log10()
    })
}

/// Table 5's reading of a PSNR.
pub fn quality_band(db: f64) -> &'static str {
    match db {
        d if d >= 40.0 => "excellent",
        d if d >= 30.0 => "good",
        d if d >= 20.0 => "poor",
        _ => "very poor",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_cases() {
        // One pixel of four off by 255 at MAX 255: MSE = 255²/4, PSNR = 10·log10(4) = 6.0206 dB.
        let p = psnr(&[0.0, 0.0, 0.0, 0.0], &[255.0, 0.0, 0.0, 0.0], 255.0).expect("psnr");
        assert!((p - 6.020_599_913).abs() < 1e-9);
        // Every pixel off by 1 at MAX 255: 20·log10(255) = 48.1308 dB.
        let p = psnr(&[10.0; 9], &[11.0; 9], 255.0).expect("psnr");
        assert!((p - 48.130_803_608).abs() < 1e-9);
        // 16-bit: off by 2 everywhere: 10·log10(65535² / 4).
        let p = psnr(&[100.0; 4], &[102.0; 4], 65535.0).expect("psnr");
        assert!((p - 10.0 * (65535.0f64 * 65535.0 / 4.0).log10()).abs() < 1e-9);
        assert_eq!(psnr(&[1.0], &[1.0], 255.0), Some(f64::INFINITY));
        assert_eq!(psnr(&[1.0], &[1.0, 2.0], 255.0), None);
        assert_eq!(
            (
                quality_band(44.05),
                quality_band(37.35),
                quality_band(25.0),
                quality_band(12.0)
            ),
            ("excellent", "good", "poor", "very poor")
        );
    }
}

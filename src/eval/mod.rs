//! Evaluation of the sensor and its filters against references: PSNR and its bands, and the
//! paper's denoising experiment.

pub mod denoise;
pub mod psnr;

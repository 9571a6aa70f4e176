//! Evaluation of the sensor and its filters against references: PSNR and its bands, the
//! paper's denoising experiment, and the depth scale correction from gauge blocks.

pub mod accuracy;
pub mod denoise;
pub mod gauge;
pub mod psnr;
pub mod scale;

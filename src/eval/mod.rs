//! Evaluation of the sensor and its filters against references: PSNR and its bands, the
//! paper's denoising experiment, the depth scale correction from gauge blocks, and the
//! process capability and control charts of the measured pieces (SPC).

pub mod accuracy;
pub mod denoise;
pub mod gauge;
pub mod psnr;
pub mod scale;
pub mod spc;

//! Evaluation of the sensor and its filters against references: PSNR and its bands, the
//! paper's denoising experiment, the accuracy study on synthetic scenes and the depth scale
//! correction from gauge blocks. The statistics of production (process capability, the gauge
//! study) are [`crate::capability`]'s.

pub mod accuracy;
pub mod denoise;
pub mod profile_accuracy;
pub mod psnr;
pub mod scale;

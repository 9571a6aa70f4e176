//! Point-cloud files: PCL's PCD (read, for checks on real data) and PLY (written, for viewers).

pub mod pcd;
pub mod ply;

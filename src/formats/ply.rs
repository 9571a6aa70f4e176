//! Writing point clouds as binary little-endian PLY, which Open3D, CloudCompare and MeshLab
//! open, for looking at the pipeline's intermediate clouds.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use nalgebra::Vector3;

/// Writes `points` (mm, camera frame) with an optional uniform colour.
pub fn write_ply(
    path: &Path,
    points: &[Vector3<f64>],
    color: Option<[u8; 3]>,
) -> std::io::Result<()> {
    let mut out = BufWriter::new(File::create(path)?);
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\ncomment treadgauge, millimetres, camera frame\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
        points.len()
    )?;
    if color.is_some() {
        write!(
            out,
            "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        )?;
    }
    writeln!(out, "end_header")?;
    for p in points {
        for c in [p.x, p.y, p.z] {
            out.write_all(&(c as f32).to_le_bytes())?;
        }
        if let Some(rgb) = color {
            out.write_all(&rgb)?;
        }
    }
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_body_sizes() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("c.ply");
        write_ply(
            &path,
            &[Vector3::new(1.0, 2.0, 3.0), Vector3::new(4.0, 5.0, 6.0)],
            Some([255, 0, 0]),
        )
        .expect("write");
        let bytes = std::fs::read(&path).expect("read");
        let header_end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .expect("header")
            + 11;
        let header = String::from_utf8_lossy(&bytes[..header_end]);
        assert!(header.contains("element vertex 2"));
        assert_eq!(bytes.len() - header_end, 2 * 15);
        assert_eq!(
            f32::from_le_bytes(bytes[header_end + 4..header_end + 8].try_into().expect("4")),
            2.0
        );
    }
}

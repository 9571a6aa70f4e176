//! Reading PCL's PCD point clouds (v0.7: `ascii`, `binary` and `binary_compressed` data), so
//! the measuring code can be checked on real clouds that no one here made.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;

/// A cloud read from a PCD file; organised clouds keep their grid.
#[derive(Debug, Clone)]
pub struct PointCloud {
    /// Points per row (the point count for unorganised clouds).
    pub width: u32,
    /// Rows (1 for unorganised clouds).
    pub height: u32,
    /// x, y, z of every point in file order; NaN coordinates mark missing points.
    pub points: Vec<Vector3<f64>>,
}

impl PointCloud {
    /// The points with finite coordinates, in file order.
    pub fn finite(&self) -> Vec<Vector3<f64>> {
        self.points
            .iter()
            .copied()
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .collect()
    }
}

/// What can be wrong with a PCD file.
#[derive(Debug, thiserror::Error)]
pub enum PcdError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The header or data is malformed.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    size: usize,
    kind: char,
    count: usize,
}

/// Reads a PCD file's x, y, z.
pub fn read_pcd(path: &Path) -> Result<PointCloud, PcdError> {
    let bytes = std::fs::read(path).map_err(|source| PcdError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_pcd(&bytes, path)
}

/// Parses PCD bytes; `path` only names the source in errors.
pub fn parse_pcd(bytes: &[u8], path: &Path) -> Result<PointCloud, PcdError> {
    let fail = |message: String| PcdError::Format {
        path: path.to_owned(),
        message,
    };
    let mut fields: Vec<Field> = Vec::new();
    let (mut sizes, mut types, mut counts) = (Vec::new(), Vec::new(), Vec::new());
    let (mut width, mut height, mut points) = (None, None, None);
    let mut offset = 0;
    let mut data_kind = None;
    let mut line_no = 0;
    while offset < bytes.len() {
        let end = bytes[offset..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |e| offset + e);
        let line = String::from_utf8_lossy(&bytes[offset..end])
            .trim()
            .to_owned();
        offset = (end + 1).min(bytes.len());
        line_no += 1;
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or("");
        let values: Vec<&str> = words.collect();
        let number = |v: &str| {
            v.parse::<usize>().map_err(|_| {
                fail(format!(
                    "line {line_no}: `{key}` wants whole numbers, found `{v}`"
                ))
            })
        };
        match key {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" => {
                fields = values
                    .iter()
                    .map(|n| Field {
                        name: n.to_string(),
                        size: 4,
                        kind: 'F',
                        count: 1,
                    })
                    .collect()
            }
            "SIZE" => sizes = values.iter().map(|v| number(v)).collect::<Result<_, _>>()?,
            "TYPE" => {
                types = values
                    .iter()
                    .map(|v| v.chars().next().unwrap_or('?'))
                    .collect()
            }
            "COUNT" => counts = values.iter().map(|v| number(v)).collect::<Result<_, _>>()?,
            "WIDTH" => width = Some(number(values.first().copied().unwrap_or(""))?),
            "HEIGHT" => height = Some(number(values.first().copied().unwrap_or(""))?),
            "POINTS" => points = Some(number(values.first().copied().unwrap_or(""))?),
            "DATA" => {
                data_kind = values.first().map(|v| v.to_string());
                break;
            }
            other => {
                return Err(fail(format!(
                    "line {line_no}: unknown header key `{other}`"
                )));
            }
        }
    }
    let data_kind = data_kind.ok_or_else(|| fail("no DATA line in the header".into()))?;
    if sizes.len() != fields.len() || types.len() != fields.len() {
        return Err(fail(format!(
            "FIELDS has {} entries but SIZE {} and TYPE {}",
            fields.len(),
            sizes.len(),
            types.len()
        )));
    }
    for (i, f) in fields.iter_mut().enumerate() {
        f.size = sizes[i];
        f.kind = types[i];
        f.count = counts.get(i).copied().unwrap_or(1);
    }
    let width = width.ok_or_else(|| fail("no WIDTH".into()))?;
    let height = height.unwrap_or(1);
    let n = points.unwrap_or(width * height);
    if n != width * height {
        return Err(fail(format!(
            "POINTS {n} is not WIDTH × HEIGHT = {}",
            width * height
        )));
    }
    let index_of = |name: &str| {
        fields
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| fail(format!("no `{name}` field")))
    };
    let xyz = [index_of("x")?, index_of("y")?, index_of("z")?];
    for &i in &xyz {
        let f = &fields[i];
        if f.kind != 'F' || !(f.size == 4 || f.size == 8) || f.count != 1 {
            return Err(fail(format!(
                "field `{}` must be a single F4 or F8",
                f.name
            )));
        }
    }
    let body = &bytes[offset.min(bytes.len())..];
    let mut out = vec![Vector3::new(f64::NAN, f64::NAN, f64::NAN); n];
    let point_size: usize = fields.iter().map(|f| f.size * f.count).sum();
    let read_float = |chunk: &[u8], size: usize| -> f64 {
        if size == 4 {
            f64::from(f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]))
        } else {
            f64::from_le_bytes(chunk[..8].try_into().unwrap_or([0; 8]))
        }
    };
    match data_kind.as_str() {
        "ascii" => {
            let text = String::from_utf8_lossy(body);
            let columns: Vec<usize> = xyz
                .iter()
                .map(|&f| fields[..f].iter().map(|g| g.count).sum::<usize>())
                .collect();
            let mut rows = text.lines().filter(|l| !l.trim().is_empty());
            for (i, point) in out.iter_mut().enumerate() {
                let row = rows
                    .next()
                    .ok_or_else(|| fail(format!("ascii data ends after {i} of {n} points")))?;
                let values: Vec<&str> = row.split_whitespace().collect();
                for (axis, &col) in columns.iter().enumerate() {
                    let v = values
                        .get(col)
                        .ok_or_else(|| fail(format!("point {i}: too few values")))?;
                    point[axis] = if v.eq_ignore_ascii_case("nan") {
                        f64::NAN
                    } else {
                        v.parse()
                            .map_err(|_| fail(format!("point {i}: `{v}` is not a number")))?
                    };
                }
            }
        }
        "binary" => {
            if body.len() < n * point_size {
                return Err(fail(format!(
                    "binary data holds {} bytes, {n} points need {}",
                    body.len(),
                    n * point_size
                )));
            }
            let offsets: Vec<usize> = xyz
                .iter()
                .map(|&f| fields[..f].iter().map(|g| g.size * g.count).sum())
                .collect();
            for (i, point) in out.iter_mut().enumerate() {
                for (axis, &field) in xyz.iter().enumerate() {
                    let at = i * point_size + offsets[axis];
                    point[axis] = read_float(&body[at..], fields[field].size);
                }
            }
        }
        "binary_compressed" => {
            if body.len() < 8 {
                return Err(fail("binary_compressed data lacks its size header".into()));
            }
            let compressed = u32::from_le_bytes([body[0], body[1], body[2], body[3]]) as usize;
            let raw_size = u32::from_le_bytes([body[4], body[5], body[6], body[7]]) as usize;
            let payload = body.get(8..8 + compressed).ok_or_else(|| {
                fail(format!(
                    "compressed data is cut short: {} of {compressed} bytes",
                    body.len() - 8
                ))
            })?;
            if raw_size != n * point_size {
                return Err(fail(format!(
                    "uncompressed size {raw_size} is not {n} points × {point_size} bytes"
                )));
            }
            let raw =
                lzf::decompress(payload, raw_size).map_err(|e| fail(format!("LZF: {e:?}")))?;
            // Compressed data is laid out field by field: all x, then all y, …
            let mut field_start = 0;
            let mut starts = Vec::new();
            for f in &fields {
                starts.push(field_start);
                field_start += n * f.size * f.count;
            }
            for (i, point) in out.iter_mut().enumerate() {
                for (axis, &field) in xyz.iter().enumerate() {
                    let size = fields[field].size;
                    point[axis] = read_float(&raw[starts[field] + i * size..], size);
                }
            }
        }
        other => {
            return Err(fail(format!(
                "DATA `{other}` is not ascii, binary or binary_compressed"
            )));
        }
    }
    Ok(PointCloud {
        width: width as u32,
        height: height as u32,
        points: out,
    })
}

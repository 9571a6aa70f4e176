//! Reading PCL's PCD point clouds (v0.7: `ascii`, `binary` and `binary_compressed` data), so
//! the measuring code can be checked on real clouds that no one here made.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use crate::toml_file::{QUOTE_CHARS, quote_prefix};

/// Most points a cloud may declare: 16 M (a 4096 × 4096 organised cloud), 400 MB as read.
pub const MAX_POINTS: usize = 1 << 24;

/// Most bytes the point data may take uncompressed: a header cannot make the reader allocate
/// more than this, whatever its WIDTH, HEIGHT, SIZE and COUNT say.
pub const MAX_DATA_BYTES: usize = 1 << 29;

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
    #[error("{}: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// The header or data is malformed.
    #[error("{}: {message}", path.display())]
    Format {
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
        cause: source,
    })?;
    parse_pcd(&bytes, path)
}

/// Parses PCD bytes; `path` only names the source in errors.
pub fn parse_pcd(bytes: &[u8], path: &Path) -> Result<PointCloud, PcdError> {
    let fail = |message: String| PcdError::Format {
        path: path.to_owned(),
        message,
    };
    let header = read_header(bytes, &fail)?.check(&fail)?;
    let xyz = header.xyz_fields(&fail)?;
    let body = &bytes[header.body_offset.min(bytes.len())..];
    let points = match header.data_kind.as_str() {
        "ascii" => read_ascii(&header, xyz, body, &fail)?,
        "binary" => read_binary(&header, xyz, body, &fail)?,
        "binary_compressed" => read_binary_compressed(&header, xyz, body, &fail)?,
        other => {
            return Err(fail(format!(
                "DATA `{}` is not ascii, binary or binary_compressed",
                quote_prefix(other, QUOTE_CHARS)
            )));
        }
    };
    Ok(PointCloud {
        width: header.width as u32,
        height: header.height as u32,
        points,
    })
}

/// Builds the format error for a message.
type Fail<'a> = dyn Fn(String) -> PcdError + 'a;

/// The header's keys as written, before they are checked against each other.
#[derive(Default)]
struct RawHeader {
    names: Vec<String>,
    sizes: Vec<usize>,
    types: Vec<char>,
    counts: Vec<usize>,
    width: Option<usize>,
    height: Option<usize>,
    points: Option<usize>,
    data_kind: Option<String>,
    /// Where the data starts: just past the `DATA` line.
    body_offset: usize,
}

/// The checked header.
struct Header {
    fields: Vec<Field>,
    width: usize,
    height: usize,
    points: usize,
    data_kind: String,
    body_offset: usize,
}

/// Reads header lines up to and including `DATA`.
fn read_header(bytes: &[u8], fail: &Fail) -> Result<RawHeader, PcdError> {
    let mut header = RawHeader::default();
    let mut offset = 0;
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
        if header.read_line(&line, line_no, fail)? {
            break;
        }
    }
    header.body_offset = offset;
    Ok(header)
}

impl RawHeader {
    /// Takes one non-comment header line; `true` once it was the `DATA` line.
    fn read_line(&mut self, line: &str, line_no: usize, fail: &Fail) -> Result<bool, PcdError> {
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or("");
        let values: Vec<&str> = words.collect();
        let number = |v: &str| {
            v.parse::<usize>().map_err(|_| {
                fail(format!(
                    "line {line_no}: `{}` wants whole numbers, found `{}`",
                    quote_prefix(key, QUOTE_CHARS),
                    quote_prefix(v, QUOTE_CHARS)
                ))
            })
        };
        let first = values.first().copied().unwrap_or("");
        match key {
            "VERSION" | "VIEWPOINT" => {}
            "FIELDS" => self.names = values.iter().map(|n| n.to_string()).collect(),
            "SIZE" => self.sizes = values.iter().map(|v| number(v)).collect::<Result<_, _>>()?,
            "TYPE" => {
                self.types = values
                    .iter()
                    .map(|v| v.chars().next().unwrap_or('?'))
                    .collect()
            }
            "COUNT" => self.counts = values.iter().map(|v| number(v)).collect::<Result<_, _>>()?,
            "WIDTH" => self.width = Some(number(first)?),
            "HEIGHT" => self.height = Some(number(first)?),
            "POINTS" => self.points = Some(number(first)?),
            "DATA" => {
                self.data_kind = values.first().map(|v| v.to_string());
                return Ok(true);
            }
            other => {
                return Err(fail(format!(
                    "line {line_no}: unknown header key `{}`",
                    quote_prefix(other, QUOTE_CHARS)
                )));
            }
        }
        Ok(false)
    }

    /// The keys checked against each other: one size and type per field, the point count.
    fn check(self, fail: &Fail) -> Result<Header, PcdError> {
        let data_kind = self
            .data_kind
            .ok_or_else(|| fail("no DATA line in the header".into()))?;
        if self.sizes.len() != self.names.len() || self.types.len() != self.names.len() {
            return Err(fail(format!(
                "FIELDS has {} entries but SIZE {} and TYPE {}",
                self.names.len(),
                self.sizes.len(),
                self.types.len()
            )));
        }
        let fields: Vec<Field> = (self.names.into_iter().enumerate())
            .map(|(i, name)| Field {
                name,
                size: self.sizes[i],
                kind: self.types[i],
                count: self.counts.get(i).copied().unwrap_or(1),
            })
            .collect();
        for field in &fields {
            check_field(field, fail)?;
        }
        let width = self.width.ok_or_else(|| fail("no WIDTH".into()))?;
        let height = self.height.unwrap_or(1);
        let grid = width
            .checked_mul(height)
            .filter(|&n| n <= MAX_POINTS && u32::try_from(width).is_ok())
            .ok_or_else(|| {
                fail(format!(
                    "WIDTH {width} × HEIGHT {height} is more than {MAX_POINTS} points"
                ))
            })?;
        let points = self.points.unwrap_or(grid);
        if points != grid {
            return Err(fail(format!(
                "POINTS {points} is not WIDTH × HEIGHT = {grid}"
            )));
        }
        let data_bytes = fields
            .iter()
            .try_fold(0usize, |sum, f| sum.checked_add(f.size * f.count))
            .and_then(|point| point.checked_mul(points))
            .filter(|&bytes| bytes <= MAX_DATA_BYTES);
        if data_bytes.is_none() {
            return Err(fail(format!(
                "{points} points of these FIELDS take more than {MAX_DATA_BYTES} bytes"
            )));
        }
        Ok(Header {
            fields,
            width,
            height,
            points,
            data_kind,
            body_offset: self.body_offset,
        })
    }
}

/// Most bytes LZF produces per compressed byte (a 3-byte back-reference copies 264).
const LZF_MAX_RATIO: usize = 88;

/// Field sizes PCD allows, bytes.
const FIELD_SIZES: [usize; 4] = [1, 2, 4, 8];
/// Most values one field may hold per point (PCL's largest descriptors hold a few hundred).
const MAX_FIELD_COUNT: usize = 4096;

fn check_field(field: &Field, fail: &Fail) -> Result<(), PcdError> {
    if !FIELD_SIZES.contains(&field.size) || !(1..=MAX_FIELD_COUNT).contains(&field.count) {
        return Err(fail(format!(
            "field `{}`: SIZE must be 1, 2, 4 or 8 and COUNT 1…{MAX_FIELD_COUNT}, found {} and {}",
            quote_prefix(&field.name, QUOTE_CHARS),
            field.size,
            field.count
        )));
    }
    Ok(())
}

impl Header {
    /// The positions of the x, y and z fields, each a single F4 or F8.
    fn xyz_fields(&self, fail: &Fail) -> Result<[usize; 3], PcdError> {
        let index_of = |name: &str| {
            self.fields
                .iter()
                .position(|f| f.name == name)
                .ok_or_else(|| fail(format!("no `{name}` field")))
        };
        let xyz = [index_of("x")?, index_of("y")?, index_of("z")?];
        for &i in &xyz {
            let f = &self.fields[i];
            if f.kind != 'F' || !(f.size == 4 || f.size == 8) || f.count != 1 {
                return Err(fail(format!(
                    "field `{}` must be a single F4 or F8",
                    quote_prefix(&f.name, QUOTE_CHARS)
                )));
            }
        }
        Ok(xyz)
    }

    /// Bytes of one point in the interleaved binary layout.
    fn point_size(&self) -> usize {
        self.fields.iter().map(|f| f.size * f.count).sum()
    }

    /// Every point missing, to be filled in.
    fn missing_points(&self) -> Vec<Vector3<f64>> {
        vec![Vector3::new(f64::NAN, f64::NAN, f64::NAN); self.points]
    }
}

/// A little-endian float of `size` (4 or 8) bytes at the start of `chunk`.
fn read_float(chunk: &[u8], size: usize) -> f64 {
    if size == 4 {
        f64::from(f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]))
    } else {
        f64::from_le_bytes(chunk[..8].try_into().unwrap_or([0; 8]))
    }
}

/// `DATA ascii`: one point per non-empty line, values separated by whitespace.
fn read_ascii(
    header: &Header,
    xyz: [usize; 3],
    body: &[u8],
    fail: &Fail,
) -> Result<Vec<Vector3<f64>>, PcdError> {
    let (fields, n) = (&header.fields, header.points);
    // Every point takes at least a digit and a separator: checked before allocating for them.
    if n > body.len() / 2 + 1 {
        return Err(fail(format!(
            "ascii data of {} bytes cannot hold {n} points",
            body.len()
        )));
    }
    let mut out = header.missing_points();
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
                v.parse().map_err(|_| {
                    fail(format!(
                        "point {i}: `{}` is not a number",
                        quote_prefix(v, QUOTE_CHARS)
                    ))
                })?
            };
        }
    }
    Ok(out)
}

/// `DATA binary`: points one after the other, fields interleaved.
fn read_binary(
    header: &Header,
    xyz: [usize; 3],
    body: &[u8],
    fail: &Fail,
) -> Result<Vec<Vector3<f64>>, PcdError> {
    let (fields, n, point_size) = (&header.fields, header.points, header.point_size());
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
    let mut out = header.missing_points();
    for (i, point) in out.iter_mut().enumerate() {
        for (axis, &field) in xyz.iter().enumerate() {
            let at = i * point_size + offsets[axis];
            point[axis] = read_float(&body[at..], fields[field].size);
        }
    }
    Ok(out)
}

/// `DATA binary_compressed`: two sizes, then LZF-compressed data laid out field by field.
fn read_binary_compressed(
    header: &Header,
    xyz: [usize; 3],
    body: &[u8],
    fail: &Fail,
) -> Result<Vec<Vector3<f64>>, PcdError> {
    let (fields, n, point_size) = (&header.fields, header.points, header.point_size());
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
    // An LZF back-reference of three bytes yields at most 264: a size beyond that ratio is a
    // lie, refused before the output is allocated.
    if raw_size > compressed.saturating_mul(LZF_MAX_RATIO) {
        return Err(fail(format!(
            "{compressed} compressed bytes cannot hold the {raw_size} the header promises"
        )));
    }
    let raw = lzf::decompress(payload, raw_size).map_err(|e| fail(format!("LZF: {e:?}")))?;
    // The decompressor may stop short of the size the header promised.
    if raw.len() != raw_size {
        return Err(fail(format!(
            "compressed data decompresses to {} bytes, the header promised {raw_size}",
            raw.len()
        )));
    }
    // Compressed data is laid out field by field: all x, then all y, …
    let mut field_start = 0;
    let mut starts = Vec::new();
    for f in fields {
        starts.push(field_start);
        field_start += n * f.size * f.count;
    }
    let mut out = header.missing_points();
    for (i, point) in out.iter_mut().enumerate() {
        for (axis, &field) in xyz.iter().enumerate() {
            let size = fields[field].size;
            point[axis] = read_float(&raw[starts[field] + i * size..], size);
        }
    }
    Ok(out)
}

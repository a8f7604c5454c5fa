//! C3D (c3d.org): points with labels, rate and units, written through `c3dio`, then
//! checked against the format before anything is left on disk.
//!
//! `c3dio` 0.8 builds the header, the parameter section and the frames; read
//! against the C3D User Guide its output has six defects, which this module
//! repairs in the bytes and then verifies with its own reader of the format
//! ([`inspect`]), independent of `c3dio`'s:
//!
//! 1. A group record lacks the byte that gives its description's length (the
//!    description follows the offset directly), so a reader of the format takes the
//!    description's first letter for its length and loses its way; ezc3d refuses the
//!    file. The parameter section is emitted again in the format's layout (groups in a
//!    fixed order, so the bytes of an export no longer depend on hash-map order).
//! 2. In floating-point files a point cannot be marked missing: the fourth word (camera
//!    mask and residual, as a float) is never negative, so a missing point would read as
//!    a point at the origin. Missing points get the word `−1.0`, the format's "no data".
//! 3. `POINT:RATE`, `POINT:SCALE` and `POINT:DATA_START`, required by the format, are
//!    not written; they are added as parameters and `DATA_START` set to the header's
//!    data block.
//! 4. It panics (indexing a map) unless the groups it writes into exist: `POINT`,
//!    `ANALOG`, `FORCE_PLATFORM` and `EVENT` are created first.
//! 5. The count of parameter blocks is one too many when the section fills its last
//!    block exactly; it is counted again with the new section.
//! 6. `POINT:FRAMES` is written as a float, where the format has an integer (ezc3d
//!    refuses the float); it is written as the integer.

use crate::error::{ExportError, write_atomic};
use crate::markers::MarkerTable;
use c3dio::DataFormat;
use c3dio::prelude::{C3d, MarkerPoint, Parameter};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The C3D block size, bytes.
const BLOCK: usize = 512;
/// Intel processor type in the parameter section's header (83 + 1).
const INTEL: u8 = 84;
/// The fourth word of a missing point (floating-point format): negative = no data.
pub const MISSING_RESIDUAL: f32 = -1.0;
/// The header's frame fields are 16-bit.
pub const MAX_FRAMES: usize = 65_535;

/// One parameter as the file holds it.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamData {
    /// Characters (type −1), as a string per column of the first dimension.
    Chars(Vec<String>),
    /// Bytes (type 1).
    Bytes(Vec<u8>),
    /// 16-bit integers (type 2).
    Integers(Vec<i16>),
    /// 32-bit floats (type 4).
    Floats(Vec<f32>),
}

/// What a C3D file holds, read by this module's own reader of the format.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dContents {
    /// Header word 2: points per frame.
    pub points_per_frame: usize,
    /// Header words 4 and 5: first and last frame (1-based).
    pub frames: (u16, u16),
    /// Header words 7-8: the scale (negative: floating-point data).
    pub scale: f32,
    /// Header word 9: the first block of the data section (1-based).
    pub data_start_block: u16,
    /// Header words 11-12: the frame rate, Hz.
    pub rate_hz: f32,
    /// The parameter section's count of its blocks.
    pub parameter_blocks: u8,
    /// Every parameter, by `(GROUP, NAME)`.
    pub parameters: BTreeMap<(String, String), ParamData>,
    /// `points[k][j]`: `([x, y, z], fourth word)` of point `j` in frame `k`.
    pub points: Vec<Vec<([f32; 3], f32)>>,
}

impl C3dContents {
    /// A parameter by group and name.
    pub fn parameter(&self, group: &str, name: &str) -> Option<&ParamData> {
        self.parameters.get(&(group.to_owned(), name.to_owned()))
    }

    /// `POINT:LABELS`, trailing blanks removed.
    pub fn labels(&self) -> Vec<String> {
        match self.parameter("POINT", "LABELS") {
            Some(ParamData::Chars(s)) => s.iter().map(|l| l.trim_end().to_owned()).collect(),
            _ => Vec::new(),
        }
    }
}

fn u16_at(b: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes([*b.get(at)?, *b.get(at + 1)?]))
}

fn f32_at(b: &[u8], at: usize) -> Option<f32> {
    Some(f32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// How group records are laid out: the format's, or `c3dio`'s (no byte for the
/// description's length: the description runs from after the offset to where the
/// offset points).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    Format,
    C3dio,
}

/// One record of the parameter section.
#[derive(Debug, Clone, PartialEq)]
struct Record {
    /// Name length's sign: locked when negative.
    locked: bool,
    /// Negative: a group's id; positive: the group a parameter belongs to.
    id: i8,
    name: Vec<u8>,
    description: Vec<u8>,
    /// A parameter's type, dimensions and data bytes.
    body: Option<(i8, Vec<u8>, Vec<u8>)>,
    /// Where the offset field is, and where the next record starts by the layout.
    offset_field: usize,
    next: usize,
}

/// Walks the parameter section's records from `start` (the section's first byte) up
/// to `end`, by `layout`.
fn records(b: &[u8], start: usize, end: usize, layout: Layout) -> Result<Vec<Record>, String> {
    let mut out = Vec::new();
    let mut at = start + 4;
    let b = b
        .get(..end)
        .ok_or("the parameter section runs past the file")?;
    let byte = |at: usize| {
        b.get(at)
            .copied()
            .ok_or("the parameter section ends inside a record")
    };
    let slice = |from: usize, len: usize| {
        b.get(from..from + len)
            .map(<[u8]>::to_vec)
            .ok_or("a record runs past the parameter section")
    };
    while at + 1 < end {
        #[allow(clippy::cast_possible_wrap)]
        let (name_len, id) = (byte(at)? as i8, byte(at + 1)? as i8);
        if name_len == 0 || id == 0 {
            break;
        }
        let n = usize::from(name_len.unsigned_abs());
        let name = slice(at + 2, n)?;
        let offset_field = at + 2 + n;
        let stored = usize::from(u16_at(b, offset_field).ok_or("no offset")?);
        let p = offset_field + 2;
        let (description, mut body, next) = if id < 0 {
            match layout {
                Layout::Format => {
                    let d = usize::from(byte(p)?);
                    (slice(p + 1, d)?, None, p + 1 + d)
                }
                Layout::C3dio => {
                    let d = stored.checked_sub(2).ok_or("a group offset under 2")?;
                    (slice(p, d)?, None, p + d)
                }
            }
        } else {
            #[allow(clippy::cast_possible_wrap)]
            let kind = byte(p)? as i8;
            let ndims = usize::from(byte(p + 1)?);
            let dims = slice(p + 2, ndims)?;
            let count: usize = dims.iter().map(|&d| usize::from(d)).product();
            let size = usize::from(kind.unsigned_abs());
            if ![1, 2, 4].contains(&size) {
                return Err(format!(
                    "parameter {}: data type {kind} is not one of −1, 1, 2, 4",
                    String::from_utf8_lossy(&name)
                ));
            }
            let data_at = p + 2 + ndims;
            let data = slice(data_at, count * size)?;
            let desc_at = data_at + count * size;
            let d = usize::from(byte(desc_at)?);
            (
                slice(desc_at + 1, d)?,
                Some((kind, dims, data)),
                desc_at + 1 + d,
            )
        };
        if layout == Layout::C3dio && name == b"FRAMES" {
            // 6: POINT:FRAMES as the format's integer (c3dio writes a float; ezc3d
            // refuses it). The header's 16-bit frame count bounds it.
            if let Some((4, _, data)) = &body {
                let frames = f32::from_le_bytes(data[..4].try_into().map_err(|_| "FRAMES")?);
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let frames = frames as u16;
                body = Some((2, vec![1], frames.to_le_bytes().to_vec()));
            }
        }
        out.push(Record {
            locked: name_len < 0,
            id,
            name,
            description,
            body,
            offset_field,
            next,
        });
        at = next;
    }
    Ok(out)
}

/// A parameter's data by its type and dimensions.
fn param_data(kind: i8, dims: &[u8], data: &[u8]) -> ParamData {
    match kind {
        -1 => {
            let width = usize::from(dims.first().copied().unwrap_or(0)).max(1);
            ParamData::Chars(
                data.chunks(width)
                    .map(|c| String::from_utf8_lossy(c).to_string())
                    .collect(),
            )
        }
        1 => ParamData::Bytes(data.to_vec()),
        2 => ParamData::Integers(
            data.chunks_exact(2)
                .map(|c| i16::from_le_bytes([c[0], c[1]]))
                .collect(),
        ),
        _ => ParamData::Floats(
            data.chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        ),
    }
}

/// Reads a C3D file's header, parameter section and point data by the format alone:
/// Intel byte order, floating-point points (the only kind this module writes).
pub fn inspect(b: &[u8]) -> Result<C3dContents, String> {
    if b.len() < 2 * BLOCK {
        return Err(format!(
            "{} bytes: shorter than a header and one parameter block",
            b.len()
        ));
    }
    let param_block = usize::from(b[0]);
    if param_block != 2 || b[1] != 0x50 {
        return Err(format!(
            "header word 1 is {:#04x} {:#04x}: expected the parameter section at block 2 and 0x50",
            b[0], b[1]
        ));
    }
    let word = |w: usize| u16_at(b, 2 * (w - 1)).ok_or("header too short");
    let points_per_frame = usize::from(word(2)?);
    let analog = word(3)?;
    let first = word(4)?;
    let last = word(5)?;
    let scale = f32_at(b, 12).ok_or("header too short")?;
    let data_start_block = word(9)?;
    let rate_hz = f32_at(b, 20).ok_or("header too short")?;
    if analog != 0 {
        return Err(format!(
            "{analog} analog samples per frame: only points are written"
        ));
    }
    let p0 = (param_block - 1) * BLOCK;
    if b[p0 + 3] != INTEL {
        return Err(format!(
            "processor type {} (expected {INTEL}, Intel)",
            b[p0 + 3]
        ));
    }
    let data_at = (usize::from(data_start_block).max(1) - 1) * BLOCK;
    if data_at <= p0 || data_at > b.len() {
        return Err(format!(
            "data start block {data_start_block} is not after the parameters and inside the file"
        ));
    }
    let recs = records(b, p0, data_at, Layout::Format)?;
    for (i, r) in recs.iter().enumerate() {
        let stored = usize::from(u16_at(b, r.offset_field).unwrap_or(0));
        let expected = r.next - r.offset_field;
        let last = i + 1 == recs.len();
        if (stored == 0 && !last) || (stored != 0 && stored != expected) {
            return Err(format!(
                "a record's offset to the next is {stored}, its layout says {expected} (byte {})",
                r.offset_field
            ));
        }
    }
    let groups: BTreeMap<i8, String> = recs
        .iter()
        .filter(|r| r.id < 0)
        .map(|r| (-r.id, String::from_utf8_lossy(&r.name).to_string()))
        .collect();
    if !groups.values().any(|g| g == "POINT") {
        return Err("no POINT group in the parameter section".into());
    }
    let mut parameters = BTreeMap::new();
    for r in recs.iter().filter(|r| r.id > 0) {
        let name = String::from_utf8_lossy(&r.name).to_string();
        let group = groups.get(&r.id).ok_or_else(|| {
            format!(
                "parameter {name} belongs to group {}, which is not defined",
                r.id
            )
        })?;
        if let Some((kind, dims, data)) = &r.body {
            parameters.insert((group.clone(), name), param_data(*kind, dims, data));
        }
    }
    match parameters.get(&("POINT".to_owned(), "USED".to_owned())) {
        Some(ParamData::Integers(u))
            if u.first().map(|&u| usize::from(u.unsigned_abs())) == Some(points_per_frame) => {}
        other => {
            return Err(format!(
                "POINT:USED is {other:?}, the header has {points_per_frame} points"
            ));
        }
    }
    if !(first >= 1 && last >= first) {
        return Err(format!("frames {first} to {last}"));
    }
    if scale >= 0.0 {
        return Err(format!("scale {scale}: not floating-point data"));
    }
    let frames = usize::from(last - first) + 1;
    let needed = data_at + frames * points_per_frame * 16;
    if b.len() < needed {
        return Err(format!(
            "{} bytes, the header's {frames} frames need {needed}",
            b.len()
        ));
    }
    let points = (0..frames)
        .map(|k| {
            (0..points_per_frame)
                .map(|j| {
                    let at = data_at + (k * points_per_frame + j) * 16;
                    let f = |i: usize| f32_at(b, at + 4 * i).unwrap_or(f32::NAN);
                    ([f(0), f(1), f(2)], f(3))
                })
                .collect()
        })
        .collect();
    Ok(C3dContents {
        points_per_frame,
        frames: (first, last),
        scale,
        data_start_block,
        rate_hz,
        parameter_blocks: b[p0 + 2],
        parameters,
        points,
    })
}

/// The file `c3dio` should have written (defects 1, 2, 3's `DATA_START` and 5 in the
/// module documentation): its header, its parameter records re-emitted in the format's
/// layout (groups numbered in a fixed order, `POINT` first, parameters sorted, each
/// offset from the layout, the last 0, `DATA_START` the new data block), then its data
/// with every missing point's fourth word set to [`MISSING_RESIDUAL`].
fn repair(b: &[u8], table: &MarkerTable) -> Result<Vec<u8>, String> {
    let old_start = usize::from(u16_at(b, 16).ok_or("no header")?);
    let p0 = BLOCK;
    let old_data = (old_start.max(1) - 1) * BLOCK;
    if old_data <= p0 || old_data > b.len() {
        return Err(format!("c3dio wrote data start block {old_start}"));
    }
    let recs = records(b, p0, old_data, Layout::C3dio)?;
    // Groups in a fixed order, then each group's parameters by name.
    let order = |name: &[u8]| {
        ["POINT", "ANALOG", "FORCE_PLATFORM", "EVENT"]
            .iter()
            .position(|g| g.as_bytes() == name)
            .unwrap_or(usize::MAX)
    };
    let mut groups: Vec<&Record> = recs.iter().filter(|r| r.id < 0).collect();
    groups.sort_by(|a, c| {
        order(&a.name)
            .cmp(&order(&c.name))
            .then(a.name.cmp(&c.name))
    });
    let new_id = |old: i8| {
        groups
            .iter()
            .position(|g| -g.id == old)
            .and_then(|i| i8::try_from(i + 1).ok())
    };
    let mut params: Vec<(i8, &Record)> = recs
        .iter()
        .filter(|r| r.id > 0)
        .map(|r| {
            new_id(r.id)
                .map(|id| (id, r))
                .ok_or("a parameter of an undefined group")
        })
        .collect::<Result<_, _>>()?;
    params.sort_by(|(a, ra), (c, rc)| a.cmp(c).then(ra.name.cmp(&rc.name)));

    // Emit: groups, then parameters; offsets patched once every record's length is known.
    let mut section = vec![1u8, 0x50, 0, INTEL];
    let mut offsets = Vec::new();
    let mut data_start_at = None;
    let point_id = groups.first().filter(|g| g.name == b"POINT").map(|_| 1i8);
    let emit = |section: &mut Vec<u8>, r: &Record, id: i8| -> Result<(usize, usize), String> {
        let start = section.len();
        let n = i8::try_from(r.name.len()).map_err(|_| "a name over 127 characters")?;
        section.push((if r.locked { -n } else { n }).to_le_bytes()[0]);
        section.push(id.to_le_bytes()[0]);
        section.extend_from_slice(&r.name);
        let offset_at = section.len();
        section.extend_from_slice(&[0, 0]);
        if let Some((kind, dims, data)) = &r.body {
            section.push(kind.to_le_bytes()[0]);
            section.push(u8::try_from(dims.len()).map_err(|_| "too many dimensions")?);
            section.extend_from_slice(dims);
            section.extend_from_slice(data);
        }
        section
            .push(u8::try_from(r.description.len()).map_err(|_| "a description over 255 bytes")?);
        section.extend_from_slice(&r.description);
        Ok((start, offset_at))
    };
    for (i, g) in groups.iter().enumerate() {
        let id = -i8::try_from(i + 1).map_err(|_| "too many groups")?;
        offsets.push(emit(&mut section, g, id)?);
    }
    for (id, r) in &params {
        let (start, at) = emit(&mut section, r, *id)?;
        if Some(*id) == point_id && r.name == b"DATA_START" {
            // The parameter's data: after the offset, type, dimension count and its one dimension.
            data_start_at = Some(at + 2 + 2 + r.body.as_ref().map_or(0, |(_, d, _)| d.len()));
        }
        offsets.push((start, at));
    }
    // Each offset: from its own field to the next record's first byte; the last is 0.
    let ends: Vec<usize> = offsets.iter().skip(1).map(|&(start, _)| start).collect();
    for (k, &(_, at)) in offsets.iter().enumerate() {
        let value = match ends.get(k) {
            Some(&next) => u16::try_from(next - at).map_err(|_| "a record over 64 KiB")?,
            None => 0,
        };
        section[at..at + 2].copy_from_slice(&value.to_le_bytes());
    }
    let blocks = section.len().div_ceil(BLOCK);
    section.resize(blocks * BLOCK, 0);
    section[2] = u8::try_from(blocks).map_err(|_| "more than 255 parameter blocks")?;
    let data_start = u16::try_from(2 + blocks).map_err(|_| "parameters too long")?;
    let Some(ds) = data_start_at else {
        return Err("no POINT:DATA_START to set".into());
    };
    section[ds..ds + 2].copy_from_slice(&data_start.to_le_bytes());

    let mut out = Vec::with_capacity(BLOCK + section.len() + b.len() - old_data);
    out.extend_from_slice(&b[..BLOCK]);
    out[16..18].copy_from_slice(&data_start.to_le_bytes());
    out.extend_from_slice(&section);
    let data_at = out.len();
    out.extend_from_slice(&b[old_data..]);
    let n = table.labels.len();
    for (k, row) in table.points.iter().enumerate() {
        for (j, p) in row.iter().enumerate() {
            if p.is_none() {
                let at = data_at + (k * n + j) * 16;
                let word = out
                    .get_mut(at..at + 16)
                    .ok_or("c3dio wrote fewer frames than asked")?;
                word[..12].copy_from_slice(&[0u8; 12]);
                word[12..].copy_from_slice(&MISSING_RESIDUAL.to_le_bytes());
            }
        }
    }
    Ok(out)
}

/// The points of a table as `c3dio`'s structure: floating-point, millimetres, scale
/// −1 (residuals in millimetres), frames 1 to N, the required parameters added.
fn build(table: &MarkerTable) -> Result<C3d, String> {
    let mut c3d = C3d::new();
    for (group, description) in [
        ("POINT", "3-D point parameters"),
        ("ANALOG", "Analog data parameters"),
        ("FORCE_PLATFORM", "Force platform parameters"),
        ("EVENT", "Events"),
    ] {
        c3d.parameters.insert_group(group, description.to_owned());
    }
    for row in &table.points {
        let row: Vec<MarkerPoint> = row
            .iter()
            .map(|p| {
                p.map_or_else(MarkerPoint::default, |p| {
                    #[allow(clippy::cast_possible_truncation)]
                    let mp = MarkerPoint::new(p.x as f32, p.y as f32, p.z as f32);
                    mp
                })
            })
            .collect();
        // `Points` dereferences to its grid of points: a row per frame.
        c3d.points.push_row(row);
    }
    let frames = table.points.len();
    let rate = table.grid.rate_hz();
    #[allow(clippy::cast_possible_truncation)]
    let rate_f32 = rate as f32;
    c3d.points.labels.clone_from(&table.labels);
    c3d.points.descriptions = table
        .labels
        .iter()
        .map(|l| describe(l).to_owned())
        .collect();
    c3d.points.units = ['m', 'm', ' ', ' '];
    c3d.points.frame_rate = rate_f32;
    c3d.points.scale_factor = 1.0;
    c3d.points.format = DataFormat::Float;
    c3d.points.first_frame = 1;
    c3d.points.last_frame = u16::try_from(frames).map_err(|_| "too many frames")?;
    c3d.parameters
        .insert("POINT", "RATE", Parameter::float(rate_f32));
    c3d.parameters
        .insert("POINT", "SCALE", Parameter::float(-1.0));
    // Set to the header's data block once the layout is known (`repair`).
    c3d.parameters
        .insert("POINT", "DATA_START", Parameter::integer(0));
    Ok(c3d)
}

/// A point's description: a single digit's by its bare name, a hand's `DIGIT.JOINT`
/// by its joint (the thumb's `cmc` the midpoint of its two axes' common perpendicular).
fn describe(label: &str) -> &'static str {
    match label.split_once('.') {
        None => match label {
            "mp" => "metacarpophalangeal joint centre",
            "pip" => "proximal interphalangeal joint centre",
            "dip" => "distal interphalangeal joint centre",
            "tip" => "fingertip (distal edge of the nail)",
            _ => "point",
        },
        Some(("thumb", joint)) => match joint {
            "cmc" => "carpometacarpal joint (midpoint of its two axes)",
            "mp" => "metacarpophalangeal joint centre",
            "ip" => "interphalangeal joint centre",
            "tip" => "thumb tip (distal edge of the nail)",
            _ => "point",
        },
        Some((_, joint)) => describe(joint),
    }
}

/// What [`write_c3d`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dWritten {
    /// The file.
    pub path: PathBuf,
    /// Frames.
    pub frames: usize,
    /// Points per frame.
    pub points: usize,
    /// Points marked missing (residual −1).
    pub missing: usize,
    /// Rate, Hz.
    pub rate_hz: f64,
}

/// Writes a C3D file of the table's points: through `c3dio`, repaired and checked
/// against the format ([`inspect`]: labels, units, rate, scale, data block, every value
/// equal to the table's as 32-bit floats, every missing point's fourth word negative),
/// then renamed into place. Nothing is left under `path` unless all of that holds.
pub fn write_c3d(path: &Path, table: &MarkerTable) -> Result<C3dWritten, ExportError> {
    let fail = |problem: String| ExportError::C3d {
        path: path.to_owned(),
        problem,
    };
    let frames = table.points.len();
    if frames == 0 {
        return Err(fail("no frames".into()));
    }
    if frames > MAX_FRAMES {
        return Err(fail(format!(
            "{frames} frames: a C3D header holds at most {MAX_FRAMES} (4.5 min at 240 Hz); export a shorter recording"
        )));
    }
    let c3d = build(table).map_err(fail)?;
    // c3dio writes only to a path ending in `.c3d`.
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let stem = path.file_name().unwrap_or_default().to_string_lossy();
    let scratch = dir.join(format!(".{stem}.c3dio.c3d"));
    let written = c3d.write_path(scratch.clone());
    let bytes = written
        .map_err(|e| fail(format!("c3dio: {e}")))
        .and_then(|_| {
            std::fs::read(&scratch).map_err(|e| ExportError::io(&scratch, "cannot read back", e))
        });
    let _ = std::fs::remove_file(&scratch);
    let bytes = repair(&bytes?, table).map_err(|e| fail(format!("c3dio's output: {e}")))?;
    let contents = inspect(&bytes).map_err(|e| fail(format!("after repair: {e}")))?;
    let missing = verify(&contents, table).map_err(fail)?;
    write_atomic(path, &bytes)?;
    Ok(C3dWritten {
        path: path.to_owned(),
        frames,
        points: table.labels.len(),
        missing,
        rate_hz: table.grid.rate_hz(),
    })
}

/// Checks that the file holds the table; returns the number of missing points. The
/// comparisons are exact: the file must hold the very 32-bit floats meant.
#[allow(clippy::float_cmp)]
fn verify(c: &C3dContents, table: &MarkerTable) -> Result<usize, String> {
    let n = table.labels.len();
    if c.points_per_frame != n || c.labels() != table.labels {
        return Err(format!(
            "labels {:?}, expected {:?}",
            c.labels(),
            table.labels
        ));
    }
    match c.parameter("POINT", "USED") {
        Some(ParamData::Integers(v)) if v.first() == Some(&i16::try_from(n).unwrap_or(-1)) => {}
        other => return Err(format!("POINT:USED is {other:?}")),
    }
    match c.parameter("POINT", "UNITS") {
        Some(ParamData::Chars(u)) if u.concat().trim() == "mm" => {}
        other => return Err(format!("POINT:UNITS is {other:?}")),
    }
    #[allow(clippy::cast_possible_truncation)]
    let rate = table.grid.rate_hz() as f32;
    match c.parameter("POINT", "RATE") {
        Some(ParamData::Floats(r)) if r.first() == Some(&rate) && c.rate_hz == rate => {}
        other => {
            return Err(format!(
                "POINT:RATE is {other:?}, header {} Hz, expected {rate}",
                c.rate_hz
            ));
        }
    }
    match c.parameter("POINT", "SCALE") {
        Some(ParamData::Floats(s)) if s.first() == Some(&c.scale) && c.scale < 0.0 => {}
        other => return Err(format!("POINT:SCALE is {other:?}, header {}", c.scale)),
    }
    match c.parameter("POINT", "DATA_START") {
        Some(ParamData::Integers(d))
            if d.first().copied() == i16::try_from(c.data_start_block).ok() => {}
        other => {
            return Err(format!(
                "POINT:DATA_START is {other:?}, header {}",
                c.data_start_block
            ));
        }
    }
    if usize::from(c.parameter_blocks) + 2 != usize::from(c.data_start_block) {
        return Err(format!(
            "{} parameter blocks but the data starts at block {}",
            c.parameter_blocks, c.data_start_block
        ));
    }
    if c.points.len() != table.points.len() {
        return Err(format!(
            "{} frames, expected {}",
            c.points.len(),
            table.points.len()
        ));
    }
    let mut missing = 0;
    for (k, (got, want)) in c.points.iter().zip(&table.points).enumerate() {
        for (j, ((xyz, word), p)) in got.iter().zip(want).enumerate() {
            match p {
                None if *word < 0.0 => missing += 1,
                None => {
                    return Err(format!(
                        "frame {}, {}: missing, but its residual word is {word}",
                        k + 1,
                        table.labels[j]
                    ));
                }
                Some(p) => {
                    #[allow(clippy::cast_possible_truncation)]
                    let expected = [p.x as f32, p.y as f32, p.z as f32];
                    if *word < 0.0 || *xyz != expected {
                        return Err(format!(
                            "frame {}, {}: {xyz:?} (word {word}), expected {expected:?}",
                            k + 1,
                            table.labels[j]
                        ));
                    }
                }
            }
        }
    }
    Ok(missing)
}

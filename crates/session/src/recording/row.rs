//! One recording row: the checked parse of its nine sample columns, and the one-pass
//! parse of a plain row (no quotes, no blanks) that most rows take.

use super::{Euler, Header, MAX_STATION, Pose, Row, Sample, SessionError, Vector3, scan, table};

/// Parses the nine sample columns, starting at required column `first`.
pub(crate) fn parse_sample(row: &Row<'_>, first: usize) -> Result<Sample, SessionError> {
    let frame = row.u64(first)?;
    let t_s = row.f64(first + 1)?;
    let station = row.station(first + 2)?;
    let x = row.f64(first + 3)?;
    let y = row.f64(first + 4)?;
    let z = row.f64(first + 5)?;
    let az = row.angle_deg(first + 6)?;
    let el = row.angle_deg(first + 7)?;
    let roll = row.angle_deg(first + 8)?;
    let flag = row.flag(0)?;
    Ok(Sample {
        frame,
        t_s,
        station,
        pose: Pose::from_liberty(Vector3::new(x, y, z), Euler::from_deg(az, el, roll)),
        flag,
    })
}

/// What the fast path does with each column of a recording.
#[derive(Clone, Copy)]
pub(super) enum Role {
    Skip,
    Frame,
    /// Index into `t_s, x, y, z, azimuth, elevation, roll`.
    Number(usize),
    Station,
    Flags,
}

/// The fast path through a row of the recording schema: the fields parsed in place, in
/// one pass over the record, without splitting it first. It takes only what it can read
/// exactly as the checked path ([`parse_sample`] on a [`Row`]) reads it, and refuses
/// (`None`) anything else, which then goes through that path: so a row gives the same
/// sample, or the same error, either way.
pub(crate) struct FastRow {
    pub(super) roles: Vec<Role>,
    /// Stations whose samples the reader drops (bit `s`): their rows are checked the
    /// same, but their pose is not computed (it is the identity).
    pub(super) dropped: u32,
}

impl FastRow {
    /// The plan for `header`, whose sample columns start at required column `first`.
    pub fn new(header: &Header, first: usize) -> Self {
        let mut roles = vec![Role::Skip; header.names.len()];
        let c = &header.cols[first..];
        roles[c[0]] = Role::Frame;
        roles[c[1]] = Role::Number(0);
        roles[c[2]] = Role::Station;
        for k in 1..7 {
            roles[c[2 + k]] = Role::Number(k);
        }
        if let Some(Some(flags)) = header.opt.first() {
            roles[*flags] = Role::Flags;
        }
        Self { roles, dropped: 0 }
    }

    /// The plan that leaves the pose of the stations in `dropped` (bit `s`) uncomputed.
    pub fn dropping(mut self, dropped: u32) -> Self {
        self.dropped = dropped;
        self
    }

    /// The sample of the record that starts at `data[start]`, and where the next record
    /// starts (after its line end), or `None` if the record needs the checked path: a
    /// field that is not plain (quotes, blanks, exponents, ...), fewer or more fields
    /// than the header, or no line end (the last line of a file, which may be cut).
    #[inline]
    pub fn sample_line(&self, data: &[u8], start: usize) -> Option<(Sample, usize)> {
        let mut numbers = [0.0f64; 7];
        let (mut frame, mut station, mut flag) = (0u64, 0u8, None);
        let mut pos = start;
        let last = self.roles.len().checked_sub(1)?;
        let mut after = start;
        for (col, role) in self.roles.iter().enumerate() {
            let end = match *role {
                Role::Skip => skip_field(data, pos)?,
                Role::Number(k) => {
                    let (v, end) = scan::decimal_field(data, pos)?;
                    numbers[k] = v;
                    end
                }
                Role::Frame => {
                    let (v, end) = scan::integer_field(data, pos)?;
                    frame = v;
                    end
                }
                Role::Station => {
                    let (v, end) = scan::integer_field(data, pos)?;
                    station = u8::try_from(v)
                        .ok()
                        .filter(|s| (1..=MAX_STATION).contains(s))?;
                    end
                }
                Role::Flags => {
                    // ASCII letters up to the field's end; anything else (blanks, other
                    // characters) stops the field short, and the checked path reads it.
                    let rest = data.get(pos..)?;
                    let len = rest
                        .iter()
                        .position(|c| !c.is_ascii_alphabetic())
                        .unwrap_or(rest.len());
                    flag = flag_letter(&rest[..len]);
                    pos + len
                }
            };
            // The field must end as the header says: a `,` before the last column, a
            // line end after it (more fields, or none: the checked path).
            match (data.get(end), col == last) {
                (Some(b','), false) => pos = end + 1,
                (Some(b'\n'), true) => after = end + 1,
                (Some(b'\r'), true) => {
                    after = end
                        + if data.get(end + 1) == Some(&b'\n') {
                            2
                        } else {
                            1
                        };
                }
                _ => return None,
            }
        }
        let [t_s, x, y, z, az, el, roll] = numbers;
        let in_range = |v: f64| {
            v > -180.0 - table::ANGLE_TOLERANCE_DEG && v <= 180.0 + table::ANGLE_TOLERANCE_DEG
        };
        if !(in_range(az) && in_range(el) && in_range(roll)) {
            return None;
        }
        let pose = if self.dropped & (1u32 << station) == 0 {
            Pose::from_liberty(Vector3::new(x, y, z), Euler::from_deg(az, el, roll))
        } else {
            Pose::identity()
        };
        let sample = Sample {
            frame,
            t_s,
            station,
            pose,
            flag,
        };
        Some((sample, after))
    }
}

/// The end of a column the reader does not use that starts at `data[at]`: the next `,`
/// or line end; `None` at the end of the data or at a quote (the checked path then reads
/// the record).
pub(super) fn skip_field(data: &[u8], at: usize) -> Option<usize> {
    let rest = data.get(at..)?;
    let len = memchr::memchr3(b',', b'\n', b'\r', rest)?;
    if memchr::memchr(b'"', &rest[..len]).is_some() {
        return None;
    }
    Some(at + len)
}

/// The mark a `flags` field of ASCII letters gives (as [`Row::flag`] reads it).
pub(super) fn flag_letter(field: &[u8]) -> Option<char> {
    let letter = field.iter().find(|&&c| c != b'm').or(field.first());
    letter.map(|&c| char::from(c))
}

//! The fast path through a recording row by well-kept crates instead of [`crate::scan`]:
//! `csv-core` (the `csv` crate's allocation-free tokenizer) splits the record into its
//! output buffer, `fast-float2` (Lemire's algorithm, exact for every input) parses the
//! numbers, the standard library the integers. It stands where [`FastRow`] stands
//! (feature `csv-core`, [`ReadOptions::csv_core`](super::ReadOptions)), takes only
//! what the checked path reads the same, and refuses (`None`) anything else, which
//! then goes through that path: the same samples and the same errors (file, line,
//! field) either way, so that timing the two compares the tokenizers and nothing else
//! (`cargo bench -p phalanx-session --features csv-core --bench read_long`).

use super::row::{FastRow, Role, flag_letter};
use super::{Euler, MAX_STATION, Pose, Sample, Vector3, table};
use csv_core::{ReadRecordResult, Reader};

/// A record longer than this goes to the checked path.
const MAX_RECORD_BYTES: usize = 1024;

/// [`FastRow`]'s plan, read through `csv-core` and `fast-float2`.
pub(crate) struct CoreRow {
    roles: Vec<Role>,
    dropped: u32,
    reader: Reader,
    out: Vec<u8>,
    /// One more than the header's fields: a record with more fills it.
    ends: Vec<usize>,
}

impl CoreRow {
    /// The plan of `fast`.
    pub fn new(fast: &FastRow) -> Self {
        Self {
            roles: fast.roles.clone(),
            dropped: fast.dropped,
            reader: Reader::new(),
            out: vec![0; MAX_RECORD_BYTES],
            ends: vec![0; fast.roles.len() + 1],
        }
    }

    /// As [`FastRow::sample_line`]: the sample of the record that starts at
    /// `data[start]` and where the next record starts, or `None` for the checked path.
    #[inline]
    pub fn sample_line(&mut self, data: &[u8], start: usize) -> Option<(Sample, usize)> {
        let input = data.get(start..)?;
        // csv-core skips empty lines without a word: the checked path counts them.
        if matches!(input.first(), None | Some(b'\n' | b'\r')) {
            return None;
        }
        let (result, nin, nout, nends) =
            self.reader
                .read_record(input, &mut self.out, &mut self.ends);
        if result != ReadRecordResult::Record {
            // Left inside a record: the next starts afresh.
            self.reader.reset();
            return None;
        }
        // More or fewer fields than the header.
        if nends != self.roles.len() {
            return None;
        }
        // Every byte copied but the delimiters and the one line end: no quote was
        // taken out (a quoted line end would be a line the caller does not count).
        if nin != nout + nends {
            return None;
        }
        // csv-core ends a record at the `\r` of a `\r\n`: the `\n` is this line's.
        let mut after = start + nin;
        if data[after - 1] == b'\r' && data.get(after) == Some(&b'\n') {
            after += 1;
        }
        let mut numbers = [0.0f64; 7];
        let (mut frame, mut station, mut flag) = (0u64, 0u8, None);
        let mut a = 0;
        for (role, &b) in self.roles.iter().zip(&self.ends[..nends]) {
            let field = &self.out[a..b];
            a = b;
            match *role {
                // A quote after blanks opens a quoted field for the checked path.
                Role::Skip => {
                    if memchr::memchr(b'"', field).is_some() {
                        return None;
                    }
                }
                Role::Number(k) => {
                    numbers[k] = fast_float2::parse::<f64, _>(field)
                        .ok()
                        .filter(|v| v.is_finite())?;
                }
                Role::Frame => frame = integer(field)?,
                Role::Station => {
                    station = u8::try_from(integer(field)?)
                        .ok()
                        .filter(|s| (1..=MAX_STATION).contains(s))?;
                }
                Role::Flags => {
                    if !field.iter().all(u8::is_ascii_alphabetic) {
                        return None;
                    }
                    flag = flag_letter(field);
                }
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

/// A non-negative integer as the checked path reads one (the standard library's).
fn integer(field: &[u8]) -> Option<u64> {
    std::str::from_utf8(field).ok()?.parse().ok()
}

#[cfg(test)]
mod tests {
    // Tests fail by panicking.
    #![allow(clippy::unwrap_used)]

    use super::super::{RECORDING_HEADER, SCHEMA};
    use super::*;
    use crate::table::Header;
    use std::path::Path;

    /// Plain rows take this path (so the benches time it), each as [`FastRow`] reads it;
    /// what it refuses goes to the checked path.
    #[test]
    fn plain_rows_are_read_as_the_crates_own_fast_path_reads_them() {
        let header = Header::parse(Path::new("r.csv"), 1, RECORDING_HEADER, &SCHEMA).unwrap();
        let fast = FastRow::new(&header, 0);
        let mut core = CoreRow::new(&fast);
        let rows: [&[u8]; 4] = [
            b"7,0.029167,3,251.301200,-12.071100,40.5,179.999999,-60.25,0.0,u\nnext",
            b"7,0.029167,3,251.3012,-12.0711,40.5,1e1,-60.25,0.0,\r\nnext",
            b"7,0.029167,3,251.3012,-12.0711,40.5,10,-60.25,0.0,\rnext",
            b"7,0.029167,3,251.3012,-12.0711,40.5,10,-60.25,0.0,mu\n",
        ];
        for row in rows {
            let ours = core.sample_line(row, 0).unwrap();
            let text = std::str::from_utf8(row).unwrap();
            // The next record starts after the whole line end.
            assert_eq!(ours.1, text.find("next").unwrap_or(text.len()), "{text:?}");
            if let Some(theirs) = fast.sample_line(row, 0) {
                assert_eq!(ours, theirs);
            }
        }
        for row in [
            &b"7,0.029167,3,\"251.3\",-12.0711,40.5,10,-60.25,0.0,\n"[..],
            b"7,0.029167,3,251.3, -12.0711,40.5,10,-60.25,0.0,\n",
            b"7,0.029167,3,251.3,-12.0711,40.5,10,-60.25,0.0,u\n\n",
            b"7,0.029167,3,251.3,-12.0711,40.5,10,-60.25,0.0\n",
            b"7,0.029167,3,251.3,-12.0711,40.5,10,-60.25,0.0,,\n",
            b"7,0.029167,3,251.3,-12.0711,40.5,10,-60.25,0.0,u",
            b"7,0.029167,17,251.3,-12.0711,40.5,10,-60.25,0.0,\n",
            b"7,0.029167,3,251.3,-12.0711,inf,10,-60.25,0.0,\n",
            b"7,0.029167,3,251.3,-12.0711,40.5,190,-60.25,0.0,\n",
            b"\n7,0.029167,3,251.3,-12.0711,40.5,10,-60.25,0.0,\n",
        ] {
            // Each but the third (whose empty line is the next record's) is refused.
            let got = core.sample_line(row, 0);
            if row.ends_with(b"\n\n") {
                assert_eq!(got.unwrap().1, row.len() - 1);
            } else {
                assert!(got.is_none(), "{}", String::from_utf8_lossy(row));
            }
        }
    }
}

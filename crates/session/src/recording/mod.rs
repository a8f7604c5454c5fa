//! Recording CSVs (`stylus_pivot.csv`, `reference.csv`, `grasp.csv`,
//! `trials/*.csv`): long format, one row per station per frame (FORMATS.md).

mod frames;
mod pieces;
mod row;
mod write;

pub(crate) use frames::{FrameCollector, Order};
pub(crate) use pieces::ReadOptions;
use pieces::{
    Buffers, Job, MAX_PIECE_BYTES, Piece, PieceContext, Stitch, Tail, parse_piece, plan_pieces,
};
pub(crate) use row::FastRow;
pub(crate) use row::parse_sample;
pub use write::{RECORDING_HEADER_WITH_DISTORTION, RecordingWriter, write_recording};
pub(crate) use write::{check_writable, format_sample};

use crate::error::{Problem, SessionError, Warning};
use crate::scan;
use crate::sink::Sink;
use crate::table::{self, ChunkReader, CutLine, Header, Records, Row, RowSplitter, Schema};
use phalanx_core::math::Vector3;
use phalanx_core::pose::{Euler, Pose};
use phalanx_core::sample::{Frame, MAX_STATION, Sample, Station, StationMap};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError, mpsc};

/// The header a [`RecordingWriter`] writes: FORMATS.md's columns, then `flags`.
pub const RECORDING_HEADER: &str =
    "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg,flags";

pub(crate) const SAMPLE_COLUMNS: [&str; 9] = [
    "frame",
    "t_s",
    "station",
    "x_mm",
    "y_mm",
    "z_mm",
    "azimuth_deg",
    "elevation_deg",
    "roll_deg",
];

/// `a` then `b`, in a constant: the readers whose columns are the sample's with others
/// around them (`landmarks.csv`, the importer) name them from [`SAMPLE_COLUMNS`].
/// `C` must be `A + B` (checked when the constant is evaluated).
pub(crate) const fn joined<const A: usize, const B: usize, const C: usize>(
    a: [&'static str; A],
    b: [&'static str; B],
) -> [&'static str; C] {
    assert!(A + B == C, "joined: C must be A + B");
    let mut out = [""; C];
    let mut i = 0;
    while i < A {
        out[i] = a[i];
        i += 1;
    }
    while i < C {
        out[i] = b[i - A];
        i += 1;
    }
    out
}

pub(crate) const PRECISE_COLUMNS: &[&str] = &[
    "x_mm",
    "y_mm",
    "z_mm",
    "azimuth_deg",
    "elevation_deg",
    "roll_deg",
];

const SCHEMA: Schema = Schema {
    required: &SAMPLE_COLUMNS,
    optional: &["flags"],
    precise: PRECISE_COLUMNS,
};

/// What a reader got, its warnings, and where a dropped cut line began (byte offset).
pub(crate) type Read<T> = (T, Vec<Warning>, Option<u64>);

/// Reads the recording at `path`: the file is read in pieces of whole records, parsed
/// in parallel and joined in order, so that memory holds the frames and a few pieces.
/// Errors are those of reading it row by row: the first refusal in file order, after
/// a byte that is not UTF-8 anywhere in the file.
pub(crate) fn read_recording_file(
    path: &Path,
    stations: Option<&StationMap>,
    cut: CutLine,
    options: ReadOptions,
) -> Result<Read<Vec<Frame>>, SessionError> {
    let mut reader = ChunkReader::open(path, MAX_PIECE_BYTES)?;
    let len = reader.file_len();
    let (threads, size) = plan_pieces(len);
    let (threads, size) = options
        .piece_size
        .map_or((threads, size), |s| (threads.max(2), s));
    reader.set_size(size);
    let mut pool = Buffers::take();
    let Some(mut chunk) = reader.next_chunk(pool.get())? else {
        return Err(SessionError::invalid(path, 1, "header", Problem::Empty));
    };
    let first_names = table::first_line_names(&chunk.data);
    // The header: the first non-empty record (empty lines may fill whole pieces).
    let mut line0 = 1;
    let (head, start) = loop {
        let mut records = Records::new(&chunk.data, line0);
        if let Some(head) = records.next() {
            let text = table::check_utf8(&chunk.data[..head.end], line0)
                .map_err(|at| table::utf8_error(path, at, &first_names))?;
            let header = Header::parse(path, head.line, &text[head.start..], &SCHEMA);
            line0 = records.line;
            break (header, records.position());
        }
        line0 = records.line;
        chunk = reader
            .next_chunk(chunk.data)?
            .ok_or_else(|| SessionError::invalid(path, 1, "header", Problem::Empty))?;
    };
    let header = match head {
        Ok(header) => header,
        Err(e) => {
            // A byte that is not text anywhere is reported first, as reading the whole
            // file would.
            let mut line = line0;
            let mut data = chunk.data.split_off(start);
            loop {
                table::check_utf8(&data, line)
                    .map_err(|at| table::utf8_error(path, at, &first_names))?;
                line += scan::count_lines(&data);
                match reader.next_chunk(data)? {
                    Some(next) => data = next.data,
                    None => return Err(e),
                }
            }
        }
    };
    let ctx = PieceContext {
        path,
        stations,
        header: &header,
        fast: (!options.checked_only).then(|| FastRow::new(&header, 0).dropping(options.dropped)),
        cut,
        dropped: options.dropped,
    };
    let abandon = AtomicBool::new(false);
    let mut join = Join {
        path,
        first_names: &first_names,
        stitch: Stitch {
            collector: FrameCollector::new(path, stations).dropping(options.dropped),
            frames: Vec::new(),
        },
        line: line0,
        refused: None,
        dropped: None,
        abandon: &abandon,
        file_len: len,
    };
    let first = Job {
        seq: 0,
        buf: chunk.data,
        start,
        offset: chunk.offset,
    };
    if threads < 2 {
        let piece = parse_piece(&ctx, &first.buf[first.start..], &abandon);
        join.add(piece, &first)?;
        let mut buf = first.buf;
        while let Some(next) = reader.next_chunk(buf)? {
            let job = Job {
                seq: 0,
                buf: next.data,
                start: 0,
                offset: next.offset,
            };
            join.add(parse_piece(&ctx, &job.buf, &abandon), &job)?;
            buf = job.buf;
        }
        pool.put(reader.into_buffer());
        return join.finish();
    }
    let (job_tx, job_rx) = mpsc::channel::<Job>();
    let job_rx = Mutex::new(job_rx);
    let (done_tx, done_rx) = mpsc::channel::<(Piece, Job)>();
    let read = std::thread::scope(|scope| {
        for _ in 0..threads {
            let done_tx = done_tx.clone();
            let (ctx, job_rx, abandon) = (&ctx, &job_rx, &abandon);
            scope.spawn(move || {
                loop {
                    // The lock is held only to take the next job.
                    let next = job_rx.lock().unwrap_or_else(PoisonError::into_inner).recv();
                    let Ok(job) = next else {
                        return;
                    };
                    let piece = parse_piece(ctx, &job.buf[job.start..], abandon);
                    if done_tx.send((piece, job)).is_err() {
                        return;
                    }
                }
            });
        }
        drop(done_tx);
        // Pieces in flight: a few per thread keep every thread busy.
        let max_in_flight = 3 * threads;
        let mut waiting: BTreeMap<usize, (Piece, Job)> = BTreeMap::new();
        let (mut sent, mut joined) = (0usize, 0usize);
        let mut next_job = Some(first);
        loop {
            if let Some(job) = next_job.take() {
                sent += 1;
                if job_tx.send(job).is_err() {
                    break;
                }
            }
            // Join what has come back, in order; wait when enough is in flight.
            while sent - joined >= max_in_flight || (joined < sent && waiting.contains_key(&joined))
            {
                if !waiting.contains_key(&joined) {
                    let Ok((piece, job)) = done_rx.recv() else {
                        break;
                    };
                    waiting.insert(job.seq, (piece, job));
                    continue;
                }
                if let Some((piece, job)) = waiting.remove(&joined) {
                    join.add(piece, &job)?;
                    pool.put(job.buf);
                    joined += 1;
                }
            }
            let buf = pool.get();
            match reader.next_chunk(buf)? {
                Some(next) => {
                    next_job = Some(Job {
                        seq: sent,
                        buf: next.data,
                        start: 0,
                        offset: next.offset,
                    });
                }
                None => break,
            }
        }
        drop(job_tx);
        while joined < sent {
            if let Some((piece, job)) = waiting.remove(&joined) {
                join.add(piece, &job)?;
                pool.put(job.buf);
                joined += 1;
                continue;
            }
            let Ok((piece, job)) = done_rx.recv() else {
                break;
            };
            waiting.insert(job.seq, (piece, job));
        }
        join.finish()
    });
    pool.put(reader.into_buffer());
    read
}

/// The pieces joined in order, and what the file's reading has found so far.
struct Join<'a> {
    path: &'a Path,
    first_names: &'a [String],
    stitch: Stitch<'a>,
    /// The file's line the next piece starts on.
    line: u64,
    /// The first refusal: reported once the rest of the file is known to be text.
    refused: Option<SessionError>,
    dropped: Option<(u64, u64)>,
    abandon: &'a AtomicBool,
    /// The file's size, bytes: the first piece's frames per byte tell how many to make
    /// room for.
    file_len: u64,
}

impl Join<'_> {
    /// Adds the next piece in file order. Returns the error that ends the reading: a
    /// byte that is not UTF-8 (reported before any other refusal, as reading the whole
    /// file first would).
    fn add(&mut self, piece: Piece, job: &Job) -> Result<(), SessionError> {
        if let Some(at) = piece.not_utf8 {
            let at = (at.0 + self.line, at.1);
            return Err(table::utf8_error(self.path, at, self.first_names));
        }
        let line0 = self.line;
        self.line += piece.lines;
        if self.refused.is_some() {
            return Ok(());
        }
        if let Some((line, byte)) = piece.dropped {
            self.dropped = Some((line0 + line, job.offset + (job.start + byte) as u64));
        }
        if self.stitch.frames.is_empty() && piece.frames.len() > 1 {
            let bytes = (job.buf.len() - job.start).max(1) as f64;
            let frames = (piece.frames.len() + 2) as f64;
            // A count (the cast rounds down): a frame is a row of 18 bytes at least, so
            // this is below 2.25 times the file's size.
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let estimate = (self.file_len as f64 / bytes * frames * 1.125) as usize;
            self.stitch.frames.reserve(estimate);
        }
        if let Err(e) = self.stitch.add(piece, line0) {
            self.refused = Some(e);
            self.abandon.store(true, Ordering::Relaxed);
        }
        Ok(())
    }

    /// The frames and warnings, or the first refusal.
    fn finish(self) -> Result<Read<Vec<Frame>>, SessionError> {
        if let Some(e) = self.refused {
            return Err(e);
        }
        let Stitch {
            mut collector,
            mut frames,
        } = self.stitch;
        frames.extend(collector.take());
        let mut warnings = collector.warnings();
        if let Some((line, _)) = self.dropped {
            warnings.push(Warning::DroppedCutLine {
                path: self.path.to_owned(),
                line,
            });
        }
        Ok((frames, warnings, self.dropped.map(|(_, byte)| byte)))
    }
}

/// Reads a recording CSV into frames.
///
/// With a station map, rows of stations it does not map are ignored with a
/// [`Warning::UnmappedStation`]; with `None` every station is kept. A station
/// missing from a frame stays missing. Columns are found by header name in any
/// order; unknown columns are ignored; the optional `flags` column fills
/// [`Sample::flag`]. CRLF line ends and a UTF-8 byte-order mark are accepted.
///
/// ```
/// # let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("grasp.csv");
/// std::fs::write(&path, "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg\n\
///     7,0.000000,1,1.0,2.0,3.0,0.0,0.0,0.0\n\
///     9,0.008333,1,1.0,2.0,3.0,0.0,0.0,0.0\n").unwrap();
/// let (frames, warnings) = phalanx_session::read_recording(&path, None).unwrap();
/// assert_eq!(frames.len(), 2);
/// assert_eq!(frames[1].frame, 9);
/// assert!(warnings.is_empty());
/// ```
pub fn read_recording(
    path: &Path,
    stations: Option<&StationMap>,
) -> Result<(Vec<Frame>, Vec<Warning>), SessionError> {
    let (frames, warnings, _) =
        read_recording_file(path, stations, CutLine::Check, ReadOptions::default())?;
    Ok((frames, warnings))
}

/// Reads the unfinished recording a [`RecordingWriter`] left at `partial`
/// (`<name>.partial`) when it was dropped without [`RecordingWriter::finish`]:
/// every complete row, with a cut last line dropped (and reported as
/// [`Warning::DroppedCutLine`]).
pub fn read_partial_recording(
    partial: &Path,
    stations: Option<&StationMap>,
) -> Result<(Vec<Frame>, Vec<Warning>), SessionError> {
    let (frames, warnings, _) =
        read_recording_file(partial, stations, CutLine::Drop, ReadOptions::default())?;
    Ok((frames, warnings))
}

/// Completes an interrupted recording: reads `<path>.partial`, cuts off a line
/// the interruption left unfinished, and renames it to `path`. Returns the
/// frames it holds (every station) and the warnings.
///
/// Until this is done, a session folder treats the `.partial` as not there:
/// [`crate::read_capture`] reports it as [`Warning::UnfinishedRecording`], and
/// if the finished file is missing, the [`SessionError::MissingFile`] error names
/// the partial.
pub fn recover_recording(path: &Path) -> Result<(Vec<Frame>, Vec<Warning>), SessionError> {
    let partial = crate::sink::partial_path(path);
    let (frames, warnings, cut_at) =
        read_recording_file(&partial, None, CutLine::Drop, ReadOptions::default())?;
    crate::sink::promote(&partial, path, cut_at)?;
    Ok((frames, warnings))
}

#[cfg(test)]
mod tests {
    // Tests fail by panicking.
    #![allow(clippy::unwrap_used)]

    use super::*;
    use phalanx_core::sample::Segment;
    use proptest::prelude::*;

    /// What a read gave, comparable: the frames, warnings and dropped byte, or the
    /// error's message (which holds file, line and field).
    fn outcome(
        path: &Path,
        stations: Option<&StationMap>,
        cut: CutLine,
        piece: Option<usize>,
    ) -> Result<Read<Vec<Frame>>, String> {
        outcome_dropping(path, stations, cut, piece, 0)
    }

    fn outcome_dropping(
        path: &Path,
        stations: Option<&StationMap>,
        cut: CutLine,
        piece: Option<usize>,
        dropped: u32,
    ) -> Result<Read<Vec<Frame>>, String> {
        let options = ReadOptions {
            piece_size: piece,
            checked_only: false,
            dropped,
        };
        read_recording_file(path, stations, cut, options).map_err(|e| e.to_string())
    }

    /// Reading `bytes` in pieces of any size (so in parallel, pieces joined across
    /// frames, lines and CRLFs) gives what reading it in one piece gives, error included,
    /// and so does reading every row through the checked path.
    fn same_in_pieces(bytes: &[u8], sizes: &[usize]) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        std::fs::write(&path, bytes).unwrap();
        let map = StationMap::new([(Segment::Dorsum, 1), (Segment::Distal, 3)]).unwrap();
        for stations in [None, Some(&map)] {
            for cut in [CutLine::Check, CutLine::Drop] {
                let whole = outcome(&path, stations, cut, None);
                let checked = ReadOptions {
                    checked_only: true,
                    ..ReadOptions::default()
                };
                let checked =
                    read_recording_file(&path, stations, cut, checked).map_err(|e| e.to_string());
                assert_eq!(
                    whole, checked,
                    "the fast path and the checked path, {cut:?}"
                );
                for &size in sizes {
                    let pieces = outcome(&path, stations, cut, Some(size));
                    assert_eq!(pieces, whole, "pieces of {size} bytes, {cut:?}");
                }
                // Station 3 checked but left out: the same errors and warnings, the
                // frames without its samples (a frame of it alone goes), in any pieces.
                let without = whole.clone().map(|(frames, warnings, cut_at)| {
                    let frames = frames
                        .into_iter()
                        .map(|mut f| {
                            f.samples.retain(|s| s.station != 3);
                            f
                        })
                        .filter(|f| !f.samples.is_empty())
                        .collect::<Vec<_>>();
                    (frames, warnings, cut_at)
                });
                for size in std::iter::once(None).chain(sizes.iter().copied().map(Some)) {
                    let dropped = outcome_dropping(&path, stations, cut, size, 1 << 3);
                    assert_eq!(
                        dropped, without,
                        "station 3 dropped, pieces {size:?}, {cut:?}"
                    );
                }
            }
        }
    }

    /// A valid recording of `frames` frames of stations 1-4, CRLF line ends when `crlf`.
    fn recording(frames: u64, crlf: bool) -> Vec<u8> {
        let end = if crlf { "\r\n" } else { "\n" };
        let mut text = format!("{RECORDING_HEADER}{end}");
        for f in 0..frames {
            for s in 1..=4u8 {
                let a = f as f64 * 0.1 + f64::from(s);
                let flag = if s == 2 && f % 3 == 0 { "u" } else { "" };
                writeln!(
                    text,
                    "{f},{:.6},{s},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{flag}",
                    f as f64 / 240.0,
                    250.0 + a.sin(),
                    -12.0 * a.cos(),
                    40.0 + a,
                    170.0 * a.sin(),
                    60.0 * a.cos(),
                    -120.0 + a
                )
                .unwrap();
                if crlf {
                    text.insert(text.len() - 1, '\r');
                }
            }
        }
        text.into_bytes()
    }

    const SIZES: &[usize] = &[1, 2, 5, 40, 97, 331, 1000, 4096];

    #[test]
    fn the_corpus_reads_the_same_in_pieces() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus/recording");
        for entry in std::fs::read_dir(dir).unwrap() {
            let bytes = std::fs::read(entry.unwrap().path()).unwrap();
            same_in_pieces(&bytes, SIZES);
        }
    }

    #[test]
    fn valid_recordings_read_the_same_in_pieces() {
        for crlf in [false, true] {
            let bytes = recording(60, crlf);
            same_in_pieces(&bytes, SIZES);
            let mut bom = b"\xEF\xBB\xBF".to_vec();
            bom.extend_from_slice(&bytes);
            same_in_pieces(&bom, SIZES);
            // Cut short (a writer interrupted) and with blank lines between rows.
            same_in_pieces(&bytes[..bytes.len() - 7], SIZES);
            let text = String::from_utf8(bytes)
                .unwrap()
                .replace("\n5,", "\n\n\n5,");
            same_in_pieces(text.as_bytes(), SIZES);
        }
    }

    /// Each ordering rule broken at rows all through the file, so at the start, middle
    /// and end of pieces: the same refusal (line, field, previous line) either way.
    #[test]
    fn ordering_errors_read_the_same_in_pieces() {
        let text = String::from_utf8(recording(40, false)).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for row in (2..lines.len()).step_by(5) {
            let fields: Vec<&str> = lines[row].split(',').collect();
            let frame: u64 = fields[0].parse().unwrap();
            for broken in 0..4 {
                let mut f: Vec<String> = fields.iter().map(|&s| s.to_owned()).collect();
                match broken {
                    // A frame number from before: backwards.
                    0 => f[0] = frame.saturating_sub(2).to_string(),
                    // Another time within the frame (or time backwards, first row).
                    1 => f[1] = "0.001".to_owned(),
                    // The station of the row before: a duplicate, or a new frame.
                    2 => f[2] = lines[row - 1].split(',').nth(2).unwrap().to_owned(),
                    // An unmapped station.
                    _ => f[2] = "9".to_owned(),
                }
                let mut edited = lines.clone();
                let joined = f.join(",");
                edited[row] = &joined;
                let bytes = edited.join("\n") + "\n";
                same_in_pieces(bytes.as_bytes(), &[150, 331, 700]);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Any edit of a valid recording (a byte changed, inserted or deleted) reads the
        /// same in pieces: the same frames, or the same error at the same line and field.
        #[test]
        fn edited_recordings_read_the_same_in_pieces(
            edits in proptest::collection::vec((0.0..1.0f64, 0u8..4, any::<u8>()), 1..4),
            size in 1usize..600,
        ) {
            let mut bytes = recording(12, false);
            for (at, kind, byte) in edits {
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let at = ((at * bytes.len() as f64) as usize).min(bytes.len() - 1);
                let byte = match byte % 8 {
                    0 => b'"',
                    1 => b'\n',
                    2 => b'\r',
                    3 => b',',
                    4 => 0xFF,
                    _ => byte,
                };
                match kind {
                    0 => bytes[at] = byte,
                    1 => bytes.insert(at, byte),
                    2 => { bytes.remove(at); }
                    _ => bytes.truncate(at),
                }
                if bytes.is_empty() {
                    break;
                }
            }
            same_in_pieces(&bytes, &[size]);
        }
    }
}

//! Recording CSVs (`stylus_pivot.csv`, `reference.csv`, `grasp.csv`,
//! `trials/*.csv`): long format, one row per station per frame (FORMATS.md).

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

/// The ordering rules every long-format file obeys: frame numbers never go
/// back, the rows of one frame are adjacent and share its `t_s`, and time
/// never goes back from one frame to the next.
#[derive(Default)]
pub(crate) struct Order {
    last: Option<(u64, f64, u64)>,
}

impl Order {
    /// Checks a row; `Ok(true)` when it starts a new frame.
    pub fn check(
        &mut self,
        path: &Path,
        line: u64,
        frame: u64,
        t_s: f64,
    ) -> Result<bool, SessionError> {
        let Some((last_frame, last_t_s, last_line)) = self.last else {
            self.last = Some((frame, t_s, line));
            return Ok(true);
        };
        if frame == last_frame {
            // Compared exactly: the rows of one frame are written from one value.
            #[allow(clippy::float_cmp)]
            if t_s != last_t_s {
                return Err(SessionError::invalid(
                    path,
                    line,
                    "t_s",
                    Problem::TimeMismatch {
                        frame,
                        t_s,
                        frame_t_s: last_t_s,
                    },
                ));
            }
            self.last = Some((frame, t_s, line));
            return Ok(false);
        }
        if frame < last_frame {
            return Err(SessionError::invalid(
                path,
                line,
                "frame",
                Problem::FrameBackwards {
                    frame,
                    previous: last_frame,
                    previous_line: last_line,
                },
            ));
        }
        if t_s < last_t_s {
            return Err(SessionError::invalid(
                path,
                line,
                "t_s",
                Problem::TimeBackwards {
                    frame,
                    t_s,
                    previous: last_t_s,
                },
            ));
        }
        self.last = Some((frame, t_s, line));
        Ok(true)
    }

    /// The frame of the last accepted row.
    pub fn frame(&self) -> Option<u64> {
        self.last.map(|(f, _, _)| f)
    }
}

/// Collects checked rows into frames, dropping (and counting) stations the
/// station map does not know.
pub(crate) struct FrameCollector<'a> {
    path: &'a Path,
    stations: Option<&'a StationMap>,
    order: Order,
    /// Stations seen in the current frame, mapped or not (bit `s`).
    seen: u32,
    current: Option<Frame>,
    unmapped: BTreeMap<Station, (u64, u64)>,
}

impl<'a> FrameCollector<'a> {
    pub fn new(path: &'a Path, stations: Option<&'a StationMap>) -> Self {
        Self {
            path,
            stations,
            order: Order::default(),
            seen: 0,
            current: None,
            unmapped: BTreeMap::new(),
        }
    }

    /// Continues as if the last row read had been `(frame, t_s)` on `line`, starting a
    /// frame (a piece of a file read in parallel, after its first frame).
    fn resume(&mut self, frame: u64, t_s: f64, line: u64) {
        self.order.last = Some((frame, t_s, line));
    }

    /// The state after the last row: the frame being collected, its stations and the
    /// last row's frame, time and line; and the unmapped stations' rows.
    fn into_tail(self) -> (Tail, BTreeMap<Station, (u64, u64)>) {
        let tail = Tail {
            current: self.current,
            seen: self.seen,
            last: self.order.last,
        };
        (tail, self.unmapped)
    }

    /// Takes over a piece's state after its last row (its lines counted from
    /// `line0`), the frames before having been collected.
    fn adopt(&mut self, tail: Tail, line0: u64) {
        self.current = tail.current;
        self.seen = tail.seen;
        self.order.last = tail.last.map(|(f, t, line)| (f, t, line + line0));
    }

    /// Counts `rows` rows of an unmapped station, the first on `first_line`.
    fn count_unmapped(&mut self, station: Station, first_line: u64, rows: u64) {
        self.unmapped.entry(station).or_insert((first_line, 0)).1 += rows;
    }

    /// Whether the next row of `frame` would continue the current frame.
    pub fn continues(&self, frame: u64) -> bool {
        self.order.frame() == Some(frame)
    }

    /// Adds one row; returns the previous frame when this row starts a new one.
    pub fn push(&mut self, line: u64, sample: Sample) -> Result<Option<Frame>, SessionError> {
        let new_frame = self
            .order
            .check(self.path, line, sample.frame, sample.t_s)?;
        let mut done = None;
        if new_frame {
            done = self.take();
            // Room for as many stations as the frame before: one allocation per frame.
            let stations = self.seen.count_ones().max(1) as usize;
            self.seen = 0;
            self.current = Some(Frame {
                frame: sample.frame,
                t_s: sample.t_s,
                samples: Vec::with_capacity(stations),
            });
        }
        let bit = 1u32 << sample.station;
        if self.seen & bit != 0 {
            return Err(SessionError::invalid(
                self.path,
                line,
                "station",
                Problem::DuplicateStation {
                    station: sample.station,
                    frame: sample.frame,
                },
            ));
        }
        self.seen |= bit;
        let mapped = self
            .stations
            .is_none_or(|map| map.segment(sample.station).is_some());
        if mapped {
            if let Some(frame) = self.current.as_mut() {
                frame.insert(sample.station, sample.pose, sample.flag);
            }
        } else {
            let entry = self.unmapped.entry(sample.station).or_insert((line, 0));
            entry.1 += 1;
        }
        Ok(done)
    }

    /// The frame being collected, if it holds any sample.
    pub fn take(&mut self) -> Option<Frame> {
        self.current.take().filter(|f| !f.samples.is_empty())
    }

    /// Warnings about the unmapped stations seen.
    pub fn warnings(&self) -> Vec<Warning> {
        self.unmapped
            .iter()
            .map(|(&station, &(first_line, rows))| Warning::UnmappedStation {
                path: self.path.to_owned(),
                station,
                first_line,
                rows,
            })
            .collect()
    }
}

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
enum Role {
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
    roles: Vec<Role>,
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
        Self { roles }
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
        let sample = Sample {
            frame,
            t_s,
            station,
            pose: Pose::from_liberty(Vector3::new(x, y, z), Euler::from_deg(az, el, roll)),
            flag,
        };
        Some((sample, after))
    }
}

/// The end of a column the reader does not use that starts at `data[at]`: the next `,`
/// or line end; `None` at the end of the data or at a quote (the checked path then reads
/// the record).
fn skip_field(data: &[u8], at: usize) -> Option<usize> {
    let rest = data.get(at..)?;
    let len = memchr::memchr3(b',', b'\n', b'\r', rest)?;
    if memchr::memchr(b'"', &rest[..len]).is_some() {
        return None;
    }
    Some(at + len)
}

/// The mark a `flags` field of ASCII letters gives (as [`Row::flag`] reads it).
fn flag_letter(field: &[u8]) -> Option<char> {
    let letter = field.iter().find(|&&c| c != b'm').or(field.first());
    letter.map(|&c| char::from(c))
}

/// What a reader of pieces needs to know of the file.
struct PieceContext<'a> {
    path: &'a Path,
    stations: Option<&'a StationMap>,
    header: &'a Header,
    /// `None`: every row through the checked path.
    fast: Option<FastRow>,
    cut: CutLine,
}

/// The frame being collected at the end of a piece, and the last row's frame, time and
/// line (the line counted from the piece's first).
pub(crate) struct Tail {
    current: Option<Frame>,
    seen: u32,
    last: Option<(u64, f64, u64)>,
}

/// One piece of a recording, parsed. Lines are counted from the piece's first line (0):
/// where that lies in the file is known only once the pieces before are counted.
#[derive(Default)]
struct Piece {
    /// The rows of the piece's first frame, with their lines, not yet checked against
    /// each other or the rows before: that frame may continue the previous piece's last.
    first_rows: Vec<(u64, Sample)>,
    /// The frames after the first, collected and checked, but the last.
    frames: Vec<Frame>,
    /// The state after the last row, once the piece went past its first frame.
    tail: Option<Tail>,
    /// Rows of unmapped stations after the first frame: first line and count.
    unmapped: BTreeMap<Station, (u64, u64)>,
    /// Line ends in the piece.
    lines: u64,
    /// The first row the piece refused (the rows after it are not read).
    error: Option<SessionError>,
    /// Where the piece stops being UTF-8 (line, field).
    not_utf8: Option<(u64, usize)>,
    /// The line and byte (in the piece) of a dropped cut last line.
    dropped: Option<(u64, usize)>,
}

/// Reads the rows of `data`, a piece of whole records of the file. With `abandon` set
/// (the file is already refused), only checks that it is text and counts its lines.
fn parse_piece(ctx: &PieceContext<'_>, data: &[u8], abandon: &AtomicBool) -> Piece {
    let mut piece = Piece::default();
    let text = match table::check_utf8(data, 0) {
        Ok(text) => text,
        Err(at) => {
            piece.not_utf8 = Some(at);
            return piece;
        }
    };
    if abandon.load(Ordering::Relaxed) {
        piece.lines = scan::count_lines(data);
        return piece;
    }
    let mut records = Records::new(data, 0);
    let mut rows = RowSplitter::new(ctx.path, &SCHEMA, ctx.header);
    let mut collector: Option<FrameCollector<'_>> = None;
    piece.frames = Vec::with_capacity(data.len() / 450);
    loop {
        // A plain record is parsed in place, without finding its end first.
        let fast = ctx
            .fast
            .as_ref()
            .and_then(|f| f.sample_line(data, records.position()));
        let (line, sample) = if let Some((sample, after)) = fast {
            let line = records.line;
            records.skip_line(after);
            (line, Ok(sample))
        } else {
            let Some(record) = records.next() else {
                break;
            };
            if record.unterminated && ctx.cut == CutLine::Drop {
                piece.dropped = Some((record.line, record.start));
                break;
            }
            let sample = rows.with_row(text, &record, record.line, |row| parse_sample(row, 0));
            (record.line, sample)
        };
        let collected = sample.and_then(|sample| match collector.as_mut() {
            Some(c) => {
                if let Some(done) = c.push(line, sample)? {
                    piece.frames.push(done);
                }
                Ok(())
            }
            None => match piece.first_rows.last() {
                Some(&(last_line, ref last)) if last.frame != sample.frame => {
                    // The second frame starts: from here on the piece checks its rows.
                    let mut c = FrameCollector::new(ctx.path, ctx.stations);
                    c.resume(last.frame, last.t_s, last_line);
                    c.push(line, sample)?;
                    collector = Some(c);
                    Ok(())
                }
                _ => {
                    piece.first_rows.push((line, sample));
                    Ok(())
                }
            },
        });
        if let Err(e) = collected {
            piece.error = Some(e);
            piece.lines = scan::count_lines(data);
            return piece;
        }
    }
    piece.lines = records.line;
    if let Some(c) = collector {
        let (tail, unmapped) = c.into_tail();
        piece.tail = Some(tail);
        piece.unmapped = unmapped;
    }
    piece
}

/// Lines of a refusal made in a piece counted from its line 0, moved to the file's.
fn shifted(e: SessionError, line0: u64) -> SessionError {
    match e {
        SessionError::Invalid {
            path,
            line,
            field,
            mut problem,
        } => {
            if let Problem::FrameBackwards { previous_line, .. } = &mut problem {
                *previous_line += line0;
            }
            SessionError::Invalid {
                path,
                line: line + line0,
                field,
                problem,
            }
        }
        other => other,
    }
}

/// The pieces of a file joined in order into its frames, with the checks that cross
/// from one piece into the next.
struct Stitch<'a> {
    collector: FrameCollector<'a>,
    frames: Vec<Frame>,
}

impl Stitch<'_> {
    /// Adds the next piece, whose first line is `line0` of the file.
    fn add(&mut self, piece: Piece, line0: u64) -> Result<(), SessionError> {
        // The first frame's rows go through the same checks as if read one by one.
        for (line, sample) in piece.first_rows {
            if let Some(done) = self.collector.push(line0 + line, sample)? {
                self.frames.push(done);
            }
        }
        if let Some(tail) = piece.tail {
            self.frames.extend(self.collector.take());
            self.frames.extend(piece.frames);
            self.collector.adopt(tail, line0);
        }
        for (station, (first_line, rows)) in piece.unmapped {
            self.collector
                .count_unmapped(station, line0 + first_line, rows);
        }
        match piece.error {
            Some(e) => Err(shifted(e, line0)),
            None => Ok(()),
        }
    }
}

/// Pieces are at least this large.
const MIN_PIECE_BYTES: usize = 128 << 10;
/// A file smaller than this is parsed on the calling thread alone. Below it parsing takes
/// tens of milliseconds on one core, and what a second thread costs (a malloc arena of
/// its own grown a few pages at a time for the frames it allocates, pieces handed over)
/// eats most of what it saves: `model build` on a 55k-row session (files up to 2 MB)
/// took 45 ms of CPU read on one thread, 60 ms on two, in the same wall time.
const MIN_PARALLEL_BYTES: usize = 16 << 20;
/// Pieces are at most this large: the memory a read holds besides its frames is a few
/// pieces per thread.
const MAX_PIECE_BYTES: usize = 4 << 20;
/// At most this many threads parse one file.
const MAX_THREADS: usize = 8;

/// How many threads parse a file of `len` bytes, and the size of its pieces.
fn plan_pieces(len: u64) -> (usize, usize) {
    let threads = std::thread::available_parallelism()
        .map_or(1, std::num::NonZero::get)
        .min(MAX_THREADS);
    let len = usize::try_from(len).unwrap_or(usize::MAX);
    if threads < 2 || len < MIN_PARALLEL_BYTES {
        return (1, len.saturating_add(1));
    }
    // Four pieces per thread at least: the threads finish close together.
    let size = (len / (4 * threads)).clamp(MIN_PIECE_BYTES, MAX_PIECE_BYTES);
    (threads, size)
}

/// A piece handed to a thread: its bytes are `buf[start..]`.
struct Job {
    seq: usize,
    buf: Vec<u8>,
    start: usize,
    /// The file offset of `buf[0]`.
    offset: u64,
}

/// How a recording is read; the default is what the public readers do.
#[derive(Clone, Copy, Default)]
pub(crate) struct ReadOptions {
    /// Pieces of this size, parsed in parallel (tests); `None`: chosen from the size of
    /// the file.
    pub piece_size: Option<usize>,
    /// Every row through the checked path (tests: the fast path must agree with it).
    pub checked_only: bool,
}

std::thread_local! {
    /// The piece buffers a thread's reads reuse from file to file: a session's files are
    /// read one after the other, and fresh memory for each costs page faults.
    static PIECE_BUFFERS: std::cell::RefCell<Vec<Vec<u8>>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// At most this much piece buffer is kept for the next read.
const KEEP_PIECE_BYTES: usize = 32 << 20;

/// The piece buffers of one read, given back to [`PIECE_BUFFERS`] when it ends.
struct Buffers(Vec<Vec<u8>>);

impl Buffers {
    fn take() -> Self {
        Self(
            PIECE_BUFFERS
                .try_with(std::cell::RefCell::take)
                .unwrap_or_default(),
        )
    }

    fn get(&mut self) -> Vec<u8> {
        self.0.pop().unwrap_or_default()
    }

    fn put(&mut self, buf: Vec<u8>) {
        self.0.push(buf);
    }
}

impl Drop for Buffers {
    fn drop(&mut self) {
        let mut kept = 0;
        let mut keep = std::mem::take(&mut self.0);
        keep.retain(|b| {
            kept += b.capacity();
            kept <= KEEP_PIECE_BYTES
        });
        // Nothing to keep them in once the thread is ending.
        let _ = PIECE_BUFFERS.try_with(|cell| {
            if let Ok(mut pool) = cell.try_borrow_mut() {
                *pool = keep;
            }
        });
    }
}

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
        fast: (!options.checked_only).then(|| FastRow::new(&header, 0)),
        cut,
    };
    let abandon = AtomicBool::new(false);
    let mut join = Join {
        path,
        first_names: &first_names,
        stitch: Stitch {
            collector: FrameCollector::new(path, stations),
            frames: Vec::with_capacity(usize::try_from(len / 450).unwrap_or(0)),
        },
        line: line0,
        refused: None,
        dropped: None,
        abandon: &abandon,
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

/// Appends one sample row to `buf`.
pub(crate) fn format_sample(buf: &mut String, frame: u64, t_s: f64, sample: &Sample) {
    let p = &sample.pose.translation;
    let [az, el, roll] = sample.pose.euler().to_deg();
    // Writing to a String cannot fail.
    let _ = write!(
        buf,
        "{frame},{t_s:.6},{},{:.6},{:.6},{:.6},{az:.6},{el:.6},{roll:.6},",
        sample.station, p.x, p.y, p.z
    );
    if let Some(flag) = sample.flag {
        buf.push(flag);
    }
}

/// Checks that a sample can be written so that the readers accept it back.
pub(crate) fn check_writable(
    path: &Path,
    line: u64,
    t_s: f64,
    sample: &Sample,
) -> Result<(), SessionError> {
    let bad = |field: &str, problem| Err(SessionError::invalid(path, line, field, problem));
    if !(1..=MAX_STATION).contains(&sample.station) {
        return bad(
            "station",
            Problem::StationOutOfRange {
                text: sample.station.to_string(),
            },
        );
    }
    if !t_s.is_finite() {
        return bad(
            "t_s",
            Problem::NotFinite {
                text: t_s.to_string(),
            },
        );
    }
    let p = &sample.pose.translation;
    for (name, v) in [("x_mm", p.x), ("y_mm", p.y), ("z_mm", p.z)] {
        if !v.is_finite() {
            return bad(
                name,
                Problem::NotFinite {
                    text: v.to_string(),
                },
            );
        }
    }
    if sample.pose.rotation.matrix().iter().any(|v| !v.is_finite()) {
        return bad(
            "azimuth_deg",
            Problem::NotFinite {
                text: "NaN".to_owned(),
            },
        );
    }
    if let Some(flag) = sample.flag
        && !table::is_flag_letter(flag)
    {
        return bad(
            "flags",
            Problem::BadFlag {
                text: flag.to_string(),
                letter: flag,
            },
        );
    }
    Ok(())
}

/// Streams a recording to disk as it is captured.
///
/// [`RecordingWriter::create`] writes the header to `<name>.partial`; every
/// [`write_sample`](Self::write_sample) or [`write_frame`](Self::write_frame)
/// appends and flushes, so a crash keeps every row handed to the writer;
/// [`finish`](Self::finish) syncs and renames the file into place. Dropped
/// without `finish`, the `.partial` file stays on disk, readable by
/// [`read_partial_recording`] and completed by [`recover_recording`].
///
/// The writer refuses rows the readers would refuse (frames going back, a
/// station twice in a frame, non-finite numbers), so what it writes reads back.
///
/// ```
/// use phalanx_core::pose::Pose;
/// use phalanx_core::sample::Frame;
/// # let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("grasp.csv");
/// let mut writer = phalanx_session::RecordingWriter::create(&path).unwrap();
/// let mut frame = Frame::new(0, 0.0);
/// frame.insert(1, Pose::identity(), None);
/// writer.write_frame(&frame).unwrap();
/// writer.finish().unwrap();
/// let (frames, _) = phalanx_session::read_recording(&path, None).unwrap();
/// assert_eq!(frames, vec![frame]);
/// ```
pub struct RecordingWriter {
    sink: Sink,
    order: Order,
    seen: u32,
    buf: String,
    distortion: bool,
}

/// The header of a [`RecordingWriter::create_with_distortion`]: the recording
/// columns, `flags`, then `distortion` (FORMATS.md: the Liberty's output item 11).
pub const RECORDING_HEADER_WITH_DISTORTION: &str =
    "frame,t_s,station,x_mm,y_mm,z_mm,azimuth_deg,elevation_deg,roll_deg,flags,distortion";

impl RecordingWriter {
    /// Starts writing the recording that will be `path` once finished.
    pub fn create(path: &Path) -> Result<Self, SessionError> {
        Ok(Self {
            sink: Sink::create(path, RECORDING_HEADER)?,
            order: Order::default(),
            seen: 0,
            buf: String::with_capacity(128),
            distortion: false,
        })
    }

    /// The same, with a `distortion` column after `flags`, filled by
    /// [`write_sample_with_distortion`](Self::write_sample_with_distortion).
    pub fn create_with_distortion(path: &Path) -> Result<Self, SessionError> {
        Ok(Self {
            sink: Sink::create(path, RECORDING_HEADER_WITH_DISTORTION)?,
            order: Order::default(),
            seen: 0,
            buf: String::with_capacity(128),
            distortion: true,
        })
    }

    /// The file being written until [`finish`](Self::finish).
    pub fn partial_path(&self) -> &Path {
        self.sink.partial()
    }

    fn row(
        &mut self,
        frame: u64,
        t_s: f64,
        sample: &Sample,
        distortion: Option<u8>,
    ) -> Result<(), SessionError> {
        let line = self.sink.next_line;
        check_writable(self.sink.partial(), line, t_s, sample)?;
        let new_frame = self.order.check(self.sink.partial(), line, frame, t_s)?;
        if new_frame {
            self.seen = 0;
        }
        let bit = 1u32 << sample.station;
        if self.seen & bit != 0 {
            return Err(SessionError::invalid(
                self.sink.partial(),
                line,
                "station",
                Problem::DuplicateStation {
                    station: sample.station,
                    frame,
                },
            ));
        }
        self.seen |= bit;
        self.buf.clear();
        format_sample(&mut self.buf, frame, t_s, sample);
        if self.distortion {
            self.buf.push(',');
            if let Some(d) = distortion {
                let _ = write!(self.buf, "{d}");
            }
        }
        self.sink.write_line(&self.buf)
    }

    /// Appends one sample (its own `frame` and `t_s`) and flushes.
    pub fn write_sample(&mut self, sample: &Sample) -> Result<(), SessionError> {
        self.row(sample.frame, sample.t_s, sample, None)?;
        self.sink.flush()
    }

    /// Appends one sample with the unit's distortion level (0-2; `None`: not
    /// reported, an empty field) and flushes.
    pub fn write_sample_with_distortion(
        &mut self,
        sample: &Sample,
        distortion: Option<u8>,
    ) -> Result<(), SessionError> {
        self.row(sample.frame, sample.t_s, sample, distortion)?;
        self.sink.flush()
    }

    /// Appends every sample of a frame (under the frame's `frame` and `t_s`) and flushes.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), SessionError> {
        for sample in &frame.samples {
            self.row(frame.frame, frame.t_s, sample, None)?;
        }
        self.sink.flush()
    }

    /// Syncs the file and renames it into place; returns its final path.
    pub fn finish(self) -> Result<PathBuf, SessionError> {
        self.sink.finish()
    }
}

/// Writes a whole recording (through a [`RecordingWriter`], so it appears
/// under `path` only once complete).
pub fn write_recording(path: &Path, frames: &[Frame]) -> Result<(), SessionError> {
    let mut writer = RecordingWriter::create(path)?;
    for frame in frames {
        writer.write_frame(frame)?;
    }
    writer.finish().map(|_| ())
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
        let options = ReadOptions {
            piece_size: piece,
            checked_only: false,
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
                    piece_size: None,
                    checked_only: true,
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

//! A recording read in pieces of whole records, parsed on several threads and stitched
//! together in file order with the checks that cross from one piece into the next.

use super::{
    AtomicBool, BTreeMap, CutLine, FastRow, Frame, FrameCollector, Header, Ordering, Path, Problem,
    Records, RowSplitter, SCHEMA, Sample, SessionError, Station, StationMap, parse_sample, scan,
    table,
};

/// What a reader of pieces needs to know of the file.
pub(super) struct PieceContext<'a> {
    pub(super) path: &'a Path,
    pub(super) stations: Option<&'a StationMap>,
    pub(super) header: &'a Header,
    /// `None`: every row through the checked path.
    pub(super) fast: Option<FastRow>,
    pub(super) cut: CutLine,
    /// Stations checked but not kept (bit `s`): [`ReadOptions::dropped`].
    pub(super) dropped: u32,
}

/// The frame being collected at the end of a piece, and the last row's frame, time and
/// line (the line counted from the piece's first).
pub(crate) struct Tail {
    pub(super) current: Option<Frame>,
    pub(super) seen: u32,
    pub(super) last: Option<(u64, f64, u64)>,
}

/// One piece of a recording, parsed. Lines are counted from the piece's first line (0):
/// where that lies in the file is known only once the pieces before are counted.
#[derive(Default)]
pub(super) struct Piece {
    /// The rows of the piece's first frame, with their lines, not yet checked against
    /// each other or the rows before: that frame may continue the previous piece's last.
    pub(super) first_rows: Vec<(u64, Sample)>,
    /// The frames after the first, collected and checked, but the last.
    pub(super) frames: Vec<Frame>,
    /// The state after the last row, once the piece went past its first frame.
    pub(super) tail: Option<Tail>,
    /// Rows of unmapped stations after the first frame: first line and count.
    pub(super) unmapped: BTreeMap<Station, (u64, u64)>,
    /// Line ends in the piece.
    pub(super) lines: u64,
    /// The first row the piece refused (the rows after it are not read).
    pub(super) error: Option<SessionError>,
    /// Where the piece stops being UTF-8 (line, field).
    pub(super) not_utf8: Option<(u64, usize)>,
    /// The line and byte (in the piece) of a dropped cut last line.
    pub(super) dropped: Option<(u64, usize)>,
}

/// Reads the rows of `data`, a piece of whole records of the file. With `abandon` set
/// (the file is already refused), only checks that it is text and counts its lines.
pub(super) fn parse_piece(ctx: &PieceContext<'_>, data: &[u8], abandon: &AtomicBool) -> Piece {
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
    piece.frames = Vec::with_capacity(4);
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
            if record.is_cut() && ctx.cut == CutLine::Drop {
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
                    if piece.frames.len() == 1 {
                        // Room for the piece's frames at the size of those so far: a
                        // vector grown by doubling copies itself into fresh pages.
                        let per_frame = records.position().max(1) / 2;
                        piece
                            .frames
                            .reserve(data.len() / per_frame.max(1) * 9 / 8 + 4);
                    }
                }
                Ok(())
            }
            None => match piece.first_rows.last() {
                Some(&(last_line, ref last)) if last.frame != sample.frame => {
                    // The second frame starts: from here on the piece checks its rows.
                    let mut c = FrameCollector::new(ctx.path, ctx.stations).dropping(ctx.dropped);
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
pub(super) fn shifted(e: SessionError, line0: u64) -> SessionError {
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
pub(super) struct Stitch<'a> {
    pub(super) collector: FrameCollector<'a>,
    pub(super) frames: Vec<Frame>,
}

impl Stitch<'_> {
    /// Adds the next piece, whose first line is `line0` of the file.
    pub(super) fn add(&mut self, piece: Piece, line0: u64) -> Result<(), SessionError> {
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
pub(super) const MIN_PIECE_BYTES: usize = 128 << 10;
/// A file smaller than this is parsed on the calling thread alone. Below it parsing takes
/// tens of milliseconds on one core, and what a second thread costs (a malloc arena of
/// its own grown a few pages at a time for the frames it allocates, pieces handed over)
/// eats most of what it saves: `model build` on a 55k-row session (files up to 2 MB)
/// took 45 ms of CPU read on one thread, 60 ms on two, in the same wall time. A
/// session's files are read side by side instead (`read_capture`), one per thread.
pub(super) const MIN_PARALLEL_BYTES: usize = 16 << 20;
/// Pieces a file is read in on one thread: one buffer, reused from piece to piece and
/// from file to file, stays in the caches and costs no fresh pages, where a buffer the
/// size of the file would fault in every page of it (a 55k-row session, 4 MB of files,
/// spent a tenth of its `model build` in the page faults of reading whole files).
pub(super) const SERIAL_PIECE_BYTES: usize = 256 << 10;
/// Pieces are at most this large: the memory a read holds besides its frames is a few
/// pieces per thread.
pub(super) const MAX_PIECE_BYTES: usize = 4 << 20;
/// At most this many threads parse one file.
pub(super) const MAX_THREADS: usize = 8;

/// How many threads parse a file of `len` bytes, and the size of its pieces.
pub(super) fn plan_pieces(len: u64) -> (usize, usize) {
    let threads = crate::cores().min(MAX_THREADS);
    let len = usize::try_from(len).unwrap_or(usize::MAX);
    if threads < 2 || len < MIN_PARALLEL_BYTES {
        return (1, len.saturating_add(1).min(SERIAL_PIECE_BYTES));
    }
    // Four pieces per thread at least: the threads finish close together.
    let size = (len / (4 * threads)).clamp(MIN_PIECE_BYTES, MAX_PIECE_BYTES);
    (threads, size)
}

/// A piece handed to a thread: its bytes are `buf[start..]`.
pub(super) struct Job {
    pub(super) seq: usize,
    pub(super) buf: Vec<u8>,
    pub(super) start: usize,
    /// The file offset of `buf[0]`.
    pub(super) offset: u64,
}

/// How a recording is read; the default is what the public readers do.
#[derive(Clone, Copy, Default)]
pub(crate) struct ReadOptions {
    /// Pieces of this size, parsed in parallel (tests); `None`: chosen from the size of
    /// the file.
    pub piece_size: Option<usize>,
    /// Every row through the checked path (tests: the fast path must agree with it).
    pub checked_only: bool,
    /// Mapped stations whose rows are checked but whose samples are not kept (bit `s`).
    pub dropped: u32,
}

std::thread_local! {
    /// The piece buffers a thread's reads reuse from file to file: a session's files are
    /// read one after the other, and fresh memory for each costs page faults.
    static PIECE_BUFFERS: std::cell::RefCell<Vec<Vec<u8>>> =
        const { std::cell::RefCell::new(Vec::new()) };
}

/// At most this much piece buffer is kept for the next read.
pub(super) const KEEP_PIECE_BYTES: usize = 32 << 20;

/// The piece buffers of one read, given back to [`PIECE_BUFFERS`] when it ends.
pub(super) struct Buffers(Vec<Vec<u8>>);

impl Buffers {
    pub(super) fn take() -> Self {
        Self(
            PIECE_BUFFERS
                .try_with(std::cell::RefCell::take)
                .unwrap_or_default(),
        )
    }

    pub(super) fn get(&mut self) -> Vec<u8> {
        self.0.pop().unwrap_or_default()
    }

    pub(super) fn put(&mut self, buf: Vec<u8>) {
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

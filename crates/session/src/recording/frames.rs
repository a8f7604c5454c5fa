//! The ordering rules of a long-format file and the collection of its rows into frames.

use super::{
    BTreeMap, Frame, MAX_STATION, Path, Problem, Sample, SessionError, Station, StationMap, Tail,
    Warning,
};

/// The ordering rules every long-format file obeys: frame numbers never go
/// back, the rows of one frame are adjacent and share its `t_s`, and time
/// never goes back from one frame to the next.
#[derive(Default)]
pub(crate) struct Order {
    pub(super) last: Option<(u64, f64, u64)>,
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
    pub(super) path: &'a Path,
    pub(super) order: Order,
    /// Stations seen in the current frame, mapped or not (bit `s`).
    pub(super) seen: u32,
    pub(super) current: Option<Frame>,
    pub(super) unmapped: BTreeMap<Station, (u64, u64)>,
    /// The stations the map knows (bit `s`), or every one without a map: asked once,
    /// not per row.
    mapped: u32,
    /// Mapped stations whose rows are checked but not kept (bit `s`): what the caller
    /// does not use ([`crate::read_capture_steps`]).
    dropped: u32,
}

impl<'a> FrameCollector<'a> {
    pub fn new(path: &'a Path, stations: Option<&'a StationMap>) -> Self {
        Self {
            path,
            order: Order::default(),
            seen: 0,
            current: None,
            unmapped: BTreeMap::new(),
            mapped: (0..=MAX_STATION)
                .filter(|&s| stations.is_none_or(|map| map.segment(s).is_some()))
                .fold(0, |bits, s| bits | 1u32 << s),
            dropped: 0,
        }
    }

    /// The collector that checks the rows of the stations in `dropped` (bit `s`) as any
    /// other but keeps none of their samples; a frame holding nothing else is left out,
    /// as one of unmapped stations only is.
    pub fn dropping(mut self, dropped: u32) -> Self {
        self.dropped = dropped;
        self
    }

    /// Continues as if the last row read had been `(frame, t_s)` on `line`, starting a
    /// frame (a piece of a file read in parallel, after its first frame).
    pub(super) fn resume(&mut self, frame: u64, t_s: f64, line: u64) {
        self.order.last = Some((frame, t_s, line));
    }

    /// The state after the last row: the frame being collected, its stations and the
    /// last row's frame, time and line; and the unmapped stations' rows.
    pub(super) fn into_tail(self) -> (Tail, BTreeMap<Station, (u64, u64)>) {
        let tail = Tail {
            current: self.current,
            seen: self.seen,
            last: self.order.last,
        };
        (tail, self.unmapped)
    }

    /// Takes over a piece's state after its last row (its lines counted from
    /// `line0`), the frames before having been collected.
    pub(super) fn adopt(&mut self, tail: Tail, line0: u64) {
        self.current = tail.current;
        self.seen = tail.seen;
        self.order.last = tail.last.map(|(f, t, line)| (f, t, line + line0));
    }

    /// Counts `rows` rows of an unmapped station, the first on `first_line`.
    pub(super) fn count_unmapped(&mut self, station: Station, first_line: u64, rows: u64) {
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
            let stations = (self.seen & !self.dropped).count_ones().max(1) as usize;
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
        if self.mapped & bit != 0 {
            if self.dropped & bit == 0
                && let Some(frame) = self.current.as_mut()
            {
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

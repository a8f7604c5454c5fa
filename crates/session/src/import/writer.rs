//! The frames written out: repeats found, hemisphere mirrors repaired (a bounded
//! window of pending frames), every row of the recording CSV streamed to the partial.

#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::*;

/// Per-station running state.
pub(super) struct StationState {
    pub(super) last_raw: Option<[u64; 13]>,
    pub(super) repair: Option<MirrorRepair>,
    /// Held records: (frame sequence number, index in that frame).
    pub(super) held: VecDeque<(u64, usize)>,
    pub(super) stats: StationStats,
}

/// More frames than this waiting on a hemisphere decision are released as they are:
/// it bounds memory when a receiver that was held back drops out for a long time.
pub(super) const MAX_PENDING_FRAMES: usize = 4096;

/// The last step before a frame is written: the evidence for the sides gathered, and
/// the sides decided (on the second reading, [`super::import_file`]) applied.
pub(super) struct Emit<'s> {
    pub(super) evidence: SideEvidence,
    sides: Option<&'s [SideVerdict]>,
    samples: Vec<(ChainKey, Vector3, Decision)>,
    /// Per station: restored, stretches, ambiguous as written, and whether the last
    /// written sample was restored.
    written: Vec<(u64, u64, u64, bool)>,
}

impl<'s> Emit<'s> {
    pub(super) fn new(
        zenith: Option<Vector3>,
        slack_mm: f64,
        sides: Option<&'s [SideVerdict]>,
    ) -> Self {
        Self {
            evidence: SideEvidence::new(zenith, slack_mm),
            sides,
            samples: Vec::new(),
            written: vec![(0, 0, 0, false); usize::from(MAX_STATION) + 1],
        }
    }

    fn side(&self, key: ChainKey) -> Side {
        self.sides
            .and_then(|s| s.iter().find(|v| v.key == key))
            .map_or(Side::AsTracked, |v| v.side)
    }

    /// Gathers the frame's evidence, applies the sides, writes it.
    pub(super) fn emit(
        &mut self,
        frame: &mut OutFrame,
        writer: &mut Writer,
    ) -> Result<(), SessionError> {
        self.samples.clear();
        for r in &frame.records {
            if let Some((d, chain)) = r.decision {
                let key = ChainKey {
                    station: r.station,
                    chain,
                };
                self.samples.push((key, r.pose.translation, d));
            }
        }
        self.evidence.frame(frame.frame, &self.samples);
        for r in &mut frame.records {
            let Some((d, chain)) = r.decision else {
                continue;
            };
            let (d, ambiguous) = self
                .side(ChainKey {
                    station: r.station,
                    chain,
                })
                .apply(d);
            r.decision = Some((d, chain));
            let w = &mut self.written[usize::from(r.station)];
            if ambiguous {
                if !r.flags.contains(AMBIGUOUS_FLAG) {
                    r.flags.insert(0, AMBIGUOUS_FLAG);
                }
                w.2 += 1;
            }
            if d == Decision::Restore {
                r.pose.translation = -r.pose.translation;
                if !r.flags.contains('m') {
                    r.flags.push('m');
                }
                w.0 += 1;
                w.1 += u64::from(!w.3);
            }
            if d != Decision::Drop {
                w.3 = d == Decision::Restore;
            }
        }
        writer.write(frame)
    }

    /// The station's counts as written: restored, stretches and ambiguous replace the
    /// repair's own (the sides may have changed them).
    pub(super) fn counts(&self, station: usize, counts: &mut MirrorCounts) {
        if let Some(&(restored, stretches, ambiguous, _)) = self.written.get(station) {
            counts.restored = restored;
            counts.stretches = stretches;
            counts.ambiguous = ambiguous;
        }
    }
}

pub(super) struct Writer {
    pub(super) sink: Sink,
    pub(super) line: String,
    pub(super) frames: u64,
    pub(super) records: u64,
    pub(super) host_column: bool,
}

impl Writer {
    pub(super) fn write(&mut self, frame: &OutFrame) -> Result<(), SessionError> {
        let mut wrote = false;
        for r in &frame.records {
            if r.decision.map(|(d, _)| d) == Some(Decision::Drop) {
                continue;
            }
            self.line.clear();
            if let Some(text) = &r.text {
                if r.decision.map(|(d, _)| d) == Some(Decision::Restore) {
                    for (k, field) in text.split(',').enumerate() {
                        if k > 0 {
                            self.line.push(',');
                        }
                        if (3..6).contains(&k) {
                            negate_text(field, &mut self.line);
                        } else {
                            self.line.push_str(field);
                        }
                    }
                } else {
                    self.line.push_str(text);
                }
                self.line.push(',');
                self.line.push_str(&r.flags);
                self.line.push_str(&r.extras);
                self.sink.write_line(&self.line)?;
                self.records += 1;
                wrote = true;
                continue;
            }
            let p = &r.pose.translation;
            let [az, el, roll] = r.pose.euler().to_deg();
            // Writing to a String cannot fail.
            let _ = write!(
                self.line,
                "{},{:.6},{},{:.6},{:.6},{:.6},{az:.6},{el:.6},{roll:.6},{}",
                frame.frame, frame.t_s, r.station, p.x, p.y, p.z, r.flags
            );
            if self.host_column {
                match r.host_t_s {
                    Some(h) => {
                        let _ = write!(self.line, ",{h}");
                    }
                    None => self.line.push(','),
                }
            }
            self.line.push_str(&r.extras);
            self.sink.write_line(&self.line)?;
            self.records += 1;
            wrote = true;
        }
        self.frames += u64::from(wrote);
        Ok(())
    }
}

/// Appends the text of `−x` for the number written `x` (exactly: only the sign changes).
pub(super) fn negate_text(x: &str, out: &mut String) {
    if let Some(rest) = x.strip_prefix('-') {
        out.push_str(rest);
    } else {
        out.push('-');
        out.push_str(x.strip_prefix('+').unwrap_or(x));
    }
}

//! A hand session reopened where it stopped: the hand's `session.json`, each
//! pass folder reopened as the single-digit session it is
//! ([`crate::protocol::resume::reopen`]: finished steps done, unfinished
//! recordings recovered), the thumb's motions and the hand's trials as finished.

use super::{HandGates, HandProtocol, HandRecord, HandSetup, PassStep, plan::HandPlan};
use crate::error::SessionError;
use crate::hand::{CIRCUMDUCTION_CSV, OPPOSITION_CSV, is_hand_folder, read_hand_meta};
use crate::protocol::Step;
use crate::protocol::resume::reopen;
use crate::{SESSION_JSON, TRIALS_DIR, list_dir, read_recording, stem_before};
use phalanx_core::digit::Digit;
use phalanx_core::sample::MAX_STATION;
use std::fmt::Write as _;
use std::path::Path;

/// A reopened hand session.
#[derive(Debug, Clone)]
pub struct HandResumed {
    /// The session, at its first step not done.
    pub protocol: HandProtocol,
    /// What to write before anything else: every pass's recovered partial
    /// recordings begun again with their frames.
    pub records: Vec<HandRecord>,
    /// What was found, in words.
    pub summary: String,
}

/// Reopens the hand folder `dir`: `None` when it holds no hand session. The
/// unit is `fresh`'s (its stations, rate, device); the plan is the folder's:
/// when `fresh`'s station count would number the stylus otherwise, the count
/// that gives the folder's stations is taken.
pub fn reopen_hand(
    dir: &Path,
    fresh: &HandSetup,
    gates: &HandGates,
) -> Result<Option<HandResumed>, SessionError> {
    if !is_hand_folder(dir) {
        return Ok(None);
    }
    let meta = read_hand_meta(&dir.join(SESSION_JSON))?;
    let fits =
        |unit: usize| HandPlan::new(&meta.digits, unit).is_ok_and(|p| p.stations == meta.stations);
    let unit = std::iter::once(fresh.unit_stations)
        .chain((1..=usize::from(MAX_STATION)).rev())
        .find(|&u| fits(u))
        .unwrap_or(fresh.unit_stations);
    let setup = HandSetup {
        subject: meta.subject.clone(),
        hand: meta.hand,
        digits: meta.digits.clone(),
        unit_stations: unit,
        rate_hz: fresh.rate_hz,
        created: meta.created.clone(),
        device: meta.device.clone(),
    };
    let mut p = HandProtocol::new(setup, gates.clone());
    p.setup_done = true;
    let mut records = Vec::new();
    let mut summary = String::new();
    for &d in &meta.digits {
        let pass_dir = dir.join(d.name());
        let Some(resumed) = reopen(&pass_dir, gates.pass.clone())? else {
            continue;
        };
        let _ = write!(summary, "{d}: {} ", resumed.summary());
        records.extend(resumed.records.into_iter().map(|r| HandRecord::Pass(d, r)));
        let inner = resumed.protocol;
        // The pair was checked on the digit before its reference was recorded.
        p.placed.insert(d, inner.is_done(Step::Reference));
        p.passes.insert(d, inner);
        if d == Digit::Thumb {
            for (step, file) in [
                (PassStep::Circumduction, CIRCUMDUCTION_CSV),
                (PassStep::Opposition, OPPOSITION_CSV),
            ] {
                let path = pass_dir.join(file);
                if path.is_file() {
                    // Finished into place only once its gate passed.
                    let (frames, _) = read_recording(&path, None)?;
                    p.extras.insert(step, frames);
                    p.extras_done.insert(step, true);
                    let _ = write!(summary, "thumb {file}: done; ");
                }
            }
        }
    }
    let trials_dir = dir.join(TRIALS_DIR);
    if trials_dir.is_dir() {
        let (files, _) = list_dir(&trials_dir, ".csv")?;
        p.trials = files.iter().map(|f| stem_before(f, ".csv")).collect();
    }
    records.extend(p.advance());
    let _ = write!(summary, "resumes at {}.", p.current());
    Ok(Some(HandResumed {
        protocol: p,
        records,
        summary,
    }))
}

//! A hand session reopened where it stopped: the hand's `session.json`, each
//! pass folder reopened as the single-digit session it is
//! ([`crate::protocol::resume::reopen`]: finished steps done, unfinished
//! recordings recovered), the thumb's motions and the hand's trials as finished.

use super::plan::{HandPlan, StationRole, staying_roles};
use super::{HandGates, HandProtocol, HandRecord, HandSetup, HandStep, PassStep};
use crate::error::SessionError;
use crate::hand::{CIRCUMDUCTION_CSV, OPPOSITION_CSV, is_hand_folder, read_hand_meta};
use crate::protocol::Step;
use crate::protocol::resume::{modified, reopen};
use crate::{
    GRASP_CSV, LANDMARKS_CSV, REFERENCE_CSV, SESSION_JSON, STYLUS_PIVOT_CSV, TRIALS_DIR, list_dir,
    read_recording, stem_before,
};
use phalanx_core::digit::Digit;
use phalanx_core::hand::HandModel;
use phalanx_core::hand_capture::HandMeta;
use phalanx_core::sample::{MAX_STATION, Segment, Station};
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
    // Every pass folder first: their roaming pairs are the plan's.
    let mut reopened = Vec::new();
    for &d in &meta.digits {
        if let Some(resumed) = reopen(&dir.join(d.name()), gates.pass.clone())? {
            reopened.push((d, resumed));
        }
    }
    let folder_pairs: Vec<(Digit, [Station; 2])> = reopened
        .iter()
        .filter_map(|(d, r)| {
            let st = &r.protocol.meta().stations;
            let a = Station::try_from(st.station(Segment::Proximal)?).ok()?;
            let b = Station::try_from(st.station(Segment::Middle)?).ok()?;
            Some((*d, [a, b]))
        })
        .collect();
    let (unit, plan) = folder_plan(&meta, &folder_pairs, fresh.unit_stations);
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
    if let Some(plan) = plan {
        p.plan = Ok(plan);
    }
    p.setup_done = true;
    let mut records = Vec::new();
    let mut summary = String::new();
    for (d, resumed) in reopened {
        let pass_dir = dir.join(d.name());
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
    if p.waits_for(HandStep::Model).is_none()
        && let Some(model) = read_hand_model(dir, &meta, &mut summary)
    {
        // Built from the passes as they are (none redone since): the model step
        // is done, as a single session's valid `model.json` is.
        p.model = Some(Ok(model));
        p.model_accepted = true;
        summary.push_str("model.json: read; ");
    }
    records.extend(p.advance());
    let _ = write!(summary, "resumes at {}.", p.current());
    Ok(Some(HandResumed {
        protocol: p,
        records,
        summary,
    }))
}

/// The unit and the plan of a hand folder: its staying stations (`meta`) and
/// the roaming pairs of the pass folders there are. The unit is the first of
/// `fresh`, 16, 15, … whose default plan has the folder's staying stations
/// (the plan the studio makes unless the setup moved a station), else the
/// first on which the folder's stations fit (a plan the setup changed: its
/// passes as that unit's); the pass folders' pairs are put on it, each in its
/// place in its pass. `None` for the plan when none fits: then the unit's
/// default plan.
fn folder_plan(
    meta: &HandMeta,
    pairs: &[(Digit, [Station; 2])],
    fresh: usize,
) -> (usize, Option<HandPlan>) {
    let known = |unit: usize| -> Option<Vec<(StationRole, Station)>> {
        let plan = HandPlan::new(&meta.digits, unit).ok()?;
        let mut known = staying_roles(&meta.stations);
        for &(d, pair) in pairs {
            let (_, i) = plan.pass_of(d)?;
            for (receiver, s) in pair.into_iter().enumerate() {
                let role = StationRole::Roaming { pair: i, receiver };
                // Two digits of one place in their passes wear one pair.
                if known.iter().any(|&(r, t)| r == role && t != s) {
                    return None;
                }
                known.push((role, s));
            }
        }
        Some(known)
    };
    let fit = |unit: usize| HandPlan::with_stations(&meta.digits, unit, &known(unit)?).ok();
    let units: Vec<usize> = std::iter::once(fresh)
        .chain((1..=usize::from(MAX_STATION)).rev())
        .collect();
    let default_fit = units.iter().copied().find(|&u| {
        HandPlan::new(&meta.digits, u).is_ok_and(|p| p.stations == meta.stations)
            && fit(u).is_some()
    });
    match default_fit.or_else(|| units.iter().copied().find(|&u| fit(u).is_some())) {
        Some(u) => (u, fit(u)),
        None => (fresh, None),
    }
}

/// The hand folder's `model.json`, when it reads as a hand model of this session
/// (its digits, hand and staying stations) and is no older than any recording of
/// the passes it is built from; otherwise `None`, with why in `summary` (a model
/// built before a pass was redone is stale: the model step is then to do again).
fn read_hand_model(dir: &Path, meta: &HandMeta, summary: &mut String) -> Option<HandModel> {
    let path = dir.join("model.json");
    let built = modified(&path)?;
    for &d in &meta.digits {
        for file in [
            STYLUS_PIVOT_CSV,
            REFERENCE_CSV,
            LANDMARKS_CSV,
            GRASP_CSV,
            CIRCUMDUCTION_CSV,
            OPPOSITION_CSV,
        ] {
            // The thumb's motions exist only in its pass; every pass step is done
            // (the caller checks), so a missing single-digit file cannot be.
            if modified(&dir.join(d.name()).join(file)).is_some_and(|t| t > built) {
                let _ = write!(
                    summary,
                    "model.json is older than {d}/{file}: build the model again; "
                );
                return None;
            }
        }
    }
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) => {
            let _ = write!(summary, "{}: cannot read ({e}); ", path.display());
            return None;
        }
    };
    // The session's JSON reader first: broken JSON is reported with its line.
    if let Err(e) = crate::json::parse(&path, &bytes) {
        let _ = write!(summary, "{e}; build the model again; ");
        return None;
    }
    let model = match HandModel::from_json(&String::from_utf8_lossy(&bytes)) {
        Ok(m) => m,
        Err(e) => {
            let e = e.to_string();
            let e = e.strip_prefix("model.json: ").unwrap_or(&e);
            let _ = write!(summary, "{}: {e}; build the model again; ", path.display());
            return None;
        }
    };
    let mut digits = model.digit_list();
    digits.sort_unstable();
    let mut want = meta.digits.clone();
    want.sort_unstable();
    let mut distal = model.stations.distal.clone();
    distal.sort_unstable();
    let mut want_distal = meta.stations.distal.clone();
    want_distal.sort_unstable();
    let why = if digits != want {
        let names = |ds: &[Digit]| ds.iter().map(|d| d.name()).collect::<Vec<_>>().join(", ");
        Some(format!(
            "is a model of the {}, the session of the {}",
            names(&digits),
            names(&want)
        ))
    } else if model.hand != meta.hand {
        Some(format!(
            "is of the {} hand, the session of the {}",
            model.hand, meta.hand
        ))
    } else if model.stations.dorsum != meta.stations.dorsum || distal != want_distal {
        Some("names other stations than the session's".to_owned())
    } else {
        None
    };
    if let Some(why) = why {
        let _ = write!(
            summary,
            "{}: {why}; build the model again; ",
            path.display()
        );
        return None;
    }
    Some(model)
}

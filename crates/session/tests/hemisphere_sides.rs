//! The side of each mirrored stretch decided from the whole recording (METHODS §13):
//! two receivers of a knee that cross the Liberty's hemisphere boundary at the start,
//! at the end, twice, or both of them, imported and compared with the truth.
//!
//! Where the recordings come from: `phalanx_testkit::hemisphere` simulates the knee
//! (thigh and shank receivers 250-360 mm apart, about 0.7 m from the transmitter, near
//! the default hemisphere's boundary plane x = 0) and reports it as a Liberty does: the
//! position folded into the hemisphere of zenith +X, the orientation untouched, each
//! switch of side blended by the position filter over a few frames (LIBERTY.md
//! "Hemisphere"; manual rev. H pp. 12, 33). They are written as a `device record` file
//! (our own format) and imported as `repair-hemisphere` does. No licence applies: the
//! data are made here.

#![allow(clippy::unwrap_used, missing_docs)]

use phalanx_core::hemisphere::{AMBIGUOUS_FLAG, SideReason};
use phalanx_core::sample::Frame;
use phalanx_session::import::{ImportOptions, ImportReport, ImportSource, import_file};
use phalanx_session::{read_recording, write_recording};
use phalanx_testkit::hemisphere::{SHANK, THIGH, ZENITH, knee_truth, liberty_report};
use std::collections::BTreeSet;

/// The recording written with 6 decimals: a restored position is the truth to 1e-6 mm
/// (negation only flips the sign of the text), half a unit of the 6th decimal.
const WRITTEN_MM: f64 = 1e-6;

struct Imported {
    report: ImportReport,
    truth: Vec<Frame>,
    reported: Vec<Frame>,
    got: Vec<Frame>,
    blended: BTreeSet<(u64, u8)>,
}

fn import(x_of: impl Fn(f64) -> f64, hemisphere: Option<[f64; 3]>) -> Imported {
    let dir = tempfile::tempdir().unwrap();
    let truth = knee_truth(10.0, x_of);
    let (reported, blended) = liberty_report(&truth, &ZENITH);
    let blended = blended
        .into_iter()
        .map(|(i, s)| (truth[i].frame, s))
        .collect();
    let input = dir.path().join("knee.csv");
    write_recording(&input, &reported).unwrap();
    let out = dir.path().join("repaired.csv");
    let options = ImportOptions {
        hemisphere,
        ..ImportOptions::default()
    };
    let report = import_file(&input, &ImportSource::Phalanx, &out, &options).unwrap();
    let (got, _) = read_recording(&out, None).unwrap();
    let (truth, _) = {
        let path = dir.path().join("truth.csv");
        write_recording(&path, &truth).unwrap();
        read_recording(&path, None).unwrap()
    };
    let (reported, _) = read_recording(&input, None).unwrap();
    Imported {
        report,
        truth,
        reported,
        got,
        blended,
    }
}

/// Every sample the device reported on a side (not a blend) is written, is the truth
/// (to the written digits) and is flagged `m` exactly where the truth lies outside the
/// hemisphere. The filter's blends lie on neither side: the repair drops those it
/// recognises; a switch whose blend it takes for a jump faster than any hand (the
/// receiver moving towards the transmitter as the device switches) is passed on
/// unchanged, blends and all, and counted as such (`resettled`), so blends are not
/// compared.
fn assert_truth(i: &Imported, what: &str) {
    let mut missing = 0;
    let mut j = 0;
    for t in &i.truth {
        let g = i.got.get(j).filter(|g| g.frame == t.frame);
        if g.is_some() {
            j += 1;
        }
        for s in &t.samples {
            let blend = i.blended.contains(&(t.frame, s.station));
            match g.and_then(|g| g.samples.iter().find(|x| x.station == s.station)) {
                Some(_) if blend => {}
                Some(x) => {
                    let d = (x.pose.translation - s.pose.translation).amax();
                    assert!(
                        d <= WRITTEN_MM,
                        "{what}: frame {} station {}: {d} mm from the truth\n{}",
                        t.frame,
                        s.station,
                        i.report
                    );
                    let outside = s.pose.translation.dot(&ZENITH) < 0.0;
                    assert_eq!(x.flag == Some('m'), outside, "{what}: frame {}", t.frame);
                }
                None => {
                    assert!(
                        blend,
                        "{what}: frame {} station {} dropped but not a blend",
                        t.frame, s.station
                    );
                    missing += 1;
                }
            }
        }
    }
    assert_eq!(j, i.got.len(), "{what}: every frame written matched");
    assert!(missing <= i.blended.len(), "{what}");
    assert_eq!(i.report.ambiguous(), 0, "{what}: {}", i.report);
}

fn reason(i: &Imported, station: u8) -> &SideReason {
    &i.report
        .sides
        .iter()
        .find(|v| v.key.station == station)
        .unwrap()
        .reason
}

/// The shank receiver begins on the mirror side and comes in after 1 s; the thigh never
/// crosses. Taking the first sample's side as the truth would put the two receivers a
/// metre apart for 9 s; their distance decides the shank's side instead.
#[test]
fn a_recording_that_starts_mirrored_is_restored_to_the_side_near_the_other_receiver() {
    let i = import(|t| 60.0 * (t / 3.0).min(1.0), None);
    let first = &i.reported[0];
    assert!(
        first.pose(SHANK).unwrap().translation.dot(&ZENITH) >= 0.0,
        "the device reports inside the hemisphere"
    );
    assert!(
        i.truth[0].pose(SHANK).unwrap().translation.x < 0.0,
        "starts mirrored"
    );
    assert_truth(&i, "starts mirrored");
    assert!(matches!(reason(&i, THIGH), SideReason::NoCrossing));
    let SideReason::Distance {
        to,
        chosen_mm,
        other_mm,
        ..
    } = reason(&i, SHANK)
    else {
        panic!("{}", i.report);
    };
    assert_eq!(to.station, THIGH);
    // The receivers are 250-360 mm apart; the mirror would put them about twice their
    // 0.7 m from the transmitter apart.
    assert!(*chosen_mm < 400.0 && *other_mm > 1000.0, "{}", i.report);
    let text = i.report.to_string();
    assert!(text.contains("distance to station 1"), "{text}");
    // A tenth of the shank's samples restored, not nine tenths.
    let m = i.report.stations[&SHANK].mirror;
    assert_eq!(m.stretches, 1, "{text}");
    assert!(m.restored < 150, "{text}");
}

/// The shank goes out of the hemisphere for the last second.
#[test]
fn a_recording_that_ends_mirrored_is_restored() {
    let i = import(|t| 60.0 - 20.0 * ((t - 7.0) / 1.0).clamp(0.0, 3.0), None);
    assert!(i.truth.last().unwrap().pose(SHANK).unwrap().translation.x < 0.0);
    assert_truth(&i, "ends mirrored");
    assert!(matches!(reason(&i, SHANK), SideReason::Distance { .. }));
    assert_eq!(i.report.stations[&SHANK].mirror.stretches, 1);
}

/// The shank goes out and back twice (1.8 s each time).
#[test]
fn a_recording_mirrored_twice_is_restored() {
    let i = import(
        |t| 30.0 + 25.0 * (t * std::f64::consts::TAU / 5.0).cos(),
        None,
    );
    assert_truth(&i, "mirrored twice");
    assert_eq!(
        i.report.stations[&SHANK].mirror.stretches, 2,
        "{}",
        i.report
    );
    assert_eq!(i.report.stations[&THIGH].mirror.restored, 0);
}

/// Both receivers begin on the mirror side and come in at different times: no receiver
/// stayed put, so their distance ties their sides together but decides neither. Without
/// the hemisphere the import says the side is ambiguous and leaves the data as the device
/// reported it, flagged; stated (+X), the side that keeps most of the samples inside it
/// (84 %) is the truth.
#[test]
fn when_every_receiver_crosses_only_the_stated_hemisphere_decides() {
    let x_of = |t: f64| -60.0 + 160.0 * (t / 5.0).min(1.0);
    let i = import(x_of, None);
    assert_eq!(
        i.report.ambiguous(),
        i.reported
            .iter()
            .map(|f| f.samples.len() as u64)
            .sum::<u64>(),
        "{}",
        i.report
    );
    for (a, b) in i.got.iter().zip(&i.reported) {
        for (x, y) in a.samples.iter().zip(&b.samples) {
            assert!((x.pose.translation - y.pose.translation).amax() <= WRITTEN_MM);
            assert_eq!(x.flag, Some(AMBIGUOUS_FLAG));
        }
    }
    assert_eq!(
        i.got.len(),
        i.reported.len(),
        "left as reported: nothing dropped"
    );
    let text = i.report.to_string();
    assert!(
        text.contains("WARNING") && text.contains("ambiguous"),
        "{text}"
    );

    let i = import(x_of, Some([1.0, 0.0, 0.0]));
    assert_truth(&i, "both cross, hemisphere stated");
    assert!(
        i.report
            .sides
            .iter()
            .any(|v| matches!(v.reason, SideReason::Hemisphere { .. })),
        "{}",
        i.report
    );
}

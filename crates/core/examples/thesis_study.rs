//! The thesis's evaluation over many simulated subjects, by the thesis's method and by
//! ours, with every method against the truth (METHODS §10): what `phalanx evaluate
//! --subjects N --realism thesis` prints, from the library.
//!
//! `cargo run -p phalanx-core --release --example thesis_study -- [SUBJECTS] [REALISM] [RATE_HZ]`
//! (defaults: 20 subjects, both hands, `thesis`, 240 Hz).

// A report on fixed seeds: a failed unwrap is a bug in the simulator.
#![allow(clippy::unwrap_used)]

use phalanx_synth::study::{StudyOptions, run_study};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let defaults = StudyOptions::default();
    let options = StudyOptions {
        subjects: args
            .get(1)
            .map_or(defaults.subjects, |s| s.parse().unwrap()),
        realism: args.get(2).map_or(defaults.realism, |s| s.parse().unwrap()),
        rate_hz: args.get(3).map_or(defaults.rate_hz, |s| s.parse().unwrap()),
        ..defaults
    };
    let study = run_study(&options, |s| {
        eprintln!("{} ({}): done", s.subject, s.hand);
    })
    .unwrap();
    print!("{}", study.to_table());
}

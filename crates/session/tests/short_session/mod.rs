//! A short simulated session folder and the gates it passes, for the tests of
//! reopening (a whole default session is 1.5 MB of CSV; this one a few kB, so
//! that hundreds of damaged copies stay fast).

use phalanx_session::protocol::Gates;
use phalanx_synth::{SimConfig, Subject};

/// Writes a short session of preset C into a new temporary folder: 120 Hz,
/// 2 grasp cycles, every fourth frame kept, with the session writers.
pub fn write() -> tempfile::TempDir {
    let subject = Subject::preset("C").expect("preset C exists");
    let config = SimConfig {
        rate_hz: 120.0,
        grasp_cycles: 2,
        pivot_s: 1.0,
        reference_s: 0.5,
        landmark_s: 0.1,
        two_receiver_s: 0.3,
        keep_every: 4,
        ..SimConfig::default()
    };
    phalanx_testkit::simulated_folder(&subject, &config).0
}

/// Gates the short session passes, so that resuming goes through every step.
pub fn gates() -> Gates {
    Gates {
        pivot_min_frames: 20,
        stillness_window_s: 0.3,
        reference_duration_s: 0.3,
        landmark_duration_s: 0.05,
        grasp_cycles: 2,
        ..Gates::default()
    }
}

//! Two-receiver trials (thesis chapter 5): open-ended recordings under
//! `trials/`, each complete when stopped, named `two_receiver`,
//! `two_receiver_2`, … by the first name not taken.

use super::{Active, Protocol, RecordingFile};

impl Protocol {
    /// The trials recorded so far (file stems).
    pub fn trials(&self) -> &[String] {
        &self.trials
    }

    /// The name the next trial will take.
    pub fn next_trial_name(&self) -> String {
        // The first name not taken: a reopened session may hold any trials.
        // n names, n + 1 candidates: one is free.
        (0..=self.trials.len())
            .map(|n| match n {
                0 => "two_receiver".to_owned(),
                n => format!("two_receiver_{}", n + 1),
            })
            .find(|name| !self.trials.contains(name))
            .unwrap_or_default()
    }

    /// Whether a trial is recording now.
    pub(super) fn trial_recording(&self) -> bool {
        matches!(
            self.active,
            Some(Active {
                file: RecordingFile::Trial(_),
                ..
            })
        )
    }

    /// Frames of the trial recording now (0 when none is).
    pub(super) fn trial_frames(&self) -> usize {
        match &self.active {
            Some(Active {
                file: RecordingFile::Trial(_),
                frames,
                ..
            }) => *frames,
            _ => 0,
        }
    }
}

//! A hand's `model.json` (FORMATS.md): the hand model with its `format` tag first,
//! each digit's entry a single-finger model body (its own stations, joints,
//! quality), the thumb's with its `cmc` beside them; read back with the tag checked.
//! A single-finger `model.json` reads as a one-digit hand too
//! ([`HandModel::from_json`]).

use super::HandModel;
use crate::model::{FingerModel, MODEL_FORMAT, ModelFileError};

/// The `format` tag of a hand's `model.json`.
pub const HAND_MODEL_FORMAT: &str = "phalanx-hand-model/1";

/// A hand's `model.json` that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HandModelFileError {
    /// Not JSON, or a field is missing or mistyped.
    #[error("model.json: {0}")]
    Json(serde_json::Error),
    /// The `format` tag is missing or unknown.
    #[error(
        "model.json: format is {found:?}, expected \"phalanx-hand-model/1\" (or \"phalanx-model/1\")"
    )]
    Format {
        /// The tag found.
        found: Option<String>,
    },
    /// A single-finger model that does not read.
    #[error(transparent)]
    Finger(#[from] ModelFileError),
}

impl HandModel {
    /// `model.json` text of the hand (FORMATS.md), its `format` tag first.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        let mut value = serde_json::to_value(self)?;
        let mut tagged = serde_json::Map::new();
        tagged.insert("format".into(), HAND_MODEL_FORMAT.into());
        if let serde_json::Value::Object(map) = &mut value {
            tagged.append(map);
        }
        serde_json::to_string_pretty(&serde_json::Value::Object(tagged))
    }

    /// Parses a hand's `model.json`, or a single finger's (`phalanx-model/1`) as a
    /// one-digit hand ([`HandModel::from_finger`]).
    pub fn from_json(text: &str) -> Result<Self, HandModelFileError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(HandModelFileError::Json)?;
        match value.get("format").and_then(serde_json::Value::as_str) {
            Some(HAND_MODEL_FORMAT) => {
                serde_json::from_value(value).map_err(HandModelFileError::Json)
            }
            Some(MODEL_FORMAT) => Ok(Self::from_finger(FingerModel::from_json(text)?)),
            other => Err(HandModelFileError::Format {
                found: other.map(str::to_owned),
            }),
        }
    }

    /// Whether `model.json` text is a hand's (its `format` tag), without parsing the rest
    /// into a model.
    pub fn is_hand_json(text: &str) -> bool {
        serde_json::from_str::<serde_json::Value>(text)
            .ok()
            .and_then(|v| v.get("format").and_then(|f| f.as_str().map(str::to_owned)))
            .is_some_and(|f| f == HAND_MODEL_FORMAT)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::Capture;
    use crate::hand::{HandBuildOptions, HandCapture, HandTracker};
    use crate::kinematics::ik::IkMethod;
    use crate::kinematics::tracker::Tracker;
    use crate::model::{BuildOptions, build_model};
    use phalanx_synth::{SimConfig, Subject, TWO_RECEIVER_TRIAL, simulate_session};

    fn session() -> Capture {
        simulate_session(&Subject::preset("A").unwrap(), &SimConfig::default()).capture
    }

    #[test]
    fn a_single_finger_is_a_one_digit_hand() {
        let capture = session();
        let finger = build_model(&capture, &BuildOptions::default()).unwrap();
        let hand = HandModel::build(
            &HandCapture::single(capture.clone()),
            &HandBuildOptions::default(),
        )
        .unwrap();
        // The same model, to the last bit (its file's text), and the same hand.
        let digit = hand.digit(crate::digit::Digit::Index).unwrap();
        assert_eq!(digit.chain.to_json().unwrap(), finger.to_json().unwrap());
        assert!(digit.cmc.is_none());
        let text = hand.to_json().unwrap();
        assert_eq!(
            HandModel::from_finger(finger.clone()).to_json().unwrap(),
            text
        );
        // A hand's model.json reads back (serde_json's floats to within an ulp); a
        // finger's reads as a one-digit hand.
        assert!(HandModel::is_hand_json(&text));
        let back = HandModel::from_json(&text).unwrap();
        assert_eq!(back.digit_list(), hand.digit_list());
        assert_eq!(back.stations, hand.stations);
        let pip = |h: &HandModel| {
            h.digit(crate::digit::Digit::Index)
                .unwrap()
                .chain
                .reference
                .pip
        };
        assert!((pip(&back) - pip(&hand)).norm() < 1e-9);
        let from_finger = HandModel::from_json(&finger.to_json().unwrap()).unwrap();
        assert!((pip(&from_finger) - pip(&hand)).norm() < 1e-9);
        assert!(!HandModel::is_hand_json(&finger.to_json().unwrap()));
        assert!(matches!(
            HandModel::from_json(r#"{"format":"nope"}"#),
            Err(HandModelFileError::Format { .. })
        ));

        // The hand tracker places the finger exactly as the finger's tracker does.
        let trial = &capture.trial(TWO_RECEIVER_TRIAL).unwrap().frames;
        let mut single = Tracker::new(&finger, IkMethod::UserAxis).unwrap();
        let mut whole = HandTracker::new(&hand).unwrap();
        for frame in trial.iter().take(200) {
            let a = single.feed(frame);
            let b = whole.feed(frame);
            assert_eq!(b.digits.len(), 1);
            assert_eq!(&b.digits[0].1, &a);
            let rows = b.joint_samples();
            if a.tracked().is_some() {
                assert_eq!(rows.len(), 4);
                assert_eq!(rows[1].name(), "index.pip");
            }
        }
    }
}

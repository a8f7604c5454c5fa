//! A hand's `model.json` (FORMATS.md): the hand model with its `format` tag (keys in
//! name order), each digit's entry a single-finger model body (its own stations, joints,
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
    /// `model.json` text of the hand (FORMATS.md), its `format` tag, keys in name order.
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

//! `model.json` (FORMATS.md): the model as JSON with its `format` tag (keys in name
//! order, as ever), and reading it back with the tag checked. The file alone drives
//! `fk` and `ik`.

use super::FingerModel;

/// The `format` tag of `model.json`.
pub const MODEL_FORMAT: &str = "phalanx-model/1";

impl FingerModel {
    /// `model.json` text (FORMATS.md): the model with its `format` tag, keys in name
    /// order (the order every `model.json` so far has had; readers go by key).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        let mut value = serde_json::to_value(self)?;
        let mut tagged = serde_json::Map::new();
        tagged.insert("format".into(), MODEL_FORMAT.into());
        if let serde_json::Value::Object(map) = &mut value {
            tagged.append(map);
        }
        serde_json::to_string_pretty(&serde_json::Value::Object(tagged))
    }

    /// Parses `model.json` text, checking its `format` tag.
    pub fn from_json(text: &str) -> Result<Self, ModelFileError> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(ModelFileError::Json)?;
        match value.get("format").and_then(serde_json::Value::as_str) {
            Some(MODEL_FORMAT) => {}
            other => {
                return Err(ModelFileError::Format {
                    found: other.map(str::to_owned),
                });
            }
        }
        serde_json::from_value(value).map_err(ModelFileError::Json)
    }
}

/// A `model.json` that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelFileError {
    /// Not JSON, or a field is missing or mistyped.
    #[error("model.json: {0}")]
    Json(serde_json::Error),
    /// The `format` tag is missing or unknown.
    #[error("model.json: format is {found:?}, expected \"phalanx-model/1\"")]
    Format {
        /// The tag found.
        found: Option<String>,
    },
}

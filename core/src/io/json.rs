//! Reading JSON files into typed settings and headers so that an error names the key it is
//! about (`labels[3].start`), its line and column, and what was expected, not only a position.

use serde::de::DeserializeOwned;

/// Why a JSON document is not the type asked for.
#[derive(Debug, thiserror::Error)]
#[error("{}line {line}, column {column}: {message}", if path.is_empty() || path == "." { String::new() } else { format!("`{path}`, ") })]
pub struct JsonError {
    /// The key, as `labels[3].start` (empty for the document itself).
    pub path: String,
    /// Line of the error (1-based).
    pub line: usize,
    /// Column.
    pub column: usize,
    /// serde's message without its position.
    pub message: String,
}

/// Parses `text` as `T`, naming the key of any error.
pub fn from_str<T: DeserializeOwned>(text: &str) -> Result<T, JsonError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        located(path, &e.into_inner())
    })?;
    de.end().map_err(|e| located(String::new(), &e))?;
    Ok(value)
}

fn located(path: String, e: &serde_json::Error) -> JsonError {
    let mut message = e.to_string();
    // serde_json appends " at line L column C"; the position is said once, up front.
    if let Some(i) = message.rfind(" at line ") {
        message.truncate(i);
    }
    JsonError {
        path,
        line: e.line(),
        column: e.column(),
        message,
    }
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Label {
        #[allow(dead_code)]
        start: usize,
    }

    #[derive(Debug, Deserialize)]
    struct Doc {
        #[allow(dead_code)]
        labels: Vec<Label>,
    }

    #[test]
    fn errors_name_the_key_line_and_column() {
        let text = "{\"labels\": [\n {\"start\": 1},\n {\"start\": \"x\"}\n]}";
        let e = super::from_str::<Doc>(text).unwrap_err();
        assert_eq!(e.path, "labels[1].start");
        assert_eq!(e.line, 3);
        assert_eq!(
            e.to_string(),
            "`labels[1].start`, line 3, column 14: invalid type: string \"x\", expected usize"
        );
        let e = super::from_str::<Doc>("{\"labels\": [{\"stat\": 1}]}").unwrap_err();
        assert!(e.to_string().starts_with("`labels[0].stat`, line 1"), "{e}");
        assert!(e.message.contains("unknown field `stat`"), "{e}");
        let e = super::from_str::<Doc>("{\"labels\": []} trailing").unwrap_err();
        assert!(e.message.contains("trailing characters"), "{e}");
    }
}

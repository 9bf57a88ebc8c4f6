//! One line for an error and its causes, each said once. Errors that print their source in
//! their own message and also return it as `source()` (the thiserror shape of `LoadError`,
//! `TakeError`, `ModelError`) would otherwise repeat it ("x.bvh: line 0: ...: line 0: ...").

/// The error and every cause the text so far does not already contain, joined by `: `.
#[must_use]
pub fn error_text(error: &anyhow::Error) -> String {
    joined(error.chain().map(ToString::to_string))
}

/// [`error_text`] for a standard error and its `source()` chain.
#[must_use]
pub fn chain_text(error: &(dyn std::error::Error + 'static)) -> String {
    joined(std::iter::successors(Some(error), |e| e.source()).map(ToString::to_string))
}

/// The causes' texts, each one the text so far does not already contain, joined by `: `.
fn joined(causes: impl Iterator<Item = String>) -> String {
    let mut out = String::new();
    for text in causes {
        if out.is_empty() {
            out = text;
        } else if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{chain_text, error_text};

    use std::fmt;

    #[derive(Debug)]
    struct Inner;
    impl fmt::Display for Inner {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str("line 0: the file ends here")
        }
    }
    impl std::error::Error for Inner {}

    /// Prints its source and returns it, as thiserror's `{source}` errors do.
    #[derive(Debug)]
    struct Outer {
        source: Inner,
    }
    impl fmt::Display for Outer {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            write!(f, "empty.bvh: {}", self.source)
        }
    }
    impl std::error::Error for Outer {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.source)
        }
    }

    #[test]
    fn each_cause_is_said_once() {
        let e = anyhow::Error::new(Outer { source: Inner });
        assert_eq!(
            format!("{e:#}"),
            "empty.bvh: line 0: the file ends here: line 0: the file ends here"
        );
        assert_eq!(error_text(&e), "empty.bvh: line 0: the file ends here");
        let wrapped = e.context("reading the take");
        assert_eq!(
            error_text(&wrapped),
            "reading the take: empty.bvh: line 0: the file ends here"
        );
        let plain = anyhow::anyhow!("no frames").context("cleanup");
        assert_eq!(error_text(&plain), "cleanup: no frames");
        // The same for a standard error's own chain.
        assert_eq!(
            chain_text(&Outer { source: Inner }),
            "empty.bvh: line 0: the file ends here"
        );
    }
}

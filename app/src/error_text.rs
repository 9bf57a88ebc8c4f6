//! One line for an error and its causes, each said once. Errors that print their source in
//! their own message and also return it as `source()` (the thiserror shape of `LoadError`,
//! `TakeError`, `ModelError`) would otherwise repeat it ("x.bvh: line 0: ...: line 0: ...").

/// The error and every cause the text so far does not already contain, joined by `: `.
#[must_use]
pub fn error_text(error: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in error.chain() {
        let text = cause.to_string();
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
    use super::error_text;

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
    }
}

//! An error and its causes as one line, for the binaries' last words.

/// `err` followed by each cause, joined by `": "`, leaving out a cause whose text the message
/// so far already ends with (errors that name their file usually print their cause too, as in
/// `"{path}: {source}"`, and would otherwise say it twice).
pub fn error_chain(err: &(dyn std::error::Error + 'static)) -> String {
    let mut line = err.to_string();
    let mut cause = err.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !text.is_empty() && !line.ends_with(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        cause = c.source();
    }
    line
}

#[cfg(test)]
mod tests {
    use super::error_chain;

    #[derive(Debug, thiserror::Error)]
    #[error("{path}: {source}")]
    struct Named {
        path: String,
        source: std::io::Error,
    }

    #[derive(Debug, thiserror::Error)]
    #[error("loading the model")]
    struct Context(#[source] Named);

    #[test]
    fn each_cause_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = Context(Named { path: "m/manifest.json".into(), source: io });
        assert_eq!(error_chain(&e), "loading the model: m/manifest.json: no such file");
    }
}

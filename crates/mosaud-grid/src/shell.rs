//! Words for a POSIX shell: what `--dry-run` prints and what the Slurm scripts run, so that
//! a command survives the trip through `sh` exactly as the plan has it.

use std::path::Path;

/// `word` as one shell word: unchanged when it holds only characters no shell treats
/// specially, otherwise in single quotes (a `'` inside becomes `'\''`).
pub fn quote(word: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_./=,:+-@%".contains(c);
    if !word.is_empty() && word.chars().all(plain) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

/// A path as one shell word (lossy for paths that are not UTF-8).
pub fn quote_path(path: &Path) -> String {
    quote(&path.to_string_lossy())
}

/// The words, each quoted, separated by spaces.
pub fn join<S: AsRef<str>>(words: &[S]) -> String {
    words.iter().map(|w| quote(w.as_ref())).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_words_stay_and_the_rest_is_single_quoted() {
        assert_eq!(quote("online.planner=cem"), "online.planner=cem");
        assert_eq!(quote(""), "''");
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), r"'it'\''s'");
        assert_eq!(quote("$HOME"), "'$HOME'");
        assert_eq!(join(&["train", "--set", "x=a b"]), "train --set 'x=a b'");
    }
}

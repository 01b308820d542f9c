//! What the cases of a generator came to, for the tables of `docs/reliability.md`.
//!
//! Each case is counted under `(generator, kind, class)`: the generator's name, the kind of
//! case (the test's own words for what the case did: its first edit, the fault it put in)
//! and the class of its outcome. The class of an `Ok` is `"Ok"`; the class of an error is
//! found from its message by the test's table of [`Rule`]s: the first rule whose needle the
//! message contains gives it. [`Tally::print`] writes one line per entry,
//!
//! ```text
//! TALLY <generator> | <kind> | <class> | <count>
//! ```

use std::collections::BTreeMap;
use std::sync::Mutex;

/// A classification rule: `(needle, class)`, an error whose message contains `needle` is of
/// class `class` (unless an earlier rule of the table matched). Several rules may give one
/// class.
pub type Rule = (&'static str, &'static str);

/// The class of an error that no rule matches, in a [`Tally::new`].
pub const OTHER_ERROR: &str = "other error";

/// The counts of one test binary, `(generator, kind, class) → count` (usually a `static`).
pub struct Tally {
    rules: &'static [Rule],
    unmatched: &'static str,
    report_unmatched: bool,
    counts: Mutex<BTreeMap<(String, String, &'static str), usize>>,
}

impl Tally {
    /// Classes from `rules`; an error that no rule matches is of class [`OTHER_ERROR`] and its
    /// message is printed (`OTHER ERROR (<generator>, <kind>): <message>`), so that a new kind
    /// of answer is seen and given a rule.
    pub const fn new(rules: &'static [Rule]) -> Self {
        Self { rules, unmatched: OTHER_ERROR, report_unmatched: true, counts: Mutex::new(BTreeMap::new()) }
    }

    /// Classes from `rules`; an error that no rule matches is of class `otherwise` (the table's
    /// last class, which has no needle of its own), silently.
    pub const fn with_fallback(rules: &'static [Rule], otherwise: &'static str) -> Self {
        Self { rules, unmatched: otherwise, report_unmatched: false, counts: Mutex::new(BTreeMap::new()) }
    }

    /// The class of an outcome: `"Ok"` for `None`, else the class of the error's message.
    pub fn class(&self, error: Option<&str>) -> &'static str {
        let Some(e) = error else { return "Ok" };
        self.rules.iter().find(|(needle, _)| e.contains(needle)).map_or(self.unmatched, |(_, class)| class)
    }

    /// Counts one case of `generator`, of kind `kind`, that ended in `error` (`None`: `Ok`).
    pub fn record(&self, generator: &str, kind: String, error: Option<&str>) {
        let class = self.class(error);
        if let Some(e) = error
            && self.report_unmatched
            && class == self.unmatched
        {
            println!("OTHER ERROR ({generator}, {kind}): {e}");
        }
        *self.lock().entry((generator.to_string(), kind, class)).or_insert(0) += 1;
    }

    /// The counts of `generator`: `(kind, class, count)`, sorted by kind, then class.
    pub fn counts(&self, generator: &str) -> Vec<(String, &'static str, usize)> {
        self.lock()
            .iter()
            .filter(|((g, ..), _)| g == generator)
            .map(|((_, kind, class), n)| (kind.clone(), *class, *n))
            .collect()
    }

    /// Prints the counts of `generator`, one `TALLY` line each (at the end of the generator).
    pub fn print(&self, generator: &str) {
        for (kind, class, n) in self.counts(generator) {
            println!("TALLY {generator} | {kind} | {class} | {n}");
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<(String, String, &'static str), usize>> {
        self.counts.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULES: &[Rule] = &[
        ("non-finite", "NaN/inf"),
        ("declares", "declared size not stored"),
        ("past the end", "declared size not stored"),
        ("has shape", "wrong shape"),
    ];

    #[test]
    fn a_rule_matches_by_needle_and_the_first_one_wins() {
        let t = Tally::new(RULES);
        assert_eq!(t.class(None), "Ok");
        assert_eq!(t.class(Some("file x: field `a` row 5 holds a non-finite value")), "NaN/inf");
        assert_eq!(t.class(Some("chunk 3 lies past the end of the file")), "declared size not stored");
        // Both needles are in the message: the earlier rule gives the class.
        assert_eq!(t.class(Some("field `a` has shape [2] but declares [3]")), "declared size not stored");
        assert_eq!(t.class(Some("something else")), OTHER_ERROR);
        let f = Tally::with_fallback(RULES, "inconsistent fields");
        assert_eq!(f.class(Some("something else")), "inconsistent fields");
        assert_eq!(f.class(Some("has shape [1]")), "wrong shape");
    }

    #[test]
    fn cases_are_counted_by_generator_kind_and_class() {
        static T: Tally = Tally::new(RULES);
        T.record("bytes", "Flip".into(), Some("holds a non-finite value"));
        T.record("bytes", "Flip".into(), Some("a non-finite value again"));
        T.record("bytes", "Flip".into(), None);
        T.record("bytes", "Truncate".into(), Some("an unknown message"));
        T.record("flat", "valid".into(), None);
        assert_eq!(
            T.counts("bytes"),
            [("Flip".into(), "NaN/inf", 2), ("Flip".into(), "Ok", 1), ("Truncate".into(), OTHER_ERROR, 1)]
        );
        assert_eq!(T.counts("flat"), [("valid".into(), "Ok", 1)]);
        assert!(T.counts("minari").is_empty());
    }
}

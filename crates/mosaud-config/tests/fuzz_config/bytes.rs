//! Byte edits of either shipped file (**bytes**): cut, bit-flipped, overwritten, runs deleted,
//! and TOML fragments inserted.

use crate::{run_generator, shipped, write_pair};
use mosaud_fuzz::bytes::fraction;
use mosaud_fuzz::{cases, variant};
use proptest::prelude::*;

/// A byte edit of either file: at a fraction of the file, inserting a TOML fragment.
type Edit = mosaud_fuzz::bytes::Edit<u32, &'static str>;

const FRAGMENTS: &[&str] = &[
    "[",
    "]",
    "]]",
    "[[",
    "\"",
    "'",
    "=",
    "= =",
    "nan",
    "inf",
    "-inf",
    "1e999",
    "-0",
    "0x",
    "9223372036854775808",
    "\n[sac]\n",
    "\n[skills]\nhorizon = 0\n",
    "\nextends = \"base.toml\"\n",
    "\nextends = \"kitchen-complete.toml\"\n",
    "\u{0}",
    "\u{fffd}",
    "{",
    "}",
    ",",
    "\n",
    "#",
    "\"\"\"",
    "tau = nan\n",
    "\n[[planner.cem]]\n",
    "\\",
];

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        any::<u32>().prop_map(Edit::Truncate),
        (any::<u32>(), 0u8..8).prop_map(|(a, b)| Edit::Flip(a, b)),
        (any::<u32>(), any::<u8>()).prop_map(|(a, b)| Edit::Byte(a, b)),
        (any::<u32>(), 1u8..40).prop_map(|(a, n)| Edit::Delete(a, n.into())),
        (any::<u32>(), proptest::sample::select(FRAGMENTS)).prop_map(|(a, f)| Edit::Insert(a, f)),
    ]
}

fn apply(seed: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for e in edits {
        if b.is_empty() {
            b.push(b' ');
        }
        e.apply(&mut b, |&f, len| fraction(f, len));
    }
    b
}

#[test]
fn byte_edits_of_the_shipped_configs_end_in_ok_or_a_named_error() {
    let (base, child) = (shipped("base.toml"), shipped("kitchen-complete.toml"));
    let strategy = (any::<bool>(), proptest::collection::vec(edit(), 1..4));
    run_generator("bytes", "config byte edits", cases(600), 21, strategy, |dir, (edit_base, edits)| {
        if *edit_base {
            write_pair(dir, &apply(&base, edits), &child);
        } else {
            write_pair(dir, &base, &apply(&child, edits));
        }
        let what = format!("{} edits {edits:?}", if *edit_base { "base.toml" } else { "kitchen-complete.toml" });
        let kind = match &edits[0] {
            Edit::Insert(_, f) => format!("Insert {f:?}"),
            e => variant(e),
        };
        (what, kind)
    });
}

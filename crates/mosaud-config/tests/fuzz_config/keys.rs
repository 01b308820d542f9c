//! Key edits of the merged config (**keys**): a key removed, renamed (unknown), or its value
//! replaced by another type, `nan`, `±inf`, 0, −1, `i64::MAX`, an empty or a nested array, an
//! empty table; the `extends` chain pointed at itself, a loop, a missing file, a folder, a
//! binary file, a number, an absolute path, or 20 files deep.

use crate::{run_generator, shipped, write_pair};
use mosaud_config::MosaudConfig;
use mosaud_fuzz::cases;
use proptest::prelude::*;
use std::path::Path;

#[derive(Debug, Clone)]
enum KeyEdit {
    Remove,
    Rename,
    Replace(&'static str),
    Extends(u8),
}

const VALUES: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "+nan",
    "0",
    "-1",
    "1",
    "9223372036854775807",
    "-9223372036854775808",
    "1e308",
    "-1e308",
    "0.0",
    "1e-320",
    "\"\"",
    "\"x\"",
    "true",
    "[]",
    "[[]]",
    "[1, \"a\"]",
    "{}",
    "{ a = 1 }",
    "1979-05-27T07:32:00Z",
    "[nan]",
    "[1e999]",
];

fn key_edit() -> impl Strategy<Value = KeyEdit> {
    prop_oneof![
        2 => Just(KeyEdit::Remove),
        1 => Just(KeyEdit::Rename),
        8 => proptest::sample::select(VALUES).prop_map(KeyEdit::Replace),
        1 => (0u8..8).prop_map(KeyEdit::Extends),
    ]
}

/// The dotted paths of the leaves of a table.
fn leaves(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            toml::Value::Table(sub) => leaves(sub, &p, out),
            _ => out.push(p),
        }
    }
}

/// The table at `path` in `t`, created where missing (`None` where a value is in the way).
fn table_at<'a>(t: &'a mut toml::Table, path: &[&str]) -> Option<&'a mut toml::Table> {
    let mut cur = t;
    for p in path {
        cur = cur.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new())).as_table_mut()?;
    }
    Some(cur)
}

/// Applies `edit` to the key `which` of the full config and returns the child's text: a
/// replaced or renamed key is written into the child (which overrides the base there), a
/// removed one is taken out of both files. Values TOML cannot parse (`[1e999]`) go in as text.
fn key_case(dir: &Path, child: &str, all: &[String], which: usize, edit: &KeyEdit) -> String {
    let key = &all[which % all.len()];
    let parts: Vec<&str> = key.split('.').collect();
    let (section, leaf) = parts.split_at(parts.len() - 1);
    let leaf = leaf[0];
    let mut text = child.to_string();
    let Ok(mut table) = toml::from_str::<toml::Table>(child) else { return text };
    let set = |table: &mut toml::Table, name: String, value: toml::Value| {
        if let Some(t) = table_at(table, section) {
            t.insert(name, value);
        }
    };
    match edit {
        KeyEdit::Remove => {
            let base_text = std::fs::read_to_string(dir.join("base.toml")).unwrap();
            if let Ok(mut base) = toml::from_str::<toml::Table>(&base_text) {
                if let Some(t) = table_at(&mut base, section) {
                    t.remove(leaf);
                }
                std::fs::write(dir.join("base.toml"), toml::to_string(&base).unwrap()).unwrap();
            }
            if let Some(t) = table_at(&mut table, section) {
                t.remove(leaf);
            }
            text = toml::to_string(&table).unwrap();
        }
        KeyEdit::Rename => {
            set(&mut table, format!("{leaf}_renamed"), toml::Value::Integer(1));
            text = toml::to_string(&table).unwrap();
        }
        KeyEdit::Replace(v) => match toml::from_str::<toml::Table>(&format!("v = {v}")) {
            Ok(mut one) => {
                set(&mut table, leaf.to_string(), one.remove("v").unwrap());
                text = toml::to_string(&table).unwrap();
            }
            Err(_) => text.push_str(&format!("\n[{}]\n{leaf} = {v}\n", section.join("."))),
        },
        KeyEdit::Extends(k) => {
            let target = match k {
                0 => "\"kitchen-complete.toml\"".to_string(),
                1 => {
                    std::fs::write(dir.join("base.toml"), "extends = \"kitchen-complete.toml\"\n").unwrap();
                    "\"base.toml\"".into()
                }
                2 => "\"missing.toml\"".into(),
                3 => {
                    std::fs::create_dir_all(dir.join("folder.toml")).unwrap();
                    "\"folder.toml\"".into()
                }
                4 => {
                    std::fs::write(dir.join("binary.toml"), [0u8, 159, 146, 150, 255, 0]).unwrap();
                    "\"binary.toml\"".into()
                }
                5 => "7".into(),
                6 => {
                    for i in 0..20 {
                        let next = if i == 19 { "base.toml".to_string() } else { format!("c{}.toml", i + 1) };
                        std::fs::write(dir.join(format!("c{i}.toml")), format!("extends = \"{next}\"\n")).unwrap();
                    }
                    "\"c0.toml\"".into()
                }
                _ => format!("\"{}\"", dir.join("base.toml").display()),
            };
            text = text.replace("extends = \"base.toml\"", &format!("extends = {target}"));
        }
    }
    text
}

/// What the `extends` edits point the chain at, for the tally.
const EXTENDS: [&str; 8] =
    ["itself", "a loop", "a missing file", "a folder", "a binary file", "a number", "20 deep", "an absolute path"];

#[test]
fn key_edits_end_in_ok_or_a_named_error() {
    let (base, child) = (shipped("base.toml"), shipped("kitchen-complete.toml"));
    let merged = toml::Table::try_from(MosaudConfig::default()).unwrap();
    let mut all = vec![];
    leaves(&merged, "", &mut all);
    let child_text = String::from_utf8(child.clone()).unwrap();
    let strategy = proptest::collection::vec((any::<usize>(), key_edit()), 1..3);
    run_generator("keys", "config key edits", cases(600), 22, strategy, |dir, edits| {
        write_pair(dir, &base, &child);
        let mut text = child_text.clone();
        for (which, e) in edits {
            text = key_case(dir, &text, &all, *which, e);
        }
        std::fs::write(dir.join("kitchen-complete.toml"), &text).unwrap();
        let what = format!("key edits {:?}", edits.iter().map(|(w, e)| (&all[w % all.len()], e)).collect::<Vec<_>>());
        let kind = match &edits[0].1 {
            KeyEdit::Replace(v) => format!("value {v}"),
            KeyEdit::Extends(k) => format!("extends {}", EXTENDS[*k as usize]),
            e => format!("{e:?}"),
        };
        (what, kind)
    });
}

//! Field edits of `checkpoint.json` (**json fields**): a key removed, added, or its value
//! replaced by another type, a negative, huge (2^40, 2^63, u64::MAX, 1e308) or empty value;
//! `weights_file` pointed outside the folder; the SHA-256 changed.

use crate::{TALLY, check, run_case, runner, start, tally};
use mosaud_fuzz::{cases, variant};
use proptest::prelude::*;
use serde_json::{Value, json};
use std::time::Instant;

#[derive(Debug, Clone)]
enum FieldEdit {
    Remove,
    Replace(Value),
    AddKey,
}

fn paths(v: &Value, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                prefix.push(k.clone());
                out.push(prefix.clone());
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                prefix.push(i.to_string());
                out.push(prefix.clone());
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn node<'a>(v: &'a mut Value, path: &[String]) -> Option<&'a mut Value> {
    let mut cur = v;
    for p in path {
        cur = match cur {
            Value::Object(m) => m.get_mut(p)?,
            Value::Array(a) => a.get_mut(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn field_edit() -> impl Strategy<Value = FieldEdit> {
    let value = prop_oneof![
        Just(Value::Null),
        Just(json!(true)),
        Just(json!("text")),
        Just(json!("")),
        Just(json!(-1)),
        Just(json!(0)),
        Just(json!(3)),
        Just(json!(1u64 << 40)),
        Just(json!(i64::MAX)),
        Just(json!(u64::MAX)),
        Just(json!(1e308)),
        Just(json!(-1e308)),
        Just(json!(0.5)),
        Just(json!([])),
        Just(json!([1, 2])),
        Just(json!({})),
        Just(json!("../weights.safetensors")),
        Just(json!("/etc/hostname")),
        Just(json!("a/b")),
        Just(json!("0".repeat(64))),
    ];
    prop_oneof![
        2 => Just(FieldEdit::Remove),
        6 => value.prop_map(FieldEdit::Replace),
        1 => Just(FieldEdit::AddKey),
    ]
}

fn short_value(v: &Value) -> String {
    let t = v.to_string();
    if t.len() > 24 { format!("{}…", &t[..24]) } else { t }
}

fn apply_field(json: &Value, which: usize, e: &FieldEdit) -> Value {
    let mut v = json.clone();
    let mut all = vec![];
    paths(&v, &mut vec![], &mut all);
    let path = &all[which % all.len()];
    let (parent, last) = path.split_at(path.len() - 1);
    match e {
        FieldEdit::Remove => match node(&mut v, parent) {
            Some(Value::Object(m)) => {
                m.remove(&last[0]);
            }
            Some(Value::Array(a)) => {
                let i: usize = last[0].parse().unwrap();
                if i < a.len() {
                    a.remove(i);
                }
            }
            _ => {}
        },
        FieldEdit::Replace(x) => {
            if let Some(n) = node(&mut v, path) {
                *n = x.clone();
            }
        }
        FieldEdit::AddKey => {
            if let Some(Value::Object(m)) = node(&mut v, parent) {
                m.insert("unexpected_key".into(), json!(1));
            }
        }
    }
    v
}

#[test]
fn json_field_edits_end_in_ok_or_a_named_error() {
    let (_serial, seeds, parsed) = start();
    let n = cases(400);
    let started = Instant::now();
    let ok = std::cell::Cell::new(0);
    runner(n, 12)
        .run(&(0..2usize, proptest::collection::vec((any::<usize>(), field_edit()), 1..3)), |(s, edits)| {
            let seed = &seeds[s];
            let mut v = parsed[s].clone();
            for (which, e) in &edits {
                v = apply_field(&v, *which, e);
            }
            let json = serde_json::to_vec_pretty(&v).unwrap();
            let what = format!("seed {s}, field edits {edits:?}");
            let (out, dir) = run_case(&json, &seed.weights_file, &seed.weights, &what)?;
            let _ = std::fs::remove_dir_all(dir);
            let kind = match &edits[0].1 {
                FieldEdit::Replace(x) => format!("Replace with {}", short_value(x)),
                e => variant(e),
            };
            tally("json fields", kind, &out);
            if check(&out, seed, &what)? {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    TALLY.print("json fields");
    println!("json field edits: {n} cases, {} Ok, in {:.1} s", ok.get(), started.elapsed().as_secs_f64());
}

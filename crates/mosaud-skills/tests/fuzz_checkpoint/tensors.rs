//! Weights rebuilt tensor by tensor (**weights tensors**): the safetensors file parsed into its
//! tensors ([`St`]) and written back with a tensor dropped, added, stored as another dtype,
//! reshaped or poisoned, the format-version tensor changed, the header's length or byte ranges
//! corrupted; [`must_refuse`] knows which of them a load must refuse.

use crate::{TALLY, check, run_case, runner, start, tally, with_sha};
use mosaud_fuzz::{cases, variant};
use proptest::prelude::*;
use serde_json::{Value, json};
use std::time::Instant;
use tch::Tensor;

/// A safetensors file as its parts: the header's tensors (name, dtype, shape, bytes).
#[derive(Clone)]
pub(crate) struct St {
    pub(crate) tensors: Vec<(String, String, Vec<u64>, Vec<u8>)>,
}

impl St {
    pub(crate) fn parse(bytes: &[u8]) -> Self {
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header: Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
        let data = &bytes[8 + n..];
        let mut tensors = vec![];
        for (name, info) in header.as_object().unwrap() {
            if name == "__metadata__" {
                continue;
            }
            let off: Vec<usize> =
                info["data_offsets"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as usize).collect();
            let shape = info["shape"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).collect();
            tensors.push((
                name.clone(),
                info["dtype"].as_str().unwrap().to_string(),
                shape,
                data[off[0]..off[1]].to_vec(),
            ));
        }
        Self { tensors }
    }

    /// Serialises, with `header_edit` applied to the header JSON and `len_edit` to its length.
    fn bytes(&self, header_edit: Option<&dyn Fn(&mut Value)>, len_edit: Option<u64>) -> Vec<u8> {
        let mut header = serde_json::Map::new();
        let mut data = vec![];
        for (name, dtype, shape, bytes) in &self.tensors {
            let start = data.len();
            data.extend_from_slice(bytes);
            header.insert(name.clone(), json!({"dtype": dtype, "shape": shape, "data_offsets": [start, data.len()]}));
        }
        let mut h = Value::Object(header);
        if let Some(f) = header_edit {
            f(&mut h);
        }
        let text = serde_json::to_vec(&h).unwrap();
        let mut out = len_edit.unwrap_or(text.len() as u64).to_le_bytes().to_vec();
        out.extend_from_slice(&text);
        out.extend_from_slice(&data);
        out
    }
}

#[derive(Debug, Clone)]
pub(crate) enum TensorEdit {
    Drop(usize),
    Extra,
    Dtype(usize, &'static str),
    Reshape(usize, u8),
    Poison(usize, usize, u8),
    Version(u8),
    HeaderLen(u64),
    Offsets(usize, u64),
    UnknownDtype(usize),
}

fn tensor_edit() -> impl Strategy<Value = TensorEdit> {
    prop_oneof![
        any::<usize>().prop_map(TensorEdit::Drop),
        Just(TensorEdit::Extra),
        (any::<usize>(), proptest::sample::select(&["F64", "F16", "BF16", "I64", "I32", "BOOL", "U8"][..]))
            .prop_map(|(i, d)| TensorEdit::Dtype(i, d)),
        (any::<usize>(), 0u8..4).prop_map(|(i, k)| TensorEdit::Reshape(i, k)),
        (any::<usize>(), any::<usize>(), 0u8..3).prop_map(|(i, j, k)| TensorEdit::Poison(i, j, k)),
        (0u8..5).prop_map(TensorEdit::Version),
        prop_oneof![Just(0u64), Just(7), Just(u64::MAX), Just(100_000_001), Just(1 << 40)]
            .prop_map(TensorEdit::HeaderLen),
        (any::<usize>(), prop_oneof![Just(u64::MAX), Just(1 << 40), Just(3)])
            .prop_map(|(i, o)| TensorEdit::Offsets(i, o)),
        any::<usize>().prop_map(TensorEdit::UnknownDtype),
    ]
}

/// Converts f32 bytes to another dtype (values kept where the dtype can hold them).
fn convert(bytes: &[u8], dtype: &str) -> Vec<u8> {
    let vals: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
    let t = Tensor::from_slice(&vals);
    let kind = match dtype {
        "F64" => tch::Kind::Double,
        "F16" => tch::Kind::Half,
        "BF16" => tch::Kind::BFloat16,
        "I64" => tch::Kind::Int64,
        "I32" => tch::Kind::Int,
        "BOOL" => tch::Kind::Bool,
        _ => tch::Kind::Uint8,
    };
    let t = t.to_kind(kind);
    let mut out = vec![0u8; t.numel() * kind.elt_size_in_bytes()];
    t.copy_data_u8(&mut out, t.numel());
    out
}

/// An edit of the safetensors header JSON.
type HeaderEdit = Box<dyn Fn(&mut Value)>;

/// The edited file, its tensors after the edits, and whether its header was corrupted.
pub(crate) fn rebuild(st: &St, edits: &[TensorEdit]) -> (Vec<u8>, St, bool) {
    let mut st = st.clone();
    let mut header_edit: Option<HeaderEdit> = None;
    let mut len_edit = None;
    let pick = |i: usize, st: &St| i % st.tensors.len().max(1);
    for e in edits {
        if st.tensors.is_empty() {
            break;
        }
        match e {
            TensorEdit::Drop(i) => {
                let i = pick(*i, &st);
                st.tensors.remove(i);
            }
            TensorEdit::Extra => st.tensors.push(("model.extra.weight".into(), "F32".into(), vec![2], vec![0; 8])),
            TensorEdit::Dtype(i, d) => {
                let i = pick(*i, &st);
                if st.tensors[i].1 == "F32" {
                    st.tensors[i].3 = convert(&st.tensors[i].3, d);
                    st.tensors[i].1 = d.to_string();
                }
            }
            TensorEdit::Reshape(i, k) => {
                let i = pick(*i, &st);
                let t = &mut st.tensors[i];
                let n: u64 = t.2.iter().product();
                t.2 = match k {
                    0 => vec![n],
                    1 => t.2.iter().rev().copied().collect(),
                    2 => t.2.iter().copied().chain([1]).collect(),
                    _ => vec![1, n],
                };
            }
            TensorEdit::Poison(i, j, k) => {
                let i = pick(*i, &st);
                let t = &mut st.tensors[i];
                if t.1 == "F32" && t.3.len() >= 4 {
                    let at = (j % (t.3.len() / 4)) * 4;
                    let v = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][*k as usize];
                    t.3[at..at + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
            TensorEdit::Version(k) => {
                st.tensors.retain(|t| t.0 != "__format_version__");
                let (dtype, shape, bytes): (&str, Vec<u64>, Vec<u8>) = match k {
                    0 => ("I64", vec![3], [1i64, 1, 1].iter().flat_map(|x| x.to_le_bytes()).collect()),
                    1 => ("I64", vec![0], vec![]),
                    2 => ("F32", vec![], 1f32.to_le_bytes().to_vec()),
                    3 => ("I64", vec![], 2i64.to_le_bytes().to_vec()),
                    _ => ("BOOL", vec![], vec![1]),
                };
                st.tensors.push(("__format_version__".into(), dtype.into(), shape, bytes));
            }
            TensorEdit::HeaderLen(n) => len_edit = Some(*n),
            TensorEdit::Offsets(i, o) => {
                let name = st.tensors[pick(*i, &st)].0.clone();
                let o = *o;
                header_edit = Some(Box::new(move |h: &mut Value| {
                    if let Some(end) =
                        h.get_mut(&name).and_then(|t| t.get_mut("data_offsets")).and_then(|d| d.get_mut(1))
                    {
                        *end = json!(o);
                    }
                }));
            }
            TensorEdit::UnknownDtype(i) => {
                let name = st.tensors[pick(*i, &st)].0.clone();
                header_edit = Some(Box::new(move |h: &mut Value| {
                    if let Some(t) = h.get_mut(&name) {
                        t["dtype"] = json!("F8_E9M9");
                    }
                }));
            }
        }
    }
    let bytes = st.bytes(header_edit.as_deref(), len_edit);
    // A header edit whose tensor was dropped afterwards left the header as it was.
    let corrupt = len_edit.is_some() || (header_edit.is_some() && bytes != st.bytes(None, None));
    (bytes, st, corrupt)
}

/// Whether the edited tensors must be refused: a corrupt header, a format-version tensor that
/// is not one integer ≤ 1, or a tensor the model loads that is missing, not f32 or not finite.
fn must_refuse(seed: &St, edited: &St, corrupt: bool, prefix: &str) -> bool {
    if corrupt {
        return true;
    }
    let version_ok = |t: &(String, String, Vec<u64>, Vec<u8>)| {
        t.1 == "I64" && t.2.iter().product::<u64>() == 1 && i64::from_le_bytes(t.3[..8].try_into().unwrap()) <= 1
    };
    if edited.tensors.iter().any(|t| t.0 == "__format_version__" && !version_ok(t)) {
        return true;
    }
    seed.tensors.iter().filter(|t| t.0.starts_with(prefix)).any(|want| {
        match edited.tensors.iter().find(|t| t.0 == want.0) {
            None => true,
            Some(t) => {
                t.1 != "F32" || t.3.chunks_exact(4).any(|c| !f32::from_le_bytes(c.try_into().unwrap()).is_finite())
            }
        }
    })
}

#[test]
fn weights_tensor_edits_end_in_ok_or_a_named_error() {
    let (_serial, seeds, parsed) = start();
    let files: Vec<St> = seeds.iter().map(|s| St::parse(&s.weights)).collect();
    // Rebuilding without an edit gives a valid file.
    for (s, st) in files.iter().enumerate() {
        let w = st.bytes(None, None);
        let (out, dir) = run_case(&with_sha(&parsed[s], &w), &seeds[s].weights_file, &w, "unedited").unwrap();
        let _ = std::fs::remove_dir_all(dir);
        assert!(check(&out, &seeds[s], "unedited").unwrap(), "the rebuilt seed {s} must load");
    }
    let n = cases(400);
    let started = Instant::now();
    let (ok, refused) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
    runner(n, 14)
        .run(&(0..2usize, proptest::collection::vec(tensor_edit(), 1..3)), |(s, edits)| {
            let seed = &seeds[s];
            let (weights, edited, corrupt) = rebuild(&files[s], &edits);
            let json = with_sha(&parsed[s], &weights);
            let what = format!("seed {s}, tensor edits {edits:?}");
            let (out, dir) = run_case(&json, &seed.weights_file, &weights, &what)?;
            let _ = std::fs::remove_dir_all(dir);
            let kind = match &edits[0] {
                TensorEdit::Dtype(_, d) => format!("Dtype {d}"),
                TensorEdit::Version(k) => {
                    format!("Version {}", ["[1, 1, 1]", "empty", "f32", "2", "bool"][*k as usize])
                }
                e => variant(e),
            };
            tally("weights tensors", kind, &out);
            let loaded = check(&out, seed, &what)?;
            let prefix = if s == 1 { "ema." } else { "model." };
            if must_refuse(&files[s], &edited, corrupt, prefix) {
                refused.set(refused.get() + 1);
                prop_assert!(!loaded, "{what}: loaded, but the file must be refused");
            }
            if loaded {
                ok.set(ok.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    TALLY.print("weights tensors");
    println!(
        "weights tensor edits: {n} cases, {} Ok, {} that must be refused, in {:.1} s",
        ok.get(),
        refused.get(),
        started.elapsed().as_secs_f64()
    );
}

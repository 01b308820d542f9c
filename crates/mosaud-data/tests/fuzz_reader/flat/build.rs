//! Writing a [`FlatSpec`]'s file, and what reading it must give.

use super::{Dt, EndsSpec, FieldSpec, FlatSpec, ListSpec, Poison, ShapeSpec};
use crate::{COMPLETE_GOAL, Expected, act_rows, obs_rows};
use mosaud_data::{ACTION_DIM, Dataset, FULL_OBS_DIM, FileMeta};

fn values_for(dt: Dt, plausible: Vec<f32>) -> Vec<f64> {
    match dt {
        // Integers hold the rounded values (still plausible: every range holds its midpoint's
        // rounding), u8 and bools only 0/1.
        Dt::I32 | Dt::I64 => plausible.iter().map(|&v| f64::from(v).round()).collect(),
        Dt::U8 | Dt::BoolEnum => plausible.iter().map(|&v| if v != 0.0 { 1.0 } else { 0.0 }).collect(),
        _ => plausible.iter().map(|&v| f64::from(v)).collect(),
    }
}

fn put(ds: &mut hdf5_pure::DatasetBuilder, dt: Dt, values: &[f64], shape: &[u64], gzip: bool) {
    match dt {
        Dt::F32 => ds.with_f32_data(&values.iter().map(|&v| v as f32).collect::<Vec<_>>()),
        Dt::F64 => ds.with_f64_data(values),
        Dt::I32 => ds.with_i32_data(&values.iter().map(|&v| v as i32).collect::<Vec<_>>()),
        Dt::I64 => ds.with_i64_data(&values.iter().map(|&v| v as i64).collect::<Vec<_>>()),
        Dt::U8 => ds.with_u8_data(&values.iter().map(|&v| v as u8).collect::<Vec<_>>()),
        Dt::BoolEnum => {
            let t = hdf5_pure::EnumTypeBuilder::u8_based().u8_value("FALSE", 0).u8_value("TRUE", 1).build().unwrap();
            ds.with_enum_u8_data(t, &values.iter().map(|&v| v as u8).collect::<Vec<_>>())
        }
        Dt::Str => {
            let s: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
            let r: Vec<&str> = s.iter().map(String::as_str).collect();
            ds.with_vlen_strings(&r)
        }
    };
    ds.with_shape(shape);
    let elements: u64 = shape.iter().product();
    if gzip && elements > 0 && dt != Dt::Str {
        let mut chunk = shape.to_vec();
        chunk[0] = chunk[0].clamp(1, 4);
        ds.with_chunks(&chunk).with_deflate(4);
    }
}

/// What a field's shape spec makes of it: the stored shape and values, and whether the
/// reader must refuse it.
struct Stored {
    shape: Vec<u64>,
    values: Vec<f64>,
    rows: usize,
    bad_shape: bool,
}

fn shaped(spec: &FieldSpec, rows: usize, width: usize, matrix: bool, make: &dyn Fn(usize) -> Vec<f32>) -> Stored {
    let (rows, shape, bad_shape) = match spec.shape {
        ShapeSpec::Right | ShapeSpec::Rows(_) => {
            let r = match spec.shape {
                ShapeSpec::Rows(d) => (rows as i64 + d as i64).max(0) as usize,
                _ => rows,
            };
            (r, if matrix { vec![r as u64, width as u64] } else { vec![r as u64] }, false)
        }
        ShapeSpec::Width(w) => {
            if matrix {
                let w = if w as usize == width { width + 1 } else { w as usize };
                return Stored {
                    shape: vec![rows as u64, w as u64],
                    values: vec![0.0; rows * w],
                    rows,
                    bad_shape: true,
                };
            }
            return Stored { shape: vec![rows as u64, 2], values: vec![0.0; rows * 2], rows, bad_shape: true };
        }
        ShapeSpec::ExtraDim => {
            let mut s = vec![rows as u64, width as u64, 1];
            if !matrix {
                s = vec![rows as u64, 1, 1];
            }
            (rows, s, true)
        }
        ShapeSpec::Flat => {
            if matrix {
                (rows, vec![(rows * width) as u64], true)
            } else {
                // [N, 1] is a valid vector.
                (rows, vec![rows as u64, 1], false)
            }
        }
    };
    let values = values_for(spec.dt, make(rows));
    Stored { shape, values, rows, bad_shape }
}

impl FlatSpec {
    /// Builds the file and says what reading it must give.
    pub(crate) fn build(&self) -> (Vec<u8>, Expected) {
        let n = self.rows;
        let mut faults: Vec<String> = vec![];
        let mut b = hdf5_pure::FileBuilder::new();
        let goal = COMPLETE_GOAL;
        let flags_of = |rows: usize, which: u8| -> Vec<f32> {
            (0..rows)
                .map(|i| {
                    let end = self.split.contains(&(i + 1));
                    let set = if which == 0 { end } else { i % 4 == 2 };
                    if set { 1.0 } else { 0.0 }
                })
                .collect()
        };
        let specs: [(&str, &FieldSpec, usize, bool); 4] = [
            ("observations", &self.obs, FULL_OBS_DIM, true),
            ("actions", &self.act, ACTION_DIM, true),
            ("rewards", &self.rew, 1, false),
            ("terminals", &self.term, 1, false),
        ];
        let mut stored: Vec<Option<Stored>> = vec![];
        let mut all: Vec<(&str, &FieldSpec, usize, bool)> = specs.to_vec();
        if let Some(t) = &self.timeouts {
            all.push(("timeouts", t, 1, false));
        }
        for (i, (name, spec, width, matrix)) in all.iter().enumerate() {
            if !spec.present {
                // `timeouts` is optional (D4RL's kitchen files have none).
                if i != 4 {
                    faults.push(format!("`{name}`"));
                }
                stored.push(None);
                continue;
            }
            let make = |rows: usize| -> Vec<f32> {
                match i {
                    0 => obs_rows(rows, &goal),
                    1 => act_rows(rows),
                    2 => (0..rows).map(|r| (r % 5) as f32).collect(),
                    3 => flags_of(rows, 0),
                    _ => flags_of(rows, 1),
                }
            };
            let mut s = shaped(spec, n, *width, *matrix, &make);
            if s.bad_shape || spec.dt == Dt::Str {
                faults.push(format!("`{name}`"));
            } else if let Some((field, row, col, p)) = self.poison
                && field as usize == i
                && s.rows > 0
                && matches!(spec.dt, Dt::F32 | Dt::F64)
            {
                let r = row % s.rows;
                let k = r * width + col % width;
                s.values[k] = match p {
                    Poison::Nan => f64::NAN,
                    Poison::Inf => f64::INFINITY,
                    Poison::NegInf => f64::NEG_INFINITY,
                    Poison::F64Overflow if spec.dt == Dt::F64 => -1e300,
                    Poison::F64Overflow => f64::INFINITY,
                    Poison::Far => -97.8,
                };
                if p == Poison::Far {
                    // Goal-block columns are not checked; every other column is.
                    if i != 0 || col % width < 30 {
                        faults.push("implausible".into());
                    }
                } else {
                    faults.push("non-finite".into());
                }
            }
            put(b.create_dataset(name), spec.dt, &s.values, &s.shape, self.gzip);
            stored.push(Some(s));
        }
        // Row counts must agree with `observations`.
        let obs_rows_n = stored[0].as_ref().map(|s| s.rows);
        if let Some(m) = obs_rows_n {
            for (k, s) in stored.iter().enumerate().skip(1) {
                if let Some(s) = s
                    && s.rows != m
                {
                    faults.push(format!("`{}`", all[k].0));
                }
            }
        }
        let rows = obs_rows_n.unwrap_or(n);
        // Episode boundaries.
        let good_split = self.split.iter().all(|&e| e <= rows) && self.split.last().copied().unwrap_or(0) == rows;
        let mut ends: Vec<usize> = self.split.clone();
        let written_ends: Option<Vec<i64>> = match self.ends {
            EndsSpec::Absent => None,
            EndsSpec::Valid => Some(self.split.iter().map(|&e| e as i64).collect()),
            EndsSpec::ZeroLength if !self.split.is_empty() => {
                let mut v: Vec<i64> = self.split.iter().map(|&e| e as i64).collect();
                v.insert(0, v[0]);
                Some(v)
            }
            EndsSpec::PastTheEnd => Some(vec![rows as i64 + 3]),
            EndsSpec::ShortOfTheEnd if rows > 1 => Some(vec![rows as i64 - 1]),
            EndsSpec::Negative => Some(vec![-1, rows as i64]),
            EndsSpec::Decreasing if rows > 2 => Some(vec![2, 1, rows as i64]),
            EndsSpec::Empty if rows > 0 => Some(vec![]),
            EndsSpec::Float => None,
            _ => Some(self.split.iter().map(|&e| e as i64).collect()),
        };
        let explicit = written_ends.is_some() || self.ends == EndsSpec::Float;
        match (&written_ends, self.ends) {
            (_, EndsSpec::Float) => {
                b.create_dataset("episode_ends")
                    .with_f64_data(&self.split.iter().map(|&e| e as f64).collect::<Vec<_>>());
                faults.push("episode_ends".into());
            }
            (Some(v), _) => {
                b.create_dataset("episode_ends").with_i64_data(v).with_shape(&[v.len() as u64]);
                let ok = v.last().copied() == Some(rows as i64) || (v.is_empty() && rows == 0);
                let increasing = v.windows(2).all(|w| w[0] < w[1]) && v.first().is_none_or(|&f| f > 0);
                if !(ok && increasing) || v.iter().any(|&e| e < 0) {
                    faults.push("episode".into());
                } else {
                    ends = v.iter().map(|&e| e as usize).collect();
                }
            }
            (None, _) => {}
        }
        if !explicit {
            // D4RL: boundaries from the flags.
            if let Some(Some(t)) = stored.get(3) {
                let term: Vec<bool> = t.values.iter().map(|&v| v != 0.0).collect();
                let tout: Vec<bool> = match stored.get(4) {
                    Some(Some(s)) => s.values.iter().map(|&v| v != 0.0).collect(),
                    _ => vec![false; term.len()],
                };
                ends = Dataset::ends_from_flags(&term, &tout);
            }
        } else if !good_split && faults.is_empty() {
            faults.push("episode".into());
        }
        let episodes = ends.len();
        // Plans and seeds.
        let mut plans = vec![];
        match self.plans {
            ListSpec::Absent => {}
            ListSpec::Match | ListSpec::Longer | ListSpec::Negative => {
                let k = episodes + usize::from(self.plans == ListSpec::Longer);
                let p: Vec<String> = (0..k).map(|e| format!("plan {e}")).collect();
                let r: Vec<&str> = p.iter().map(String::as_str).collect();
                b.create_dataset("episode_plans").with_vlen_strings(&r);
                if k != episodes && k > 0 {
                    faults.push("episode_plans".into());
                }
                if k > 0 {
                    plans = p;
                }
            }
            ListSpec::WrongType => {
                b.create_dataset("episode_plans").with_f32_data(&vec![1.0; episodes]).with_shape(&[episodes as u64]);
                faults.push("episode_plans".into());
            }
        }
        let mut seeds = vec![];
        match self.seeds {
            ListSpec::Absent => {}
            ListSpec::Match | ListSpec::Longer => {
                let k = episodes + usize::from(self.seeds == ListSpec::Longer);
                let s: Vec<u64> = (0..k as u64).map(|e| e.wrapping_mul(0x9e37_79b9_7f4a_7c15)).collect();
                b.create_dataset("episode_noise_seeds").with_u64_data(&s).with_shape(&[k as u64]);
                if k != episodes && k > 0 {
                    faults.push("episode_noise_seeds".into());
                }
                seeds = s;
            }
            ListSpec::WrongType => {
                b.create_dataset("episode_noise_seeds")
                    .with_f64_data(&vec![1.0; episodes])
                    .with_shape(&[episodes as u64]);
                faults.push("episode_noise_seeds".into());
            }
            ListSpec::Negative => {
                let s: Vec<i64> = (0..episodes as i64).map(|e| -e - 1).collect();
                b.create_dataset("episode_noise_seeds").with_i64_data(&s).with_shape(&[episodes as u64]);
                if episodes > 0 {
                    faults.push("episode_noise_seeds".into());
                }
            }
        }
        for (k, &x) in self.extras.iter().enumerate() {
            match x {
                0 => {
                    b.create_dataset("infos").with_i64_data(&vec![0; rows]).with_shape(&[rows as u64]);
                }
                1 => {
                    b.create_dataset(&format!("extra_{k}")).with_f32_data(&[1.0, 2.0]).with_shape(&[2]);
                }
                2 => {
                    let mut g = b.create_group(&format!("metadata_{k}"));
                    g.create_dataset("note").with_vlen_strings(&["extra"]);
                    b.add_group(g.finish());
                }
                _ => b.set_attr(&format!("attr_{k}"), hdf5_pure::AttrValue::String("x".into())),
            }
        }
        let bytes = b.finish().unwrap();
        if !faults.is_empty() {
            return (bytes, Err(faults));
        }
        let f32s = |s: &Option<Stored>| s.as_ref().unwrap().values.iter().map(|&v| v as f32).collect::<Vec<f32>>();
        let flags = |s: &Option<Stored>| s.as_ref().unwrap().values.iter().map(|&v| v != 0.0).collect::<Vec<bool>>();
        let timeouts = match stored.get(4) {
            Some(Some(s)) => s.values.iter().map(|&v| v != 0.0).collect(),
            _ => vec![false; rows],
        };
        let d = Dataset {
            name: String::new(),
            observations: f32s(&stored[0]),
            actions: f32s(&stored[1]),
            rewards: f32s(&stored[2]),
            terminals: flags(&stored[3]),
            timeouts,
            episode_ends: ends,
        };
        let meta = FileMeta { episode_plans: plans, episode_noise_seeds: seeds, ..FileMeta::default() };
        (bytes, Ok((d, meta)))
    }
}

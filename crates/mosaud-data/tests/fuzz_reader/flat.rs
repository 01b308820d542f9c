//! Flat (D4RL-layout) files built field by field ([`FlatSpec`]: each field present or not, of
//! a dtype and a shape; a poisoned value; `episode_ends`, `episode_plans` and
//! `episode_noise_seeds` right or wrong; extra fields), each knowing what reading it must
//! give ([`build`]).

mod build;

use crate::run_known;
use mosaud_fuzz::cases;
use proptest::prelude::*;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Dt {
    F32,
    F64,
    I32,
    I64,
    U8,
    BoolEnum,
    Str,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ShapeSpec {
    Right,
    /// This many rows more (or fewer) than the file's row count.
    Rows(i8),
    /// Another width (matrices) or a second column of 2 (vectors).
    Width(u8),
    /// One dimension more ([N, W, 1]).
    ExtraDim,
    /// A matrix stored flat ([N·W]).
    Flat,
}

#[derive(Debug, Clone, Copy)]
struct FieldSpec {
    present: bool,
    dt: Dt,
    shape: ShapeSpec,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Poison {
    Nan,
    Inf,
    NegInf,
    /// Stored as f64 past f32's range: reads as ±inf.
    F64Overflow,
    /// A finite value no kitchen row holds (a flipped exponent bit).
    Far,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum EndsSpec {
    /// D4RL: no `episode_ends`, boundaries from the flags.
    Absent,
    Valid,
    ZeroLength,
    PastTheEnd,
    ShortOfTheEnd,
    Negative,
    Decreasing,
    Empty,
    Float,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ListSpec {
    Absent,
    Match,
    /// One entry more than there are episodes.
    Longer,
    /// The wrong kind of values (floats for seeds, numbers for plans).
    WrongType,
    /// A negative seed.
    Negative,
}

#[derive(Debug, Clone)]
pub(crate) struct FlatSpec {
    rows: usize,
    obs: FieldSpec,
    act: FieldSpec,
    rew: FieldSpec,
    term: FieldSpec,
    timeouts: Option<FieldSpec>,
    pub(crate) ends: EndsSpec,
    /// Episode ends of the valid file (the flags follow them).
    split: Vec<usize>,
    plans: ListSpec,
    seeds: ListSpec,
    poison: Option<(u8, usize, usize, Poison)>,
    extras: Vec<u8>,
    pub(crate) gzip: bool,
}

impl FieldSpec {
    fn right(dt: Dt) -> Self {
        Self { present: true, dt, shape: ShapeSpec::Right }
    }
}

impl FlatSpec {
    pub(crate) fn valid(rows: usize) -> Self {
        Self {
            rows,
            obs: FieldSpec::right(Dt::F32),
            act: FieldSpec::right(Dt::F32),
            rew: FieldSpec::right(Dt::F32),
            term: FieldSpec::right(Dt::F32),
            timeouts: None,
            ends: EndsSpec::Valid,
            split: if rows == 0 { vec![] } else { vec![rows] },
            plans: ListSpec::Absent,
            seeds: ListSpec::Absent,
            poison: None,
            extras: vec![],
            gzip: false,
        }
    }
}

impl FlatSpec {
    /// The case's most telling departure from a valid file, for the tally.
    fn kind(&self) -> String {
        let mut fields = vec![
            ("observations", &self.obs),
            ("actions", &self.act),
            ("rewards", &self.rew),
            ("terminals", &self.term),
        ];
        for (name, f) in &fields {
            if !f.present {
                return format!("`{name}` missing");
            }
        }
        if let Some(t) = &self.timeouts {
            fields.push(("timeouts", t));
        }
        for (name, f) in &fields {
            if f.present && f.dt == Dt::Str {
                return format!("`{name}` stored as strings");
            }
            let vector = !matches!(*name, "observations" | "actions");
            if f.present && f.shape != ShapeSpec::Right && !(f.shape == ShapeSpec::Flat && vector) {
                let shape = match f.shape {
                    ShapeSpec::Rows(_) => "another row count",
                    ShapeSpec::Width(_) => "another width",
                    ShapeSpec::ExtraDim => "an extra dimension",
                    _ => "its values stored flat",
                };
                return format!("`{name}` with {shape}");
            }
        }
        if let Some((_, _, _, p)) = self.poison {
            return format!("poisoned value ({p:?})");
        }
        if !matches!(self.ends, EndsSpec::Valid | EndsSpec::Absent) {
            return format!("episode_ends {:?}", self.ends);
        }
        for (name, l) in [("episode_plans", self.plans), ("episode_noise_seeds", self.seeds)] {
            if !matches!(l, ListSpec::Absent | ListSpec::Match) {
                return format!("{name} {l:?}");
            }
        }
        if fields.iter().any(|(_, f)| f.dt != Dt::F32) {
            return "valid, other numeric dtypes".into();
        }
        let layout = if self.ends == EndsSpec::Absent { "valid D4RL layout" } else { "valid, ours" };
        if self.rows == 0 {
            format!("{layout}, 0 rows")
        } else if !self.extras.is_empty() {
            format!("{layout}, extra fields")
        } else {
            layout.to_string()
        }
    }
}

fn field_spec(numeric: &'static [Dt]) -> impl Strategy<Value = FieldSpec> {
    let dt = prop_oneof![8 => Just(numeric[0]), 4 => proptest::sample::select(numeric), 1 => Just(Dt::Str)];
    let shape = prop_oneof![
        12 => Just(ShapeSpec::Right),
        1 => prop_oneof![Just(-2i8), Just(-1), Just(1), Just(3)].prop_map(ShapeSpec::Rows),
        1 => (0u8..70).prop_map(ShapeSpec::Width),
        1 => Just(ShapeSpec::ExtraDim),
        1 => Just(ShapeSpec::Flat),
    ];
    (proptest::bool::weighted(0.95), dt, shape).prop_map(|(present, dt, shape)| FieldSpec { present, dt, shape })
}

fn split(rows: usize) -> impl Strategy<Value = Vec<usize>> {
    proptest::collection::vec(1..rows.max(2), 0..4).prop_map(move |mut cuts| {
        if rows == 0 {
            return vec![];
        }
        cuts.retain(|&c| c < rows);
        cuts.sort();
        cuts.dedup();
        cuts.push(rows);
        cuts
    })
}

fn flat_spec() -> impl Strategy<Value = FlatSpec> {
    const MATRIX: &[Dt] = &[Dt::F32, Dt::F64, Dt::I32];
    const FLAGS: &[Dt] = &[Dt::F32, Dt::F64, Dt::I64, Dt::U8, Dt::BoolEnum];
    let ends = prop_oneof![
        6 => Just(EndsSpec::Valid),
        4 => Just(EndsSpec::Absent),
        1 => proptest::sample::select(&[
            EndsSpec::ZeroLength,
            EndsSpec::PastTheEnd,
            EndsSpec::ShortOfTheEnd,
            EndsSpec::Negative,
            EndsSpec::Decreasing,
            EndsSpec::Empty,
            EndsSpec::Float,
        ][..]),
    ];
    let list = prop_oneof![
        4 => Just(ListSpec::Absent),
        4 => Just(ListSpec::Match),
        1 => proptest::sample::select(&[ListSpec::Longer, ListSpec::WrongType, ListSpec::Negative][..]),
    ];
    let poison = proptest::option::weighted(
        0.25,
        (
            0u8..3,
            any::<usize>(),
            any::<usize>(),
            proptest::sample::select(&[Poison::Nan, Poison::Inf, Poison::NegInf, Poison::F64Overflow, Poison::Far][..]),
        ),
    );
    (0usize..11).prop_flat_map(move |rows| {
        (
            (
                field_spec(MATRIX),
                field_spec(MATRIX),
                field_spec(MATRIX),
                field_spec(FLAGS),
                proptest::option::of(field_spec(FLAGS)),
            ),
            (ends.clone(), split(rows), list.clone(), list.clone(), poison.clone()),
            (proptest::collection::vec(0u8..4, 0..3), any::<bool>()),
        )
            .prop_map(
                move |((obs, act, rew, term, timeouts), (ends, split, plans, seeds, poison), (extras, gzip))| {
                    FlatSpec { rows, obs, act, rew, term, timeouts, ends, split, plans, seeds, poison, extras, gzip }
                },
            )
    })
}

/// Logical values of a field (f64, what an ideal reader returns as f32).

#[test]
fn flat_files_with_wrong_fields_are_refused_naming_the_field() {
    run_known("flat", "flat files", cases(1200), 2, flat_spec(), FlatSpec::build, FlatSpec::kind);
}

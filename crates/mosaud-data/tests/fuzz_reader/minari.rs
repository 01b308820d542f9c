//! Minari files built episode by episode ([`MinariSpec`]: flat or dict observations, each
//! episode valid or with one fault), each knowing what reading it must give.

use crate::{Expected, act_rows, obs_rows, run_known};
use mosaud_data::{ACTION_DIM, Dataset, FULL_OBS_DIM, FileMeta};
use mosaud_fuzz::cases;
use proptest::prelude::*;

#[derive(Debug, Clone, Copy, PartialEq)]
enum EpFault {
    None,
    /// T observations instead of T + 1.
    ObsRows(i8),
    ActionWidth,
    Missing(u8),
    RewardRows,
    FlagStrings,
    /// Dict only: `observation` of another width.
    GymWidth(u8),
    NoDesiredGoal,
    UnknownTask,
    GoalWidth,
    GoalRows,
    GoalSubgroup,
    /// A NaN in the observations.
    Nan,
    /// The other kind of observations than the first episode.
    OtherKind,
}

#[derive(Debug, Clone)]
pub(crate) struct EpisodeSpec {
    steps: usize,
    dict: bool,
    tasks: Vec<usize>,
    fault: EpFault,
}

impl EpisodeSpec {
    pub(crate) fn valid(steps: usize, dict: bool) -> Self {
        Self { steps, dict, tasks: vec![0, 5], fault: EpFault::None }
    }
}

#[derive(Debug, Clone)]
pub(crate) struct MinariSpec {
    pub(crate) episodes: Vec<EpisodeSpec>,
    /// Group numbers (sorted numerically by the reader, not as text).
    pub(crate) ids: Vec<u64>,
}

const GYM_TASKS: [(&str, &[usize], &[f32]); 7] = [
    ("bottom burner", &[11, 12], &[-0.88, -0.01]),
    ("top burner", &[15, 16], &[-0.92, -0.01]),
    ("light switch", &[17, 18], &[-0.69, -0.05]),
    ("slide cabinet", &[19], &[0.37]),
    ("hinge cabinet", &[20, 21], &[0.0, 1.45]),
    ("microwave", &[22], &[-0.75]),
    ("kettle", &[23, 24, 25, 26, 27, 28, 29], &[-0.23, 0.75, 1.62, 0.99, 0.0, 0.0, -0.06]),
];

fn minari_spec() -> impl Strategy<Value = MinariSpec> {
    let fault = prop_oneof![
        10 => Just(EpFault::None),
        1 => prop_oneof![
            prop_oneof![Just(-1i8), Just(1), Just(-2)].prop_map(EpFault::ObsRows),
            Just(EpFault::ActionWidth),
            (0u8..5).prop_map(EpFault::Missing),
            Just(EpFault::RewardRows),
            Just(EpFault::FlagStrings),
            (0u8..70).prop_map(EpFault::GymWidth),
            Just(EpFault::NoDesiredGoal),
            Just(EpFault::UnknownTask),
            Just(EpFault::GoalWidth),
            Just(EpFault::GoalRows),
            Just(EpFault::GoalSubgroup),
            Just(EpFault::Nan),
            Just(EpFault::OtherKind),
        ],
    ];
    let episode = (
        prop_oneof![1 => Just(0usize), 8 => 1usize..6],
        proptest::sample::subsequence((0..7).collect::<Vec<_>>(), 0..=7),
        fault,
    );
    (any::<bool>(), proptest::collection::vec(episode, 1..4), proptest::collection::btree_set(0u64..40, 3)).prop_map(
        |(dict, eps, ids)| MinariSpec {
            episodes: eps.into_iter().map(|(steps, tasks, fault)| EpisodeSpec { steps, dict, tasks, fault }).collect(),
            ids: ids.into_iter().collect(),
        },
    )
}

impl MinariSpec {
    /// The first episode fault (or the kind of a valid file), for the tally.
    fn kind(&self) -> String {
        let dict = if self.episodes[0].dict { "dict" } else { "flat" };
        for e in &self.episodes {
            if e.steps == 0 {
                return format!("{dict}: a zero-step episode");
            }
            if e.fault != EpFault::None {
                let f = format!("{:?}", e.fault);
                return format!("{dict}: {}", f.split('(').next().unwrap_or_default());
            }
        }
        format!("{dict}: valid")
    }
}

impl MinariSpec {
    /// Builds the file and says what reading it must give.
    pub(crate) fn build(&self) -> (Vec<u8>, Expected) {
        let mut b = hdf5_pure::FileBuilder::new();
        let mut faults: Vec<String> = vec![];
        let (mut obs, mut act, mut rew, mut term, mut trunc, mut ends) =
            (vec![], vec![], vec![], vec![], vec![], vec![]);
        let first_dict = self.episodes[0].dict;
        let kinds: Vec<bool> = self
            .episodes
            .iter()
            .map(|e| if e.fault == EpFault::OtherKind { !first_dict } else { first_dict })
            .collect();
        if kinds.iter().any(|&k| k != kinds[0]) {
            faults.push("episode_".into());
        }
        // The task set is the env's: the same in every episode of a file.
        let tasks = self.episodes[0].tasks.clone();
        for (k, ep) in self.episodes.iter().enumerate() {
            let name = format!("episode_{}", self.ids[k]);
            let mut g = b.create_group(&name);
            let t = ep.steps;
            let dict = kinds[k];
            let f = ep.fault;
            let mut fault = |s: &str| faults.push(s.to_string());
            if t == 0 {
                fault(&name);
            }
            let o_rows = match f {
                EpFault::ObsRows(d) => (t as i64 + 1 + d as i64).max(0) as usize,
                _ => t + 1,
            };
            if o_rows != t + 1 {
                fault(&name);
            }
            let goal: Vec<(usize, f32)> = tasks
                .iter()
                .flat_map(|&i| GYM_TASKS[i].1.iter().copied().zip(GYM_TASKS[i].2.iter().copied()))
                .collect();
            let mut rows60 = obs_rows(o_rows, &goal);
            if f == EpFault::Nan && o_rows > 0 {
                rows60[o_rows / 2 * FULL_OBS_DIM + 3] = f32::NAN;
                if o_rows / 2 < t {
                    fault("non-finite");
                }
            }
            let missing = |i: u8| f == EpFault::Missing(i);
            if !missing(0) {
                if dict {
                    let mut o = g.create_group("observations");
                    let width = match f {
                        EpFault::GymWidth(w) if w as usize != 59 => {
                            fault(&name);
                            w as usize
                        }
                        _ => 59,
                    };
                    let mut gym = vec![0.0f64; o_rows * width];
                    for r in 0..o_rows {
                        let src = &rows60[r * 60..r * 60 + 30];
                        let dst = &mut gym[r * width..(r + 1) * width];
                        for (i, x) in dst.iter_mut().enumerate() {
                            *x = match i {
                                0..9 => f64::from(src[i]),
                                9..18 => 0.01 * i as f64,
                                18..39 => f64::from(src[i - 9]),
                                _ => -0.02,
                            };
                        }
                    }
                    o.create_dataset("observation").with_f64_data(&gym).with_shape(&[o_rows as u64, width as u64]);
                    if f != EpFault::NoDesiredGoal {
                        let mut dg = o.create_group("desired_goal");
                        let mut ag = o.create_group("achieved_goal");
                        for &ti in &tasks {
                            let (tname, idx, gv) = GYM_TASKS[ti];
                            let w = if f == EpFault::GoalWidth && ti == tasks[0] { idx.len() + 1 } else { idx.len() };
                            let r = if f == EpFault::GoalRows && ti == tasks[0] { o_rows + 1 } else { o_rows };
                            let vals: Vec<f64> =
                                (0..r).flat_map(|_| (0..w).map(|j| f64::from(gv[j.min(gv.len() - 1)]))).collect();
                            dg.create_dataset(tname).with_f64_data(&vals).with_shape(&[r as u64, w as u64]);
                            ag.create_dataset(tname).with_f64_data(&vals).with_shape(&[r as u64, w as u64]);
                        }
                        let first = !tasks.is_empty();
                        if first && matches!(f, EpFault::GoalWidth | EpFault::GoalRows) {
                            fault(&name);
                        }
                        if f == EpFault::UnknownTask {
                            dg.create_dataset("toaster")
                                .with_f64_data(&vec![0.0; o_rows])
                                .with_shape(&[o_rows as u64, 1]);
                            fault("toaster");
                        }
                        if f == EpFault::GoalSubgroup {
                            let mut sub = dg.create_group("nested");
                            sub.create_dataset("x").with_f64_data(&[0.0]);
                            dg.add_group(sub.finish());
                            fault(&name);
                        }
                        o.add_group(dg.finish());
                        o.add_group(ag.finish());
                    } else {
                        fault(&name);
                    }
                    g.add_group(o.finish());
                } else {
                    let v: Vec<f64> = rows60.iter().map(|&x| f64::from(x)).collect();
                    // The dict-only faults do not apply: a valid episode.
                    g.create_dataset("observations").with_f64_data(&v).with_shape(&[o_rows as u64, 60]);
                }
            } else {
                fault(&name);
            }
            let aw = if f == EpFault::ActionWidth { 8 } else { ACTION_DIM };
            if aw != ACTION_DIM {
                fault(&name);
            }
            let a = act_rows(t);
            if !missing(1) {
                let v: Vec<f32> = (0..t * aw).map(|i| a.get(i).copied().unwrap_or(0.0)).collect();
                g.create_dataset("actions").with_f32_data(&v).with_shape(&[t as u64, aw as u64]);
            } else {
                fault(&name);
            }
            let rr = if f == EpFault::RewardRows { t + 1 } else { t };
            if rr != t {
                fault(&name);
            }
            let r: Vec<f64> = (0..rr).map(|i| (i % 3) as f64).collect();
            if !missing(2) {
                g.create_dataset("rewards").with_f64_data(&r).with_shape(&[rr as u64]);
            } else {
                fault(&name);
            }
            let te: Vec<u8> = (0..t).map(|i| u8::from(i + 1 == t && k % 2 == 0)).collect();
            let tr: Vec<u8> = (0..t).map(|i| u8::from(i + 1 == t && k % 2 == 1)).collect();
            let bools =
                || hdf5_pure::EnumTypeBuilder::u8_based().u8_value("FALSE", 0).u8_value("TRUE", 1).build().unwrap();
            if !missing(3) {
                if f == EpFault::FlagStrings {
                    let s: Vec<&str> = te.iter().map(|&x| if x == 1 { "yes" } else { "no" }).collect();
                    g.create_dataset("terminations").with_vlen_strings(&s);
                    fault(&name);
                } else {
                    g.create_dataset("terminations").with_enum_u8_data(bools(), &te).with_shape(&[t as u64]);
                }
            } else {
                fault(&name);
            }
            if !missing(4) {
                g.create_dataset("truncations").with_enum_u8_data(bools(), &tr).with_shape(&[t as u64]);
            } else {
                fault(&name);
            }
            b.add_group(g.finish());
            obs.extend_from_slice(&rows60[..t.min(o_rows) * FULL_OBS_DIM]);
            act.extend_from_slice(&a);
            rew.extend(r.iter().take(t).map(|&x| x as f32));
            term.extend(te.iter().map(|&x| x == 1));
            trunc.extend(tr.iter().map(|&x| x == 1));
            ends.push(rew.len());
        }
        b.set_attr("total_episodes", hdf5_pure::AttrValue::I64(self.episodes.len() as i64));
        let bytes = b.finish().unwrap();
        if !faults.is_empty() {
            return (bytes, Err(faults));
        }
        let d = Dataset {
            name: String::new(),
            observations: obs,
            actions: act,
            rewards: rew,
            terminals: term,
            timeouts: trunc,
            episode_ends: ends,
        };
        (bytes, Ok((d, FileMeta::default())))
    }
}

#[test]
fn minari_files_with_wrong_episodes_are_refused_naming_the_episode() {
    run_known("minari", "minari files", cases(1200), 3, minari_spec(), MinariSpec::build, MinariSpec::kind);
}

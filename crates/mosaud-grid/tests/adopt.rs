//! Adopting a record's finished runs: which are taken, which are left to run and why, what the
//! run folder gets, and that the status rule then counts them as done.

use mosaud_grid::adopt::ADOPTED_JSON;
use mosaud_grid::{
    AdoptedRun, Dataset, DoneWhen, GridSpec, Status, WeightsCheck, adopt_finished_runs, check_adopted_weights, expand,
    status,
};
use std::path::Path;

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// A record run: `config.toml` with the seed and 60,000 env steps, `eval.csv` up to `last`.
fn record_run(record: &Path, run: &str, seed: u64, last: u64) {
    let dir = record.join("kitchen-complete").join(run);
    write(&dir.join("config.toml"), &format!("[online]\nseed = {seed}\nmax_env_steps = 60000\nplanner = \"none\"\n"));
    let mut csv = String::from("env_step,skill_step,return\n");
    for step in (0..=last).step_by(5000) {
        csv.push_str(&format!("{step},{},0.5\n", step / 4 + 1));
    }
    write(&dir.join("eval.csv"), &csv);
}

#[test]
fn finished_runs_of_the_record_are_adopted_and_count_as_done() {
    let work = tempfile::tempdir().unwrap();
    let record = work.path().join("record");
    record_run(&record, "supe-seed1", 1, 60_000);
    record_run(&record, "mosaud-seed1", 1, 40_000); // unfinished
    record_run(&record, "supe-seed2", 3, 60_000); // another seed's run under this name
    record_run(&record, "mosaud-seed2", 2, 60_000); // its run folder has a checkpoint here
    record_run(&record, "supe-seed3", 3, 60_000); // finished here: neither adopted nor left to run
    let mut spec = GridSpec::new("results/figure1");
    spec.datasets = vec![Dataset::Complete];
    spec.seeds = vec![1, 2, 3];
    let plan = expand(&spec).unwrap();
    let own = work.path().join("results/figure1/kitchen-complete/mosaud-seed2/checkpoint/checkpoint.json");
    write(&own, r#"{"env_step": 12000}"#);
    let finished = work.path().join("results/figure1/kitchen-complete/supe-seed3/checkpoint/checkpoint.json");
    write(&finished, r#"{"env_step": 60004}"#);

    let dry = adopt_finished_runs(&plan, &record, work.path(), true).unwrap();
    assert_eq!(dry.adopted, ["online-kitchen-complete-supe-seed1"]);
    assert!(!work.path().join("results/figure1/kitchen-complete/supe-seed1").exists(), "a dry run writes nothing");

    let a = adopt_finished_runs(&plan, &record, work.path(), false).unwrap();
    assert_eq!(a, dry);
    let reasons: Vec<(&str, &str)> = a.skipped.iter().map(|s| (s.step.as_str(), s.reason.as_str())).collect();
    assert_eq!(reasons.len(), 3, "{reasons:?}");
    assert!(
        reasons
            .contains(&("online-kitchen-complete-mosaud-seed1", "unfinished in the record (last evaluation at 40000)"))
    );
    assert!(reasons.iter().any(|(s, r)| *s == "online-kitchen-complete-supe-seed2" && r.contains("online.seed = 3")));
    assert!(reasons.iter().any(|(s, r)| *s == "online-kitchen-complete-mosaud-seed2" && r.contains("checkpoint")));

    let run = work.path().join("results/figure1/kitchen-complete/supe-seed1");
    for f in ["eval.csv", "config.toml"] {
        let src = record.join("kitchen-complete/supe-seed1").join(f);
        assert_eq!(std::fs::read(run.join(f)).unwrap(), std::fs::read(src).unwrap(), "{f} copied as is");
    }
    let marker: AdoptedRun = serde_json::from_slice(&std::fs::read(run.join(ADOPTED_JSON)).unwrap()).unwrap();
    assert_eq!((marker.last_env_step, marker.evaluations), (60_000, 13));
    assert_eq!(marker.from, record.join("kitchen-complete/supe-seed1"));

    let status_of = |id: &str| status(&plan.step(id).unwrap().done_when, work.path()).unwrap();
    assert_eq!(status_of("online-kitchen-complete-supe-seed1"), Status::Done);
    assert_eq!(status_of("online-kitchen-complete-mosaud-seed1"), Status::NotStarted);
    assert_eq!(status_of("online-kitchen-complete-mosaud-seed2"), Status::Partial { at: 12_000, total: 60_000 });

    let again = adopt_finished_runs(&plan, &record, work.path(), false).unwrap();
    assert!(again.adopted.is_empty(), "adopting twice takes nothing more");
    assert_eq!(again.skipped, a.skipped, "an adopted run is done, not listed as left to run");
}

#[test]
fn a_missing_record_or_a_broken_curve_is_an_error_naming_the_file() {
    let work = tempfile::tempdir().unwrap();
    let mut spec = GridSpec::new("results/figure1");
    spec.datasets = vec![Dataset::Complete];
    let plan = expand(&spec).unwrap();
    let e = adopt_finished_runs(&plan, &work.path().join("nowhere"), work.path(), false).unwrap_err().to_string();
    assert!(e.contains("nowhere") && e.contains("--copy-runs"), "{e}");

    let record = work.path().join("record");
    record_run(&record, "supe-seed1", 1, 60_000);
    write(&record.join("kitchen-complete/supe-seed1/eval.csv"), "env_step,return\n5000,0\nx,1\n");
    let e = adopt_finished_runs(&plan, &record, work.path(), false).unwrap_err().to_string();
    assert!(e.contains("supe-seed1/eval.csv") && e.contains("row 2"), "{e}");
}

#[test]
fn adopted_runs_are_compared_with_the_skill_weights_pretrained_here() {
    let work = tempfile::tempdir().unwrap();
    let record = work.path().join("record");
    record_run(&record, "supe-seed1", 1, 60_000);
    record_run(&record, "mosaud-seed1", 1, 60_000);
    let provenance = r#"{"skills_weights_sha256": "aaaa1111", "dataset_fingerprint": "ff"}"#;
    write(&record.join("kitchen-complete/supe-seed1/provenance.json"), provenance);
    let mut spec = GridSpec::new("results/figure1");
    spec.datasets = vec![Dataset::Complete];
    spec.seeds = vec![1];
    let plan = expand(&spec).unwrap();
    adopt_finished_runs(&plan, &record, work.path(), false).unwrap();
    let run = work.path().join("results/figure1/kitchen-complete/supe-seed1");
    assert_eq!(std::fs::read_to_string(run.join("provenance.json")).unwrap(), provenance, "copied as is");

    let DoneWhen::SkillSteps { dir, steps } = &plan.step("pretrain-kitchen-complete-seed1").unwrap().done_when else {
        panic!("a pretraining step waits for skill steps")
    };
    let skills = work.path().join(dir).join("checkpoint.json");
    let checks = |weights: &str, at: u64| {
        write(&skills, &format!(r#"{{"step": {at}, "weights_sha256": "{weights}"}}"#));
        let c = check_adopted_weights(&plan, work.path()).unwrap();
        c.into_iter().map(|c| (c.step, c.check)).collect::<Vec<_>>()
    };
    let (supe, mosaud) =
        ("online-kitchen-complete-supe-seed1".to_string(), "online-kitchen-complete-mosaud-seed1".to_string());
    let unknown = (mosaud, WeightsCheck::RecordUnknown);
    assert_eq!(checks("aaaa1111", *steps), vec![(supe.clone(), WeightsCheck::Same), unknown.clone()]);
    assert_eq!(checks("aaaa1111", steps - 1000), vec![(supe.clone(), WeightsCheck::NotPrepared), unknown.clone()]);
    let differs = WeightsCheck::Differs { record: "aaaa1111".into(), here: "bbbb2222".into() };
    assert_eq!(checks("bbbb2222", *steps), vec![(supe.clone(), differs), unknown]);

    write(&skills, r#"{"step": 25000}"#);
    let e = check_adopted_weights(&plan, work.path()).unwrap_err().to_string();
    assert!(e.contains("checkpoint.json") && e.contains("weights_sha256"), "{e}");
}

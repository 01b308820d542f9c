//! `[planner.cem]`: profiles resolve to the documented values, explicit keys override them,
//! unknown keys and out-of-range values are rejected by name.

use mosaud_plan::{Cem, CemConfig, CemSection, MomentumOn, Output, PlanReward, Profile, Terminal};

fn parse(s: &str) -> CemConfig {
    toml::from_str(s).unwrap_or_else(|e| panic!("{s}: {e}"))
}

/// The reference's §9.1 constants, shared by every profile.
fn assert_reference_counts(c: &CemConfig) {
    assert_eq!(
        (c.skill_dim, c.horizon, c.policy_trajectories, c.samples, c.iterations, c.elites),
        (8, 5, 25, 512, 6, 64)
    );
    assert_eq!((c.temperature, c.min_std, c.max_std, c.sample_clip, c.momentum), (0.5, 0.05, 2.0, 0.999, 0.1));
    assert_eq!(c.candidates(), 537);
}

#[test]
fn profiles_resolve_to_the_documented_values() {
    let r = parse("");
    assert_eq!(r, CemConfig::default());
    assert_eq!(r, parse("profile = \"reference\""));
    assert_reference_counts(&r);
    assert_eq!(r.profile, Profile::Reference);
    assert_eq!((r.init_std, r.momentum_on, r.discount), (2.0, MomentumOn::Old, 1.0));
    assert_eq!(
        (r.terminal, r.reward, r.warm_start, r.output),
        (Terminal::MeanAll, PlanReward::Model, false, Output::EliteFirstStep)
    );

    let t = parse("profile = \"tdmpc\"");
    assert_reference_counts(&t);
    assert_eq!((t.init_std, t.momentum_on, t.discount), (2.0, MomentumOn::New, 0.99));
    assert_eq!(
        (t.terminal, t.reward, t.warm_start, t.output),
        (Terminal::MinTwo, PlanReward::Optimistic, true, Output::EliteFirstStep)
    );

    let p = parse("profile = \"paper\"");
    assert_reference_counts(&p);
    assert_eq!(p, CemConfig { profile: Profile::Paper, init_std: 1.0, output: Output::MeanSample, ..r.clone() });

    for c in [&r, &t, &p] {
        c.validate().unwrap();
        assert_eq!(c, &CemConfig::profile(c.profile));
    }
}

#[test]
fn explicit_keys_override_the_profile() {
    let c = parse("profile = \"tdmpc\"\nwarm_start = false\ndiscount = 1.0\nsamples = 256\noutput = \"mean_sample\"");
    assert_eq!(c.profile, Profile::Tdmpc);
    assert_eq!((c.warm_start, c.discount, c.samples, c.output), (false, 1.0, 256, Output::MeanSample));
    // The rest stays the profile's.
    assert_eq!((c.momentum_on, c.terminal, c.reward), (MomentumOn::New, Terminal::MinTwo, PlanReward::Optimistic));

    let c = parse("momentum_on = \"new\"\ninit_std = 1.0");
    assert_eq!(c, CemConfig { momentum_on: MomentumOn::New, init_std: 1.0, ..CemConfig::default() });

    // Written back, every key is explicit and reads as the same config.
    let text = toml::to_string(&c).unwrap();
    assert!(text.contains("momentum_on = \"new\"") && text.contains("profile = \"reference\""), "{text}");
    assert_eq!(parse(&text), c);
    let section: CemSection = toml::from_str("elites = 32").unwrap();
    assert_eq!(section.resolve().elites, 32);
}

#[test]
fn unknown_keys_and_values_are_named() {
    let e = toml::from_str::<CemConfig>("n_elites = 32").unwrap_err().to_string();
    assert!(e.contains("n_elites"), "{e}");
    let e = toml::from_str::<CemConfig>("profile = \"skimo\"").unwrap_err().to_string();
    assert!(e.contains("skimo") && e.contains("reference") && e.contains("tdmpc"), "{e}");
    let e = toml::from_str::<CemConfig>("terminal = \"min\"").unwrap_err().to_string();
    assert!(e.contains("min") && e.contains("mean_all") && e.contains("min_two"), "{e}");
    let e = toml::from_str::<CemConfig>("samples = -1").unwrap_err().to_string();
    assert!(e.contains("samples") || e.contains("-1"), "{e}");
}

#[test]
fn out_of_range_values_name_the_key_and_the_range() {
    let key = |c: CemConfig| c.validate().unwrap_err().key;
    let d = CemConfig::default;
    assert_eq!(key(CemConfig { horizon: 0, ..d() }), "planner.cem.horizon");
    assert_eq!(key(CemConfig { samples: 0, ..d() }), "planner.cem.samples");
    assert_eq!(key(CemConfig { iterations: 0, ..d() }), "planner.cem.iterations");
    assert_eq!(key(CemConfig { elites: 0, ..d() }), "planner.cem.elites");
    assert_eq!(key(CemConfig { skill_dim: 0, ..d() }), "planner.cem.skill_dim");
    assert_eq!(key(CemConfig { temperature: 0.0, ..d() }), "planner.cem.temperature");
    assert_eq!(key(CemConfig { init_std: f64::NAN, ..d() }), "planner.cem.init_std");
    assert_eq!(key(CemConfig { min_std: -0.1, ..d() }), "planner.cem.min_std");
    assert_eq!(key(CemConfig { max_std: 0.01, ..d() }), "planner.cem.max_std");
    assert_eq!(key(CemConfig { sample_clip: 1.0, ..d() }), "planner.cem.sample_clip");
    CemConfig { sample_clip: 1.0 - 1e-5, ..d() }.validate().unwrap();
    assert_eq!(key(CemConfig { momentum: 1.1, ..d() }), "planner.cem.momentum");
    assert_eq!(key(CemConfig { discount: 0.0, ..d() }), "planner.cem.discount");
    assert_eq!(key(CemConfig { output_noise_scale: -0.5, ..d() }), "planner.cem.output_noise_scale");
    assert_eq!(key(CemConfig { output_noise_scale: f64::INFINITY, ..d() }), "planner.cem.output_noise_scale");
    CemConfig { output_noise_scale: 0.0, ..d() }.validate().unwrap();

    let e = CemConfig { elites: 600, ..d() }.validate().unwrap_err().to_string();
    assert_eq!(e, "`planner.cem.elites` = 600: must be at most samples + policy_trajectories = 537");
    let e = CemConfig { discount: 1.5, ..d() }.validate().unwrap_err().to_string();
    assert!(e.contains("`planner.cem.discount` = 1.5") && e.contains("(0, 1]"), "{e}");
    // Elites may come from the policy trajectories alone.
    CemConfig { samples: 1, elites: 26, ..d() }.validate().unwrap();

    // The planner refuses an invalid config.
    let e = Cem::new(CemConfig { sample_clip: 0.0, ..d() }).unwrap_err();
    assert_eq!(e.key, "planner.cem.sample_clip");
}

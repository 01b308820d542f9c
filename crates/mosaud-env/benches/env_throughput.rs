//! Throughput of the kitchen env (issue 3 targets, numbers in `docs/benchmarks.md`):
//! - `step/raw_mujoco`: one env step of raw mujoco-rs stepping on the same model (ctrl set,
//!   40 `mj_step`, no observation, noise or task logic), vs `step/kitchen_env`: one
//!   `KitchenEnv::step` (D4RL control law, 40 substeps, noisy observation, task checks).
//!   Target: kitchen_env ≥ 0.95 × raw in steps/s.
//! - `eval/threads_N`: full 280-step evaluation episodes through [`evaluate`] on N threads.
//!   Target: 2 threads ≥ 1.8 × 1 thread in episodes/s.
//!
//! Both rollouts reset to the D4RL init state every 280 steps and apply the same kind of
//! random velocity actions, so the physics workload is the same. After criterion's report the
//! bench prints the ratios of the two pairs, measured in this same run.
//!
//! Run: `cargo bench -p mosaud-env --bench env_throughput`

use criterion::{BenchmarkId, Criterion, Throughput};
use mosaud_base::Env;
use mosaud_base::rng::{RandomStream, Xoshiro256};
use mosaud_env::control::servo_targets;
use mosaud_env::eval::EvalOptions;
use mosaud_env::layout::{INIT_QPOS, N_ROBOT};
use mosaud_env::{KitchenConfig, KitchenEnv, evaluate, load_shared_model};
use mujoco_rs::prelude::{MjData, MjModel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const EPISODE: usize = 280;
const EVAL_EPISODES: usize = 4;

/// CPU time of the whole process (all threads) in seconds, from /proc (Linux; 0 elsewhere):
/// shows how many cores a run actually got on a shared machine.
fn process_cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return 0.0 };
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(") ").map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0 // USER_HZ is 100 on Linux
}

/// On-CPU time of the calling thread in seconds (`/proc/thread-self/schedstat`, ns; Linux).
fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<f64>().ok()))
        .map_or(0.0, |ns| ns * 1e-9)
}

/// Raw vs KitchenEnv steps alternated in short blocks, so both see the same machine load
/// (criterion runs one benchmark after the other, which on a shared machine can differ).
/// Returns (raw wall, env wall, raw cpu, env cpu) seconds per step.
fn interleaved_step_times(model: &Arc<MjModel>, rounds: usize, block: usize) -> (f64, f64, f64, f64) {
    let mut raw = Raw::new(model.clone());
    let mut env = KitchenEnv::with_model(model.clone(), KitchenConfig::default()).unwrap();
    env.reset(0).unwrap();
    let (mut rng_raw, mut rng_env) = (Xoshiro256::seed_from_u64(2), Xoshiro256::seed_from_u64(2));
    let (mut wr, mut we, mut cr, mut ce) = (0.0, 0.0, 0.0, 0.0);
    let mut episode = 0;
    for _ in 0..rounds {
        let (c0, t0) = (thread_cpu_seconds(), Instant::now());
        for _ in 0..block {
            raw.step(&random_action(&mut rng_raw));
        }
        wr += t0.elapsed().as_secs_f64();
        cr += thread_cpu_seconds() - c0;
        let (c0, t0) = (thread_cpu_seconds(), Instant::now());
        for _ in 0..block {
            if env.step(&random_action(&mut rng_env)).unwrap().done() {
                episode += 1;
                env.reset(episode).unwrap();
            }
        }
        we += t0.elapsed().as_secs_f64();
        ce += thread_cpu_seconds() - c0;
    }
    let n = (rounds * block) as f64;
    (wr / n, we / n, cr / n, ce / n)
}

/// CPU seconds used by each eval benchmark, keyed by thread count.
static EVAL_CPU: Mutex<Vec<(usize, f64)>> = Mutex::new(Vec::new());

/// Total (iterations, time) per benchmark, over every call criterion makes (warm-up included),
/// for the ratio summary.
static TOTALS: Mutex<Vec<(String, u64, Duration)>> = Mutex::new(Vec::new());

fn record(name: &str, iters: u64, elapsed: Duration) {
    let mut t = TOTALS.lock().unwrap();
    match t.iter_mut().find(|(n, _, _)| n == name) {
        Some(entry) => {
            entry.1 += iters;
            entry.2 += elapsed;
        }
        None => t.push((name.to_string(), iters, elapsed)),
    }
}

fn per_iter(name: &str) -> f64 {
    let t = TOTALS.lock().unwrap();
    let (_, iters, d) = t.iter().find(|(n, _, _)| n == name).expect("benchmark ran");
    d.as_secs_f64() / *iters as f64
}

fn random_action(rng: &mut Xoshiro256) -> [f32; 9] {
    let mut a = [0f32; 9];
    for x in &mut a {
        *x = (0.5 * rng.next_signed()) as f32;
    }
    a
}

/// Raw mujoco-rs: the same model, same substeps and reset state, ctrl from the true qpos.
struct Raw {
    data: MjData<Arc<MjModel>>,
    ctrlrange: [[f64; 2]; N_ROBOT],
    t: usize,
}

impl Raw {
    fn new(model: Arc<MjModel>) -> Self {
        let mut ctrlrange = [[0.0; 2]; N_ROBOT];
        ctrlrange.copy_from_slice(model.actuator_ctrlrange());
        let mut raw = Self { data: MjData::new(model), ctrlrange, t: 0 };
        raw.reset();
        raw
    }
    fn reset(&mut self) {
        self.data.reset();
        self.data.qpos_mut().copy_from_slice(&INIT_QPOS);
        self.data.forward();
        self.t = 0;
    }
    fn step(&mut self, action: &[f32; 9]) {
        let mut ctrl = [0.0; N_ROBOT];
        servo_targets(action, &self.data.qpos()[..N_ROBOT], 0.08, &self.ctrlrange, &mut ctrl);
        self.data.ctrl_mut().copy_from_slice(&ctrl);
        for _ in 0..40 {
            self.data.step();
        }
        self.t += 1;
        if self.t == EPISODE {
            self.reset();
        }
    }
}

fn bench_step(c: &mut Criterion, model: &Arc<MjModel>) {
    let mut group = c.benchmark_group("step");
    group.throughput(Throughput::Elements(1));
    group.warm_up_time(Duration::from_secs(2));
    group.measurement_time(Duration::from_secs(8));

    let mut raw = Raw::new(model.clone());
    let mut rng = Xoshiro256::seed_from_u64(1);
    group.bench_function("raw_mujoco", |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                raw.step(&random_action(&mut rng));
            }
            let d = start.elapsed();
            record("raw", iters, d);
            d
        })
    });

    let mut env = KitchenEnv::with_model(model.clone(), KitchenConfig::default()).unwrap();
    env.reset(0).unwrap();
    let mut rng = Xoshiro256::seed_from_u64(1);
    let mut episode = 0;
    group.bench_function("kitchen_env", |b| {
        b.iter_custom(|iters| {
            let start = Instant::now();
            for _ in 0..iters {
                let s = env.step(&random_action(&mut rng)).unwrap();
                if s.done() {
                    episode += 1;
                    env.reset(episode).unwrap();
                }
            }
            let d = start.elapsed();
            record("env", iters, d);
            d
        })
    });
    group.finish();
}

fn bench_eval(c: &mut Criterion, model: &Arc<MjModel>) {
    let mut group = c.benchmark_group("eval");
    group.throughput(Throughput::Elements(EVAL_EPISODES as u64));
    group.sample_size(10);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(20));
    let cfg = KitchenConfig::default();
    let seeds: Vec<u64> = (0..EVAL_EPISODES as u64).collect();
    for threads in [1usize, 2] {
        group.bench_with_input(BenchmarkId::new("threads", threads), &threads, |b, &threads| {
            b.iter_custom(|iters| {
                let cpu0 = process_cpu_seconds();
                let start = Instant::now();
                for _ in 0..iters {
                    let r = evaluate(model, &cfg, &seeds, EvalOptions { threads }, || {
                        |seed| {
                            let mut rng = Xoshiro256::seed_from_u64(seed);
                            move |_obs: &[f32]| random_action(&mut rng).to_vec()
                        }
                    })
                    .unwrap();
                    assert!(r.iter().all(|e| e.steps == EPISODE));
                }
                let d = start.elapsed();
                record(&format!("eval{threads}"), iters, d);
                let mut cpu = EVAL_CPU.lock().unwrap();
                match cpu.iter_mut().find(|(t, _)| *t == threads) {
                    Some(e) => e.1 += process_cpu_seconds() - cpu0,
                    None => cpu.push((threads, process_cpu_seconds() - cpu0)),
                }
                d
            })
        });
    }
    group.finish();
}

fn main() {
    let model = load_shared_model().expect("run `cargo xtask setup` first");
    let mut c = Criterion::default().configure_from_args();
    bench_step(&mut c, &model);
    bench_eval(&mut c, &model);
    c.final_summary();

    let (raw, env) = (per_iter("raw"), per_iter("env"));
    let (iwr, iwe, icr, ice) = interleaved_step_times(&model, 40, 20);
    let (e1, e2) = (per_iter("eval1"), per_iter("eval2"));
    let eps = EVAL_EPISODES as f64;
    println!("\n== issue 3 summary (means over all timed iterations of this run, warm-up included) ==");
    println!("raw mujoco-rs : {:8.1} env steps/s ({:.3} ms/step)", 1.0 / raw, raw * 1e3);
    println!("KitchenEnv    : {:8.1} env steps/s ({:.3} ms/step)", 1.0 / env, env * 1e3);
    println!("ratio KitchenEnv/raw = {:.3} (target >= 0.95)", raw / env);
    println!(
        "interleaved (40 x 20 steps each): raw {:.3} ms, KitchenEnv {:.3} ms per step wall -> ratio {:.3}; \
         on-CPU {:.3} / {:.3} ms -> ratio {:.3}",
        iwr * 1e3,
        iwe * 1e3,
        iwr / iwe,
        icr * 1e3,
        ice * 1e3,
        icr / ice
    );
    println!("eval 1 thread : {:8.3} episodes/s", eps / e1);
    println!("eval 2 threads: {:8.3} episodes/s", eps / e2);
    println!("speed-up 2/1 threads = {:.3} (target >= 1.8)", e1 / e2);
    for (threads, cpu) in EVAL_CPU.lock().unwrap().iter() {
        let (iters, wall) = {
            let t = TOTALS.lock().unwrap();
            let (_, i, d) = t.iter().find(|(n, _, _)| *n == format!("eval{threads}")).unwrap().clone();
            (i as f64, d.as_secs_f64())
        };
        println!(
            "eval {threads} thread(s): cores actually used = CPU time / wall time = {:.2}; {:.3} episodes per CPU-second",
            cpu / wall,
            eps * iters / cpu
        );
    }
    println!("cpus available: {}", std::thread::available_parallelism().map_or(0, |n| n.get()));
}

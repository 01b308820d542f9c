//! Rendering the kitchen headless (Mesa's software renderer through EGL): a 20-frame render of
//! a generated kitchen-complete demo, a video file of it, and rendering beside a running env
//! leaving its trajectory bit for bit as it is. About a minute on 2 cores.

use mosaud_env::{KitchenConfig, KitchenEnv, KitchenTask, TaskMask, TaskSetName, load_shared_model};
use mosaud_render::{
    KitchenRenderer, Recorder, Rect, RenderOptions, dataset_states, shots_from_states, thin, write_video,
};
use mosaud_scripted::generate::{GenerateSpec, generate};

/// One scripted kitchen-complete demo (microwave first).
fn demo() -> mosaud_data::Dataset {
    let spec = GenerateSpec { episodes: Some(1), ..GenerateSpec::new(TaskSetName::Complete, 3) };
    generate(&spec, load_shared_model().unwrap(), &|| {}).unwrap().0
}

#[test]
fn a_dataset_episode_renders_moving_and_the_microwave_door_opens() {
    let ds = demo();
    let states = dataset_states(&ds, 0).unwrap();
    assert!(dataset_states(&ds, 1).unwrap_err().to_string().contains("has 1 episodes"));
    let opened = states
        .iter()
        .position(|q| TaskMask::satisfied_by(q).contains(KitchenTask::Microwave))
        .expect("the demo opens the microwave");
    // 20 frames from the first state to the one after the microwave's completion.
    let last = (opened + 1).min(states.len() - 1);
    let picks: Vec<usize> = (0..20).map(|k| (k * last + 9) / 19).collect();
    let options = RenderOptions { width: 240, height: 180, ..RenderOptions::default() };
    let mut r = KitchenRenderer::new(&options).unwrap();
    let frames: Vec<_> = picks.iter().map(|&i| r.render(&states[i], i).unwrap()).collect();
    assert_eq!(frames.len(), 20);
    for (f, &i) in frames.iter().zip(&picks) {
        assert_eq!((f.width, f.height, f.rgb.len()), (240, 180, 240 * 180 * 3));
        let v = f.variance(f.full());
        assert!(v > 300.0, "frame of row {i} looks blank: variance {v}");
    }
    for k in 1..20 {
        let arm = (0..7).map(|j| (states[picks[k]][j] - states[picks[k - 1]][j]).abs()).fold(0.0, f64::max);
        if arm > 1e-2 {
            let d = frames[k].mean_abs_diff(&frames[k - 1], frames[k].full());
            assert!(
                d > 0.05,
                "rows {} and {}: the arm moved {arm} rad but the frames differ by {d}",
                picks[k - 1],
                picks[k]
            );
        }
    }
    // The microwave handle's place in the first frame (door closed) after the completion.
    r.set_state(&states[0], 0).unwrap();
    let (hx, hy) = r.site_pixel("microhandle_site").expect("the handle is in front of the camera");
    assert!((0.0..240.0).contains(&hx) && (0.0..180.0).contains(&hy), "handle drawn at {hx}, {hy}");
    let door = Rect::around(hx, hy, 10, 240, 180);
    let changed = frames[19].mean_abs_diff(&frames[0], door);
    let far = Rect { x: 220, y: 160, w: 20, h: 20 };
    assert!(changed > 8.0, "the door region changed by {changed} only");
    assert!(frames[19].mean_abs_diff(&frames[0], far) < changed);

    // The same episode as a (short, every 10th state) GIF with captions.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("demo.gif");
    let shots = thin(shots_from_states("demo 0", &states[..=last], Some(4)), 10);
    let n = shots.len();
    let summary = write_video(&path, &options, &[shots], 10).unwrap();
    assert_eq!(summary.frames, n);
    let bytes = std::fs::read(&path).unwrap();
    assert!(bytes.starts_with(b"GIF89a") && summary.bytes == bytes.len() as u64);
    let e = write_video(&dir.path().join("demo.avi"), &options, &[vec![]], 1).unwrap_err().to_string();
    assert!(e.contains("nothing to encode"), "{e}");
}

#[test]
fn rendering_beside_an_episode_leaves_its_trajectory_as_it_is() {
    let model = load_shared_model().unwrap();
    let config = KitchenConfig { max_episode_steps: 30, ..KitchenConfig::named(TaskSetName::Complete) };
    let policy = |obs: &[f32]| (0..9).map(|j| (0.7 * (j as f32 + 1.0) * obs[0]).sin()).collect::<Vec<f32>>();
    let run = |render: bool| {
        let mut env = KitchenEnv::with_model(model.clone(), config.clone()).unwrap();
        let mut renderer = render
            .then(|| KitchenRenderer::new(&RenderOptions { width: 96, height: 72, ..Default::default() }).unwrap());
        let mut recorder = Recorder::new("seed 7", config.tasks.tasks(), Some(4));
        let mut frames = 0;
        let result = mosaud_env::run_episode_observed(&mut env, 7, policy, |env, step| {
            recorder.observe(env, step);
            if let Some(r) = renderer.as_mut() {
                r.render(env.data().qpos(), frames).unwrap();
                frames += 1;
            }
        })
        .unwrap();
        assert_eq!(env.elapsed_steps(), 30);
        (result, recorder.shots, frames)
    };
    let (plain, plain_shots, none) = run(false);
    let (rendered, rendered_shots, frames) = run(true);
    assert_eq!((none, frames), (0, 31));
    assert_eq!(plain, rendered);
    assert_eq!(plain_shots.len(), 31);
    for (a, b) in plain_shots.iter().zip(&rendered_shots) {
        let bits = |q: &[f64]| q.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.qpos), bits(&b.qpos), "step {}", a.caption.step);
    }
    assert_eq!(rendered_shots[5].caption.skill, Some(1));
    // A state of the wrong length is refused, not drawn.
    let mut r = KitchenRenderer::new(&RenderOptions { width: 32, height: 24, ..Default::default() }).unwrap();
    assert!(r.render(&[0.0; 29], 4).unwrap_err().to_string().contains("state 4"));
    let e = KitchenRenderer::new(&RenderOptions { camera: "nope".into(), ..Default::default() }).unwrap_err();
    assert!(e.to_string().contains("tasks") && e.to_string().contains("left_cap"), "{e}");
}

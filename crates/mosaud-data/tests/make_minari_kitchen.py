"""Writes `data/minari_kitchen_tiny.hdf5`: a Minari dataset file in the layout of Minari's
D4RL/kitchen/{complete,partial,mixed}-v2, recorded by `minari.DataCollector` over
gymnasium-robotics' FrankaKitchen-v1 itself, and `data/minari_kitchen_tiny.json`: the values the
Rust test checks the reader against.

Run from the repository root with the project venv (`pip install minari gymnasium-robotics`):

    .venv/bin/python crates/mosaud-data/tests/make_minari_kitchen.py

Three episodes with the complete/partial task set (microwave, kettle, light switch, slide
cabinet) and a 5-step limit: episode 0 takes two random actions, then the four objects are put
at their goals, so the third step pays 4 and terminates; episodes 1 and 2 take random actions
until they are truncated. Seeds are fixed, so the file is the same on every run with the same
library versions (printed below).

gymnasium-robotics 1.4.2 with the MuJoCo 3.17 bindings fails an assertion in
`mujoco_utils.get_joint_qpos`/`get_joint_qvel` (a joint type read as `np.int32` is compared
with `mjtJoint` members, `shared/docs/kitchen-env.md` §10); the two functions are replaced
here by copies that compare integers, in this process only.
"""

import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import gymnasium_robotics
import h5py
import minari
import mujoco
import numpy as np
from gymnasium_robotics.utils import mujoco_utils

HERE = Path(__file__).resolve().parent
OUT = HERE / "data" / "minari_kitchen_tiny.hdf5"
EXPECTED = HERE / "data" / "minari_kitchen_tiny.json"
TASKS = ["microwave", "kettle", "light switch", "slide cabinet"]
# gymnasium-robotics' OBS_ELEMENT_GOALS for those tasks, at their qpos indices.
GOAL_QPOS = {22: -0.75, 23: -0.23, 24: 0.75, 25: 1.62, 26: 0.99, 27: 0.0, 28: 0.0, 29: -0.06, 17: -0.69, 18: -0.05, 19: 0.37}


def _joint_slice(model, name, kind):
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    assert jid != -1, f"Joint with name '{name}' is not part of the model!"
    jtype = int(model.jnt_type[jid])
    if jtype == int(mujoco.mjtJoint.mjJNT_FREE):
        n = 7 if kind == "qpos" else 6
    elif jtype == int(mujoco.mjtJoint.mjJNT_BALL):
        n = 4 if kind == "qpos" else 3
    else:
        n = 1
    start = int(model.jnt_qposadr[jid] if kind == "qpos" else model.jnt_dofadr[jid])
    return slice(start, start + n)


def get_joint_qpos(model, data, name):
    return data.qpos[_joint_slice(model, name, "qpos")].copy()


def get_joint_qvel(model, data, name):
    return data.qvel[_joint_slice(model, name, "qvel")].copy()


mujoco_utils.get_joint_qpos = get_joint_qpos
mujoco_utils.get_joint_qvel = get_joint_qvel


def main():
    work = Path(tempfile.mkdtemp(prefix="minari-kitchen-"))
    os.environ["MINARI_DATASETS_PATH"] = str(work)
    gym.register_envs(gymnasium_robotics)
    env = gym.make("FrankaKitchen-v1", tasks_to_complete=TASKS, max_episode_steps=5)
    env = minari.DataCollector(env, record_infos=False, data_format="hdf5")
    env.action_space.seed(7)
    for episode, seed in enumerate([0, 1, 2]):
        env.reset(seed=seed)
        for step in range(5):
            if episode == 0 and step == 2:
                base = env.unwrapped
                for i, v in GOAL_QPOS.items():
                    base.data.qpos[i] = v
                mujoco.mj_forward(base.model, base.data)
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                break
    dataset = env.create_dataset(
        dataset_id="mosaud/kitchen-tiny-v0",
        algorithm_name="random actions; episode 0 teleports the objects to their goals",
        author="mosaud tests",
        code_permalink="crates/mosaud-data/tests/make_minari_kitchen.py",
        description="A tiny FrankaKitchen-v1 dataset in the layout of Minari's D4RL/kitchen v2.",
    )
    env.close()
    del dataset
    src = work / "mosaud" / "kitchen-tiny-v0" / "data" / "main_data.hdf5"
    for p in work.rglob("*"):
        print("  made", p.relative_to(work), p.stat().st_size if p.is_file() else "")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, OUT)

    expected = {"versions": {"minari": minari.__version__, "gymnasium_robotics": gymnasium_robotics.__version__, "mujoco": mujoco.__version__, "h5py": h5py.__version__}, "episodes": []}
    with h5py.File(OUT, "r") as f:
        def show(name, obj):
            kind = "group" if isinstance(obj, h5py.Group) else f"{obj.dtype} {obj.shape}"
            print(f"  {name}: {kind}")
        print(f"{OUT.name} ({OUT.stat().st_size} bytes):")
        f.visititems(show)
        for e in range(len([k for k in f.keys() if k.startswith("episode_")])):
            g = f[f"episode_{e}"]
            o = g["observations"]
            expected["episodes"].append({
                "observation": o["observation"][:].tolist(),
                "desired_goal": {t: o["desired_goal"][t][0].tolist() for t in o["desired_goal"]},
                "achieved_goal_last": {t: o["achieved_goal"][t][-1].tolist() for t in o["achieved_goal"]},
                "actions": g["actions"][:].tolist(),
                "rewards": g["rewards"][:].tolist(),
                "terminations": [bool(x) for x in g["terminations"][:]],
                "truncations": [bool(x) for x in g["truncations"][:]],
            })
    EXPECTED.write_text(json.dumps(expected, indent=1) + "\n")
    for e, ep in enumerate(expected["episodes"]):
        print(f"episode {e}: {len(ep['actions'])} steps, rewards {ep['rewards']}, terminations {ep['terminations']}, truncations {ep['truncations']}")
    print("versions:", expected["versions"])
    shutil.rmtree(work)


if __name__ == "__main__":
    sys.exit(main())

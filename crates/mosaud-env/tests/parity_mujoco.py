"""Reference rollout for the Rust parity test (crates/mosaud-env/tests/kitchen_env/parity.rs).

Runs D4RL's kitchen control law with observation noise off on the kitchen MJCF through the
official MuJoCo Python bindings, transcribed independently from shared/docs/kitchen-env.md
(init_qpos §6, velocity->position mapping and pos_bound §5), and writes qpos after every env
step as raw little-endian float64 (steps x 30) so the comparison is exact.

usage: python parity_mujoco.py MODEL_XML ACTIONS_TXT OUT_BIN [BASE_BIN]
  ACTIONS_TXT: one env step per line, 9 whitespace-separated decimal floats.
  BASE_BIN: optional raw little-endian float64 (steps x 9): the noisy robot qpos of the
    observation before each step, used as the servo base instead of the true qpos. This
    checks D4RL's "ctrl from the most recent noisy observation" with noise on.
"""
import sys

import mujoco
import numpy as np

INIT_QPOS = np.array([
    1.48388023e-01, -1.76848573e+00, 1.84390296e+00, -2.47685760e+00, 2.60252026e-01,
    7.12533105e-01, 1.59515394e+00, 4.79267505e-02, 3.71350919e-02, -2.66279850e-04,
    -5.18043486e-05, 3.12877220e-05, -4.51199853e-05, -3.90842156e-06, -4.22629655e-05,
    6.28065475e-05, 4.04984708e-05, 4.62730939e-04, -2.26906415e-04, -4.65501369e-04,
    -6.44129196e-03, -1.77048263e-03, 1.08009684e-03, -2.69397440e-01, 3.50383255e-01,
    1.61944683e+00, 1.00618764e+00, 4.06395120e-03, -6.62095997e-03, -2.68278933e-04,
])
POS_BOUND = np.array([
    [-2.9, 2.9], [-1.8, 1.8], [-2.9, 2.9], [-3.1, 0.0], [-2.9, 2.9],
    [0.0, 3.8], [-2.9, 2.9], [0.0, 0.04], [0.0, 0.04],
])
FRAME_SKIP = 40
ACT_MID, ACT_AMP, VEL_BOUND = 0.0, 2.0, 10.0


def main(xml, actions_path, out_path, base_path=None):
    assert mujoco.__version__ == "3.17.0", mujoco.__version__
    model = mujoco.MjModel.from_xml_path(xml)
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    data.qpos[:] = INIT_QPOS
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    step_duration = FRAME_SKIP * model.opt.timestep
    actions = np.loadtxt(actions_path, dtype=np.float64, ndmin=2)
    out = np.empty((len(actions), model.nq), dtype="<f8")
    last_qpos = data.qpos[:9].copy()  # noise off: the "noisy" observation is the true qpos
    bases = None
    if base_path is not None:
        bases = np.fromfile(base_path, dtype="<f8").reshape(len(actions), 9)
    for t, a in enumerate(actions):
        if bases is not None:
            last_qpos = bases[t]
        a = np.clip(a, -1.0, 1.0)
        vel = np.clip(ACT_MID + a * ACT_AMP, -VEL_BOUND, VEL_BOUND)
        ctrl = np.clip(last_qpos + vel * step_duration, POS_BOUND[:, 0], POS_BOUND[:, 1])
        data.ctrl[:] = ctrl  # MuJoCo clamps to the actuator ctrlrange itself
        for _ in range(FRAME_SKIP):
            mujoco.mj_step(model, data)
        out[t] = data.qpos
        last_qpos = data.qpos[:9].copy()
    out.tofile(out_path)


if __name__ == "__main__":
    main(*sys.argv[1:5])

"""Writes the h5py-made seed files of `fuzz_reader.rs` into `data/`:

- `d4rl_h5py_gzip.hdf5`: D4RL's flat layout as D4RL's own script writes it (gzip, no
  `episode_ends`), with numpy-bool `timeouts`;
- `d4rl_h5py_raw.hdf5`: the same, uncompressed (contiguous storage), plus `episode_ends`.

h5py writes the oldest file format by default (superblock 0, version-1 object headers, no
checksums), as the original D4RL files are: there a flipped bit in a header is not caught by a
checksum, so these seeds reach the reader's own checks. 20 rows in 3 episodes with plausible
kitchen values (every joint inside its range, actions inside [-1, 1]).

    .venv/bin/python crates/mosaud-data/tests/make_fuzz_seeds.py
"""

from pathlib import Path

import h5py
import numpy as np

HERE = Path(__file__).resolve().parent
# `kitchen-env.md` §3: the physical range of each qpos entry (the kettle's free joint: the
# observation space), as in `mosaud_data::plausibility::QPOS_RANGES`.
RANGES = [(-2.8973, 2.8973), (-1.7628, 1.7628), (-2.8973, 2.8973), (-3.0718, -0.4), (-2.8973, 2.8973),
          (-1.6573, 2.1127), (-2.8973, 2.8973), (0.0, 0.04), (0.0, 0.04)] + [(-1.57, 0.0), (-0.009, 0.0)] * 4 + [
          (-0.7, 0.0), (-0.05, 0.0), (0.0, 0.44), (-1.57, 0.0), (0.0, 1.57), (-2.094, 0.0)] + [(-8.0, 8.0)] * 3 + [(-1.0, 1.0)] * 4
GOAL = {17: -0.69, 18: -0.05, 19: 0.37, 22: -0.75, 23: -0.23, 24: 0.75, 25: 1.62, 26: 0.99, 29: -0.06}


def rows(n):
    rng = np.random.default_rng(18)
    lo, hi = np.array(RANGES, np.float64).T
    qpos = (lo + hi) / 2 + 0.02 * np.minimum(hi - lo, 1.0) * rng.uniform(-1, 1, (n, 30))
    goal = np.zeros((n, 30))
    for i, v in GOAL.items():
        goal[:, i] = v
    obs = np.concatenate([qpos, goal], axis=1).astype(np.float32)
    act = rng.uniform(-0.9, 0.9, (n, 9)).astype(np.float32)
    return obs, act


def main():
    n, ends = 20, [7, 12, 20]
    obs, act = rows(n)
    term = np.zeros(n, np.float32)
    term[[e - 1 for e in ends]] = 1
    tout = np.zeros(n, bool)
    tout[3] = True
    for name, gzip in [("d4rl_h5py_gzip.hdf5", True), ("d4rl_h5py_raw.hdf5", False)]:
        kw = {"compression": "gzip", "chunks": True} if gzip else {}
        with h5py.File(HERE / "data" / name, "w") as f:
            f.create_dataset("observations", data=obs, **kw)
            f.create_dataset("actions", data=act, **kw)
            f.create_dataset("rewards", data=(np.arange(n) % 5).astype(np.float32), **kw)
            f.create_dataset("terminals", data=term, **kw)
            f.create_dataset("timeouts", data=tout, **kw)
            f.create_dataset("infos", data=np.zeros(n, np.int64), **kw)
            if not gzip:
                f.create_dataset("episode_ends", data=np.array(ends, np.int64))
        print(name, (HERE / "data" / name).stat().st_size, "bytes")


if __name__ == "__main__":
    main()

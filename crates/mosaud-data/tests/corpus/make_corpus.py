"""Writes the regression files of `fuzz_reader.rs` (`corpus_cases_are_refused_with_their_error`):
each is a case that found a bug in the dataset reader, rebuilt from the h5py seeds in
`../data/` (made by `../make_fuzz_seeds.py`). `expected.txt` holds what each error must say;
`docs/reliability.md` tells the bug each one found.

    .venv/bin/python crates/mosaud-data/tests/corpus/make_corpus.py
"""

import shutil
import struct
from pathlib import Path

import h5py
import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "data"


def patch_dims(src, dst, rows, width, new_rows):
    b = bytearray((DATA / src).read_bytes())
    pat = struct.pack("<QQ", rows, width)
    n = 0
    i = b.find(pat)
    while i >= 0:
        b[i:i + 8] = struct.pack("<Q", new_rows)
        n += 1
        i = b.find(pat, i + 1)
    assert n > 0, src
    (HERE / dst).write_bytes(bytes(b))


def rewrite(dst, edit):
    shutil.copyfile(DATA / "d4rl_h5py_raw.hdf5", HERE / dst)
    with h5py.File(HERE / dst, "r+") as f:
        edit(f)


def main():
    # A flipped size field in a gzip (chunked) file: the decoder reserved the declared size.
    patch_dims("d4rl_h5py_gzip.hdf5", "gzip_dims_1e6.hdf5", 20, 60, 1_000_000)
    patch_dims("d4rl_h5py_gzip.hdf5", "gzip_dims_1e8.hdf5", 20, 60, 100_000_000)

    def nan(f):
        f["observations"][5, 3] = np.nan
    rewrite("nan_observation.hdf5", nan)

    def float_ends(f):
        del f["episode_ends"]
        f["episode_ends"] = np.array([2.5, 12.0, 20.0])
    rewrite("float_episode_ends.hdf5", float_ends)

    def wide_enum(f):
        del f["terminals"]
        t = np.zeros(20, np.int32)
        t[[6, 11, 19]] = 1
        f.create_dataset("terminals", data=t, dtype=h5py.enum_dtype({"FALSE": 0, "TRUE": 1}, basetype="i4"))
    rewrite("flags_i32_enum.hdf5", wide_enum)

    # One bit flipped in the stored bytes of an action: its exponent's top bit.
    b = bytearray((DATA / "d4rl_h5py_raw.hdf5").read_bytes())
    with h5py.File(DATA / "d4rl_h5py_raw.hdf5", "r") as f:
        v = f["actions"][3, 4]
    i = b.find(struct.pack("<f", v))
    assert i >= 0
    b[i + 3] ^= 0x40
    (HERE / "action_exponent_flip.hdf5").write_bytes(bytes(b))
    print("action", v, "->", struct.unpack("<f", bytes(b[i:i + 4]))[0])


if __name__ == "__main__":
    main()

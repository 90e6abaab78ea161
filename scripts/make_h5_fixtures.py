#!/usr/bin/env python3
"""Writes the committed HDF5 fixtures under tests/fixtures/h5/ with h5py, i.e.
with a writer other than the project's own, so the C++ reader is tested on
files "other tools" produce (BRIEF §2).

    /usr/bin/python3 scripts/make_h5_fixtures.py   # needs python3-h5py (apt)

good/  files that must load: variable- and fixed-length string attributes,
       float64 datasets, other chunkings and filters, extra keys, arbitrary
       episode names, optional fields absent, the grasp scenario.
bad/   a corpus of deliberately broken files, each listed in bad/EXPECTED.tsv
       with the substring its error message must contain.
Development-time only: the production reader never depends on Python.
"""
import os
import shutil
import sys

try:
    import h5py
    import numpy as np
except ImportError:
    sys.exit("make_h5_fixtures.py: needs h5py and numpy (apt-get install python3-h5py); "
             "run it with /usr/bin/python3, not the pyenv python")

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures", "h5")
GOOD = os.path.join(ROOT, "good")
BAD = os.path.join(ROOT, "bad")
T = 8
K = 3


def fixed(s):
    return np.bytes_(s)  # fixed-length string attribute


def root_attrs(f, scenario="pick_place", fixed_strings=False, **over):
    conv = fixed if fixed_strings else (lambda s: s)
    f.attrs["schema"] = conv(over.pop("schema", "teleintent.episodes"))
    f.attrs["schema_version"] = over.pop("schema_version", np.int64(1))
    f.attrs["scenario"] = conv(over.pop("scenario", scenario))
    f.attrs["rate_hz"] = over.pop("rate_hz", 60.0)
    f.attrs["generator"] = conv(over.pop("generator", "h5py fixture writer"))
    for k, v in over.items():
        f.attrs[k] = v


def pick_place_episode(g, dtype="f4", fixed_strings=False, optional=True, chunks=None, **kw):
    conv = fixed if fixed_strings else (lambda s: s)
    t = np.arange(T) / 60.0
    g.attrs["num_samples"] = kw.pop("num_samples", np.int64(T))
    g.attrs["target"] = kw.pop("target", np.int64(1))
    g.attrs["group"] = conv(kw.pop("group", "direct"))
    g.attrs["complete"] = kw.pop("complete", np.int64(1))
    if optional:
        g.attrs["initial_target"] = np.int64(1)
        g.attrs["switch_step"] = np.int64(-1)

    def ds(name, data, dt=dtype):
        g.create_dataset(name, data=np.asarray(data, dtype=dt), chunks=chunks if np.ndim(data) else None,
                         compression="gzip" if chunks else None, track_times=False)

    pos = np.stack([np.linspace(0, 0.05, T), np.full(T, 0.2), np.linspace(0, -0.1, T)], 1)
    ds("time", t, "f8")
    ds("hand/position", pos)
    ds("hand/velocity", np.gradient(pos, axis=0) * 60)
    ds("hand/palm_normal", np.tile([0.0, -1.0, 0.0], (T, 1)))
    ds("hand/yaw", np.zeros(T))
    ds("hand/grab", np.clip(np.linspace(-0.5, 1.2, T), 0, 1))
    if optional:
        g.create_dataset("hand/tracked", data=np.ones(T, dtype="u1"), track_times=False)
    eff = np.stack([np.linspace(0, 0.1, T), np.linspace(0, 0.5, T), np.full(T, 0.1)], 1)
    ds("effector/position", eff)
    ds("effector/yaw", np.zeros(T))
    ds("scene/objects", [[-0.2, 0.55, 0, 0.03, 0.1], [0.0, 0.55, 0, 0.03, 0.1], [0.2, 0.55, 0, 0.03, 0.1]])
    ds("scene/obstacles", np.zeros((0, 5)))
    ds("scene/start", [0, 0, 0.1])
    ds("scene/goal", [0.3, 0.1, 0])
    ds("scene/line", [[-0.35, 0.55, 0.1], [0.35, 0.55, 0.1]])
    if optional:
        g.create_dataset("label/grab_step", data=np.int64(4), track_times=False)
        g.create_dataset("label/release_step", data=np.int64(-1), track_times=False)


def grasp_episode(g, seg=2, with_direction=True, H=12, W=12):
    t = np.arange(T) / 60.0
    g.attrs["num_samples"] = np.int64(T)
    g.attrs["target"] = np.int64(1)
    g.attrs["group"] = "obj1_top"
    g.attrs["complete"] = np.int64(1)
    g.attrs["grasp_type"] = "top"
    f4 = lambda name, d: g.create_dataset(name, data=np.asarray(d, "f4"), track_times=False)
    pos = np.stack([np.linspace(0, 0.05, T), np.full(T, 0.2), np.linspace(0, -0.1, T)], 1)
    f4("time", t)  # float32 time is legal too
    f4("hand/position", pos)
    f4("hand/velocity", np.gradient(pos, axis=0) * 60)
    f4("hand/palm_normal", np.tile([0.0, -1.0, 0.0], (T, 1)))
    f4("hand/yaw", np.zeros(T))
    f4("hand/grab", np.linspace(0, 1, T))
    if with_direction:
        f4("hand/direction", np.tile([0.0, 0.0, -1.0], (T, 1)))
    f4("effector/position", np.stack([np.zeros(T), np.linspace(0, 0.4, T), np.linspace(0.3, 0.1, T)], 1))
    f4("effector/yaw", np.zeros(T))
    f4("scene/objects", [[-0.2, 0.5, 0, 0.03, 0.1], [0.0, 0.5, 0, 0.03, 0.12], [0.2, 0.45, 0, 0.025, 0.1],
                         [0.1, 0.65, 0, 0.035, 0.14]])
    f4("scene/obstacles", np.zeros((0, 5)))
    f4("scene/start", [0, 0, 0.3])
    f4("scene/goal", [0.0, 0.5, 0.12])
    rng = np.random.default_rng(7)
    depth = rng.integers(400, 1200, size=(T, H, W), dtype=np.uint16)
    depth[:, 0, :] = 0
    g.create_dataset("depth", data=depth, chunks=(1, H, W), compression="gzip", track_times=False)
    mask = (depth > 800).astype("u1")
    g.create_dataset("mask", data=mask, chunks=(2, H, W), compression="gzip", track_times=False)
    f4("camera/K", [[W / 2, 0, W / 2], [0, W / 2, H / 2], [0, 0, 1]])
    f4("camera/T_world_cam", np.eye(4))
    f4("label/contact_point", [0.0, 0.5, 0.12])
    f4("label/contact_pixel", [6.0, 5.5])
    f4("label/palm_normal", [0.0, 0.0, -1.0])
    g.create_dataset("label/segment", data=np.int64(seg), track_times=False)
    g.create_dataset("label/contact_step", data=np.int64(T - 2), track_times=False)


def vlen_strings(values):
    return np.array(values, dtype=h5py.string_dtype())


def write_good():
    os.makedirs(GOOD, exist_ok=True)
    # 1. h5py defaults: variable-length UTF-8 strings, float32, arbitrary names, splits.
    with h5py.File(os.path.join(GOOD, "pp_vlen_float32.h5"), "w", track_order=False) as f:
        root_attrs(f)
        names = ["subject03_trial-7", "ép 2 (retry)", "zz last"]
        for n in names:
            pick_place_episode(f.create_group("episodes/" + n))
        f.create_dataset("splits/train", data=vlen_strings(names[:1]))
        f.create_dataset("splits/val", data=vlen_strings(names[1:2]))
        f.create_dataset("splits/test", data=vlen_strings(names[2:]))
    # 2. fixed-length strings, float64 datasets, gzip chunks of another shape,
    #    extra keys and attributes, optional fields absent, int rate, newer minor.
    with h5py.File(os.path.join(GOOD, "pp_fixed_float64_extra.h5"), "w") as f:
        root_attrs(f, fixed_strings=True, rate_hz=np.int64(60), schema_minor=np.int64(3), lab=fixed("somewhere"))
        g = f.create_group("episodes/0")
        pick_place_episode(g, dtype="f8", fixed_strings=True, optional=False, chunks=True,
                           num_samples=np.int32(T))
        g.create_dataset("hand/fingers", data=np.zeros((T, 5, 3)))  # extra dataset (newer minor)
        g.attrs["operator"] = "anonymous"
        f.create_dataset("notes", data=vlen_strings(["extra root dataset"]))
        f["splits/test"] = np.array([b"0"], dtype="S8")  # fixed-length split names
    # 3. grasp scenario.
    with h5py.File(os.path.join(GOOD, "grasp_small.h5"), "w") as f:
        root_attrs(f, scenario="grasp")
        grasp_episode(f.create_group("episodes/g0"))
        grasp_episode(f.create_group("episodes/g1"), seg=7, with_direction=False)


EXPECTED = []


def bad(name, expect, mutate=None, scenario="pick_place", raw=None):
    path = os.path.join(BAD, name)
    if raw is not None:
        with open(path, "wb") as fh:
            fh.write(raw)
    else:
        with h5py.File(path, "w") as f:
            root_attrs(f, scenario=scenario)
            g = f.create_group("episodes/ep_a")
            (grasp_episode if scenario == "grasp" else pick_place_episode)(g)
            if mutate:
                mutate(f, g)
    EXPECTED.append((name, expect))


def replace(g, name, data):
    del g[name]
    g.create_dataset(name, data=data)


def write_bad():
    if os.path.isdir(BAD):
        shutil.rmtree(BAD)
    os.makedirs(BAD)
    good = open(os.path.join(GOOD, "pp_vlen_float32.h5"), "rb").read()
    bad("empty.h5", "empty file", raw=b"")
    bad("not_hdf5.h5", "not an HDF5 file", raw=b"time,x,y\n0,1,2\n")
    bad("truncated.h5", "truncated or corrupt", raw=good[: len(good) // 2])
    bad("missing_schema_attr.h5", "attribute 'schema': missing attribute", lambda f, g: f.attrs.__delitem__("schema"))
    bad("foreign_schema.h5", "schema 'acme.trajectories' is not teleintent.episodes",
        lambda f, g: f.attrs.__setitem__("schema", "acme.trajectories"))
    bad("newer_major.h5", "schema_version 2 is newer than this reader supports",
        lambda f, g: f.attrs.__setitem__("schema_version", np.int64(2)))
    bad("unknown_scenario.h5", "attribute 'scenario': expected pick_place or grasp",
        lambda f, g: f.attrs.__setitem__("scenario", "juggling"))
    bad("no_episodes_group.h5", "missing group '/episodes'", lambda f, g: f.__delitem__("episodes"))
    bad("missing_dataset.h5", "dataset 'hand/velocity': missing dataset", lambda f, g: g.__delitem__("hand/velocity"))
    bad("wrong_dtype_class.h5", "dataset 'hand/position': expected float32 or float64, got integer",
        lambda f, g: replace(g, "hand/position", np.zeros((T, 3), dtype="i4")))
    bad("string_where_float.h5", "dataset 'time': expected float32 or float64, got string",
        lambda f, g: replace(g, "time", vlen_strings([str(i) for i in range(T)])))
    bad("wrong_shape.h5", "dataset 'hand/position': expected shape (8, 3), got (8, 2)",
        lambda f, g: replace(g, "hand/position", np.zeros((T, 2), dtype="f4")))
    bad("length_mismatch.h5", "dataset 'hand/grab': length 7 disagrees with num_samples 8",
        lambda f, g: replace(g, "hand/grab", np.zeros(T - 1, dtype="f4")))
    bad("nan_value.h5", "dataset 'hand/velocity': non-finite value",
        lambda f, g: g["hand/velocity"].__setitem__((3, 1), np.nan))
    bad("inf_value.h5", "dataset 'effector/position': non-finite value",
        lambda f, g: g["effector/position"].__setitem__((2, 0), np.inf))
    bad("time_not_increasing.h5", "dataset 'time': time not strictly increasing at sample 5",
        lambda f, g: g["time"].__setitem__(5, g["time"][4]))
    bad("incomplete.h5", "episode is incomplete (complete=0)", lambda f, g: g.attrs.__setitem__("complete", np.int64(0)))
    bad("target_out_of_range.h5", "attribute 'target': target 3 outside [0,3)",
        lambda f, g: g.attrs.__setitem__("target", np.int64(3)))
    bad("num_samples_string.h5", "attribute 'num_samples': expected an integer, got string",
        lambda f, g: g.attrs.__setitem__("num_samples", "eight"))
    bad("grab_out_of_range.h5", "dataset 'hand/grab': value 1.5 at sample 6 outside [0,1]",
        lambda f, g: g["hand/grab"].__setitem__(6, 1.5))
    bad("tracked_not_binary.h5", "dataset 'hand/tracked': value 2 at sample 1 is not 0 or 1",
        lambda f, g: g["hand/tracked"].__setitem__(1, 2))
    bad("missing_line.h5", "dataset 'scene/line': missing dataset", lambda f, g: g.__delitem__("scene/line"))
    bad("objects_wrong_columns.h5", "dataset 'scene/objects': expected shape (*, 5), got (3, 4)",
        lambda f, g: replace(g, "scene/objects", np.zeros((3, 4), dtype="f4")))

    def split_unknown(f, g):
        f.create_dataset("splits/test", data=vlen_strings(["ep_a", "ep_missing"]))
    bad("split_unknown_episode.h5", "dataset 'splits/test': names unknown episode 'ep_missing'", split_unknown)
    bad("grasp_missing_depth.h5", "dataset 'depth': missing dataset", lambda f, g: g.__delitem__("depth"),
        scenario="grasp")
    bad("grasp_bad_segment.h5", "dataset 'label/segment': segment 8 outside [0,8)",
        lambda f, g: replace(g, "label/segment", np.int64(8)), scenario="grasp")
    bad("grasp_depth_float.h5", "dataset 'depth': expected uint16, got float",
        lambda f, g: replace(g, "depth", np.zeros((T, 12, 12), dtype="f4")), scenario="grasp")
    bad("grasp_mask_shape.h5", "dataset 'mask': expected shape (8, 12, 12), got (8, 10, 12)",
        lambda f, g: replace(g, "mask", np.zeros((T, 10, 12), dtype="u1")), scenario="grasp")
    with open(os.path.join(BAD, "EXPECTED.tsv"), "w") as fh:
        fh.write("# file\tsubstring the reader's one-line error must contain (also: the file name)\n")
        for name, expect in EXPECTED:
            fh.write(f"{name}\t{expect}\n")


if __name__ == "__main__":
    write_good()
    write_bad()
    print(f"wrote {len(os.listdir(GOOD))} good and {len(EXPECTED)} bad fixtures under {os.path.normpath(ROOT)}")

#!/usr/bin/env python3
"""Merges schema-v1 episode files of one scenario into one file (docs/transfer.md:
training over several camera poses, each simulated into its own file).

    /usr/bin/python3 scripts/merge_episode_files.py OUT.h5 IN1.h5 IN2.h5 ...

Episode i of input k becomes /episodes/c<k>_<name> (k from 0, in argument order),
every dataset and attribute copied as is; /splits/{train,val,test} are the
inputs' splits with the same renaming, concatenated. The root attributes are
the first input's. Refused, exit 2, one line: fewer than two inputs, an input
that is not schema v1, inputs of different scenarios or rates, OUT among the
inputs. OUT is written to OUT.tmp-<pid> and renamed when complete; HDF5 object
time tracking is off, so the same inputs give the same bytes.
Development-time only (needs python3-h5py and numpy: scripts/setup.sh --bench).
"""
import os
import sys

try:
    import h5py
    import numpy as np
except ImportError as exc:
    sys.exit("merge_episode_files.py needs numpy and h5py: run it with /usr/bin/python3 (%s)" % exc)

SPLITS = ("train", "val", "test")


def refuse(text):
    print("merge_episode_files: " + text, file=sys.stderr)
    sys.exit(2)


def text(value):
    return value.decode() if isinstance(value, bytes) else str(value)


def check_inputs(out, inputs):
    if len(inputs) < 2:
        refuse("expected OUT.h5 and at least two input files")
    if os.path.abspath(out) in {os.path.abspath(p) for p in inputs}:
        refuse("%s: the output is also an input" % out)
    first = None
    for path in inputs:
        try:
            with h5py.File(path, "r") as f:
                a = f.attrs
                if text(a.get("schema", "")) != "teleintent.episodes" or int(a.get("schema_version", 0)) != 1:
                    refuse("%s: expected a teleintent.episodes schema v1 file" % path)
                if "scenario" not in a or "rate_hz" not in a:
                    refuse("%s: expected root attributes scenario and rate_hz (schema v1)" % path)
                key = (text(a["scenario"]), float(a["rate_hz"]))
        except OSError as exc:
            refuse("%s: cannot be read as HDF5 (%s)" % (path, exc))
        if first is None:
            first = (path, key)
        elif key != first[1]:
            refuse("%s: scenario %s at %g Hz, but %s is %s at %g Hz" % (path, key[0], key[1], first[0], *first[1]))


def new_group(parent, name):
    """A group without object time stamps (h5py's create_group has no such option)."""
    gcpl = h5py.h5p.create(h5py.h5p.GROUP_CREATE)
    gcpl.set_obj_track_times(False)
    return h5py.Group(h5py.h5g.create(parent.id, name.encode(), gcpl=gcpl))


def copy_group(src, dst, name):
    """Copies group src to dst/name, attributes and datasets as stored, without time stamps."""
    g = new_group(dst, name)
    for k, v in src.attrs.items():
        g.attrs[k] = v
    for k, item in src.items():
        if isinstance(item, h5py.Group):
            copy_group(item, g, k)
        else:
            g.create_dataset(k, data=item[()], dtype=item.dtype, chunks=item.chunks,
                             compression=item.compression, compression_opts=item.compression_opts,
                             track_times=False)


def merge(out, inputs):
    tmp = "%s.tmp-%d" % (out, os.getpid())
    try:
        with h5py.File(tmp, "w", track_order=False) as fo:
            splits = {s: [] for s in SPLITS}
            for k, path in enumerate(inputs):
                with h5py.File(path, "r") as fi:
                    if k == 0:
                        for a, v in fi.attrs.items():
                            fo.attrs[a] = v
                        episodes = new_group(fo, "episodes")
                    for name in sorted(fi["episodes"]):
                        copy_group(fi["episodes"][name], episodes, "c%d_%s" % (k, name))
                    for s in SPLITS:
                        if "splits/" + s in fi:
                            splits[s] += ["c%d_%s" % (k, text(n)) for n in fi["splits/" + s][()]]
            sg = new_group(fo, "splits")
            for s in SPLITS:
                sg.create_dataset(s, data=np.array(splits[s], dtype=object), dtype=h5py.string_dtype(),
                                  track_times=False)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def main():
    if len(sys.argv) < 2:
        refuse("usage: merge_episode_files.py OUT.h5 IN1.h5 IN2.h5 ...")
    out, inputs = sys.argv[1], sys.argv[2:]
    check_inputs(out, inputs)
    merge(out, inputs)
    print("merge_episode_files: %s (%d inputs)" % (out, len(inputs)))


if __name__ == "__main__":
    main()

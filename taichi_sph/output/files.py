"""Everything a run writes: the generated case, particle dumps, the resolved scene and
summary.json. Every file is written atomically (temporary name in the same folder, fsync, rename),
so a run killed at any moment leaves only complete files.

Output folder (a contract read by external checks):
    OUT/summary.json, OUT/scene.xml, OUT/particles/particles_000123.h5, OUT/slices/NAME.h5,
    OUT/checkpoint/ (written by checkpoint.py)
Generated case (`python -m taichi_sph generate`): CASE/scene.xml (resolved), CASE/particles.h5
(initial particles per body), CASE/case.json (metadata).
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

PARTICLE_FIELDS = ("position", "velocity", "mass", "density", "pressure", "internal_energy",
                   "deviatoric_stress", "plastic_strain", "temperature", "failed", "body", "id",
                   "process", "beta", "damage", "smoothing_length", "plastic_work")


def atomic_write(path, write):
    """Call write(temporary_path), then move the finished file to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    umask = os.umask(0)  # mkstemp makes the file 0600: give it the usual umask's permissions
    os.umask(umask)
    os.chmod(temporary, 0o666 & ~umask)
    try:
        write(temporary)
        with open(temporary, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def write_text(path, text: str):
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def write_bytes(path, data: bytes):
    atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


def write_json(path, data):
    write_text(path, json.dumps(data, indent=2, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value)}")


def write_particles(path, state: dict, time: float, step: int, body_names):
    """Particle dump with the contract's datasets; `state` as Simulation.read_state() gives it."""
    def fields():
        for name in PARTICLE_FIELDS:
            if name == "process" and "process" not in state:
                yield name, np.zeros(len(state["id"]), dtype=np.int32)
            else:
                yield name, state[name]
    write_particle_fields(path, fields(), time, step, body_names)


def write_particle_fields(path, fields, time: float, step: int, body_names):
    """Particle dump from (name, array) pairs of every name of PARTICLE_FIELDS, written as they
    come (Simulation.collect gives them one at a time)."""
    def write(tmp):
        with h5py.File(tmp, "w") as f:
            for name, data in fields:
                if name == "failed":
                    data = np.asarray(data).astype(np.uint8)
                elif name in ("body", "id", "process"):
                    data = np.asarray(data).astype(np.int32)
                f.create_dataset(name, data=data)
            f.attrs["time"] = float(time)
            f.attrs["step"] = int(step)
            f.attrs["body_names"] = np.array(body_names, dtype=h5py.string_dtype())
            f.attrs["deviatoric_stress_order"] = "xx yy zz xy yz xz"
    atomic_write(path, write)


def read_particles(path, names=PARTICLE_FIELDS):
    """Datasets `names` of a particle dump and its attributes (time, step, body_names).
    Raises InputError naming the file when it cannot be read."""
    from taichi_sph.errors import InputError
    try:
        with h5py.File(path, "r") as f:
            data = {name: f[name][...] for name in names}
            attrs = {"time": float(f.attrs["time"]), "step": int(f.attrs["step"]),
                     "body_names": [str(b) for b in f.attrs["body_names"]]}
    except (OSError, KeyError) as error:
        raise InputError([f"{path}: not a readable particle dump ({error})"]) from None
    return data, attrs


def particle_dump_path(out_dir, step: int) -> Path:
    return Path(out_dir) / "particles" / f"particles_{step:06d}.h5"


# ----------------------------------------------------------------------- generated cases
def write_case(case_dir, scene):
    """Write a generated case: resolved scene, initial particles per body, metadata."""
    case_dir = Path(case_dir)
    write_text(case_dir / "scene.xml", scene.resolved_xml or "")

    def write(tmp):
        with h5py.File(tmp, "w") as f:
            for body in scene.bodies:
                group = f.create_group(f"bodies/{body.name}")
                group.create_dataset("position", data=np.asarray(body.positions, dtype=np.float64))
                group.attrs["dx"] = body.dx
                group.attrs["material"] = body.material
    atomic_write(case_dir / "particles.h5", write)
    write_json(case_dir / "case.json", {
        "scene": scene.name, "source": scene.source, "particles": scene.particle_count(),
        "bodies": {b.name: {"particles": len(b.positions), "material": b.material, "dx": b.dx,
                            "role": b.role} for b in scene.bodies},
        "files": {"scene": "scene.xml", "particles": "particles.h5"}})


def read_case_positions(case_dir) -> dict:
    """Body name -> (N, 3) positions of a generated case."""
    path = Path(case_dir) / "particles.h5"
    with h5py.File(path, "r") as f:
        return {name: f["bodies"][name]["position"][...] for name in f["bodies"]}


# ----------------------------------------------------------------------- slices
# OUT/slices/NAME.h5 (docs/outputs.md, "Slices"): `points` (shape + (3,)) [m], `time` (T,) [s],
# `step` (T,), one dataset per field (T,) + shape, (T,) + shape + (3,) for `velocity`; file
# attributes name, scene, type, corners, resolution, fields, units (one per field), warnings.
#
# Each write is atomic (a kill at any moment leaves the previous complete file): the previous
# file is copied to a temporary name in the same folder by the kernel (sendfile: no Python-side
# serialisation), the new sample appended there (datasets chunked one sample per chunk,
# resizable along time), then the copy renamed over the original. A write so costs one
# sequential copy of the file so far: O(T) bytes per sample, O(T^2) over a run, at copy speed
# (~1 GB/s). For the bundled cube scene's 200 x 260 section plane (5 fields, 7 values per point,
# f32, 31 samples) that is ~0.7 GB copied over a run of hours; keeping the series in memory and
# rewriting it would cost the same bytes, and appending in place is not crash-safe in HDF5.

SLICE_DIR = "slices"


@dataclass(frozen=True)
class SliceHeader:
    """What a slice file holds besides its samples (set when the file is created)."""

    name: str
    scene: str
    type: str                 # line | plane | box
    corners: np.ndarray       # (2|3|4, 3) [m]
    resolution: tuple         # (N,) | (N, M) | (N, M, L)
    fields: tuple             # field names, description.SLICE_FIELDS
    units: tuple              # SI unit of each field ('' for dimensionless)
    points: np.ndarray        # resolution + (3,) probe coordinates [m]
    dtype: type = np.float64  # of the field datasets (the run's precision)
    warnings: tuple = ()

    def sample_shape(self, field: str) -> tuple:
        return tuple(self.resolution) + ((3,) if field == "velocity" else ())


def slice_path(out_dir, name: str) -> Path:
    return Path(out_dir) / SLICE_DIR / f"{name}.h5"


def _same_time_tolerance(time: float) -> float:
    return 1e-9 * abs(time) + 1e-300


def _create_slice(f, header: SliceHeader, count: int):
    f.attrs["name"] = header.name
    f.attrs["scene"] = header.scene
    f.attrs["type"] = header.type
    f.attrs["corners"] = np.asarray(header.corners, dtype=np.float64)
    f.attrs["resolution"] = np.asarray(header.resolution, dtype=np.int64)
    f.attrs["fields"] = np.array(header.fields, dtype=h5py.string_dtype())
    f.attrs["units"] = np.array(header.units, dtype=h5py.string_dtype())
    f.attrs["warnings"] = "\n".join(header.warnings)
    f.attrs["interpolation"] = ("Shepard-normalised cubic B-spline kernel sum "
                                "sum V f W / sum V W, V = m/rho; NaN where no particle is within 2h")
    f.attrs["stress"] = "stress_*: Cauchy stress sigma = -p I + S, tension positive"
    points = f.create_dataset("points", data=np.asarray(header.points, dtype=np.float64))
    points.attrs["units"] = "m"
    time = f.create_dataset("time", shape=(count,), maxshape=(None,), chunks=(256,),
                            dtype=np.float64)
    time.attrs["units"] = "s"
    f.create_dataset("step", shape=(count,), maxshape=(None,), chunks=(256,), dtype=np.int64)
    for name, unit in zip(header.fields, header.units):
        shape = header.sample_shape(name)
        data = f.create_dataset(name, shape=(count,) + shape, maxshape=(None,) + shape,
                                chunks=(1,) + shape, dtype=header.dtype)
        data.attrs["units"] = unit
        if name == "velocity":
            data.attrs["components"] = "x y z"


def _put_sample(f, fields, index: int, sample: dict, time: float, step: int):
    """Write sample number `index`, dropping any after it."""
    for name in ("time", "step", *fields):
        f[name].resize(index + 1, axis=0)
    f["time"][index] = float(time)
    f["step"][index] = int(step)
    for name in fields:
        f[name][index] = sample[name]


def append_slice_sample(path, header: SliceHeader, sample: dict, time: float, step: int,
                        fresh: bool = False):
    """Add one sample (field -> array of `header.sample_shape(field)`) at `time` to the slice
    file; `fresh` (or no file yet) starts a new file. A sample at a time already in the file
    replaces it and those after it."""
    path = Path(path)
    if fresh or not path.exists():
        def write(tmp):
            with h5py.File(tmp, "w") as f:
                _create_slice(f, header, 0)
                _put_sample(f, header.fields, 0, sample, time, step)
    else:
        def write(tmp):
            shutil.copyfile(path, tmp)
            with h5py.File(tmp, "r+") as f:
                times = f["time"][...]
                index = int(np.searchsorted(times, time - _same_time_tolerance(time), side="left"))
                _put_sample(f, header.fields, index, sample, time, step)
    atomic_write(path, write)


def _slice_matches(f, header: SliceHeader) -> bool:
    return (f.attrs.get("type") == header.type
            and tuple(f.attrs.get("resolution", ())) == tuple(header.resolution)
            and list(f.attrs.get("fields", ())) == list(header.fields)
            and np.allclose(f.attrs.get("corners", np.zeros((0, 3))), header.corners))


def truncate_slice(path, time: float, header: SliceHeader | None = None) -> bool:
    """Drop the samples after `time` from an existing slice file (a resumed run continues from
    a checkpoint at `time`). Returns True when the file is there to append to, False when there
    is none or it belongs to a different slice (the next write then starts a new file)."""
    path = Path(path)
    if not path.exists():
        return False
    with h5py.File(path, "r") as f:
        if header is not None and not _slice_matches(f, header):
            return False
        times = f["time"][...]
        keep = int(np.searchsorted(times, time + _same_time_tolerance(time), side="right"))
        if keep == len(times):
            return True

    def write(tmp):
        with h5py.File(path, "r") as source, h5py.File(tmp, "w") as target:
            for key, value in source.attrs.items():
                target.attrs[key] = value
            for name, data in source.items():
                if name == "points":
                    copy = target.create_dataset(name, data=data[...])
                else:
                    shape = data.shape[1:]
                    copy = target.create_dataset(name, data=data[:keep], maxshape=(None,) + shape,
                                                 chunks=data.chunks, dtype=data.dtype)
                for key, value in data.attrs.items():
                    copy.attrs[key] = value
    atomic_write(path, write)
    return True


def read_slice(path) -> dict:
    """A slice file as NumPy: points, time, step, every field, and `attrs` (a dict)."""
    with h5py.File(path, "r") as f:
        data = {name: f[name][...] for name in f}
        attrs = {}
        for key, value in f.attrs.items():
            if isinstance(value, np.ndarray) and value.dtype.kind in "OS":
                value = [v.decode() if isinstance(v, bytes) else str(v) for v in value]
            elif isinstance(value, bytes):
                value = value.decode()
            attrs[key] = value
        data["attrs"] = attrs
    return data

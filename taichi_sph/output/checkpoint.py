"""Restart checkpoints: OUT/checkpoint/ holds the latest complete one (docs/outputs.md).

Layout:
    OUT/checkpoint/manifest.json     which data file is current, plus the clock and run metadata
    OUT/checkpoint/state_000007.h5   every per-particle array of the state, in slot order
                                     (a decomposed run: every process's, ordered by id)

A checkpoint is the raw device state: every array of `state.LAYOUT` (rates included: the
predictor uses the previous step's rates) and the artificial stress tensor, as the particles lie
in memory (slot order, with `particle_id`), plus the host values the next step depends on
(`Simulation.RESUME_ATTRIBUTES`: time, step, dt, initial dt, ...). Written back unchanged, the
next step sees exactly what it would have seen: a resumed run is bitwise equal to an uninterrupted
one (both precisions, same arch).

Kill safety: a new checkpoint is written to a temporary file in the folder, fsynced and renamed to
a data file name not used by the current checkpoint; only then is the manifest replaced (temporary
name, fsync, `os.replace`, fsync of the folder): the single atomic step that switches to the new
checkpoint. Until that rename the old manifest names the old data file, which is never touched;
after it the new manifest names a complete, fsynced file. Files no manifest names (left by a
killed write) are removed by the next write. The manifest holds the data file's SHA-256, so a
damaged file is refused rather than resumed from.
"""
from __future__ import annotations

import hashlib
import json
import os
import time as clock
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from taichi_sph.output import files as output
from taichi_sph.errors import InputError
from taichi_sph.solver.state import LAYOUT

# 2: physics.md revision 2 (damage, plastic increment and its average in LAYOUT; contact in the
# resolved scene). A format-1 checkpoint holds a revision-1 state: it cannot continue as revision 2.
# 3: physics.md revision 3's temperature from plastic work (plastic_work and thermal_energy in
# LAYOUT; <solver temperature> in the resolved scene; the energy history in the manifest). A
# format-2 state has no plastic work: its temperature and energy budget cannot be continued.
# 4: <solver energy_split> (default own-stress, theory.md §5.1) in the resolved scene. A format-3
# state holds energies split half and half between the particles of a pair.
FORMAT = 4
# why a checkpoint of an older format cannot be resumed, by format
OLDER_FORMATS = {
    1: "it was written before physics.md revision 2 (no damage state, bodies welded)",
    2: "it was written by format 2, without plastic work (no plastic_work or thermal_energy "
       "state: physics.md revision 3 takes the temperature from the plastic work, §1, and "
       "reports the energy budget, §3.5)",
    3: "it was written by format 3, whose particles' energies were split half and half between "
       "the two particles of each pair (the default is now each particle's own stress work, "
       "<solver energy_split=\"own-stress\">, docs/theory.md §5.1)",
}
FOLDER = "checkpoint"
MANIFEST = "manifest.json"
EXTRA_ARRAYS = ("artificial_stress",)  # per-particle device arrays outside LAYOUT (when allocated)
REQUIRED = ("data", "sha256", "particles", "precision", "clock", "scene_hash", "initial",
            "initial_bodies", "wall_seconds")  # manifest keys resume needs


def scene_hash(resolved_xml: str | None, any_end_time: bool = False) -> str | None:
    """SHA-256 of a resolved scene in canonical form (re-read and re-resolved, which drops
    comments and formatting), so that resume can refuse a scene.xml that was changed.
    `any_end_time`: of the scene with its solver end_time set to a fixed value, so that a run
    extended to a later end time (`resume --end-time`) still matches its checkpoints."""
    if not resolved_xml:
        return None
    from taichi_sph.scene.reader import load_scene_string
    overrides = [f"solver.end_time={ANY_END_TIME}"] if any_end_time else []
    canonical = load_scene_string(resolved_xml, "scene.xml", overrides, generate=False).resolved_xml
    return hashlib.sha256(canonical.encode()).hexdigest()


ANY_END_TIME = "1 s"  # the end time scene_hash(any_end_time=True) puts in every scene


def checkpoint_times(output_settings, end_time: float) -> list:
    """Scheduled checkpoint times: every <output checkpoint_every> before the end time."""
    every = getattr(output_settings, "checkpoint_every", None) if output_settings else None
    if not every:
        return []
    count = int(np.floor(end_time / every + 1e-9))
    return [every * k for k in range(1, count + 1) if every * k < end_time * (1 - 1e-9)]


@dataclass
class Checkpoint:
    """A checkpoint read back: `meta` (the manifest) and `arrays` (slot order; a StoredArrays:
    read when asked for)."""

    folder: Path
    meta: dict
    arrays: dict

    @property
    def time(self) -> float:
        return self.meta["clock"]["time"]

    @property
    def step(self) -> int:
        return self.meta["clock"]["step_count"]

    def positions_by_body(self, n_bodies: int) -> list:
        """(N_b, 3) float64 positions of each body, ordered by particle id."""
        order = np.argsort(self.arrays["particle_id"], kind="stable")
        position = self.arrays["position"][order].astype(np.float64)
        body = self.arrays["body"][order]
        return [position[body == b] for b in range(n_bodies)]


# ----------------------------------------------------------------------------- writing
def capture(sim) -> tuple:
    """(arrays, clock) of `sim`: every per-particle array in slot order and the host values
    the next step depends on."""
    arrays = {name: getattr(sim.state, name).to_numpy() for name in LAYOUT}
    for name in EXTRA_ARRAYS:
        array = getattr(sim.state, name, None)
        if array is not None and array.shape[0] == sim.n:
            arrays[name] = array.to_numpy()
    return arrays, capture_clock(sim)


def capture_clock(sim) -> dict:
    """The host values the next step depends on (Simulation.RESUME_ATTRIBUTES)."""
    values = {}
    for name in sim.RESUME_ATTRIBUTES:
        value = getattr(sim, name)
        values[name] = value if isinstance(value, (bool, int, float)) else float(value)
    return values


def run_meta(scene, initial: dict, initial_bodies, wall_seconds: float, arch_request,
             phase_seconds: dict | None = None, run_on_parts: list | None = None,
             energy_history: list | None = None) -> dict:
    """The run metadata a checkpoint keeps (for `write`): the scene's name and hashes (resume
    refuses a changed scene; `any_end_time` lets `resume --end-time` extend it), the initial
    diagnostics and bodies, the wall time so far (and per phase: solver/phases.py), the
    arch asked for, the code and machine of each part of the run so far (summary.json's
    `run_on`, oldest first; a resumed run reports the earlier ones as `run_on_earlier`) and
    summary.json's `energy_history` so far (output/bodies.py, theory.md §9.2)."""
    return {"scene": scene.name, "scene_hash": scene_hash(scene.resolved_xml),
            "scene_hash_any_end_time": scene_hash(scene.resolved_xml, any_end_time=True),
            "initial": initial, "initial_bodies": initial_bodies, "wall_seconds": wall_seconds,
            "phase_seconds": dict(phase_seconds or {}), "arch_request": arch_request,
            "run_on_parts": [part for part in (run_on_parts or []) if part],
            "energy_history": list(energy_history or [])}


def write(out_dir, sim, meta: dict) -> Path:
    """Write a checkpoint of `sim` into OUT/checkpoint (see the module docstring for why a kill
    at any moment leaves the previous one usable). `meta`: run metadata to keep in the manifest
    (scene hash, initial diagnostics, wall seconds, ...). Returns the folder (None on the
    processes of a decomposed run other than 0: there it is collective, and process 0 writes
    every particle, ordered by id)."""
    if sim.processes.decomposed:  # collective: every array of every particle, one at a time, by id
        arrays, values = sim.collect_on_root(list(LAYOUT)), capture_clock(sim)
        if arrays is None:
            return None
    else:
        arrays, values = capture(sim)
        arrays = arrays.items()
    folder = Path(out_dir) / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    previous = _read_manifest(folder, missing_ok=True)
    sequence = (previous or {}).get("sequence", 0) + 1
    current = (previous or {}).get("data")
    name = f"state_{sequence:06d}.h5"
    if name == current:  # never overwrite the file the current manifest names
        sequence += 1
        name = f"state_{sequence:06d}.h5"

    def write_data(tmp):
        with h5py.File(tmp, "w") as f:
            group = f.create_group("arrays")
            for key, array in arrays:
                group.create_dataset(key, data=array)
            f.attrs["step"] = int(sim.step_count)
            f.attrs["time"] = float(sim.time)
            f.attrs["format"] = FORMAT
    output.atomic_write(folder / name, write_data)
    _fsync_dir(folder)
    manifest = dict(meta)
    manifest.update({
        "format": FORMAT, "sequence": sequence, "data": name,
        "sha256": _sha256(folder / name), "bytes": (folder / name).stat().st_size,
        "particles": sim.total_particles, "precision": sim.precision, "arch": sim.arch,
        "scheme": sim.settings.scheme, "integrator": sim.settings.integrator,
        "clock": values, "written": clock.strftime("%Y-%m-%dT%H:%M:%S%z"),
    })
    output.write_json(folder / MANIFEST, manifest)  # the switch: one atomic rename
    _fsync_dir(folder)
    _remove_unreferenced(folder, name)
    return folder


def _remove_unreferenced(folder: Path, keep: str):
    for path in folder.iterdir():
        if path.name in (keep, MANIFEST):
            continue
        if path.name.startswith("state_") or path.name.startswith("."):
            try:
                path.unlink()
            except OSError:
                pass


def _fsync_dir(folder: Path):
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


# ----------------------------------------------------------------------------- reading
def _read_manifest(folder: Path, missing_ok: bool = False):
    path = folder / MANIFEST
    if not path.is_file():
        if missing_ok:
            return None
        raise InputError([f"{folder}: no checkpoint here (no {MANIFEST}); a run writes one with "
                          "<output checkpoint_every=\"...\"> or when it is interrupted"])
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        if missing_ok:
            return None
        raise InputError([f"{path}: not a readable checkpoint manifest ({error})"]) from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        if missing_ok:
            return None
        found = manifest.get("format") if isinstance(manifest, dict) else None
        why = (f": {OLDER_FORMATS[found]}; rerun the scene from t = 0"
               if isinstance(found, int) and found in OLDER_FORMATS else "")
        raise InputError([f"{path}: unknown checkpoint format {found!r} "
                          f"(this version reads format {FORMAT}){why}"])
    return manifest


def load(out_dir) -> Checkpoint:
    """Read OUT/checkpoint; InputError (exit 2) when missing, damaged or inconsistent."""
    out_dir = Path(out_dir)
    folder = out_dir / FOLDER
    if not out_dir.is_dir():
        raise InputError([f"{out_dir}: no such output folder"])
    if not folder.is_dir():
        raise InputError([f"{out_dir}: no checkpoint (no {FOLDER}/ folder); a run writes one with "
                          "<output checkpoint_every=\"...\"> or when it is interrupted"])
    meta = _read_manifest(folder)
    lacking = [key for key in REQUIRED if key not in meta]
    if lacking or not isinstance(meta["clock"], dict) or "step_count" not in meta["clock"]:
        raise InputError([f"{folder / MANIFEST}: incomplete (no {', '.join(lacking or ['clock'])})"])
    data = folder / str(meta["data"])
    if not data.is_file():
        raise InputError([f"{folder}: the manifest names {data.name}, which is missing"])
    if _sha256(data) != meta.get("sha256"):
        raise InputError([f"{data}: damaged (its SHA-256 differs from the manifest's)"])
    try:
        with h5py.File(data, "r") as f:
            shapes = {name: f["arrays"][name].shape for name in f["arrays"]}
            step = int(f.attrs["step"])
    except (OSError, KeyError, ValueError) as error:
        raise InputError([f"{data}: not a readable checkpoint ({error})"]) from None
    missing = [name for name in LAYOUT if name not in shapes]
    if missing:
        raise InputError([f"{data}: arrays missing: {', '.join(missing)}"])
    n = meta.get("particles")
    wrong = [name for name, shape in shapes.items() if not shape or shape[0] != n]
    if wrong or step != meta["clock"]["step_count"]:
        raise InputError([f"{data}: inconsistent with {MANIFEST} (particles or step)"])
    return Checkpoint(folder, meta, StoredArrays(data, list(shapes)))


def resumable(out_dir, resolved_xml: str, precision: str | None = None):
    """(the checkpoint, None) when OUT holds a checkpoint of exactly this resolved scene (and,
    given, this precision) that `load` accepts; else (None, why not): no checkpoint, a damaged
    one, or another scene's. What `--continue` and the campaigns decide with."""
    if not (Path(out_dir) / FOLDER / MANIFEST).is_file():
        return None, "no checkpoint"
    try:
        saved = load(out_dir)
    except InputError as error:
        return None, "its checkpoint cannot be resumed (" + "; ".join(error.messages) + ")"
    if scene_hash(resolved_xml) != saved.meta.get("scene_hash"):
        return None, "its checkpoint is of another scene (file, --set, --dx or --out differ)"
    if precision and precision != saved.meta.get("precision"):
        return None, f"its checkpoint is in {saved.meta.get('precision')}, not {precision}"
    return saved, None


class StoredArrays(Mapping):
    """The per-particle arrays of a checkpoint's data file, each read when first asked for
    (and kept); `rows` reads only some rows, in blocks, without keeping them: each process of a
    decomposed resume holds its own particles' values, never every array of all particles.
    Valid while the data file is there: the next checkpoint written removes it."""

    BLOCK = 1 << 20  # rows read at a time by `rows`

    def __init__(self, path: Path, names: list):
        self.path, self.names, self._read = Path(path), names, {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.names:
            raise KeyError(name)
        if name not in self._read:
            self._read[name] = self._open(lambda f: f["arrays"][name][...])
        return self._read[name]

    def __iter__(self):
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def rows(self, name: str, mask: np.ndarray) -> np.ndarray:
        """The rows of array `name` where the boolean `mask` (one entry per particle) is true."""
        if name in self._read:
            return self._read[name][mask]

        def read(f):
            dataset = f["arrays"][name]
            parts = [dataset[start:start + self.BLOCK][mask[start:start + self.BLOCK]]
                     for start in range(0, dataset.shape[0], self.BLOCK)]
            return np.concatenate(parts) if parts else dataset[:0]
        return self._open(read)

    def _open(self, read):
        try:
            with h5py.File(self.path, "r") as f:
                return read(f)
        except (OSError, KeyError, ValueError) as error:
            raise InputError([f"{self.path}: not a readable checkpoint ({error})"]) from None


def prepare_scene(scene, checkpoint: Checkpoint):
    """Give the bodies of a scene read without particles (load_scene(generate=False)) the
    checkpoint's positions, so that `Simulation(scene)` allocates the right sizes."""
    positions = checkpoint.positions_by_body(len(scene.bodies))
    counts = [len(p) for p in positions]
    if sum(counts) != checkpoint.meta["particles"] or 0 in counts:
        raise InputError([f"{checkpoint.folder}: the checkpoint's particles do not match the "
                          f"bodies of the scene ({counts})"])
    for body, p in zip(scene.bodies, positions):
        body.positions = p
        body.velocities = None


def restore(sim, checkpoint: Checkpoint):
    """Write the checkpoint's arrays and clock into `sim` (built by `Simulation(scene)` from a
    scene prepared by `prepare_scene`, same precision)."""
    meta = checkpoint.meta
    if sim.total_particles != meta["particles"]:
        raise InputError([f"{checkpoint.folder}: {meta['particles']} particles, the scene has "
                          f"{sim.total_particles}"])
    if sim.precision != meta["precision"]:
        raise InputError([f"{checkpoint.folder}: written in {meta['precision']}, cannot resume in "
                          f"{sim.precision}"])
    sim.restore_arrays(checkpoint.arrays)  # reads the LAYOUT arrays it needs
    for name in EXTRA_ARRAYS:
        target = getattr(sim.state, name, None)
        if (name in checkpoint.arrays and target is not None and not sim.processes.decomposed
                and target.shape[0] == sim.n):
            target.from_numpy(np.ascontiguousarray(checkpoint.arrays[name]))
    clock_values = meta["clock"]
    missing = [name for name in sim.RESUME_ATTRIBUTES if name not in clock_values]
    if missing:
        raise InputError([f"{checkpoint.folder}: the manifest lacks {', '.join(missing)} "
                          "(written by another version)"])
    for name in sim.RESUME_ATTRIBUTES:
        setattr(sim, name, clock_values[name])

"""ParaView export of the particle dumps (`python -m taichi_sph export OUT --format xdmf|vtu`).

Reads OUT/particles/particles_*.h5 (output.PARTICLE_FIELDS) and writes them as a time series of
point clouds (one vertex cell per particle) with every dataset of the dump as point data:
`position` and `velocity` as 3-vectors, `deviatoric_stress` as a 6-component array in the dump's
order xx yy zz xy yz xz (also VTK's order for a symmetric tensor), the rest as scalars.

    xdmf: DIR/particles.xdmf + DIR/particles.h5, one temporal collection written with meshio's
          TimeSeriesWriter; each time has its own geometry (the particles move), the vertex
          topology is stored once and shared.
    vtu:  DIR/particles_000123.vtu per dump (meshio) and DIR/particles.pvd, the collection
          with the time of each file.
DIR defaults to OUT/paraview. The body names (the `body` index) are written to DIR/bodies.txt.
"""
from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import meshio
import numpy as np
from meshio.xdmf.time_series import TimeSeriesWriter

from taichi_sph.output import files as output
from taichi_sph.errors import InputError

FORMATS = ("xdmf", "vtu")
STRESS_ORDER = "xx yy zz xy yz xz"


def read_dumps(out_dir) -> list:
    """Paths of OUT's particle dumps ordered by step; InputError when there are none."""
    folder = Path(out_dir) / "particles"
    paths = sorted(folder.glob("particles_*.h5"))
    if not paths:
        raise InputError([f"{out_dir}: no particle dumps (expected {folder}/particles_*.h5)"])
    return paths


def read_dump(path) -> tuple:
    """(time, step, body_names, {field: array}) of one dump."""
    try:
        with h5py.File(path, "r") as f:
            fields = {name: f[name][...] for name in output.PARTICLE_FIELDS if name in f}
            time, step = float(f.attrs["time"]), int(f.attrs["step"])
            names = [n.decode() if isinstance(n, bytes) else str(n) for n in f.attrs["body_names"]]
    except (OSError, KeyError) as error:
        raise InputError([f"{path}: not a readable particle dump ({error})"]) from None
    if "position" not in fields:
        raise InputError([f"{path}: no 'position' dataset"])
    return time, step, names, fields


def _vertices(n: int) -> list:
    return [("vertex", np.arange(n, dtype=np.int64).reshape(n, 1))]


class _MovingPointsWriter(TimeSeriesWriter):
    """meshio's XDMF time series with a geometry per time (meshio's writer shares one mesh) and
    the heavy-data file next to the .xdmf (meshio puts it in the working directory)."""

    def __enter__(self):
        self.h5_filename = str(self.filename.with_suffix(".h5"))
        self.h5_file = h5py.File(self.h5_filename, "w")
        self.topology = None
        return self

    def write_step(self, t: float, points: np.ndarray, point_data: dict):
        grid = ET.SubElement(self.collection, "Grid", Name=f"particles_{self.data_counter}",
                             GridType="Uniform")
        if self.topology is None:
            self.cells(_vertices(len(points)), grid)
            self.topology = grid.find("Topology")
        else:
            grid.append(copy.deepcopy(self.topology))  # same dataset in the .h5
        self.points(grid, points)
        ET.SubElement(grid, "Time", Value=repr(float(t)))
        self.point_data(point_data, grid)


def _point_data(fields: dict) -> dict:
    return {name: np.ascontiguousarray(array) for name, array in fields.items()}


def export(out_dir, fmt: str = "xdmf", target=None) -> Path:
    """Write OUT's dumps as a ParaView time series into `target` (default OUT/paraview).
    Returns the file to open in ParaView (.xdmf or .pvd)."""
    if fmt not in FORMATS:
        raise InputError([f"--format: expected one of {', '.join(FORMATS)}, got '{fmt}'"])
    paths = read_dumps(out_dir)
    target = Path(target) if target else Path(out_dir) / "paraview"
    target.mkdir(parents=True, exist_ok=True)
    names = None
    if fmt == "xdmf":
        main = target / "particles.xdmf"
        previous_n = None
        with _MovingPointsWriter(main) as writer:
            for path in paths:
                time, _, names, fields = read_dump(path)
                n = len(fields["position"])
                if previous_n not in (None, n):
                    raise InputError([f"{path}: {n} particles, the dumps before it have "
                                      f"{previous_n}; export them separately with --format vtu"])
                previous_n = n
                writer.write_step(time, fields["position"], _point_data(fields))
    else:
        main = target / "particles.pvd"
        root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        collection = ET.SubElement(root, "Collection")
        for path in paths:
            time, step, names, fields = read_dump(path)
            name = f"particles_{step:06d}.vtu"
            mesh = meshio.Mesh(fields["position"], _vertices(len(fields["position"])),
                               point_data=_point_data(fields))
            output.atomic_write(target / name, lambda tmp: meshio.write(tmp, mesh, file_format="vtu"))
            ET.SubElement(collection, "DataSet", timestep=repr(time), group="", part="0", file=name)
        ET.indent(root)
        text = ET.tostring(root, encoding="unicode")
        output.write_text(main, '<?xml version="1.0"?>\n' + text + "\n")
    output.write_text(target / "bodies.txt", "".join(f"{i} {name}\n" for i, name in enumerate(names)))
    return main


def read_pvd(path) -> list:
    """[(time, vtu path)] of a .pvd collection."""
    root = ET.parse(path).getroot()
    folder = Path(path).parent
    return [(float(d.get("timestep")), folder / d.get("file")) for d in root.iter("DataSet")]


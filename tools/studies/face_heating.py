#!/usr/bin/env python
"""The heat a scheme leaves at an impact face, against the spacing: the uniaxial flyer-plate
impact of validation/elastic_plastic_wave (identical steel columns, 300 m/s, seed model with a
linear EOS; its analytic solution in reference.json) at several spacings.

    python tools/studies/face_heating.py [--dx '1 0.5 0.25 0.125 mm'] [--schemes hybrid riemann viscosity]
                                 [--end '10 us'] [--json FILE]

In the exact solution the internal energy is uniform behind the plastic shock up to the impact
face: by the Lagrangian jump conditions (Meyers 1994, ch. 4) e_HEL = sigma_HEL (1 - F_HEL) /
(2 rho0) behind the precursor and e_final = e_HEL + (sigma_HEL + sigma_final)(F_HEL - F_final) /
(2 rho0) behind the plastic wave (sigma compressive, F = rho0 / rho). A discrete impact heats the
first particle layers on both sides of the face above that (the start-up error of shock capturing
at an impact or a wall: Noh 1987, J. Comput. Phys. 72, 78). For each spacing and scheme this
prints, from the state at --end:

- the plateau's internal energy (the median over the case's "final" window, 0.3..0.8 of the way
  from the face to the plastic front, in the target) against e_final, and its plastic strain
  against the exact 2/3 |ln F_final - ln F_HEL| of radial return in uniaxial strain;
- the face excess: sum over the layers within --face-zone of the face, on both sides, of
  m (e - e_plateau), per unit cross-section [J/m^2], and its share of the impact's kinetic
  energy per unit area over one flyer thickness of 1 m (so that it reads as J/m^2 / (rho0 v^2/2));
- the face layer's e / e_plateau (the peak of the heating).

If the excess is a start-up error confined to a fixed number of layers it is proportional to dx:
the "order" column is log(excess ratio) / log(dx ratio) between successive spacings.
The flyer's rear release reaches the face at 2 L_flyer / C_l; --end must come before it
(checked). Runs on ti.cpu in this process.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
from taichi_sph.output import files as output  # noqa: E402
from taichi_sph.scene.units import parse_quantity  # noqa: E402
from validation.elastic_plastic_wave import case  # noqa: E402

FLYER_LENGTH = 0.04     # m: its rear release reaches the face at 2 L / C_l = 13.7 us
TARGET_LENGTH = 0.08    # m: the precursor is at 58.5 mm at 10 us


def exact_state(reference: dict) -> dict:
    """e_HEL, e_final [J/kg] and the plateau's plastic strain of the analytic solution."""
    values, rho0 = reference["values"], reference["material"]["density"]
    s_hel, s_final = values["hel_stress"], values["final_stress"]
    f_hel, f_final = values["hel_stretch"], values["final_stretch"]
    e_hel = 0.5 * s_hel * (1.0 - f_hel) / rho0
    e_final = e_hel + 0.5 * (s_hel + s_final) * (f_hel - f_final) / rho0
    return {"e_hel": e_hel, "e_final": e_final,
            "plastic_strain": 2.0 / 3.0 * abs(math.log(f_final) - math.log(f_hel))}


def layer_sums(z0: np.ndarray, mass: np.ndarray, values: np.ndarray, dx: float):
    """(layer centre z, layer mass, mass-weighted mean of `values`) per lattice layer."""
    layer = np.floor(z0 / dx).astype(np.int64)
    keys, inverse = np.unique(layer, return_inverse=True)
    layer_mass = np.bincount(inverse, weights=mass)
    return (keys + 0.5) * dx, layer_mass, np.bincount(inverse, weights=mass * values) / layer_mass


def measure(state: dict, initial_z: np.ndarray, dx: float, width: float, time: float,
            reference: dict, face_zone: float) -> dict:
    """The plateau, the face excess and the face peak of one state (module docstring)."""
    rho0 = reference["material"]["density"]
    _, plastic_speed = case.acoustic_speeds(reference["material"])
    plastic_front = plastic_speed * time
    mass = state["mass"].astype(np.float64)
    energy = state["internal_energy"].astype(np.float64)
    target = state["body"] == 1
    z, layer_mass, e = layer_sums(initial_z[target], mass[target], energy[target], dx)
    _, _, eps = layer_sums(initial_z[target], mass[target],
                           state["plastic_strain"][target].astype(np.float64), dx)
    window = (z >= 0.3 * plastic_front) & (z <= 0.8 * plastic_front)
    if face_zone >= 0.3 * plastic_front:
        raise SystemExit(f"tools/studies/face_heating.py: --face-zone {face_zone * 1e3:g} mm reaches the "
                         f"plateau window (from {0.3 * plastic_front * 1e3:.1f} mm): lower it or "
                         "raise --end")
    e_plateau = float(np.median(e[window]))
    excess, peak = 0.0, []
    for body, depth_sign in ((0, -1.0), (1, 1.0)):          # flyer z < 0, target z > 0
        mine = state["body"] == body
        zb, mb, eb = layer_sums(initial_z[mine], mass[mine], energy[mine], dx)
        near = depth_sign * zb <= face_zone
        excess += float(np.sum(mb[near] * (eb[near] - e_plateau)))
        peak.append(float(eb[np.argmin(np.abs(zb))] / e_plateau))
    area = width * width
    impact_energy = 0.5 * rho0 * reference["impact_speed"] ** 2   # J/m^3 = J/m^2 per m of flyer
    return {"e_plateau": e_plateau, "plastic_strain_plateau": float(np.median(eps[window])),
            "face_excess": excess / area, "face_excess_share": excess / area / impact_energy,
            "face_peak_flyer": peak[0], "face_peak_target": peak[1]}


def run_level(dx: float, scheme: str, end: float, face_zone: float, reference: dict,
              solver_options: dict | None = None) -> dict:
    from taichi_sph.solver.simulation import Simulation
    c_l, _ = case.acoustic_speeds(reference["material"])
    if end >= 2.0 * FLYER_LENGTH / c_l:
        raise SystemExit(f"tools/studies/face_heating.py: --end {end * 1e6:g} us is past the flyer's rear "
                         f"release at the face ({2e6 * FLYER_LENGTH / c_l:.1f} us)")
    level = {"dx": dx, "flyer_length": FLYER_LENGTH, "target_length": TARGET_LENGTH,
             "end_us": end * 1e6}
    scene = case.build("coarse", scheme=scheme, level=level, solver_options=solver_options)
    sim = Simulation(scene, arch="cpu")
    initial_z = sim.read_state()["position"][:, 2].astype(np.float64)
    sim.advance_to(end)
    state = sim.read_state()
    # read_state orders every array by particle id, so initial_z lines up with the state
    result = measure(state, initial_z, dx, case.WIDTH_CELLS * dx, sim.time, reference, face_zone)
    result.update({"dx": dx, "scheme": scheme, "time": sim.time, "steps": sim.step_count,
                   "particles": sim.n})
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="tools/studies/face_heating.py",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--dx", default="1 0.5 0.25 0.125 mm", help="spacings (one unit)")
    parser.add_argument("--schemes", nargs="+", default=["hybrid", "riemann", "viscosity"])
    parser.add_argument("--end", default="10 us", help="state to measure (default 10 us)")
    parser.add_argument("--face-zone", default="12 mm",
                        help="depth on each side of the face summed as 'near' (default 12 mm)")
    parser.add_argument("--json", help="also write the rows here")
    parser.add_argument("--solver", action="append", default=[], metavar="NAME=VALUE",
                        help="a <solver> attribute for every run (repeatable), e.g. "
                             "energy_split=own-stress")
    args = parser.parse_args(argv)
    import taichi as ti
    ti.init(arch=ti.cpu, default_fp=ti.f32, log_level=ti.WARN)
    *numbers, unit = args.dx.split()
    spacings = [parse_quantity(f"{n} {unit}", "length") for n in numbers]
    end = parse_quantity(args.end, "time")
    face_zone = parse_quantity(args.face_zone, "length")
    reference = case.load_reference()
    exact = exact_state(reference)
    print(f"exact: e_final {exact['e_final']:.1f} J/kg, plastic strain "
          f"{exact['plastic_strain']:.5f}; face excess 0 (uniform up to the face)")
    print("| scheme | dx [mm] | particles | steps | e_plateau / e_final | ε_p plateau / exact | "
          "face excess [J/m²] | / (ρ₀v²/2 · 1 m) | order | face layer e / e_plateau (flyer, target) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    rows = []
    for scheme in args.schemes:
        previous = None
        for dx in spacings:
            row = run_level(dx, scheme, end, face_zone, reference,
                            dict(item.split("=", 1) for item in args.solver) or None)
            order = "–"
            if previous and previous["face_excess"] > 0 and row["face_excess"] > 0:
                row["order"] = math.log(previous["face_excess"] / row["face_excess"]) / \
                    math.log(previous["dx"] / dx)
                order = f"{row['order']:.2f}"
            print(f"| {scheme} | {dx * 1e3:g} | {row['particles']} | {row['steps']} | "
                  f"{row['e_plateau'] / exact['e_final']:.4f} | "
                  f"{row['plastic_strain_plateau'] / exact['plastic_strain']:.4f} | "
                  f"{row['face_excess']:.4g} | {row['face_excess_share']:.3e} | {order} | "
                  f"{row['face_peak_flyer']:.3f}, {row['face_peak_target']:.3f} |", flush=True)
            rows.append(row)
            previous = row
    if args.json:
        from taichi_sph.output.provenance import run_on
        output.write_json(Path(args.json), {"exact": exact, "end": end, "face_zone": face_zone,
                                            "rows": rows, "run_on": run_on()})
    return 0


if __name__ == "__main__":
    sys.exit(main())

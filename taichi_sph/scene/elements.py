"""Builders that turn checked scene elements into description objects.

Each builder gets a `Node` whose attributes were already converted by `check_node` (the dict
`values`, SI units) and reports every problem to `Problems`; it returns None where the element
cannot be built. No particles are made here.
"""
from __future__ import annotations

import math

import numpy as np

from taichi_sph.scene import defaults, description, geometry, presets

from taichi_sph.scene import shapes
from taichi_sph.scene.description import (FrameSpec, Material, OutputSettings, ParticleOutput, SliceSpec,
                          SolverSettings)
from taichi_sph.scene.schema import ELEMENTS, MATERIAL_FIELDS, closest, convert
from taichi_sph.scene.xml_tree import Node, Problems
from taichi_sph.scene.units import UnitError, parse_numbers


def check_node(node: Node, problems: Problems) -> dict:
    """Convert the attributes of one element; report unknown and missing ones. -> values."""
    spec = ELEMENTS[node.tag]
    values = {}
    for name, text in node.attrib.items():
        attr = spec.attributes.get(name)
        if attr is None:
            problems.error(node, f"unknown attribute '{name}'{closest(name, spec.attributes)}")
            continue
        try:
            values[name] = convert(attr, text)
        except UnitError as error:
            problems.error(node, str(error), name)
    for name, attr in spec.attributes.items():
        if attr.required and name not in node.attrib:
            problems.error(node, f"missing required attribute '{name}'")
    return values


# ---------------------------------------------------------------- solver and materials

def build_solver(node: Node, values: dict, problems: Problems) -> SolverSettings:
    """The <solver> settings; the adaptive-beta attributes are checked against each other, and
    contact_friction against contact."""
    solver = SolverSettings(**values)
    adaptive_only = [name for name in ("beta_min", "beta_max", "beta_decay", "beta_gain")
                     if name in values]
    if solver.beta_mode == "adaptive":
        if solver.scheme != "hybrid":
            problems.error(node, f"beta_mode='adaptive' needs scheme='hybrid' (it is "
                           f"'{solver.scheme}'): beta only blends the hybrid scheme", "beta_mode")
        if solver.beta_min > solver.beta_max:
            problems.error(node, f"beta_min ({solver.beta_min:g}) must not exceed beta_max "
                           f"({solver.beta_max:g})", "beta_min")
        if "beta" in values:
            problems.warn(node, f"beta={values['beta']:g} is ignored with beta_mode='adaptive': "
                          "beta starts at beta_min and follows the shock sensor")
    elif adaptive_only:
        problems.error(node, f"has no effect unless beta_mode='adaptive' (it is "
                       f"'{solver.beta_mode}')", adaptive_only[0])
    _check_smoothing_length(node, solver, values, problems)
    if solver.contact == "welded" and "contact_friction" in values:
        problems.error(node, "has no effect unless contact='sliding' (it is 'welded': welded "
                       "bodies are bonded, theory.md §6)", "contact_friction")
    return solver


def _check_smoothing_length(node: Node, solver: SolverSettings, values: dict, problems: Problems):
    """h_min_factor and h_max_factor act only with smoothing_length='adaptive', and must hold
    the initial h (factor 1) between them (theory.md §2.5)."""
    bounds = [name for name in ("h_min_factor", "h_max_factor") if name in values]
    if solver.smoothing_length != "adaptive":
        if bounds:
            problems.error(node, f"has no effect unless smoothing_length='adaptive' (it is "
                           f"'{solver.smoothing_length}')", bounds[0])
        return
    if solver.h_min_factor > 1.0:
        problems.error(node, f"expected a factor <= 1 (h starts at h_factor dx and h_min_factor "
                       f"is its lower bound), got {solver.h_min_factor:g}", "h_min_factor")
    if solver.h_max_factor < 1.0:
        problems.error(node, f"expected a factor >= 1 (h starts at h_factor dx and h_max_factor "
                       f"is its upper bound), got {solver.h_max_factor:g}", "h_max_factor")


# attributes a material needs, by its eos and strength choice
_NEEDED_BY = {
    ("eos", "murnaghan"): ("bulk_modulus",),
    ("eos", "mie-gruneisen"): ("gruneisen_c0", "gruneisen_s1"),
    ("eos", "tillotson"): ("tillotson_a", "tillotson_b", "tillotson_A", "tillotson_B",
                           "tillotson_E0", "tillotson_Eiv", "tillotson_Ecv"),
    ("strength", "von-mises"): ("yield_stress", "shear_modulus"),
    ("strength", "johnson-cook"): ("jc_a", "jc_b", "shear_modulus"),
}


def material_parameters(values: dict) -> dict:
    """Material fields of a <material>: the preset's (if any), overridden by the attributes."""
    params = {}
    if "preset" in values:
        params = presets.preset_attributes(values["preset"], values.get("model", "seed"))
    params.update({k: v for k, v in values.items() if k in MATERIAL_FIELDS})
    params.setdefault("eos", defaults.MATERIAL["eos"])
    params.setdefault("strength", defaults.MATERIAL["strength"])
    return params


def build_material(node: Node, values: dict, problems: Problems):
    if node in problems.failed:
        return None
    if "model" in values and "preset" not in values:
        problems.error(node, "has no effect without 'preset' (set eos and strength instead)",
                       "model")
    if "preset" in values:
        model = values.get("model", "seed")
        if model not in presets.supported_models(values["preset"]):
            problems.error(node, f"preset '{values['preset']}' has no '{model}' model; it has "
                           + ", ".join(presets.supported_models(values["preset"])), "model")
            return None
    params = material_parameters(values)
    missing = [] if "density" in params else [("density", "every material needs it")]
    for key in ("eos", "strength"):
        for name in _NEEDED_BY.get((key, params[key]), ()):
            if name not in params:
                missing.append((name, f'needed by {key}="{params[key]}"'))
    for name, why in missing:
        problems.error(node, f"missing required attribute '{name}' ({why})")
    if params["eos"] == "mie-gruneisen" and params.get("gruneisen_c0", 1.0) <= 0:
        problems.error(node, 'must be positive with eos="mie-gruneisen"', "gruneisen_c0")
    room = params.get("room_temperature", defaults.MATERIAL["room_temperature"])
    if params.get("melt_temperature", math.inf) <= room:
        problems.error(node, f"must exceed room_temperature {room:.6g} K", "melt_temperature")
    if params["eos"] == "tillotson" and \
            params.get("tillotson_Ecv", math.inf) <= params.get("tillotson_Eiv", 0.0):
        problems.error(node, "must exceed tillotson_Eiv (complete after incipient vaporisation)",
                       "tillotson_Ecv")
    if missing or "name" not in values:
        return None
    if "bulk_modulus" not in params and params["eos"] == "tillotson":
        params["bulk_modulus"] = params["tillotson_A"]  # K of the Tillotson form at rho0, e = 0
    if "bulk_modulus" not in params:      # Mie-Grueneisen without K: the Hugoniot's rho0 c0^2
        c0 = params["gruneisen_c0"]
        params["bulk_modulus"] = params["density"] * c0 * c0
        if not math.isfinite(params["bulk_modulus"]):
            problems.error(node, f"the bulk modulus density * gruneisen_c0^2 = "
                           f"{params['density']:.6g} kg/m3 * ({c0:.6g} m/s)^2 is not a finite "
                           f"number: give bulk_modulus, or a smaller gruneisen_c0", "gruneisen_c0")
            return None
    return Material(name=values["name"], **params)


# ---------------------------------------------------------------- primitives and boundaries

def _rotation(node: Node, values: dict, problems: Problems):
    given = [name for name in ("axis", "angle", "direction") if name in values]
    if "direction" in values and ("axis" in values or "angle" in values):
        problems.error(node, "give either 'direction' or 'axis' and 'angle', not both")
        return None
    if ("axis" in values) != ("angle" in values):
        missing = "angle" if "axis" in values else "axis"
        problems.error(node, f"missing required attribute '{missing}' (rotation needs axis "
                             f"and angle)")
        return None
    try:
        if "direction" in values:
            return geometry.rotation_from_direction(values["direction"])
        if given:
            return geometry.rotation_from_axis_angle(values["axis"], values["angle"])
    except ValueError as error:
        problems.error(node, str(error), given[0])
        return None
    return np.eye(3)


def build_shape(tag: str, values: dict) -> shapes.Shape:
    if tag == "box":
        return shapes.Box(values["size"])
    if tag == "sphere":
        return shapes.Sphere(values["radius"])
    if tag == "cylinder":
        return shapes.Cylinder(values["radius"], values["length"])
    if tag == "spherical_shell":
        return shapes.SphericalShell(values["outer_radius"], values["thickness"])
    if tag == "capsule_shell":
        return shapes.CapsuleShell(values["radius"], values["length"], values["thickness"],
                                     values.get("partitions", 0),
                                     values.get("partition_thickness", values["thickness"]))
    return shapes.HollowBox(values["size"], values["wall_thickness"],
                              values.get("partitions", (0, 0, 0)),
                              values.get("partition_thickness", values["wall_thickness"]))


def build_primitive(node: Node, values: dict, problems: Problems, first: bool):
    """A geometry.Primitive, or None. `first`: the body's first primitive (adds material)."""
    if node in problems.failed:
        return None
    errors_before = problems.count()
    operation = "union"
    chosen = [name for name in ("subtract", "intersect", "fixed") if values.get(name)]
    if len(chosen) > 1:
        problems.error(node, f"a primitive cannot both {chosen[0]} and {chosen[1]}: fixed "
                             f"selects particles of the body held at rest, the others shape it",
                       chosen[1])
    elif chosen:
        operation = {"subtract": "subtract", "intersect": "intersect", "fixed": "fix"}[chosen[0]]
        if first:
            what = "be fixed" if operation == "fix" else operation
            problems.error(node, f"the first primitive of a body cannot {what}: "
                                 f"it defines the body's material and lattice", chosen[0])
    rotation = _rotation(node, values, problems)
    if problems.count() > errors_before:
        return None
    shape = build_shape(node.tag, values)
    for attribute, message in shape.problems():
        problems.error(node, message, attribute)
    if problems.count() > errors_before:
        return None
    return geometry.Primitive(shape, np.array(values["center"]), rotation, operation)


def build_boundary(node: Node, values: dict, problems: Problems):
    if node in problems.failed:
        return None
    try:
        unit = tuple(float(v) for v in geometry.unit_vector(values["normal"], "the normal"))
    except ValueError as error:
        problems.error(node, str(error), "normal")
        return None
    friction = values.get("friction", 0.0)
    if "friction" in values and values["type"] != "wall":
        problems.error(node, "friction acts only on a wall (type='wall'): a symmetry plane "
                       "mirrors the body, it has no surface to rub on", "friction")
        return None
    rule = values.get("rule", "contact")
    if "rule" in values and values["type"] != "wall":
        problems.error(node, "rule chooses how a wall's image pairs act (type='wall'): a "
                       "symmetry plane's are always the mirror problem's", "rule")
        return None
    if rule == "mirror" and friction > 0.0:
        problems.error(node, "rule='mirror' makes a pressed wall pair the frictionless mirror "
                       "problem's: it takes no friction (friction='0' or rule='contact')",
                       "friction")
        return None
    return description.Boundary(values["type"], tuple(values["point"]), unit, friction, rule)


def check_symmetry_planes(nodes_and_boundaries, problems: Problems, two_h: float):
    """Symmetry planes must be mutually perpendicular, or parallel and facing each other (a
    laterally confined slab, at most one pair per direction) at least 2h apart: the solver's
    mirror images leave out the combined image of a facing pair (boundaries.py), which only a
    particle within 2h of both planes would see."""
    planes = [(n, b) for n, b in nodes_and_boundaries if b.type == "symmetry"]
    tolerance = defaults.SCENE["perpendicular_tolerance"]
    for index, (node_a, a) in enumerate(planes):
        for node_b, b in planes[index + 1:]:
            cosine = float(np.dot(a.normal, b.normal))
            if abs(cosine) <= tolerance:
                continue
            where = f"the one on line {node_a.line}"
            if cosine < -1.0 + tolerance:
                gap = float(np.dot(np.subtract(b.point, a.point), a.normal))
                if gap <= 0.0:
                    problems.error(node_b, f"symmetry plane faces away from {where}: no point "
                                   "lies on the kept side of both (normals point into the "
                                   "simulated side)", "point")
                elif gap < two_h:
                    problems.error(node_b, f"symmetry plane is {gap * 1e3:.4g} mm from {where}, "
                                   f"less than 2h = {two_h * 1e3:.4g} mm: the mirror images "
                                   "of two facing planes are exact only for a slab wider than "
                                   "2h", "point")
            elif cosine > 1.0 - tolerance:
                problems.error(node_b, f"symmetry plane is parallel to {where} with the same "
                               "normal: two parallel planes must face each other", "normal")
            else:
                problems.error(node_b, f"symmetry plane is neither perpendicular nor parallel to "
                               f"{where}: symmetry planes must be mutually perpendicular, or "
                               "parallel and facing each other", "normal")


# ---------------------------------------------------------------- output

def _slice_points(node: Node, values: dict, problems: Problems):
    wanted = description.SLICE_POINT_COUNTS[values["type"]]
    parts = [part for part in node.attrib["points"].split(";") if part.strip()]
    if len(parts) != wanted:
        problems.error(node, f'a {values["type"]} slice takes {wanted} points separated by '
                             f"';', got {len(parts)}", "points")
        return None
    try:
        return tuple(tuple(parse_numbers(part, "length", 3)) for part in parts)
    except UnitError as error:
        problems.error(node, str(error), "points")
        return None


def _slice(node: Node, values: dict, every: float, problems: Problems):
    """A SliceSpec, or None; checks what it can even when other attributes were bad."""
    points = resolution = None
    if "type" in values and "points" in values:
        points = _slice_points(node, values, problems)
    if "type" in values and "resolution" in values:
        resolution = values["resolution"]
        wanted = description.SLICE_POINT_COUNTS[values["type"]] - 1
        if len(resolution) != wanted:
            problems.error(node, f'a {values["type"]} slice takes {wanted} resolution '
                                 f'number{"s" * (wanted > 1)}, got {len(resolution)}',
                           "resolution")
    if node in problems.failed:
        return None
    return SliceSpec(values["name"], values["type"], points, resolution, values["fields"],
                     values.get("every", every))


def _frame(node: Node, values: dict, every: float, problems: Problems, name: str):
    field = values.get("field", defaults.FRAMES["field"])
    spec = FrameSpec(name=name, every=values.get("every", every), field=field,
                     width=values.get("width", defaults.FRAMES["width"]),
                     height=values.get("height", defaults.FRAMES["height"]),
                     camera=values.get("camera"), look_at=values.get("look_at"),
                     up=values.get("up", defaults.FRAMES["up"]),
                     fov=values.get("fov", defaults.FRAMES["fov"]),
                     section=values.get("section"), section_point=values.get("section_point"),
                     failed=values.get("failed", defaults.FRAMES["failed"]),
                     renderer=values.get("renderer", defaults.FRAMES["renderer"]))
    if "range" in values:
        dimension = description.FIELD_DIMENSIONS[field]
        try:
            low, high = parse_numbers(values["range"], dimension, 2,
                                      expected=f"two values of {field} (low high)")
        except UnitError as error:
            problems.error(node, str(error), "range")
            return spec
        if not (math.isfinite(low) and math.isfinite(high)):
            problems.error(node, f"both ends must be finite, got '{values['range']}'", "range")
        elif not low < high:
            problems.error(node, f"low must be below high, got '{values['range']}'", "range")
        spec.range = (low, high)
    if spec.section is not None and not any(spec.section):
        problems.error(node, "the section normal is the zero vector", "section")
    if spec.up is not None and not any(spec.up):
        problems.error(node, "the up direction is the zero vector", "up")
    return spec


def build_output(node: Node, values_of, problems: Problems, end_time: float, scene_name: str):
    """OutputSettings of an <output> node; values_of(node) gives a child's converted values."""
    values = values_of(node)
    every = values.get("every", end_time * defaults.OUTPUT["every_fraction"])
    settings = OutputSettings(
        dir=values.get("dir", defaults.OUTPUT["dir"].format(scene=scene_name)), every=every,
        checkpoint_every=values.get("checkpoint_every", defaults.OUTPUT["checkpoint_every"]))
    names = {}
    for child in node.children:
        child_values = values_of(child)
        if child.tag == "particles":
            settings.particles = ParticleOutput(child_values.get("every", every))
            continue
        if child.tag == "frames":
            name = child_values.get("name")
            if name is None:
                name = "frames"
                if any(c.tag == "frames" for c in node.children[:node.children.index(child)]):
                    problems.error(child, "only the first <frames> may omit 'name'")
            settings.frames.append(_frame(child, child_values, every, problems, name))
        elif child.tag == "slice":
            spec = _slice(child, child_values, every, problems)
            if spec is None:
                continue
            name = spec.name
            settings.slices.append(spec)
        else:
            continue
        if name in names:
            problems.error(child, f"name '{name}' already used on line {names[name]}", "name")
        names.setdefault(name, child.line)
    return settings

"""Read a scene file (XML, docs/scene-format.md) into a SceneDescription.

    load_scene(path, overrides=(), dx=None, out_dir=None) -> SceneDescription
    load_scene_string(text, source_name="<string>", ...) -> SceneDescription

Order of work: parse (line numbers kept) -> apply overrides, dx and out_dir to the tree ->
check every element and attribute -> build materials, bodies' primitives, boundaries, output
-> raise InputError with ALL problems found so far -> fill bodies with particles (symmetry
planes cut them) -> raise for empty bodies -> warnings (overlaps, particles behind walls) ->
the resolved scene as XML text (presets expanded, overrides applied), which reads back to the
same description.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Optional

import numpy as np

from taichi_sph.scene import defaults, description, geometry, presets
from taichi_sph.scene.description import Body, SceneDescription, SolverSettings
from taichi_sph.errors import InputError
from taichi_sph.scene.elements import (build_boundary, build_material, build_output, build_primitive,
                             build_solver, check_node, check_symmetry_planes)
from taichi_sph.scene.schema import (ELEMENTS, MATERIAL_FIELDS, PRIMITIVES, ROOT, closest,
                           format_value)
from taichi_sph.scene.overrides import apply_overrides, find_or_add
from taichi_sph.scene.xml_tree import Node, Problems, parse_xml, to_xml
from taichi_sph.scene.units import format_quantity

# <frames> attributes a resolved scene leaves out at their default (added after scenes and
# checkpoints had been written without them)
_UNWRITTEN_DEFAULTS = {"failed": defaults.FRAMES["failed"], "renderer": defaults.FRAMES["renderer"]}

def load_scene(path, overrides=(), dx: Optional[float] = None, out_dir: Optional[str] = None,
               generate: bool = True) -> SceneDescription:
    """Read the scene file at `path`.

    overrides: strings "NAME.ATTRIBUTE=VALUE" (NAME = solver, output, scene, or the name of a
    body, material, frames, slice or boundary), applied to the XML before it is checked.
    dx: if given [m], the lattice spacing of every body. out_dir: replaces <output dir>.
    generate: False skips the particles (bodies get empty position arrays): a quick check.
    Raises InputError listing every problem found."""
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise InputError([f"{path}: cannot read the scene file: {error.strerror}"]) from None
    return load_scene_string(data, str(path), overrides, dx, out_dir, generate)


def load_scene_string(text, source_name: str = "<string>", overrides=(),
                      dx: Optional[float] = None, out_dir: Optional[str] = None,
                      generate: bool = True) -> SceneDescription:
    """As load_scene, from XML text (str or bytes); messages name `source_name`."""
    root = parse_xml(text, source_name)
    problems = Problems(source_name)
    if root.tag != ROOT:
        problems.error(root, f"the root element must be <{ROOT}>")
        problems.raise_if_any()
    apply_overrides(root, list(overrides), problems)
    if dx is not None:
        for body in root.children_named("body"):
            body.attrib["dx"] = format_quantity(dx, "length")
            body.overridden["dx"] = f"dx={dx:.6g} m"
    if out_dir is not None:
        output = find_or_add(root, "output")
        output.attrib["dir"] = str(out_dir)
        output.overridden["dir"] = f"out_dir={out_dir}"
    values = check_tree(root, problems)
    name = values[root].get("name") or _name_from_source(source_name)
    scene = _build(root, values, problems, name)
    problems.raise_if_any()
    bodies = _make_bodies(scene, values, problems, generate)
    problems.raise_if_any()
    if generate:
        _warn_overlaps(scene, bodies, problems)
        _warn_behind_walls(scene, bodies, problems)
    result = SceneDescription(
        name=name,
        solver=scene["solver"], materials=scene["materials"], bodies=bodies,
        boundaries=[b for _, b in scene["boundaries"]], output=scene["output"],
        source=source_name, warnings=problems.warnings)
    result.resolved_xml = resolved_xml(result, root, values, scene)
    return result


# ---------------------------------------------------------------- checking and building

def check_tree(root: Node, problems: Problems) -> dict:
    """Convert every known element's attributes; report unknown, misplaced, repeated elements.
    -> {node: values}. Unknown elements (and what they contain) get no entry."""
    values = {root: check_node(root, problems)}

    def visit(node: Node):
        spec = ELEMENTS[node.tag]
        seen = {}
        for child in node.children:
            if child.tag not in spec.children:
                allowed = ", ".join(f"<{t}>" for t in spec.children) or "none"
                problems.error(child, f"unknown element <{child.tag}>"
                                      f"{closest(child.tag, spec.children)}; allowed in "
                                      f"<{node.tag}>: {allowed}", name_the_primitive=False)
                continue
            if ELEMENTS[child.tag].unique and child.tag in seen:
                problems.error(child, f"only one <{child.tag}> allowed (the first is on line "
                                      f"{seen[child.tag]})")
            seen.setdefault(child.tag, child.line)
            values[child] = check_node(child, problems)
            visit(child)

    visit(root)
    return values


def _unique_names(nodes, values, kind: str, problems: Problems) -> dict:
    first_line = {}
    for node in nodes:
        name = values[node].get("name")
        if name is None:
            continue
        if name in first_line:
            problems.error(node, f"duplicate {kind} name '{name}' (first on line "
                                 f"{first_line[name]})", "name")
        first_line.setdefault(name, node.line)
    return first_line


def _name_from_source(source_name: str) -> str:
    """Scene name when <scene> has none: the file's stem, or "scene"."""
    if source_name.startswith("<"):
        return "scene"
    return Path(source_name).stem or "scene"


def _build(root: Node, values: dict, problems: Problems, scene_name: str) -> dict:
    """Everything but particles: solver, materials, bodies (node, primitives), boundaries."""
    checked = [node for node in root.children if node in values]
    of_tag = {tag: [n for n in checked if n.tag == tag] for tag in ELEMENTS}
    solver = (build_solver(of_tag["solver"][0], values[of_tag["solver"][0]], problems)
              if of_tag["solver"] else SolverSettings())
    material_names = _unique_names(of_tag["material"], values, "material", problems)
    materials = {}
    for node in of_tag["material"]:
        material = build_material(node, values[node], problems)
        if material is not None and material.name not in materials:
            materials[material.name] = material
    _unique_names(of_tag["body"], values, "body", problems)
    bodies = []
    for node in of_tag["body"]:
        material = values[node].get("material")
        if material is not None and material not in material_names:
            hint = closest(material, material_names)
            if material in presets.PRESETS:
                hint = (f" (a preset of that name exists: add <material name=\"{material}\" "
                        f"preset=\"{material}\"/>)")
            problems.error(node, f"unknown material '{material}'{hint}", "material")
        shapes = [child for child in node.children if child in values]
        if not shapes and not node.children:
            problems.error(node, f"the body has no primitive ({', '.join(PRIMITIVES)})")
        primitives = [build_primitive(child, values[child], problems, index == 0)
                      for index, child in enumerate(shapes)]
        bodies.append((node, primitives))
    boundaries = []
    _unique_names(of_tag["boundary"], values, "boundary", problems)
    for node in of_tag["boundary"]:
        boundary = build_boundary(node, values[node], problems)
        if boundary is not None:
            boundaries.append((node, boundary))
    spacings = [values[node]["dx"] for node in of_tag["body"] if values[node].get("dx")]
    check_symmetry_planes(boundaries, problems, 2.0 * solver.h_factor * max(spacings, default=0.0))
    if not of_tag["body"]:
        problems.error(root, "the scene has no <body>: nothing to simulate")
    output = None
    if of_tag["output"]:
        output = build_output(of_tag["output"][0], lambda n: values.get(n, {}), problems,
                              solver.end_time, scene_name)
    return {"solver": solver, "materials": materials, "bodies": bodies,
            "boundaries": boundaries, "output": output}


# ---------------------------------------------------------------- particles and warnings

def _make_bodies(scene: dict, values: dict, problems: Problems, generate: bool) -> list:
    planes = [geometry.Plane(np.array(b.point), np.array(b.normal))
              for _, b in scene["boundaries"] if b.type == "symmetry"]
    bodies = []
    for node, primitives in scene["bodies"]:
        v = values[node]
        positions = np.zeros((0, 3))
        if generate:
            positions = geometry.fill_body(primitives, v["dx"], planes)
            if len(positions) == 0:
                problems.error(node, f"no particle at dx = {v['dx']:.6g} m: the body is thinner "
                                     f"than its lattice spacing or lies wholly on the removed "
                                     f"side of a symmetry plane")
            lattice = geometry.body_lattice(primitives, v["dx"])
            for plane in planes:
                if geometry.aligned_axis(lattice, plane.normal)[0] is None:
                    problems.warn(node, f"symmetry plane with normal {tuple(plane.normal)} is "
                                        f"not aligned with the body's lattice: particles "
                                        f"near it are not mirror-symmetric")
        fixed = geometry.fixed_mask(primitives, positions) if generate else None
        if fixed is not None and len(positions) and not fixed.any():
            problems.error(node, "its fixed primitives hold no particle of the body: nothing "
                                 "would be held at rest")
        bodies.append(Body(name=v["name"], material=v["material"], positions=positions,
                           dx=v["dx"], velocity=tuple(v.get("velocity", (0.0, 0.0, 0.0))),
                           role=v.get("role", "other"), temperature=v.get("temperature"),
                           fixed=fixed))
    return bodies


def _warn_overlaps(scene: dict, bodies: list, problems: Problems):
    """Warn, once per pair, when particles of one body lie inside the shape of another."""
    shapes = [primitives for _, primitives in scene["bodies"]]

    def count_inside(points, primitives) -> int:
        low, high = geometry.body_bounds(primitives)
        near = points[np.all((points > low) & (points < high), axis=1)]
        return int(np.count_nonzero(geometry.inside_body(primitives, near)))

    for i, body in enumerate(bodies):
        for j in range(i + 1, len(bodies)):
            other = bodies[j]
            a_in_b = count_inside(body.positions, shapes[j])
            b_in_a = count_inside(other.positions, shapes[i])
            if max(a_in_b, b_in_a) >= defaults.SCENE["overlap_warning_particles"]:
                problems.warn(scene["bodies"][j][0], f"bodies '{body.name}' and '{other.name}' "
                              f"overlap: {a_in_b} particles of '{body.name}' lie inside "
                              f"'{other.name}', {b_in_a} of '{other.name}' inside '{body.name}'")


def _warn_behind_walls(scene: dict, bodies: list, problems: Problems):
    for node, wall in scene["boundaries"]:
        if wall.type != "wall":
            continue
        for body in bodies:
            behind = int(np.count_nonzero((body.positions - wall.point) @ wall.normal <= 0.0))
            if behind:
                problems.warn(node, f"{behind} particles of body '{body.name}' lie behind "
                                    f"the wall (the normal points into the simulated side)")


# ---------------------------------------------------------------- the resolved scene

def _attributes(schema: dict, pairs) -> dict:
    return {name: format_value(schema[name], value) for name, value in pairs
            if value is not None}


def resolved_xml(scene: SceneDescription, root: Node, values: dict, built: dict) -> str:
    """The scene as XML with every value explicit (SI units), presets expanded."""
    out = Node("scene", {"name": scene.name})
    schema = ELEMENTS
    # only the beta settings of the mode in use, so that the scene reads back without a warning
    # (and a constant-beta scene resolves as it did before the adaptive mode existed)
    unused = ({"beta"} if scene.solver.beta_mode == "adaptive"
              else {"beta_mode", "beta_min", "beta_max", "beta_decay", "beta_gain"})
    # contact is always listed (a scene resolved before it existed bonded its bodies: its
    # checkpoint's hash no longer matches, so it is not resumed under sliding contact by
    # mistake); contact_friction only where it acts
    if scene.solver.contact == "welded":
        unused = unused | {"contact_friction"}
    # the variable smoothing length's settings only where it is on (a scene resolved before it
    # existed keeps its text, and its checkpoints their hash)
    if scene.solver.smoothing_length == "constant":
        unused = unused | {"smoothing_length", "h_min_factor", "h_max_factor"}
    # damage_interval only where it is not 1 (every step: the schedule before it existed)
    if scene.solver.damage_interval == 1:
        unused = unused | {"damage_interval"}
    out.add(Node("solver", _attributes(schema["solver"].attributes, [
        (f.name, getattr(scene.solver, f.name)) for f in dataclasses.fields(scene.solver)
        if f.name in schema["solver"].attributes and f.name not in unused])))
    for node in root.children_named("material"):
        material = scene.materials[values[node]["name"]]
        # unset constants of the model not in use (e.g. Grueneisen c0 = 0 under Murnaghan) are
        # left out: written explicitly they would not read back as positive numbers
        fields = [(f.name, getattr(material, f.name)) for f in dataclasses.fields(material)
                  if f.name in MATERIAL_FIELDS
                  and not (MATERIAL_FIELDS[f.name].check == "positive"
                           and getattr(material, f.name) == 0)]
        preset = values[node].get("preset")
        note = f"preset {preset}, model {values[node].get('model', 'seed')}" if preset else None
        out.add(Node("material", {"name": material.name, **_attributes(MATERIAL_FIELDS, fields)},
                     comment=note))
    for (node, _), body in zip(built["bodies"], scene.bodies):
        element = out.add(Node("body", _attributes(schema["body"].attributes, [
            ("name", body.name), ("material", body.material), ("dx", body.dx),
            ("velocity", body.velocity), ("role", body.role), ("temperature", body.temperature)])))
        for child in node.children:
            element.add(Node(child.tag, _attributes(schema[child.tag].attributes,
                                                    values[child].items())))
    for node, _ in built["boundaries"]:
        out.add(Node("boundary", _attributes(schema["boundary"].attributes, values[node].items())))
    if scene.output is not None:
        out.add(_output_node(scene.output))
    return to_xml(out)


def _output_node(output: description.OutputSettings) -> Node:
    schema = ELEMENTS
    node = Node("output", _attributes(schema["output"].attributes, [
        ("dir", output.dir), ("every", output.every),
        ("checkpoint_every", output.checkpoint_every)]))
    if output.particles is not None:
        node.add(Node("particles", _attributes(schema["particles"].attributes,
                                               [("every", output.particles.every)])))
    for frame in output.frames:
        # failed and renderer only when not the default (a scene resolved before they existed
        # keeps its text, and its checkpoints their hash)
        pairs = [(f.name, getattr(frame, f.name)) for f in dataclasses.fields(frame)
                 if f.name != "range" and not (f.name in _UNWRITTEN_DEFAULTS
                                               and getattr(frame, f.name) == _UNWRITTEN_DEFAULTS[f.name])]
        attrs = _attributes(schema["frames"].attributes, pairs)
        if frame.range is not None:
            attrs["range"] = format_quantity(frame.range,
                                             description.FIELD_DIMENSIONS[frame.field])
        node.add(Node("frames", attrs))
    for spec in output.slices:
        attrs = _attributes(schema["slice"].attributes, [
            ("name", spec.name), ("type", spec.type), ("resolution", spec.resolution),
            ("fields", spec.fields), ("every", spec.every)])
        attrs["points"] = "; ".join(format_quantity(p, "length") for p in spec.points)
        node.add(Node("slice", attrs))
    return node

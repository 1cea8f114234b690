"""Scene overrides, "NAME.ATTRIBUTE=VALUE" (the CLI's --set, sweeps' --vary, docs/scene-format.md):
which element of a scene's tree an override names, and its value in the file."""
from pathlib import Path

from taichi_sph.errors import InputError
from taichi_sph.scene.schema import ELEMENTS, ROOT, closest
from taichi_sph.scene.xml_tree import Node, Problems, parse_xml

NAMED_TAGS = ("body", "material", "frames", "slice", "boundary")   # elements an override may name


def find_or_add(root: Node, tag: str) -> Node:
    found = root.children_named(tag)
    if found:
        return found[0]
    node = Node(tag, line=root.line, parent=root)
    root.children.insert(0 if tag == "solver" else len(root.children), node)
    return node


def _walk(node: Node):
    yield node
    for child in node.children:
        yield from _walk(child)


def named_elements(root: Node) -> dict:
    """name -> the <body>, <material>, <frames>, <slice> and <boundary> elements of that name."""
    named = {}
    for node in _walk(root):
        if node.tag in NAMED_TAGS and "name" in node.attrib:
            named.setdefault(node.attrib["name"], []).append(node)
    return named


def override_target(root: Node, named: dict, name: str, attribute: str):
    """((tag, node), None): the element whose `attribute` NAME.ATTRIBUTE sets (node None: a
    <solver> or <output> the file does not have yet), or (None, message) naming the problem.
    NAME is solver, output, scene, the name of a body, material, frames, slice or boundary, or
    BODY.PRIMITIVE (its first primitive of that kind). The one resolution of overrides: the
    scene reader (apply_overrides) and sweeps (current_value) use it."""
    if name in ("solver", "output"):
        candidates = [(name, None)]
    elif name == "scene":
        candidates = [(ROOT, root)]
    else:
        candidates = [(node.tag, node) for node in named.get(name, [])]
        owner, _, tag = name.rpartition(".")
        if not candidates and owner in named:      # BODY.PRIMITIVE.ATTRIBUTE
            candidates = [(child.tag, child) for node in named[owner]
                          for child in node.children if child.tag == tag][:1]
    if not candidates:
        choices = ["solver", "output", "scene"] + list(named)
        return None, (f"no element named '{name}'{closest(name, choices)}; NAME is solver, "
                      "output, scene, the name of a body, material, frames, slice or boundary, or "
                      "BODY.PRIMITIVE (its first primitive of that kind)")
    fitting = [(tag, node) for tag, node in candidates if attribute in ELEMENTS[tag].attributes]
    if not fitting:
        tag = candidates[0][0]
        return None, (f"<{tag}> has no attribute '{attribute}'"
                      f"{closest(attribute, ELEMENTS[tag].attributes)}")
    if len(fitting) > 1:
        return None, (f"'{name}' names several elements ("
                      f"{', '.join('<' + t + '>' for t, _ in fitting)})")
    return fitting[0], None


def apply_overrides(root: Node, overrides: list, problems: Problems):
    """Set the attributes named by "NAME.ATTRIBUTE=VALUE" strings; report those naming nothing."""
    named = named_elements(root)
    for text in overrides:
        where = f"override '{text}'"
        target, equals, value = text.partition("=")
        name, dot, attribute = target.strip().rpartition(".")
        if not equals or not dot or not name or not attribute:
            problems.plain_error(f"{where}: expected NAME.ATTRIBUTE=VALUE")
            continue
        found, message = override_target(root, named, name, attribute)
        if found is None:
            problems.plain_error(f"{where}: {message}")
            continue
        tag, node = found
        node = node if node is not None else find_or_add(root, tag)
        node.attrib[attribute] = value.strip()
        node.overridden[attribute] = where


def scene_tree(path) -> Node:
    """The element tree of the scene file at `path` (InputError when it cannot be read)."""
    try:
        data = Path(path).read_bytes()
    except OSError as error:
        raise InputError([f"{path}: cannot read the scene file: {error.strerror}"]) from None
    return parse_xml(data, str(path))


def current_value(root: Node, target: str):
    """The text NAME.ATTRIBUTE has in the scene tree `root` before any override (None when the
    file does not write it, or the target names nothing: reading the scene reports that)."""
    name, _, attribute = target.rpartition(".")
    found, _ = override_target(root, named_elements(root), name, attribute)
    if found is None:
        return None
    tag, node = found
    if node is None:
        existing = root.children_named(tag)
        node = existing[0] if existing else None
    return None if node is None else node.attrib.get(attribute)

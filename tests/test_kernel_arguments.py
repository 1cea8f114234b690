"""Every Taichi kernel of the package takes at most MAX_ARRAY_ARGUMENTS ndarray arguments:
the Vulkan limit on array arguments (docs/taichi-notes.md, "Kernels"), pinned on the CPU, where
the suite runs, so that the GPU path keeps working. A kernel that needs more arrays must pack
them (a matrix or a 2-D array) instead.

It reads the kernels' signatures (the annotations of the decorated Python functions), so it
compiles nothing. Arrays reaching a kernel through ti.template() parameters are not counted:
the package passes none that way.
"""
import importlib
import inspect
import pkgutil

import taichi as ti
from taichi.lang.argpack import ArgPackType
from taichi.types.ndarray_type import NdarrayType

import taichi_sph

MAX_ARRAY_ARGUMENTS = 30


def is_kernel(obj) -> bool:
    """A function decorated with @ti.kernel (Taichi 1.7.4 marks the wrapper)."""
    return callable(obj) and getattr(obj, "_is_wrapped_kernel", False)


def _arrays_of(name, annotation) -> list:
    """The ndarrays an annotation stands for: itself, or (ti.types.argpack) its members', nested
    packs included: a pack's ndarrays count one each on Vulkan (docs/taichi-notes.md)."""
    if isinstance(annotation, NdarrayType) or annotation is NdarrayType:
        return [name]
    if isinstance(annotation, ArgPackType):
        return [array for member, member_type in annotation.members.items()
                for array in _arrays_of(f"{name}.{member}", member_type)]
    return []


def array_arguments(kernel) -> list:
    """Names of a kernel's ndarray arguments: parameters annotated as ti.types.ndarray (called or
    bare) and the ndarray members of its ti.types.argpack parameters ('pack.member')."""
    function = getattr(kernel, "__wrapped__", kernel)      # a kernel's Python function
    return [array for name, parameter in inspect.signature(function).parameters.items()
            for array in _arrays_of(name, parameter.annotation)]


def package_kernels(package=taichi_sph) -> dict:
    """'module.name' -> kernel for every kernel defined at module level in `package`, and in
    classes of its modules."""
    found = {}
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        if info.name.endswith(".__main__"):          # the command line: runs when imported
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            holders = [(name, obj)]
            if inspect.isclass(obj) and obj.__module__ == module.__name__:
                holders = [(f"{name}.{attr}", value) for attr, value in vars(obj).items()]
            for label, value in holders:
                if is_kernel(value) and value.__module__ == module.__name__:
                    found[f"{module.__name__}.{label}"] = value
    return found


def test_the_kernels_are_found():
    kernels = package_kernels()
    assert "taichi_sph.solver.pair_loop.compute_rates" in kernels
    assert len(kernels) >= 20, sorted(kernels)
    assert len(array_arguments(kernels["taichi_sph.solver.pair_loop.compute_rates"])) > 20


def test_no_kernel_takes_more_array_arguments_than_lavapipe_runs():
    over = {name: len(array_arguments(kernel)) for name, kernel in package_kernels().items()
            if len(array_arguments(kernel)) > MAX_ARRAY_ARGUMENTS}
    assert not over, (f"kernels with more than {MAX_ARRAY_ARGUMENTS} ndarray arguments (the Vulkan "
                      f"limit, docs/taichi-notes.md; pack arrays into matrices or 2-D arrays): "
                      f"{over}")


def test_the_count_sees_a_kernel_over_the_limit():
    """The counter itself: a kernel of 33 ndarray parameters is counted as 33 (not compiled)."""
    names = [f"a{j}" for j in range(33)]
    source = "def probe(" + ", ".join(f"{n}: ti.types.ndarray(ndim=1)" for n in names) + \
        ", n: ti.i32):\n    pass\n"
    namespace = {"ti": ti}
    exec(source, namespace)  # only its signature is read: Taichi never sees its source
    assert len(array_arguments(namespace["probe"])) == 33


def test_the_count_sees_the_arrays_in_an_argument_pack():
    """Nine ndarrays in a ti.types.argpack (one of them in a nested pack) and one positional
    ndarray count as ten."""
    inner = ti.types.argpack(c=ti.types.ndarray(ndim=1))
    pack = ti.types.argpack(inner=inner, **{f"a{j}": ti.types.ndarray(ndim=1) for j in range(8)})
    source = "def probe(p: pack, b: ti.types.ndarray(ndim=1), n: ti.i32):\n    pass\n"
    namespace = {"ti": ti, "pack": pack}
    exec(source, namespace)  # only its signature is read: Taichi never sees its source
    assert len(array_arguments(namespace["probe"])) == 10

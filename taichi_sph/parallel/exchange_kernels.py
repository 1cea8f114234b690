"""Device kernels of the exchange of a decomposed run (parallel/distributed.py): classify the particles by
destination box (neighbours.scatter_by_key then places them in that order), select those near a box,
pack and unpack arrays to and from the send/receive buffers."""
import taichi as ti


@ti.kernel
def classify(n: ti.i32, rank: ti.i32, process: ti.types.ndarray(dtype=ti.i32, ndim=1),
              position: ti.types.ndarray(ndim=1), boxes: ti.types.ndarray(dtype=float, ndim=2),
              n_boxes: ti.i32, group: ti.types.ndarray(dtype=ti.i32, ndim=1),
              counts: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """group[i] = 1 + the process whose box holds particle i (an owned one), or 0 (a halo copy:
    dropped); counts[group[i]] += 1 (then neighbours.scatter_by_key places the particles by group)."""
    for i in range(n):
        d = -1
        if process[i] == rank:
            x = position[i]
            for b in range(n_boxes):
                if d < 0:
                    if (x[0] >= boxes[b, 0] and x[1] >= boxes[b, 1] and x[2] >= boxes[b, 2]
                            and x[0] < boxes[b, 3] and x[1] < boxes[b, 4] and x[2] < boxes[b, 5]):
                        d = b
            if d < 0:
                d = rank  # a non-finite position: kept here, the health check reports it
        group[i] = d + 1
        ti.atomic_add(counts[d + 1], 1)


@ti.func
def gap_to_box(x, box: ti.template()):
    """Per axis, how far point x lies outside the box (min xyz, max xyz; 0 inside)."""
    gap = ti.Vector([0.0, 0.0, 0.0])
    for d in ti.static(range(3)):
        gap[d] = ti.max(0.0, ti.max(box[d] - x[d], x[d] - box[3 + d]))
    return gap


@ti.kernel
def select_near(n: ti.i32, position: ti.types.ndarray(ndim=1),
                 box: ti.types.ndarray(dtype=float, ndim=1), width: float,
                 index: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 counter: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """index[0 .. counter[0]) = the particles (of slots 0 .. n) within `width` of the box."""
    counter[0] = 0
    for i in range(n):
        gap = gap_to_box(position[i], box)
        if gap.dot(gap) < width * width:
            index[ti.atomic_add(counter[0], 1)] = i


@ti.kernel
def pack_columns(source: ti.types.ndarray(), width: ti.template(), index: ti.types.ndarray(dtype=ti.i32, ndim=1),
          indexed: ti.i32, start: ti.i32, count: ti.i32, target: ti.types.ndarray(ndim=2),
          column: ti.i32):
    """target[j, column ..] = the value (width 0: a scalar; 9 or 27: a 3x3 or 9x3 matrix, the
    slopes, row after row; else a vector of `width`) of particle index[j] (`indexed`) or start + j: one
    array into its columns of a message."""
    for j in range(count):
        k = start + j
        if indexed != 0:
            k = index[j]
        if ti.static(width == 0):
            target[j, column] = source[k]
        elif ti.static(width == 9 or width == 27):
            value = source[k]
            for a, b in ti.static(ti.ndrange(width // 3, 3)):
                target[j, column + 3 * a + b] = value[a, b]
        else:
            value = source[k]
            for c in ti.static(range(width)):
                target[j, column + c] = value[c]


@ti.kernel
def unpack_columns(source: ti.types.ndarray(ndim=2), column: ti.i32, count: ti.i32,
            target: ti.types.ndarray(), width: ti.template(), start: ti.i32):
    """The inverse of pack_columns: columns of a received message into slots start .. start + count."""
    for j in range(count):
        if ti.static(width == 0):
            target[start + j] = source[j, column]
        elif ti.static(width == 9 or width == 27):
            value = target[start + j]
            for a, b in ti.static(ti.ndrange(width // 3, 3)):
                value[a, b] = source[j, column + 3 * a + b]
            target[start + j] = value
        else:
            value = target[start + j]
            for c in ti.static(range(width)):
                value[c] = source[j, column + c]
            target[start + j] = value


@ti.kernel
def fill_int(target: ti.types.ndarray(dtype=ti.i32, ndim=1), start: ti.i32, count: ti.i32,
              value: ti.i32):
    for j in range(count):
        target[start + j] = value




@ti.kernel
def owned_first_key(n: ti.i32, rank: ti.i32, process: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     group: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """group[i] = 0 for an owned particle, 1 for a halo copy (neighbours.scatter_by_key then
    places the owned ones first)."""
    for i in range(n):
        group[i] = 0 if process[i] == rank else 1


@ti.kernel
def count_plastic(n: ti.i32, rank: ti.i32, process: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   failed: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   plastic_strain_increment: ti.types.ndarray(dtype=float, ndim=1)) -> ti.i32:
    """The number of intact owned particles (of slots 0 .. n) with a nonzero plastic increment."""
    count = 0
    for i in range(n):
        if process[i] == rank and failed[i] == 0 and plastic_strain_increment[i] != 0.0:
            count += 1
    return count


@ti.kernel
def farthest_outside(n: ti.i32, position: ti.types.ndarray(ndim=1),
                      box: ti.types.ndarray(dtype=float, ndim=1),
                      result: ti.types.ndarray(dtype=float, ndim=1)):
    """result[0] = the largest distance of a particle (of slots 0 .. n) from the box (0 inside)."""
    result[0] = 0.0
    for i in range(n):
        ti.atomic_max(result[0], gap_to_box(position[i], box).norm())

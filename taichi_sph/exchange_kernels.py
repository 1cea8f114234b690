"""Device kernels of the exchange of a decomposed run (parallel.py): classify the particles by
destination box, place them in destination order, select those near a box, pack and unpack
arrays to and from the send/receive buffers."""
import taichi as ti


@ti.kernel
def _classify(n: ti.i32, rank: ti.i32, process: ti.types.ndarray(dtype=ti.i32, ndim=1),
              position: ti.types.ndarray(ndim=1), boxes: ti.types.ndarray(dtype=float, ndim=2),
              n_boxes: ti.i32, destination: ti.types.ndarray(dtype=ti.i32, ndim=1),
              counts: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """destination[i] = the process whose box holds particle i (an owned one), or -1 (a halo
    copy: dropped); counts[d + 1] += 1."""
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
        destination[i] = d
        ti.atomic_add(counts[d + 1], 1)


@ti.kernel
def _place(n: ti.i32, destination: ti.types.ndarray(dtype=ti.i32, ndim=1),
           start: ti.types.ndarray(dtype=ti.i32, ndim=1),
           fill: ti.types.ndarray(dtype=ti.i32, ndim=1),
           order: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """order[start[d + 1] + k] = the k-th particle (in no particular order) with destination d."""
    for i in range(n):
        d = destination[i] + 1
        order[start[d] + ti.atomic_add(fill[d], 1)] = i


@ti.kernel
def _select_near(n: ti.i32, position: ti.types.ndarray(ndim=1),
                 box: ti.types.ndarray(dtype=float, ndim=1), width: float,
                 index: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 counter: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """index[0 .. counter[0]) = the particles (of slots 0 .. n) within `width` of the box."""
    counter[0] = 0
    for i in range(n):
        x = position[i]
        gap = ti.Vector([0.0, 0.0, 0.0])
        for d in ti.static(range(3)):
            gap[d] = ti.max(0.0, ti.max(box[d] - x[d], x[d] - box[3 + d]))
        if gap.dot(gap) < width * width:
            index[ti.atomic_add(counter[0], 1)] = i


@ti.kernel
def _pack_range(source: ti.types.ndarray(), start: ti.i32, count: ti.i32,
                target: ti.types.ndarray()):
    for j in range(count):
        target[j] = source[start + j]


@ti.kernel
def _pack_indexed(source: ti.types.ndarray(), index: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  count: ti.i32, target: ti.types.ndarray()):
    for j in range(count):
        target[j] = source[index[j]]


@ti.kernel
def _unpack(source: ti.types.ndarray(), count: ti.i32, target: ti.types.ndarray(), start: ti.i32):
    for j in range(count):
        target[start + j] = source[j]


@ti.kernel
def _fill_int(target: ti.types.ndarray(dtype=ti.i32, ndim=1), start: ti.i32, count: ti.i32,
              value: ti.i32):
    for j in range(count):
        target[start + j] = value



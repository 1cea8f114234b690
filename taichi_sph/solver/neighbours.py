"""Dense-grid neighbour search by counting sort, rebuilt every step.

Cells are cubes of edge >= 2 h_max / `cells_per_support` over the particles' bounding box. A pair
within the kernel support 2 h_max lies at most `cells_per_support` cells apart along each axis;
the pair loop visits, around the query's cell, only the (y, z) rows of cells that reach within
2 h_max of it, and in each row only the x range that does (`stencil_rows` / `row_slots`). Build
(all on the device):

1. bounding box of the particles (blocked min/max reduction: one atomic per block, not per particle);
2. grid parameters: edge = max(2 h_max / cells_per_support, (volume / capacity)^(1/3)) — when the
   particles spread so far that the grid would exceed its capacity the cells grow instead (still
   correct, only slower), so nothing is ever written out of bounds and no particle is lost;
3. per-cell counts (atomic integer adds), exclusive prefix sum (two-level blocked scan, runs on
   every backend — Taichi's PrefixSumExecutor does not run on the CPU), scatter;
4. within each cell, slots sorted by particle id, so that the order of every neighbour sum is
   deterministic (a resumed run reproduces an uninterrupted one);
5. all particle arrays gathered into cell order (each gathered into the scratch array of its kind,
   which then swaps roles with it: no copy back), so pair loops read neighbours contiguously.

Pair loops then gather only. After the build, cell c holds slots
`cell_start[c] .. cell_start[c + 1]` (= `cell_start[c] + cell_count[c]`). Cells are numbered
x fastest, so the cells x0..x1 of one (y, z) row are the single slot range
`cell_start[row + x0] .. cell_start[row + x1 + 1]`.
"""

import taichi as ti

from taichi_sph.scene import defaults
from taichi_sph.solver import runtime

# grid_real: origin x y z, cell edge, search radius in cells (2 h_max / edge plus a round-off
# margin); its slots by name (GR_*)
GR_ORIGIN = 0           # origin x, y, z: slots 0, 1, 2
GR_EDGE = 3             # cell edge [m]
GR_RADIUS = 4           # search radius [cells]
GRID_REAL = 5
# grid_int: dims x y z, number of cells (of this grid), cell offset x y z (global cell coordinates
# of this grid's cell (0, 0, 0)), global dims x y z (GI_*). A single process's grid is the whole
# global grid (offset 0). A process of a domain-decomposed run (parallel/distributed.py) holds
# the block of cells of the global grid that covers its own and its halo particles: the global
# grid (origin, edge, search radius) is the one a single process would build over all
# particles, so every pair sum visits its neighbours in the same order as in a single-process
# run.
GI_DIMS = 0             # this grid's cells along x, y, z: slots 0, 1, 2
GI_CELLS = 3            # number of cells of this grid
GI_OFFSET = 4           # global cell coordinates of this grid's cell (0, 0, 0): slots 4, 5, 6
GI_GLOBAL_DIMS = 7      # the global grid's cells along x, y, z: slots 7, 8, 9
GRID_INT = 10


@ti.func
def _triple(array: ti.template(), base: ti.template()):
    """The three slots base, base + 1, base + 2 of a grid array as a vector (GR_*, GI_*)."""
    return ti.Vector([array[base], array[base + 1], array[base + 2]])


@ti.kernel
def _bounding_box(position: ti.types.ndarray(ndim=1), n: ti.i32, block: ti.i32,
                  box: ti.types.ndarray(dtype=float, ndim=1)):
    for d in ti.static(range(3)):
        box[d] = position[0][d]
        box[3 + d] = position[0][d]
    for b in range((n + block - 1) // block):  # serial min/max inside a block, one atomic per block
        lo = position[b * block]
        hi = lo
        for i in range(b * block + 1, ti.min((b + 1) * block, n)):
            x = position[i]
            lo = ti.min(lo, x)
            hi = ti.max(hi, x)
        for d in ti.static(range(3)):
            ti.atomic_min(box[d], lo[d])
            ti.atomic_max(box[3 + d], hi[d])


@ti.kernel
def _grid_parameters(box: ti.types.ndarray(dtype=float, ndim=1),
                     local_box: ti.types.ndarray(dtype=float, ndim=1), support: float,
                     subdivisions: ti.i32, capacity: ti.i32,
                     grid_real: ti.types.ndarray(dtype=float, ndim=1),
                     grid_int: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    # serial: a single grid for the whole step. `box` bounds all particles (of every process),
    # `local_box` the particles of this grid (the same box in a single-process run).
    min_edge = support / subdivisions
    extent = ti.Vector([box[3] - box[0], box[4] - box[1], box[5] - box[2]]) + min_edge
    edge = min_edge
    cells = (ti.floor(extent / edge) + 1.0)
    volume_cells = cells[0] * cells[1] * cells[2]
    if volume_cells > capacity:
        edge = ti.pow(extent[0] * extent[1] * extent[2] / capacity, 1.0 / 3.0) * 1.01
        edge = ti.max(edge, min_edge)
        cells = ti.floor(extent / edge) + 1.0
        while cells[0] * cells[1] * cells[2] > capacity:
            edge *= 1.05
            cells = ti.floor(extent / edge) + 1.0
    for d in ti.static(range(3)):
        grid_real[GR_ORIGIN + d] = box[d] - 0.5 * min_edge
        grid_int[GI_GLOBAL_DIMS + d] = ti.cast(cells[d], ti.i32)
    grid_real[GR_EDGE] = edge
    # Cell coordinates t = (x - origin) / edge carry a relative round-off of a few ulp (f32:
    # ~2e-7 t); the margin keeps every pair within `support` inside the visited cells.
    largest = ti.max(cells[0], ti.max(cells[1], cells[2]))
    grid_real[GR_RADIUS] = support / edge * (1.0 + 1.0e-4) + 1.0e-3 + 1.0e-6 * largest
    for d in ti.static(range(3)):  # the block of global cells that holds this grid's particles
        top = grid_int[GI_GLOBAL_DIMS + d] - 1
        origin = grid_real[GR_ORIGIN + d]
        low = ti.min(ti.max(ti.cast(ti.floor((local_box[d] - origin) / edge), ti.i32), 0), top)
        high = ti.min(ti.max(ti.cast(ti.floor((local_box[3 + d] - origin) / edge), ti.i32),
                             low), top)
        grid_int[GI_OFFSET + d] = low
        grid_int[GI_DIMS + d] = high - low + 1
    grid_int[GI_CELLS] = grid_int[GI_DIMS + 0] * grid_int[GI_DIMS + 1] * grid_int[GI_DIMS + 2]


@ti.func
def cell_coordinates(x, grid_real: ti.template(), grid_int: ti.template()):
    """Integer cell coordinates (of this grid) of point x, clamped into the global grid, then
    into this grid's block of it."""
    c = ti.cast(ti.floor(continuous_cell_coordinates(x, grid_real)), ti.i32)
    global_dims = _triple(grid_int, GI_GLOBAL_DIMS)
    offset = _triple(grid_int, GI_OFFSET)
    dims = _triple(grid_int, GI_DIMS)
    return ti.max(ti.min(ti.max(ti.min(c, global_dims - 1), 0) - offset, dims - 1), 0)


@ti.func
def continuous_cell_coordinates(x, grid_real: ti.template()):
    """(x - origin) / edge: the cell of x is its floor (x may lie outside the grid)."""
    origin = _triple(grid_real, GR_ORIGIN)
    return (x - origin) / grid_real[GR_EDGE]


@ti.func
def raw_cell_coordinates(x, grid_real: ti.template()):
    """Global cell coordinates of point x, not clamped (x may lie outside the grid): this
    grid's plus its offset (grid_int[GI_OFFSET:GI_OFFSET + 3]; 0 for a single process's grid)."""
    return ti.cast(ti.floor(continuous_cell_coordinates(x, grid_real)), ti.i32)


@ti.func
def flat_cell(c, grid_int: ti.template()):
    return (c[2] * grid_int[GI_DIMS + 1] + c[1]) * grid_int[GI_DIMS + 0] + c[0]


@ti.func
def _gap(t, c):
    """Distance, in cells, from coordinate t to the interval [c, c + 1)."""
    return ti.max(0.0, ti.max(c - t, t - (c + 1.0)))


@ti.func
def stencil_rows(t, grid_real: ti.template(), grid_int: ti.template()):
    """Range of cell rows (y0..y1, z0..z1 of this grid, both inclusive and inside it) that can
    hold a particle within the search radius of the point of (global) cell coordinates t."""
    return stencil_rows_within(t, grid_real[GR_RADIUS], grid_int)


@ti.func
def search_radius_cells(length, grid_real: ti.template(), grid_int: ti.template()):
    """A search radius of `length` [m] in cells, with the round-off margin of the grid's own
    radius (_grid_parameters): for a traversal wider than the kernel support (damage.py)."""
    largest = ti.cast(_triple(grid_int, GI_GLOBAL_DIMS).max(), float)
    return length / grid_real[GR_EDGE] * (1.0 + 1.0e-4) + 1.0e-3 + 1.0e-6 * largest


@ti.func
def stencil_rows_within(t, radius, grid_int: ti.template()):
    """`stencil_rows` for a search radius of `radius` cells."""
    offset = _triple(grid_int, GI_OFFSET)
    lo = ti.cast(ti.floor(t - radius), ti.i32) - offset
    hi = ti.cast(ti.floor(t + radius), ti.i32) - offset
    return (ti.max(lo[1], 0), ti.min(hi[1], grid_int[GI_DIMS + 1] - 1),
            ti.max(lo[2], 0), ti.min(hi[2], grid_int[GI_DIMS + 2] - 1))


@ti.func
def row_slots(t, cy, cz, grid_real: ti.template(), grid_int: ti.template(),
              cell_start: ti.template()):
    """Slot range [begin, end) of the cells of row (cy, cz) (of this grid) within the search
    radius of the point of (global) cell coordinates t (begin == end when none): one contiguous
    range, cells in x order."""
    return row_slots_within(t, grid_real[GR_RADIUS], cy, cz, grid_int, cell_start)


@ti.func
def row_cells_within(t, radius, cy, cz, grid_int: ti.template()):
    """Flat cell range [first, last) of the cells of row (cy, cz) (of this grid) within `radius`
    cells of the point of (global) cell coordinates t (first == last when none): the cells
    whose slots `row_slots_within` visits (damage.py reads per-cell flags over the same range)."""
    gy = _gap(t[1], ti.cast(cy + grid_int[GI_OFFSET + 1], float))
    gz = _gap(t[2], ti.cast(cz + grid_int[GI_OFFSET + 2], float))
    rest = radius * radius - gy * gy - gz * gz
    first = 0
    last = 0
    if rest > 0.0:
        half = ti.sqrt(rest)
        x0 = ti.max(ti.cast(ti.floor(t[0] - half), ti.i32) - grid_int[GI_OFFSET + 0], 0)
        x1 = ti.min(ti.cast(ti.floor(t[0] + half), ti.i32) - grid_int[GI_OFFSET + 0],
                    grid_int[GI_DIMS + 0] - 1)
        if x0 <= x1:
            row = (cz * grid_int[GI_DIMS + 1] + cy) * grid_int[GI_DIMS + 0]
            first = row + x0
            last = row + x1 + 1
    return first, last


@ti.func
def row_slots_within(t, radius, cy, cz, grid_int: ti.template(), cell_start: ti.template()):
    """`row_slots` for a search radius of `radius` cells."""
    first, last = row_cells_within(t, radius, cy, cz, grid_int)
    begin = 0
    end = 0
    if first < last:
        begin = cell_start[first]
        end = cell_start[last]
    return begin, end


@ti.kernel
def _count(position: ti.types.ndarray(ndim=1), n: ti.i32,
           grid_real: ti.types.ndarray(dtype=float, ndim=1),
           grid_int: ti.types.ndarray(dtype=ti.i32, ndim=1),
           cell_count: ti.types.ndarray(dtype=ti.i32, ndim=1),
           cell_fill: ti.types.ndarray(dtype=ti.i32, ndim=1),
           particle_cell: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    for c in range(grid_int[GI_CELLS]):
        cell_count[c] = 0
        cell_fill[c] = 0
    for i in range(n):
        c = flat_cell(cell_coordinates(position[i], grid_real, grid_int), grid_int)
        particle_cell[i] = c
        ti.atomic_add(cell_count[c], 1)


@ti.kernel
def scan_blocks(cell_count: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 block_sum: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 grid_int: ti.types.ndarray(dtype=ti.i32, ndim=1), block: ti.i32):
    n_cells = grid_int[GI_CELLS]
    n_blocks = (n_cells + block - 1) // block
    for b in range(n_blocks):  # parallel over blocks, serial inside each
        running = 0
        end = ti.min((b + 1) * block, n_cells)
        for c in range(b * block, end):
            cell_start[c] = running
            running += cell_count[c]
        block_sum[b] = running
    ti.loop_config(serialize=True)
    for b in range(1):  # serial exclusive scan of the block sums; cell_start[n_cells] = total
        running = 0
        for bb in range(n_blocks):
            s = block_sum[bb]
            block_sum[bb] = running
            running += s
        cell_start[n_cells] = running
    for c in range(n_cells):
        cell_start[c] += block_sum[c // block]


@ti.kernel
def scatter_by_key(n: ti.i32, particle_cell: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   cell_fill: ti.types.ndarray(dtype=ti.i32, ndim=1),
                   order: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    """Counting-sort placement: order[cell_start[c] + k] = the k-th particle (in no particular
    order) whose key particle_cell[i] is c; cell_fill must be 0. Also places the particles of
    a decomposed run's exchange by destination (parallel/distributed.py)."""
    for i in range(n):
        c = particle_cell[i]
        slot = cell_start[c] + ti.atomic_add(cell_fill[c], 1)
        order[slot] = i


@ti.kernel
def _sort_cells(grid_int: ti.types.ndarray(dtype=ti.i32, ndim=1),
                cell_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                order: ti.types.ndarray(dtype=ti.i32, ndim=1),
                particle_id: ti.types.ndarray(dtype=ti.i32, ndim=1)):
    for c in range(grid_int[GI_CELLS]):  # insertion sort of each cell's slots by particle id
        begin = cell_start[c]
        end = cell_start[c + 1]
        for a in range(begin + 1, end):
            moving = order[a]
            key = particle_id[moving]
            b = a - 1
            while b >= begin and particle_id[order[b]] > key:
                order[b + 1] = order[b]
                b -= 1
            order[b + 1] = moving


@ti.kernel
def gather(source: ti.types.ndarray(), order: ti.types.ndarray(dtype=ti.i32, ndim=1),
           target: ti.types.ndarray(), n: ti.i32):
    """target[slot] = source[order[slot]] for the first n slots (any array kind)."""
    for slot in range(n):
        target[slot] = source[order[slot]]


class NeighbourGrid:
    """Cell lists of one run. `build(state)` sorts the particles into cell order.

    `n` is the number of particle slots the grid can sort (a process of a decomposed run sorts
    fewer, `build(..., n=...)`); the cell arrays grow when a decomposed run's block of cells
    outgrows them."""

    def __init__(self, n: int, settings=None):
        settings = dict(defaults.NEIGHBOURS, **(settings or {}))
        self.n = n
        self.max_cells_per_particle = settings["max_cells_per_particle"]
        self.min_cell_capacity = settings["min_cell_capacity"]
        self.block = settings["scan_block"]
        self.reduce_block = settings["reduce_block"]
        self.subdivisions = settings["cells_per_support"]
        self.box = runtime.ndarray(float, 6)
        self.global_box = runtime.ndarray(float, 6)
        self.grid_real = runtime.ndarray(float, GRID_REAL)
        self.grid_int = runtime.ndarray(ti.i32, GRID_INT)
        self._allocate_cells(self.cell_capacity(n))
        self.particle_cell = runtime.ndarray(ti.i32, n)
        self.order = runtime.ndarray(ti.i32, n)

    def cell_capacity(self, particles: int) -> int:
        """Cells a grid over `particles` particles may have before its cells grow."""
        return cell_capacity(particles, self.min_cell_capacity, self.max_cells_per_particle)

    def _allocate_cells(self, capacity: int):
        self.capacity = capacity
        self.cell_count = runtime.ndarray(ti.i32, capacity)
        self.cell_start = runtime.ndarray(ti.i32, capacity + 1)
        self.cell_fill = runtime.ndarray(ti.i32, capacity)
        self.block_sum = runtime.ndarray(ti.i32, (capacity + self.block - 1) // self.block)

    def nbytes(self) -> int:
        """Bytes of device memory held by the grid."""
        return grid_bytes(self.n, self.capacity, self.block)

    def build(self, state, max_smoothing_length: float, reorder: bool = True, n: int | None = None,
              global_box=None, global_count: int | None = None):
        """Bin the first `n` (default: all) particles of `state` into cells for a search radius
        of 2 max_smoothing_length and, when `reorder`, permute every particle array into cell
        order (then slot == particle index). Pair loops need `reorder`.

        A process of a decomposed run passes `global_box`, a function from this process's
        bounding box (NumPy, min xyz then max xyz) to the box of all processes' particles, and
        `global_count`, the number of particles of all processes: the grid is then the block of
        the single-process grid over all particles that covers this process's particles."""
        n = self.n if n is None else n
        _bounding_box(state.position, n, self.reduce_block, self.box)
        if global_box is None:
            _grid_parameters(self.box, self.box, 2.0 * max_smoothing_length, self.subdivisions,
                             self.capacity, self.grid_real, self.grid_int)
        else:
            self.global_box.from_numpy(global_box(self.box.to_numpy()).astype(
                self.box.to_numpy().dtype))
            _grid_parameters(self.global_box, self.box, 2.0 * max_smoothing_length,
                             self.subdivisions, self.cell_capacity(global_count), self.grid_real,
                             self.grid_int)
            cells = int(self.grid_int[GI_CELLS])
            if cells > self.capacity:
                self._allocate_cells(int(cells * 1.25) + 1)
        _count(state.position, n, self.grid_real, self.grid_int, self.cell_count, self.cell_fill,
               self.particle_cell)
        scan_blocks(self.cell_count, self.cell_start, self.block_sum, self.grid_int, self.block)
        scatter_by_key(n, self.particle_cell, self.cell_start, self.cell_fill, self.order)
        _sort_cells(self.grid_int, self.cell_start, self.order, state.particle_id)
        if reorder:
            self.apply_order(state, self.order, n)

    def apply_order(self, state, order, n: int | None = None):
        """Permute the first `n` (default: all) particle slots of `state`: slot s receives the
        particle of slot order[s]."""
        n = self.n if n is None else n
        for name, scratch_name in state.reordered():
            scratch = getattr(state, scratch_name)
            gather(getattr(state, name), order, scratch, n)
            state.swap(name, scratch_name)


def cell_capacity(particles: int, min_cells: int = defaults.NEIGHBOURS["min_cell_capacity"],
                  cells_per_particle: float = defaults.NEIGHBOURS["max_cells_per_particle"]) -> int:
    """Cells a grid over `particles` particles may have before its cells grow."""
    return max(min_cells, int(cells_per_particle * particles))


def grid_bytes(slots: int, capacity: int, block: int = defaults.NEIGHBOURS["scan_block"]) -> int:
    """Bytes of device memory of a grid sorting `slots` particles into `capacity` cells."""
    block_sums = (capacity + block - 1) // block
    return 4 * (3 * capacity + 1 + 2 * slots + block_sums) + 4 * (12 + GRID_REAL) + 4 * GRID_INT


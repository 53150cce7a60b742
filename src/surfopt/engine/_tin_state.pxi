# The TinState class: allocation, copies, pickling and the Python views. Part of _tin.pyx.

# The buffers of a state, in the order of _tin.pxd (z and valid apart: they are shared).
_FIELDS = ("vr", "vc", "vz", "v_edge", "vfix", "tv", "he", "t_sse", "t_npts", "cand_r",
           "cand_c", "t_err", "t_key", "heap", "hpos", "eheap", "epos", "pending", "dirty",
           "stack", "free", "vmap", "ring", "jint", "jflt", "tmark", "tlist", "cell_i", "cell_f")
# Per-triangle fields that per_triangle() gives for the live triangles.
_PER_TRIANGLE = ("t_sse", "t_npts", "cand_r", "cand_c", "t_err", "t_key", "hpos")


def _surface_views(z, valid):
    """The surface arrays as the kernels read them: C-contiguous float64 heights and bool
    mask (the arrays themselves when they already are; the kernels see the mask as uint8)."""
    z = np.ascontiguousarray(z, dtype=np.float64)
    valid = np.ascontiguousarray(valid, dtype=np.bool_)
    return z, valid


def _tie_code(canonical, has_data=True):
    """TinState.tie for ``canonical``: False / True (TIE_KEEP / TIE_SSE), or a TIE_* code;
    without a surface (``has_data`` False: a geometry-only state) data ties become TIE_BLIND."""
    if canonical is None or isinstance(canonical, (bool, np.bool_)):
        tie = TIE_SSE if canonical else TIE_KEEP
    else:
        tie = int(canonical)
        if tie not in (TIE_KEEP, TIE_BLIND, TIE_SSE, TIE_MAX_ERROR):
            raise ValueError(f"canonical: unknown tie rule {canonical!r}")
    if tie >= TIE_SSE and not has_data:
        tie = TIE_BLIND
    return tie


def _from_parts(z, valid, arrays, scalars):
    """Unpickle a TinState (see :meth:`TinState.__reduce__`)."""
    cdef TinState s = TinState.__new__(TinState)
    s._set_surface(z, valid)
    s._bind(arrays)
    s._set_scalars(scalars)
    s._new_memo(s.mode != MODE_GEOM)
    return s


cdef class TinState:
    """The engine's state: a TIN over a grid as typed buffers and named counters.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
        Heights (NaN where invalid); shared, never written.
    valid : ndarray of shape (H, W), bool
        Valid cells; shared, never written (any shape in MODE_GEOM, which never reads it).
    vcap : int
        Most vertices the state can hold (and the ``2 vcap + 8`` triangles they allow).
    mode : int
        ``MODE_MAX_ERROR`` or ``MODE_SSE`` (the heap priority), or ``MODE_GEOM`` (an
        evaluation-only build: geometry, no accounting, heap or queue arrays).
    canonical : bool or int
        How cocircular ties are broken: False (TIE_KEEP) keeps them as they come; True
        (TIE_SSE) triangulates each Delaunay cell of four or more cocircular vertices to the
        least SSE over the grid points it covers, TIE_MAX_ERROR to the least max abs error
        (then SSE), TIE_BLIND by a fixed per-cell perturbation; the mesh then depends only on
        the vertex set (and the surface). A state whose ``valid`` is not of the grid's shape
        (geometry only) gets TIE_BLIND for the data rules.
    error_heap : bool
        Keep MODE_SSE's second heap (by max error), which only a greedy run with a max-error
        stop reads: without it the optimizers' trial moves skip its upkeep (0.94x the time of
        a relocation trial; 0.90-0.95x for the ILS on four surfaces).
    heaps : bool
        Keep the heaps from the start; False keeps none until a greedy run or an exchange
        pass needs them (:func:`heaps_on`).

    Notes
    -----
    The buffers read as read-only numpy arrays of the same names (``s.tv``, ``s.t_sse``, ...;
    ``vz`` and ``vfix`` are writable: heights for an evaluation, the fixed flags), the
    counters as ints: ``nv`` (live vertices), ``nt`` (triangle slots used), ``heap_n``,
    ``eheap_n``, ``pend_n``, ``free_n``, ``mode``, ``stack_n``, ``heaped``, ``journal_n``,
    ``journal_on``, and ``tie`` (canonical ties; set it, then :func:`legalize_all`) and
    ``in_place`` (moves inside the star made in place; clear it to always take the long way),
    which may be set; ``total`` (running total of the per-triangle SSE, refreshed by
    :func:`resum`) and ``delta`` (the exact change since an operation last zeroed it).
    """

    def __init__(self, z, valid, vcap, mode=MODE_MAX_ERROR, canonical=False, error_heap=True,
                 heaps=True):
        z, valid = _surface_views(z, valid)
        vcap = int(vcap)
        mode = int(mode)
        tcap = 2 * vcap + 8
        ecap = tcap if mode == MODE_SSE and error_heap else 0
        # An evaluation-only build never touches the accounting, heap or queue arrays.
        acap = 0 if mode == MODE_GEOM else tcap
        jcap = JOURNAL_CAP if acap else 0
        arrays = dict(
            vr=np.zeros(vcap, np.int64), vc=np.zeros(vcap, np.int64),
            vz=np.zeros(vcap, np.float64), v_edge=np.full(vcap, -1, np.int64),
            vfix=np.zeros(vcap, np.uint8), tv=np.full(3 * tcap, -1, np.int64),
            he=np.full(3 * tcap, -1, np.int64), t_sse=np.zeros(acap, np.float64),
            t_npts=np.zeros(acap, np.int64), cand_r=np.full(acap, -1, np.int64),
            cand_c=np.full(acap, -1, np.int64), t_err=np.full(acap, -1.0),
            t_key=np.full(acap, -np.inf), heap=np.zeros(acap, np.int64),
            hpos=np.full(acap, -1, np.int64), eheap=np.zeros(ecap, np.int64),
            epos=np.full(ecap, -1, np.int64), pending=np.zeros(acap, np.int64),
            dirty=np.zeros(acap, np.uint8), stack=np.zeros(3 * tcap + 16, np.int64),
            free=np.zeros(tcap, np.int64),
            vmap=np.full(0 if mode == MODE_GEOM else z.size, -1, np.int32),
            ring=np.zeros(4 * (vcap + 8), np.int64), jint=np.zeros((jcap, 6), np.int64),
            jflt=np.zeros((jcap, 3), np.float64), tmark=np.zeros(tcap, np.uint8),
            tlist=np.zeros(tcap, np.int64), cell_i=np.zeros(CELL_INT, np.int64),
            cell_f=np.zeros(CELL_FLT, np.float64),
        )  # fmt: skip
        self._set_surface(z, valid)
        self._bind(arrays)
        self._new_memo(mode != MODE_GEOM)
        self.mode = mode
        self.tie = _tie_code(canonical, z.shape == valid.shape)
        self.in_place = 1
        self.heaped = int(bool(heaps))

    def _new_memo(self, on=True):
        """An empty 4-gon memo (MEMO_SLOTS entries; none for an evaluation-only build, whose
        heights an evaluation may change)."""
        m = MEMO_SLOTS if on else 0
        self.memo_arrays = (np.full((m, 5), -1, np.int64), np.zeros((m, 4)),
                            np.zeros((m, 7), np.int64))
        self.memo_k, self.memo_f, self.memo_i = self.memo_arrays

    def _set_surface(self, z, valid):
        self.z_array = z
        self.valid_array = valid
        self.z = z
        self.valid = valid.view(np.uint8)
        self.H = z.shape[0]
        self.W = z.shape[1]

    cdef void _bind(self, dict arrays) except *:
        self._arrays = arrays
        self.vr = arrays["vr"]
        self.vc = arrays["vc"]
        self.vz = arrays["vz"]
        self.v_edge = arrays["v_edge"]
        self.vfix = arrays["vfix"]
        self.tv = arrays["tv"]
        self.he = arrays["he"]
        self.t_sse = arrays["t_sse"]
        self.t_npts = arrays["t_npts"]
        self.cand_r = arrays["cand_r"]
        self.cand_c = arrays["cand_c"]
        self.t_err = arrays["t_err"]
        self.t_key = arrays["t_key"]
        self.heap = arrays["heap"]
        self.hpos = arrays["hpos"]
        self.eheap = arrays["eheap"]
        self.epos = arrays["epos"]
        self.pending = arrays["pending"]
        self.dirty = arrays["dirty"]
        self.stack = arrays["stack"]
        self.free = arrays["free"]
        self.vmap = arrays["vmap"]
        self.ring = arrays["ring"]
        self.jint = arrays["jint"]
        self.jflt = arrays["jflt"]
        self.tmark = arrays["tmark"]
        self.tlist = arrays["tlist"]
        self.cell_i = arrays["cell_i"]
        self.cell_f = arrays["cell_f"]
        self.tl_n = 0

    def _scalars(self):
        return (self.nv, self.nt, self.heap_n, self.eheap_n, self.pend_n, self.free_n,
                self.mode, self.stack_n, self.tie, self.in_place, self.heaped, self.journal_n,
                self.journal_on, self.total, self.delta)

    def _set_scalars(self, tuple v):
        (self.nv, self.nt, self.heap_n, self.eheap_n, self.pend_n, self.free_n, self.mode,
         self.stack_n, self.tie, self.in_place, self.heaped, self.journal_n, self.journal_on,
         self.total, self.delta) = v

    def __reduce__(self):
        return _from_parts, (self.z_array, self.valid_array, self._arrays, self._scalars())

    def copy(self):
        """An independent copy (the surface arrays are shared, read-only)."""
        return _from_parts(self.z_array, self.valid_array,
                           {k: a.copy() for k, a in self._arrays.items()}, self._scalars())

    def copy_from(self, TinState other):
        """Make this state a copy of ``other``, in place: same surface and capacities (a
        copy of the same TIN); no array is reallocated."""
        if other.z_array is not self.z_array or any(
            a.shape != other._arrays[k].shape for k, a in self._arrays.items()
        ):
            raise ValueError("copy_from: the states differ in surface or capacity")
        for k, a in self._arrays.items():
            np.copyto(a, other._arrays[k])
        self._set_scalars(other._scalars())

    def set_journal_capacity(self, int n):
        """Give the trial journal room for ``n`` triangles (0: none, so every undone
        triangle is measured anew; for tests and benchmarks)."""
        self._arrays["jint"] = np.zeros((n, 6), np.int64)
        self._arrays["jflt"] = np.zeros((n, 3), np.float64)
        self._bind(self._arrays)
        self.journal_n = 0

    def clear_journal(self):
        """Zero the journal's entries (a restored entry is marked -1 in ``jint[:, 0]``)."""
        self._arrays["jint"][:] = 0

    # -- views
    def __getattr__(self, name):
        a = self._arrays.get(name) if name in _FIELDS else None
        if a is None:
            raise AttributeError(name)
        v = a.view()
        if name not in ("vz", "vfix"):
            v.flags.writeable = False
        return v

    @property
    def capacity(self) -> int:
        """Most vertices the state can hold."""
        return self.vr.shape[0]

    @property
    def has_error_heap(self) -> bool:
        """Whether MODE_SSE's second heap (by max error) exists."""
        return self.epos.shape[0] > 0

    # -- the mesh
    def alive(self):
        """(nt,) bool: which triangle slots are live."""
        return self._arrays["tv"][: 3 * self.nt : 3] >= 0

    def triangles(self):
        """(m, 3) int64 live triangles, as vertex ids, counter-clockwise in (col, row)."""
        nt = self.nt
        tris = self._arrays["tv"][: 3 * nt].reshape(nt, 3)
        return tris[tris[:, 0] >= 0].copy()

    def hull_edges(self):
        """(m, 3) bool aligned with :meth:`triangles`: edge k (corner k -> k + 1) of the
        triangle is on the hull."""
        nt = self.nt
        return (self._arrays["he"][: 3 * nt].reshape(nt, 3) < 0)[self.alive()]

    def per_triangle(self, name):
        """(m,) copy of per-triangle field ``name`` (t_sse, t_npts, cand_r, cand_c, t_err,
        t_key or hpos) for the live triangles, aligned with :meth:`triangles`."""
        if name not in _PER_TRIANGLE:
            raise ValueError(f"per_triangle: unknown field {name!r}")
        return self._arrays[name][: self.nt][self.alive()].copy()

    def vertex_at(self, int64_t r, int64_t c) -> int:
        """Vertex id at grid point (r, c), or -1."""
        if self.vmap.shape[0] == 0:
            raise ValueError("vertex_at: an evaluation-only state has no vertex map")
        return self.vmap[r * self.W + c]

    def check(self):
        """Raise AssertionError unless the topology, the heaps, the queues and the vertex map
        are consistent (for tests; the accounting itself is checked against the evaluator)."""
        A = self._arrays
        nt, nv = self.nt, self.nv
        tv, he = A["tv"][: 3 * nt], A["he"][: 3 * nt]
        live = np.repeat(tv[::3] >= 0, 3)
        e = np.flatnonzero(live & (he >= 0))
        assert (he[he[e]] == e).all(), "twins"
        assert (tv[he[e]] == tv[e - e % 3 + (e + 1) % 3]).all(), "twin ends"
        ve = A["v_edge"][:nv]
        assert (ve >= 0).all() and (tv[ve] == np.arange(nv)).all(), "v_edge"
        assert self.pend_n == 0 and self.stack_n == 0 and not self.journal_on, "queues"
        if self.mode == MODE_GEOM:
            return
        assert not A["dirty"].any(), "dirty"
        W = self.W
        vmap = A["vmap"]
        assert (vmap[A["vr"][:nv] * W + A["vc"][:nv]] == np.arange(nv)).all(), "vmap"
        assert np.count_nonzero(vmap >= 0) == nv, "vmap count"
        for heap_name, pos_name, key_name, n in (("heap", "hpos", "t_key", self.heap_n),
                                                 ("eheap", "epos", "t_err", self.eheap_n)):
            heap, pos, key = A[heap_name][:n], A[pos_name], A[key_name]
            if len(pos) == 0:
                continue
            assert (pos[heap] == np.arange(n)).all(), heap_name
            assert np.count_nonzero(pos >= 0) == n, heap_name
            kids = np.arange(1, n)
            assert (key[heap[(kids - 1) // 2]] >= key[heap[kids]]).all(), heap_name
            if self.heaped:
                want = np.flatnonzero((tv[::3] >= 0) & (A["t_npts"][:nt] > 0))
                assert sorted(heap.tolist()) == want.tolist(), heap_name
            else:
                assert n == 0, heap_name

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mpscupy.neighbors import brute_force_pairs, find_pairs


@pytest.fixture(params=["own", "cuda"])
def searcher(request, backend):
    """The suite's backend ("own"), and one whose compiled search is the CUDA ``cell_pairs``
    kernel ("cuda": the GPU's under --backend cupy, where "own" is the same, else emulated)."""
    if request.param == "own":
        return backend
    if getattr(backend.kernels, "name", None) == "cuda":
        pytest.skip("the backend's search is the CUDA kernel: the own case")
    return request.getfixturevalue("cuda")


def pair_set(backend, p):
    return set(zip(backend.to_host(p.i).tolist(), backend.to_host(p.j).tolist()))


def check(backend, x, radius, **kw):
    xd = backend.asarray(x)
    for method in ("xp", "auto"):
        p = find_pairs(xd, radius, backend, method=method, **kw)
        i, j, r = (backend.to_host(a) for a in (p.i, p.j, p.r))
        ref = brute_force_pairs(x, radius)
        assert pair_set(backend, p) == ref
        assert len(i) == len(ref)  # no duplicates
        assert np.all(np.diff(i) >= 0)  # sorted by i
        indptr = backend.to_host(p.indptr)
        assert indptr[0] == 0 and indptr[-1] == len(i)
        np.testing.assert_array_equal(np.repeat(np.arange(len(x)), np.diff(indptr)), i)
        if len(i):
            np.testing.assert_allclose(r, np.linalg.norm(x[j] - x[i], axis=1), rtol=1e-12)
            assert np.all(r < radius)
    return p


@pytest.mark.parametrize("split", [1, 2, 3])
@pytest.mark.parametrize("dim", [2, 3])
def test_random_points(searcher, dim, split):
    bk = searcher
    rng = np.random.default_rng(1 + dim)
    x = rng.random((700, dim))
    check(bk, x, 0.13, cell_split=split)


@pytest.mark.parametrize("split", [1, 2])
@pytest.mark.parametrize("dim", [2, 3])
def test_clustered_points(searcher, dim, split):
    bk = searcher
    rng = np.random.default_rng(7)
    centres = rng.random((5, dim)) * 10
    x = np.concatenate([c + 0.05 * rng.standard_normal((120, dim)) for c in centres])
    # small chunks force the chunked path through dense cells
    check(bk, x, 0.08, max_candidates=997, cell_split=split)


@pytest.mark.parametrize("split", [1, 2, 3])
@pytest.mark.parametrize("dim", [2, 3])
def test_lattice_and_cell_boundaries(searcher, dim, split):
    bk = searcher
    # lattice spacing equal to the radius (or a multiple of the cell edge radius / split)
    # puts points exactly on cell faces and exactly at distance radius (excluded: r < radius
    # is strict): the skipped rows out of reach must keep every pair at a hair under radius
    g = np.stack(np.meshgrid(*[np.arange(6.0)] * dim, indexing="ij"), -1).reshape(-1, dim)
    p = check(bk, g, 1.0, cell_split=split)
    assert len(p) == 0
    p = check(bk, g, 1.0 + 1e-9, cell_split=split)
    assert len(p) == 2 * dim * 5 * 6 ** (dim - 1)
    check(bk, g * 0.5, 1.05, cell_split=split)
    # diagonal neighbours at sqrt(2) and sqrt(3) spacing sit at the corner rows' reach
    p = check(bk, g, np.sqrt(2.0) + 1e-9, cell_split=split)
    assert len(p) == 2 * dim * 5 * 6 ** (dim - 1) + (4 * 5 * 5 if dim == 2 else 3 * 4 * 5 * 5 * 6)


def test_cell_table_is_each_cells_first_slot(backend):
    # crowded cells, empty runs, an empty first and last cell: table[c] = number of keys below c
    # (bincount + cumsum on numpy, a binary search per cell on the GPU)
    from mpscupy.neighbors import _cell_table, cell_table_by_count, cell_table_by_search

    rng = np.random.default_rng(11)
    keys = np.sort(np.concatenate([rng.integers(3, 40, 500), np.full(60, 17), [55, 55, 58]]))
    dims = [8, 8]
    table = backend.to_host(_cell_table(backend, backend.asarray(keys), dims, len(keys)))
    assert table.dtype == np.int32 and table.shape == (65,)
    expected = [(keys < c).sum() for c in range(65)]
    np.testing.assert_array_equal(table, expected)
    # both ways of building it on the host's arrays, so the CPU suite checks the GPU's too
    for build in (cell_table_by_count, cell_table_by_search):
        np.testing.assert_array_equal(build(np, keys, 64), expected)


@pytest.mark.parametrize("split", [1, 2])
def test_sparse_domain_searches_the_rows(searcher, split):
    bk = searcher
    # two clusters 1e4 radii apart: a grid of about 1e12 cells is not tabulated, so the rows'
    # bounds come from the binary searches (the tabulated grid is what the other tests use)
    from mpscupy.neighbors import _cell_table

    rng = np.random.default_rng(5)
    x = np.concatenate([rng.random((150, 3)), 1e3 + rng.random((150, 3))])
    dims = [int(1e4 * split) + 3] * 3
    assert _cell_table(bk, bk.xp.zeros(300, dtype=bk.xp.int64), dims, 300) is None
    check(bk, x, 0.1, cell_split=split)


def test_empty_one_and_coincident(backend):
    for n in (0, 1):
        p = find_pairs(backend.asarray(np.zeros((n, 3))), 1.0, backend)
        assert len(p) == 0 and backend.to_host(p.indptr).tolist() == [0] * (n + 1)
    x = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [5.0, 5.0]])
    p = check(backend, x, 0.5)
    assert len(p) == 6
    np.testing.assert_array_equal(backend.to_host(p.r), 0.0)


def test_rejects_bad_input(backend):
    with pytest.raises(ValueError, match="cell_split"):
        find_pairs(backend.asarray(np.zeros((4, 2))), 1.0, backend, cell_split=0)
    with pytest.raises(ValueError, match="NaN"):
        find_pairs(backend.asarray(np.array([[0.0, np.nan], [1.0, 1.0]])), 1.0, backend)
    with pytest.raises(ValueError, match="shape"):
        find_pairs(backend.asarray(np.zeros((4, 4))), 1.0, backend)
    with pytest.raises(ValueError, match="radius"):
        find_pairs(backend.asarray(np.zeros((4, 2))), 0.0, backend)


def test_within_is_a_subset(backend):
    rng = np.random.default_rng(3)
    x = rng.random((400, 3))
    p = find_pairs(backend.asarray(x), 0.2, backend)
    q = p.within(0.12)
    assert pair_set(backend, q) == brute_force_pairs(x, 0.12)
    assert backend.to_host(q.indptr)[-1] == len(q)


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(0, 60),
    dim=st.sampled_from([2, 3]),
    radius=st.floats(0.05, 2.0),
    scale=st.floats(0.1, 10.0),
    seed=st.integers(0, 2**31 - 1),
    split=st.integers(1, 3),
)
def test_hypothesis_matches_brute_force(n, dim, radius, scale, seed, split):
    from mpscupy.backends import get_backend

    bk = get_backend("numpy")
    rng = np.random.default_rng(seed)
    x = rng.random((n, dim)) * scale
    x = np.round(x, 1)  # rounding creates coincident points and points on cell faces
    check(bk, x, radius, max_candidates=64, cell_split=split)


@pytest.mark.parametrize("split", [1, 2])
@pytest.mark.parametrize("dim", [2, 3])
def test_fast_path_equals_xp_version(searcher, dim, split):
    bk = searcher
    # the compiled path (k-d tree on numpy, the CUDA kernel on cupy or emulated) must give
    # the same pairs as the portable xp code; the CUDA kernel even in the same order
    rng = np.random.default_rng(11)
    g = np.stack(np.meshgrid(*[np.arange(12.0)] * dim, indexing="ij"), -1).reshape(-1, dim)
    x = bk.asarray(g + rng.uniform(-0.2, 0.2, g.shape))
    a = find_pairs(x, 2.1, bk, method="auto", cell_split=split)
    b = find_pairs(x, 2.1, bk, method="xp", cell_split=split)
    assert pair_set(bk, a) == pair_set(bk, b)
    np.testing.assert_array_equal(bk.to_host(a.indptr), bk.to_host(b.indptr))
    if getattr(bk.kernels, "name", None) == "cuda":
        np.testing.assert_array_equal(bk.to_host(a.j), bk.to_host(b.j))
        np.testing.assert_allclose(bk.to_host(a.r), bk.to_host(b.r), rtol=1e-15)


@pytest.mark.parametrize("split", [1, 2])
@pytest.mark.parametrize("dim", [2, 3])
def test_near_rows_are_the_rows_pairs_within_the_near_radius(searcher, dim, split):
    """``near``: each row's pairs closer than the near radius, in the row's own order, as
    their own CSR; the CUDA kernel writes them in its passes, the other paths select them."""
    bk = searcher
    rng = np.random.default_rng(5 + dim)
    g = np.stack(np.meshgrid(*[np.arange(9.0)] * dim, indexing="ij"), -1).reshape(-1, dim)
    # a lattice (exact ties at r = 1 and r = 2: near is strict, r < 2 leaves those out), a
    # jittered copy, and two far points with no neighbour at all (empty rows)
    far = np.full((2, dim), 100.0)
    far[1, 0] = 150.0
    for x in (g, g + rng.uniform(-0.2, 0.2, g.shape)):
        x = np.concatenate([x, far])
        for method in ("xp", "auto"):
            p = find_pairs(bk.asarray(x), 3.6, bk, method=method, cell_split=split, near=2.0)
            indptr, j, r = (bk.to_host(a) for a in (p.indptr, p.j, p.r))
            nr = p.near
            assert nr.radius == 2.0
            n_ptr, n_j, n_r = (bk.to_host(a) for a in (nr.indptr, nr.j, nr.r))
            assert n_ptr[0] == 0 and n_ptr[-1] == len(n_j) and np.all(np.diff(n_ptr) >= 0)
            assert n_ptr[-1] == n_ptr[-2] == n_ptr[-3]  # the far points' rows are empty
            for a in range(len(x)):
                row = slice(indptr[a], indptr[a + 1])
                keep = r[row] < 2.0
                np.testing.assert_array_equal(n_j[n_ptr[a] : n_ptr[a + 1]], j[row][keep])
                np.testing.assert_array_equal(n_r[n_ptr[a] : n_ptr[a + 1]], r[row][keep])
            # the same pairs as a search at the near radius itself
            q = find_pairs(bk.asarray(x), 2.0, bk, method=method, cell_split=split)
            assert len(n_j) == len(q) > 0
            np.testing.assert_array_equal(n_ptr, bk.to_host(q.indptr))
    # a near radius at or above the search radius is the whole list; a bad one is refused
    x = bk.asarray(g)
    p = find_pairs(x, 1.5, bk, near=2.0)
    assert p.near.j is p.j and p.near.indptr is p.indptr
    whole = find_pairs(x, 1.5, bk)
    assert whole.near is None
    # the kernels walk the near rows where kept, else the whole rows
    assert p.kernel_rows is p.near
    assert whole.kernel_rows is whole
    with pytest.raises(ValueError, match="near"):
        find_pairs(x, 1.5, bk, near=0.0)
    assert find_pairs(x[:1], 1.5, bk, near=1.0).near.j.shape == (0,)

import numpy as np
from numba import njit

from simrt.core.unmanaged import model, unmanaged


@njit
def _write_through(a, i, v):
    b = unmanaged(a)
    view = b[1:]  # a view of an unmanaged array: no memory manager either
    view[i] = v
    return b.shape[0], b.strides[0]


def test_unmanaged_array_is_the_same_memory():
    a = np.zeros(8)
    n, stride = _write_through(a, 2, 7.5)
    assert a[3] == 7.5 and n == 8 and stride == 8
    strided = np.zeros((4, 6))[:, ::2]  # not contiguous: strides kept
    assert _write_through(strided[0], 0, 1.0) == (3, 16)


@njit
def _model_sum(M):
    U = model(M)
    return (U[0].sum() + U[1].sum() + U[2].sum() + U[3].sum() + U[4].sum() + U[5].sum()
            + U[6].sum() + U[7].sum() + U[8].sum() + U[9].sum() + U[10].sum() + U[11].sum()
            + U[12].sum() + U[13].sum() + U[14].sum())


def test_model_keeps_every_array():
    M = tuple(np.full(3, float(k)) for k in range(13)) + (np.arange(3), np.arange(4))
    assert _model_sum(M) == sum(3.0 * k for k in range(13)) + 3.0 + 6.0

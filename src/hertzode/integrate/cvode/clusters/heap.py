"""An indexed binary heap of slots by key (the scheduler's queue): ``heap`` holds slots,
``pos[s]`` slot s's place in it (-1: absent), ``hn[0]`` its size; ties go to the lower
slot."""

from __future__ import annotations

import numba

from .layout import INF


@numba.njit(cache=True)
def _less(key, heap, i, j):
    a, b = heap[i], heap[j]
    return key[a] < key[b] or (key[a] == key[b] and a < b)


@numba.njit(cache=True)
def _swap(heap, pos, i, j):
    a, b = heap[i], heap[j]
    heap[i], heap[j] = b, a
    pos[b], pos[a] = i, j


@numba.njit(cache=True)
def _raise(key, heap, pos, child, parent):
    """Swap heap places ``child`` and ``parent`` if the child's key is less; whether it was."""
    if _less(key, heap, child, parent):
        _swap(heap, pos, child, parent)
        return True
    return False


@numba.njit(cache=True)
def _sift_up(key, heap, pos, i):
    while i > 0:
        p = (i - 1) // 2
        if not _raise(key, heap, pos, i, p):
            break
        i = p


@numba.njit(cache=True)
def _sift_down(key, heap, pos, i, size):
    while True:
        lft = 2 * i + 1
        if lft >= size:
            break
        m = lft
        if lft + 1 < size and _less(key, heap, lft + 1, lft):
            m = lft + 1
        if not _raise(key, heap, pos, m, i):
            break
        i = m


@numba.njit(cache=True)
def heap_set(key, heap, pos, hn, s, k):
    """Give slot s the key k (insert if absent, remove if k is inf)."""
    if pos[s] < 0:
        if k == INF:
            return
        i = hn[0]
        heap[i] = s
        pos[s] = i
        hn[0] += 1
        key[s] = k
        _sift_up(key, heap, pos, i)
        return
    i = pos[s]
    if k == INF:
        last = hn[0] - 1
        if i != last:
            _swap(heap, pos, i, last)
        hn[0] -= 1
        pos[s] = -1
        key[s] = INF
        if i < hn[0]:
            moved = heap[i]
            _sift_up(key, heap, pos, i)
            _sift_down(key, heap, pos, pos[moved], hn[0])
        return
    old = key[s]
    key[s] = k
    if k < old:
        _sift_up(key, heap, pos, i)
    else:
        _sift_down(key, heap, pos, i, hn[0])

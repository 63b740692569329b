"""Open boundaries of triangle meshes: the closed loops of edges that belong to one face only.

Meshes are ``faces (F, 3)`` int vertex indices (the vertices themselves are not needed).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Closed loops of boundary edges, each an ordered ``(k,)`` vertex index array.

    A boundary edge is a directed face edge ``a -> b`` whose undirected edge belongs to one face only;
    loops follow the edges' own direction (the winding of the faces they belong to). A vertex where two
    loops touch (a pinch) is handled by consuming its outgoing edges one at a time.
    """
    faces = np.asarray(faces, dtype=np.int64)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    undirected = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    boundary = directed[counts[inverse.ravel()] == 1]
    outgoing: dict[int, list[int]] = defaultdict(list)
    for a, b in boundary:
        outgoing[int(a)].append(int(b))
    loops = []
    while outgoing:
        start = next(iter(outgoing))
        loop = [start]
        current = start
        while True:
            nexts = outgoing.get(current)
            if not nexts:
                break  # open chain (non-manifold boundary): stop here
            nxt = nexts.pop()
            if not nexts:
                del outgoing[current]
            if nxt == start:
                break
            loop.append(nxt)
            current = nxt
        if len(loop) >= 3:
            loops.append(np.asarray(loop, dtype=np.int64))
    return loops

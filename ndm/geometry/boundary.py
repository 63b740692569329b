"""Edges of triangle meshes: the open boundaries (closed loops of edges that belong to one face only) and the face
pairs of shared edges.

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


def edge_face_pairs(faces: np.ndarray) -> np.ndarray:
    """``(P, 2)`` every pair of faces that share an undirected edge, each pair once (on a non-manifold edge, every
    pair of its faces; a manifold mesh has one pair per interior edge)."""
    faces = np.asarray(faces, dtype=np.int64)
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    owner = np.repeat(np.arange(len(faces)), 3)
    order = np.lexsort((edges[:, 1], edges[:, 0]))
    edges, owner = edges[order], owner[order]
    pairs = [np.empty((0, 2), dtype=np.int64)]
    for offset in range(1, len(edges)):  # sorted: the faces of one edge are consecutive
        same = np.all(edges[offset:] == edges[:-offset], axis=1)
        if not same.any():
            break
        pairs.append(np.stack([owner[:-offset][same], owner[offset:][same]], axis=1))
    return np.concatenate(pairs)

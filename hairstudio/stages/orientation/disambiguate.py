"""Root-to-tip signs of the undirected direction texture (paper Sec. 4.4, Chai et al. 2013).

The samples are grouped into small clusters (a 3D cell of ``cluster_size`` on one atlas
chart); each cluster's samples are aligned with its principal axis, and one binary label
per cluster says whether that axis runs root to tip. The labelling minimises

    E(x) = sum_i u_i(x_i) + sum_(i,j) w_ij [cluster i and j point opposite ways]

where ``u_i`` is a soft prior (the growth prior: away from the scalp near it, along
gravity lower down; or the retrieved model's strands, :mod:`.model_prior`) weighted by
how clearly the cluster's axis agrees or disagrees with it, ``w_ij`` rewards neighbours
that point the same way (in proportion to their confidence and to how parallel their
axes are), and clusters under a user's direction stroke are hard
constraints. Before solving, the axes are oriented along a maximum spanning tree of the
neighbour graph, which makes every coupling attractive except on cycles the orientation
field cannot be oriented around (its half-turn singularities and noise); those few are
truncated (Rother et al. 2005), and the remaining energy is submodular, so a minimum s-t
cut (scipy's Dinic max-flow) gives its exact minimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

#: Capacities are integers: energies are scaled by this before rounding.
CAPACITY_SCALE = 1000.0
#: Capacity of a hard constraint.
HARD = 1 << 28


@dataclass(frozen=True)
class Labelling:
    """What the binary solve did.

    Attributes
    ----------
    sign : (N,) int8
        +1 where a sample's direction already runs root to tip, -1 where it flips.
    cluster : (N,) int64
        Each sample's cluster.
    stats : dict
        ``clusters``, ``edges``, ``frustrated_edges`` (truncated couplings),
        ``constrained_clusters`` (under strokes), ``prior_disagreements`` (clusters
        labelled against the prior), ``energy``.
    """

    sign: np.ndarray
    cluster: np.ndarray
    stats: dict


def growth_prior_field(positions: np.ndarray, head, near_scalp: float = 0.04,
                       downward_bias: float = 0.3) -> np.ndarray:
    """(N, 3) unit vectors of the automatic root-to-tip prior.

    Near the scalp hair runs away from the crown (radially over the top of the head);
    farther from it (below the scalp, e.g. long hair over the shoulders) it hangs along
    gravity; a weight ``exp(-d / near_scalp)`` of the distance ``d`` to the scalp blends
    the two, so the prior is continuous over the surface.

    Parameters
    ----------
    positions : (N, 3) float, metres
    head : HeadModel
    near_scalp : float, default: 0.04
        Metres over which the prior turns from "away from the crown" to "down".
    downward_bias : float, default: 0.3
        Share of "down" added everywhere.
    """
    positions = np.asarray(positions, dtype=np.float64)
    scalp = head.scalp.vertices.astype(np.float64)
    crown = scalp[np.argmax(scalp[:, 1])]
    distance, _ = cKDTree(scalp).query(positions, workers=-1)
    away = positions - crown
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-9)
    near = np.exp(-distance / max(near_scalp, 1e-6))[:, None]
    down = np.array([0.0, -1.0, 0.0])
    prior = near * away + (1.0 - near + downward_bias) * down
    return prior / np.maximum(np.linalg.norm(prior, axis=1, keepdims=True), 1e-9)


def clusters_of(positions: np.ndarray, chart: np.ndarray, cluster_size: float):
    """Cluster index of each sample: its cell of ``cluster_size`` metres on its chart.

    Returns
    -------
    cluster : (N,) int64
    cell : (K, 3) int64
        Each cluster's cell.
    """
    cell = np.floor(positions / cluster_size).astype(np.int64)
    cell -= cell.min(axis=0)
    span = cell.max(axis=0) + 3
    key = ((cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2]) * (int(chart.max()) + 1) \
        + chart
    _, first, cluster = np.unique(key, return_index=True, return_inverse=True)
    return cluster.reshape(-1), cell[first]


def cluster_axes(cluster, direction, weight, count: int):
    """Each cluster's weighted principal axis and how coherent its samples are.

    Returns
    -------
    axis : (K, 3) float64 unit
    coherence : (K,) float64
        ``(l1 - l2) / (l1 + l2)`` of the weighted scatter's two largest eigenvalues.
    """
    tensor = np.zeros((count, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            values = np.bincount(cluster, weight * direction[:, a] * direction[:, b], count)
            tensor[:, a, b] = values
            tensor[:, b, a] = values
    eigenvalues, eigenvectors = np.linalg.eigh(tensor)
    axis = eigenvectors[:, :, 2]
    top, second = eigenvalues[:, 2], eigenvalues[:, 1]
    coherence = np.where(top > 1e-12, (top - second) / np.maximum(top + second, 1e-12), 0.0)
    return axis, np.clip(coherence, 0.0, 1.0)


def neighbour_pairs(cell: np.ndarray, centre: np.ndarray, normal: np.ndarray,
                    cluster_size: float) -> np.ndarray:
    """(E, 2) int64 pairs of clusters in neighbouring cells (26-neighbourhood or the same
    cell) whose centres are within two cells and whose normals agree (the same sheet)."""
    span = cell.max(axis=0) + 3
    key = ((cell[:, 0] + 1) * span[1] + cell[:, 1] + 1) * span[2] + cell[:, 2] + 1
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    pairs = []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                target = key + (dx * span[1] + dy) * span[2] + dz
                lo = np.searchsorted(sorted_key, target, "left")
                hi = np.searchsorted(sorted_key, target, "right")
                many = hi - lo
                source = np.repeat(np.arange(len(key)), many)
                offset = np.arange(many.sum()) - np.repeat(np.cumsum(many) - many, many)
                other = order[np.repeat(lo, many) + offset]
                keep = source < other
                pairs.append(np.stack([source[keep], other[keep]], axis=1))
    pairs = np.concatenate(pairs)
    # Unique rows through one int64 key per pair (same sorted order as unique(axis=0),
    # about a third faster).
    unique_key = np.unique(pairs[:, 0] * len(key) + pairs[:, 1])
    pairs = np.stack([unique_key // len(key), unique_key % len(key)], axis=1)
    close = np.linalg.norm(centre[pairs[:, 0]] - centre[pairs[:, 1]], axis=1) < 2.0 * cluster_size
    same_sheet = (normal[pairs[:, 0]] * normal[pairs[:, 1]]).sum(1) > 0.3
    return pairs[close & same_sheet]


def min_cut(count: int, source_cap: np.ndarray, sink_cap: np.ndarray, pairs: np.ndarray,
            pair_cap: np.ndarray) -> np.ndarray:
    """Exact minimiser of a submodular binary energy by a minimum s-t cut.

    Cutting ``source -> i`` (capacity ``source_cap[i]``) puts node i on the sink side
    (label 1); cutting ``i -> sink`` (``sink_cap[i]``) gives label 0; a pair pays
    ``pair_cap`` when its labels differ.

    Returns
    -------
    (count,) bool, True for label 1
    """
    if count == 0:
        return np.zeros(0, dtype=bool)
    source, sink = count, count + 1
    nodes = np.arange(count)
    rows = np.concatenate([np.full(count, source), nodes, pairs[:, 0], pairs[:, 1]])
    cols = np.concatenate([nodes, np.full(count, sink), pairs[:, 1], pairs[:, 0]])
    caps = np.concatenate([source_cap, sink_cap, pair_cap, pair_cap]).astype(np.int64)
    keep = caps > 0
    graph = sparse.csr_matrix((caps[keep].astype(np.int32), (rows[keep], cols[keep])),
                              shape=(count + 2, count + 2))
    graph.sum_duplicates()
    flow = csgraph.maximum_flow(graph, source, sink, method="dinic").flow
    residual = (graph.astype(np.int64) - flow.astype(np.int64)).tocsr()
    residual.data = (residual.data > 0).astype(np.int8)
    residual.eliminate_zeros()
    reached = csgraph.breadth_first_order(residual, source, directed=True,
                                          return_predecessors=False)
    label = np.ones(count + 2, dtype=bool)
    label[reached] = False
    return label[:count]


def _tree_gauge(count: int, pairs: np.ndarray, strength: np.ndarray, coupling: np.ndarray):
    """+-1 per cluster orienting the axes so a maximum spanning forest's couplings are >= 0."""
    gauge = np.ones(count)
    if len(pairs) == 0:
        return gauge
    # Minimum spanning forest of (2 - strength): the strongest edges first.
    cost = sparse.csr_matrix((2.0 - strength, (pairs[:, 0], pairs[:, 1])), shape=(count, count))
    forest = csgraph.minimum_spanning_tree(cost)
    forest = (forest + forest.T).tocsr()
    key = pairs[:, 0] * count + pairs[:, 1]
    order_of_key = np.argsort(key)
    sign = np.where(coupling < 0, -1.0, 1.0)
    _, labels = csgraph.connected_components(forest, directed=False)
    _, roots = np.unique(labels, return_index=True)
    for root in roots:
        order, parent = csgraph.breadth_first_order(forest, root, directed=False)
        if len(order) < 2:
            continue
        child = order[1:]
        up = parent[child]
        edge_key = np.minimum(up, child) * count + np.maximum(up, child)
        edge_sign = sign[order_of_key[np.searchsorted(key[order_of_key], edge_key)]]
        for node, above, s in zip(child, up, edge_sign):
            gauge[node] = gauge[above] * s
    return gauge


def solve_signs(positions, normals, direction, confidence, chart, prior, stroke_direction,
                cluster_size: float = 0.003, smoothness: float = 1.0,
                prior_weight: float = 0.05, clusters=None) -> Labelling:
    """Root-to-tip signs of undirected sample directions by a binary min-cut.

    Parameters
    ----------
    positions, normals : (N, 3) float
        Sample positions (metres) and unit normals.
    direction : (N, 3) float
        Undirected unit tangent directions (zero where unknown).
    confidence : (N,) float
        In [0, 1].
    chart : (N,) int
        Atlas chart of each sample (a cluster never spans two).
    prior : (N, 3) float
        Soft root-to-tip prior (:func:`growth_prior_field`, or
        :func:`~hairstudio.stages.orientation.model_prior.model_prior_field`), of length at
        most 1: its length is how sure it is.
    stroke_direction : (N, 3) float
        Root-to-tip directions from the user's strokes, zero where none.
    cluster_size : float, default: 0.003
        Cluster cell, metres.
    smoothness : float, default: 1
        Weight of neighbours pointing the same way.
    prior_weight : float, default: 0.05
        Weight of the prior per cluster (relative to ``smoothness`` per neighbour pair):
        small, so that it decides a coherent region's sign by its total over the
        region, never single clusters against their neighbours.
    clusters : tuple, optional
        ``clusters_of(positions, chart, cluster_size)``, when the caller has it.

    Returns
    -------
    Labelling
    """
    positions = np.asarray(positions, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    known = np.linalg.norm(direction, axis=1) > 0.5
    if clusters is None:
        clusters = clusters_of(positions, np.asarray(chart, dtype=np.int64), cluster_size)
    cluster, cell = clusters
    count = len(cell)
    weight = np.where(known, np.asarray(confidence, dtype=np.float64), 0.0) + 1e-6
    axis, coherence = cluster_axes(cluster, direction, weight, count)
    members = np.bincount(cluster, minlength=count).astype(np.float64)
    centre = np.stack([np.bincount(cluster, positions[:, a], count) for a in range(3)], 1) \
        / members[:, None]
    normal = np.stack([np.bincount(cluster, normals[:, a], count) for a in range(3)], 1)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    mean_confidence = np.bincount(cluster, weight, count) / members
    strength = np.clip(mean_confidence * coherence, 0.0, 1.0)
    align = np.sign((direction * axis[cluster]).sum(1))
    align[align == 0] = 1.0

    pairs = neighbour_pairs(cell, centre, normal, cluster_size)
    coupling = (axis[pairs[:, 0]] * axis[pairs[:, 1]]).sum(1) if len(pairs) else np.zeros(0)
    edge_strength = np.sqrt(strength[pairs[:, 0]] * strength[pairs[:, 1]]) * np.abs(coupling)
    gauge = _tree_gauge(count, pairs, edge_strength, coupling)
    axis *= gauge[:, None]
    coupling = coupling * gauge[pairs[:, 0]] * gauge[pairs[:, 1]] if len(pairs) else coupling
    frustrated = coupling < 0

    # Label 0 keeps the (gauged) axis, label 1 flips it.
    prior_mean = np.stack([np.bincount(cluster, prior[:, a], count) for a in range(3)], 1)
    agreement = (axis * prior_mean).sum(1) / members
    size = members / max(np.median(members), 1.0)
    unary = prior_weight * size * strength * np.abs(agreement)
    cost_keep = np.where(agreement < 0, unary, 0.0)
    cost_flip = np.where(agreement > 0, unary, 0.0)
    stroke = np.asarray(stroke_direction, dtype=np.float64)
    vote = np.bincount(cluster, (stroke * axis[cluster]).sum(1), count)
    constrained = np.abs(vote) > 1e-9
    source_cap = np.rint(cost_flip * CAPACITY_SCALE)
    sink_cap = np.rint(cost_keep * CAPACITY_SCALE)
    source_cap[constrained & (vote > 0)] = HARD   # must keep
    sink_cap[constrained & (vote < 0)] = HARD     # must flip
    source_cap[constrained & (vote < 0)] = 0
    sink_cap[constrained & (vote > 0)] = 0
    pair_cap = np.rint(smoothness * edge_strength * CAPACITY_SCALE)
    pair_cap[frustrated] = 0
    flip = min_cut(count, source_cap, sink_cap, pairs, pair_cap)

    cluster_sign = np.where(flip, -1.0, 1.0) * gauge
    sign = (cluster_sign[cluster] * align).astype(np.int8)
    differs = flip[pairs[:, 0]] != flip[pairs[:, 1]]
    energy = (np.where(flip, cost_flip, cost_keep)[~constrained].sum()
              + (smoothness * edge_strength * (~frustrated) * differs).sum())
    stats = {"clusters": int(count), "edges": int(len(pairs)),
             "frustrated_edges": int(frustrated.sum()),
             "constrained_clusters": int(constrained.sum()),
             "prior_disagreements": int(((np.where(flip, -1, 1) * agreement) < 0).sum()),
             "energy": round(float(energy), 4)}
    return Labelling(sign, cluster, stats)

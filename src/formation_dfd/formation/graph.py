"""The directed acyclic sensing graph of the formation (Léchevin & Rabbath 2007, Sec. II.A).

Vehicle ``i`` *senses* vehicle ``j`` (written ``j ∈ N_i``, or ``i<-j``) when it measures range
and bearing to ``j``. The follower guidance, Eq. (A4), sums over ``N_i`` with the weights
``k_ij = 1/|N_i|``. A valid graph is acyclic, its leader senses no vehicle and every follower
senses at least one; together these make every vehicle reach the leader by a chain of links.

Vehicles are numbered ``1..n`` in everything a user sees (the leader is vehicle 1 by default, as
in the paper's Sec. IV); only the arrays of :meth:`FormationGraph.to_arrays` are 0-based.
"""

from __future__ import annotations

import heapq
import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from formation_dfd.errors import GraphError

__all__ = ["FormationGraph", "marked_upstream"]


def _is_integer(value: object) -> bool:
    """Whether ``value`` is an integer (Python or NumPy) and not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _count(n_vehicles: object) -> int:
    """``n_vehicles`` as an ``int`` of at least 1, or a `GraphError`."""
    if not _is_integer(n_vehicles):
        raise GraphError(f"n_vehicles must be an integer, got {n_vehicles!r}")
    n = int(n_vehicles)  # type: ignore[call-overload]
    if n < 1:
        raise GraphError(f"a formation needs at least one vehicle; n_vehicles is {n}, make it >= 1")
    return n


def _known(vehicle: object, n: int, what: str = "vehicle", where: str = "") -> int:
    """``vehicle`` as an ``int`` in ``1..n``, or a `GraphError` naming it (and ``where``)."""
    if not _is_integer(vehicle):
        raise GraphError(f"{what} {vehicle!r}{where} is not a vehicle id; use an integer 1..{n}")
    v = int(vehicle)  # type: ignore[call-overload]
    if not 1 <= v <= n:
        raise GraphError(f"{what} {v}{where} is unknown: vehicles are numbered 1..{n}")
    return v


def _check_row(vehicle: int, row: object, n: int, leader: int) -> tuple[int, ...]:
    """The predecessors of ``vehicle`` as a tuple of known, distinct ids other than itself."""
    if isinstance(row, str | bytes) or not isinstance(row, Iterable):
        raise GraphError(
            f"the predecessors of vehicle {vehicle} must be a sequence of vehicle ids, "
            f"got {row!r}; write ({row!r},) for a single link"
        )
    ids: list[int] = []
    for value in row:
        if not _is_integer(value):
            raise GraphError(
                f"vehicle {vehicle} senses {value!r}, which is not a vehicle id; "
                f"use integers 1..{n}"
            )
        j = int(value)
        if j == vehicle:
            raise GraphError(
                f"vehicle {vehicle} senses itself; remove {vehicle} from its predecessors"
            )
        if not 1 <= j <= n:
            raise GraphError(
                f"vehicle {vehicle} senses vehicle {j}, which is unknown: "
                f"vehicles are numbered 1..{n}"
            )
        if j in ids:
            raise GraphError(
                f"vehicle {vehicle} senses vehicle {j} twice; list each predecessor once"
            )
        ids.append(j)
    if vehicle == leader and ids:
        sensed = ", ".join(map(str, ids))
        raise GraphError(
            f"the leader (vehicle {leader}) must sense no vehicle, but senses {sensed}; "
            "remove its links or choose another leader"
        )
    if vehicle != leader and not ids:
        raise GraphError(f"follower {vehicle} senses no vehicle; give it at least one predecessor")
    return tuple(ids)


def _find_cycle(rows: tuple[tuple[int, ...], ...], done: set[int]) -> list[int]:
    """A cycle among the vehicles left out of a topological sort, smallest id first.

    Every such vehicle senses at least one other left-out vehicle (otherwise the sort would
    have taken it), so walking "senses" links from any of them must come back on itself.
    """
    start = min(set(range(1, len(rows) + 1)) - done)
    path = [start]
    seen = {start: 0}
    while True:
        nxt = next(j for j in rows[path[-1] - 1] if j not in done)
        if nxt in seen:
            body = path[seen[nxt] :]
            first = body.index(min(body))
            body = body[first:] + body[:first]
            return [*body, body[0]]
        seen[nxt] = len(path)
        path.append(nxt)


def _topological_order(rows: tuple[tuple[int, ...], ...]) -> tuple[int, ...]:
    """Vehicles with each one after every vehicle it senses; ties broken by smallest id.

    Raises
    ------
    GraphError
        If the graph has a cycle; the message lists it, each vehicle sensing the next.
    """
    n = len(rows)
    waiting = [len(row) for row in rows]  # predecessors not yet placed
    successors: list[list[int]] = [[] for _ in range(n)]
    for v, row in enumerate(rows, start=1):
        for j in row:
            successors[j - 1].append(v)
    ready = [v for v in range(1, n + 1) if waiting[v - 1] == 0]
    heapq.heapify(ready)
    order: list[int] = []
    while ready:
        j = heapq.heappop(ready)
        order.append(j)
        for v in successors[j - 1]:
            waiting[v - 1] -= 1
            if waiting[v - 1] == 0:
                heapq.heappush(ready, v)
    if len(order) < n:
        cycle = " -> ".join(map(str, _find_cycle(rows, set(order))))
        raise GraphError(
            f"sensing graph has a cycle {cycle} (each vehicle senses the next); "
            "a follower must sense only vehicles upstream of it"
        )
    return tuple(order)


def marked_upstream(
    predecessors: tuple[tuple[int, ...], ...], marked: Iterable[int]
) -> tuple[tuple[int, ...], ...]:
    """Per vehicle, the marked vehicles upstream of it (reachable by "senses" links), sorted.

    One pass in topological order: a vehicle's set is the union, over the vehicles it senses,
    of their sets and themselves if marked. The sets are bit masks over the marked vehicles,
    so the cost is O(n log n + E·m/64) for n vehicles, E links and m marked vehicles, plus the
    size of the answer (a search from every vehicle would cost O(n·(n + E))).

    Parameters
    ----------
    predecessors : tuple of tuple of int
        ``predecessors[v - 1]``: the ids (1-based) that vehicle ``v`` senses.
    marked : iterable of int
        The ids to report (e.g. the faulty vehicles); ids outside ``1..n`` are ignored.

    Raises
    ------
    GraphError
        If the links have a cycle.
    """
    n = len(predecessors)
    ids = sorted({int(v) for v in marked if 1 <= int(v) <= n})
    bit = [0] * n
    for k, v in enumerate(ids):
        bit[v - 1] = 1 << k
    upstream = [0] * n
    for v in _topological_order(predecessors):
        mask = 0
        for j in predecessors[v - 1]:
            mask |= upstream[j - 1] | bit[j - 1]
        upstream[v - 1] = mask
    return tuple(tuple(_set_bits(mask, ids)) for mask in upstream)


def _set_bits(mask: int, ids: list[int]) -> Iterable[int]:
    """The ``ids[k]`` whose bit ``k`` is set in ``mask``, in increasing ``k``."""
    while mask:
        low = mask & -mask
        yield ids[low.bit_length() - 1]
        mask ^= low


@dataclass(frozen=True)
class FormationGraph:
    """Who senses whom in the formation: a validated directed acyclic graph (Sec. II.A).

    Parameters
    ----------
    n_vehicles : int
        Number of vehicles, at least 1. Vehicles are numbered ``1..n_vehicles``.
    predecessors : tuple of tuple of int
        ``predecessors[v - 1]`` holds the ids of the vehicles that vehicle ``v`` senses,
        ``N_v``, in the order they will take in the rows of :meth:`to_arrays`. The leader's
        entry is empty. Any iterables of integers are accepted and stored as tuples of ``int``.
    leader : int, default 1
        Id of the leader, the one vehicle that tracks the reference path and senses none.

    Raises
    ------
    GraphError
        If the graph has fewer than one vehicle, a row count other than ``n_vehicles``, an
        unknown id, a self-link, a duplicate link, a leader that senses a vehicle, a follower
        that senses none, or a cycle. The message names the vehicle (or the cycle) and the fix.

    Notes
    -----
    Graphs are immutable; :meth:`relink` and :meth:`bypass` return new validated graphs.
    Two graphs are equal when they have the same vehicles, links (in the same order) and
    leader, and graphs are hashable.

    Examples
    --------
    >>> g = FormationGraph.string(4)
    >>> print(g)
    2<-1, 3<-2, 4<-3
    >>> print(g.bypass(2))
    2<-1, 3<-1, 4<-3
    """

    n_vehicles: int
    predecessors: tuple[tuple[int, ...], ...]
    leader: int = 1
    _order: tuple[int, ...] = field(init=False, repr=False, compare=False)
    _depths: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = _count(self.n_vehicles)
        leader = _known(self.leader, n, what="leader")
        if isinstance(self.predecessors, str | bytes) or not isinstance(
            self.predecessors, Iterable
        ):
            raise GraphError(
                f"predecessors must be a sequence of {n} rows of vehicle ids, "
                f"got {self.predecessors!r}"
            )
        raw = tuple(self.predecessors)
        if len(raw) != n:
            raise GraphError(
                f"predecessors has {len(raw)} rows for {n} vehicles; "
                "give one row per vehicle, the leader's empty"
            )
        rows = tuple(_check_row(v, row, n, leader) for v, row in enumerate(raw, start=1))
        order = _topological_order(rows)
        depths = [0] * n
        for v in order:
            if rows[v - 1]:
                depths[v - 1] = 1 + max(depths[j - 1] for j in rows[v - 1])
        object.__setattr__(self, "n_vehicles", n)
        object.__setattr__(self, "leader", leader)
        object.__setattr__(self, "predecessors", rows)
        object.__setattr__(self, "_order", order)
        object.__setattr__(self, "_depths", tuple(depths))

    # ----------------------------------------------------------------- constructors

    @classmethod
    def string(cls, n_vehicles: int) -> FormationGraph:
        """The string of the paper's experiment: vehicle 1 leads, ``N_i = {i − 1}``.

        Parameters
        ----------
        n_vehicles : int
            Number of vehicles, at least 1 (Sec. IV uses 9).

        Examples
        --------
        >>> import formation_dfd as fd
        >>> print(fd.FormationGraph.string(3))
        2<-1, 3<-2
        """
        n = _count(n_vehicles)
        return cls(n, ((), *((i - 1,) for i in range(2, n + 1))))

    @classmethod
    def from_mapping(
        cls,
        n_vehicles: int,
        links: Mapping[int, Iterable[int]],
        leader: int = 1,
    ) -> FormationGraph:
        """A graph from ``{vehicle: [ids it senses]}``, the string being the default.

        Parameters
        ----------
        n_vehicles : int
            Number of vehicles, at least 1.
        links : mapping of int to iterable of int
            The predecessors of the vehicles whose links differ from the string. A follower
            ``v`` missing from the mapping senses ``v − 1``, as in the string ``N_i = {i − 1}``
            (vehicle 1, if it is not the leader, has no default and must be given). The
            leader may appear, with an empty list.
        leader : int, default 1
            Id of the leader.

        Examples
        --------
        >>> print(FormationGraph.from_mapping(4, {4: [2, 3]}))
        2<-1, 3<-2, 4<-2, 4<-3
        """
        n = _count(n_vehicles)
        leader = _known(leader, n, what="leader")
        given: dict[int, Iterable[int]] = {}
        for key, row in links.items():
            v = _known(key, n, where=" (a key of the mapping)")
            if v in given:
                raise GraphError(f"vehicle {v} appears twice in the mapping; give it once")
            given[v] = row
        rows = []
        for v in range(1, n + 1):
            if v in given:
                rows.append(given[v])
            elif v == leader or v == 1:
                rows.append(())
            else:
                rows.append((v - 1,))
        return cls(n, tuple(rows), leader)

    @classmethod
    def from_edges(
        cls,
        n_vehicles: int,
        edges: Iterable[tuple[int, int]],
        leader: int = 1,
    ) -> FormationGraph:
        """A graph from its ``(follower, sensed)`` links, in the order given.

        The edge list is the whole graph: a follower that appears in no edge is refused (it
        would sense no vehicle). ``FormationGraph.from_edges(g.n_vehicles, g.edges(),
        g.leader) == g`` for every graph ``g``.

        Parameters
        ----------
        n_vehicles : int
            Number of vehicles, at least 1.
        edges : iterable of (int, int)
            Pairs ``(i, j)``: vehicle ``i`` senses vehicle ``j``.
        leader : int, default 1
            Id of the leader.

        Examples
        --------
        Vehicle 3 senses both vehicles ahead of it:

        >>> import formation_dfd as fd
        >>> print(fd.FormationGraph.from_edges(3, [(2, 1), (3, 1), (3, 2)]))
        2<-1, 3<-1, 3<-2
        """
        n = _count(n_vehicles)
        rows: list[list[int]] = [[] for _ in range(n)]
        for edge in edges:
            try:
                follower, sensed = edge
            except (TypeError, ValueError):
                raise GraphError(
                    f"edge {edge!r} is not a pair; write each link as (follower, sensed)"
                ) from None
            rows[_known(follower, n, where=f" (follower of edge {edge!r})") - 1].append(sensed)
        return cls(n, tuple(tuple(row) for row in rows), leader)

    # ----------------------------------------------------------------- changes of links

    def relink(self, vehicle: int, new_predecessors: Iterable[int]) -> FormationGraph:
        """A new graph in which ``vehicle`` senses ``new_predecessors`` instead.

        Parameters
        ----------
        vehicle : int
            Id of the vehicle whose links change.
        new_predecessors : iterable of int
            The ids it senses from now on (a sequence, even for one link: ``[k - 2]``).

        Raises
        ------
        GraphError
            If ``vehicle`` is unknown or the new graph is invalid (e.g. it has a cycle).

        Examples
        --------
        Vehicle 3 of a string of 3 senses the leader instead of vehicle 2:

        >>> import formation_dfd as fd
        >>> print(fd.FormationGraph.string(3).relink(3, [1]))
        2<-1, 3<-1
        """
        v = _known(vehicle, self.n_vehicles)
        rows: list[object] = list(self.predecessors)
        rows[v - 1] = new_predecessors
        return FormationGraph(self.n_vehicles, tuple(rows), self.leader)

    def bypass(self, faulty: int) -> FormationGraph:
        """A new graph in which every vehicle that senses ``faulty`` senses its predecessors.

        This is the paper's recovery (Sec. IV, Fig. 5: on an alarm about ``k − 1``, vehicle
        ``k`` drops that link and senses ``k − 2``), generalised to any graph: in each row that
        holds ``faulty``, ``faulty`` is replaced in place by ``N_faulty``, links the row already
        has being kept once. The faulty vehicle keeps its own links; no vehicle senses it any
        more. The result is acyclic whenever ``self`` is (a new link ``i<-p`` stands for the
        old chain ``i<-faulty<-p``).

        Parameters
        ----------
        faulty : int
            Id of the vehicle to take out of the sensing chain; not the leader.

        Raises
        ------
        GraphError
            If ``faulty`` is unknown or is the leader.

        Examples
        --------
        Vehicle 3 senses both 1 and 2; taking 2 out leaves it the one link to 1:

        >>> import formation_dfd as fd
        >>> print(fd.FormationGraph.from_mapping(3, {3: [1, 2]}).bypass(2))
        2<-1, 3<-1
        """
        f = _known(faulty, self.n_vehicles)
        if f == self.leader:
            raise GraphError(
                f"cannot bypass the leader (vehicle {f}): no vehicle is upstream of it; "
                "relink its followers one by one or build a graph with another leader"
            )
        upstream = self.predecessors[f - 1]
        rows = []
        for row in self.predecessors:
            if f not in row:
                rows.append(row)
                continue
            new: list[int] = []
            for j in row:
                for k in upstream if j == f else (j,):
                    if k not in new:
                        new.append(k)
            rows.append(tuple(new))
        return FormationGraph(self.n_vehicles, tuple(rows), self.leader)

    # ----------------------------------------------------------------- queries

    def predecessors_of(self, vehicle: int) -> tuple[int, ...]:
        """The ids that ``vehicle`` senses, ``N_vehicle`` (empty for the leader).

        Examples
        --------
        >>> import formation_dfd as fd
        >>> g = fd.FormationGraph.from_mapping(3, {3: [1, 2]})
        >>> g.predecessors_of(3), g.predecessors_of(1)
        ((1, 2), ())
        """
        return self.predecessors[_known(vehicle, self.n_vehicles) - 1]

    def successors(self, vehicle: int) -> tuple[int, ...]:
        """The ids of the vehicles that sense ``vehicle``, in increasing order.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> fd.FormationGraph.from_mapping(3, {3: [1, 2]}).successors(1)
        (2, 3)
        """
        v = _known(vehicle, self.n_vehicles)
        return tuple(i for i, row in enumerate(self.predecessors, start=1) if v in row)

    def topological_order(self) -> tuple[int, ...]:
        """All vehicle ids, each after every vehicle it senses (the leader first).

        Among vehicles ready at the same time the smallest id comes first, so the string's
        order is ``(1, 2, ..., n)``. Updating vehicles in this order uses, within a step,
        predecessors already updated.

        Examples
        --------
        Vehicle 2 senses vehicle 3, so it comes after it:

        >>> import formation_dfd as fd
        >>> fd.FormationGraph.from_mapping(3, {2: [3], 3: [1]}).topological_order()
        (1, 3, 2)
        """
        return self._order

    def depth(self, vehicle: int) -> int:
        """Number of links on the longest chain from ``vehicle`` to the leader.

        0 for the leader, ``i − 1`` for vehicle ``i`` of the string; thresholds that grow with
        the distance to the leader (Sec. III.C) are indexed by it.

        Examples
        --------
        Vehicle 3 senses the leader directly and through vehicle 2; the longer chain counts:

        >>> import formation_dfd as fd
        >>> fd.FormationGraph.from_mapping(3, {3: [1, 2]}).depth(3)
        2
        """
        return self._depths[_known(vehicle, self.n_vehicles) - 1]

    def edges(self) -> tuple[tuple[int, int], ...]:
        """All links as ``(follower, sensed)`` pairs, by follower, in row order.

        Examples
        --------
        >>> import formation_dfd as fd
        >>> fd.FormationGraph.from_mapping(3, {3: [1, 2]}).edges()
        ((2, 1), (3, 1), (3, 2))
        """
        return tuple((v, j) for v, row in enumerate(self.predecessors, start=1) for j in row)

    def to_arrays(self, max_links: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The graph as fixed-width arrays for compiled code (0-based).

        Parameters
        ----------
        max_links : int, optional
            Number of columns. Default: the widest row (at least 1, so that a lone leader
            still gives a usable ``(1, 1)`` array). A larger value leaves room for links added
            during a run.

        Returns
        -------
        links : numpy.ndarray of int64, shape (n_vehicles, max_links)
            ``links[i, c]`` is the 0-based index of the ``c``-th vehicle that vehicle
            ``i + 1`` senses, in row order; −1 pads the row.
        gains : numpy.ndarray of float64, shape (n_vehicles, max_links)
            ``k_ij = 1/|N_i|`` of Eq. (A4) beside each link, 0 for padding (the leader's row
            is all zeros; every follower's row sums to 1).

        Raises
        ------
        GraphError
            If ``max_links`` is not an integer or is smaller than the widest row.

        Examples
        --------
        Vehicle 3 senses vehicles 1 and 2 (0-based 0 and 1), each with the gain 1/2:

        >>> import formation_dfd as fd
        >>> links, gains = fd.FormationGraph.from_mapping(3, {3: [1, 2]}).to_arrays()
        >>> links
        array([[-1, -1],
               [ 0, -1],
               [ 0,  1]])
        >>> gains
        array([[0. , 0. ],
               [1. , 0. ],
               [0.5, 0.5]])
        """
        widest = max(len(row) for row in self.predecessors)
        if max_links is None:
            width = max(widest, 1)
        else:
            if not _is_integer(max_links):
                raise GraphError(f"max_links must be an integer or None, got {max_links!r}")
            width = int(max_links)
            if width < widest:
                v = next(i for i, r in enumerate(self.predecessors, 1) if len(r) == widest)
                plural = "vehicle" if widest == 1 else "vehicles"
                raise GraphError(
                    f"max_links = {width} is too small: vehicle {v} senses {widest} {plural}; "
                    f"pass max_links >= {widest} or None"
                )
        links = np.full((self.n_vehicles, width), -1, dtype=np.int64)
        gains = np.zeros((self.n_vehicles, width), dtype=np.float64)
        for i, row in enumerate(self.predecessors):
            if row:
                links[i, : len(row)] = np.asarray(row, dtype=np.int64) - 1
                gains[i, : len(row)] = 1.0 / len(row)
        return links, gains

    def __str__(self) -> str:
        if self.n_vehicles == 1:
            return f"{self.leader} (leader alone, no links)"
        return ", ".join(f"{i}<-{j}" for i, j in self.edges())

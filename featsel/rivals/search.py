"""Best-first forward search over feature subsets (as Weka 3.6's ``BestFirst -D 1 -N 5``).

Behaviour (worked out against Weka's own output, including its "Total number of
subsets evaluated"):

- start from the empty set, evaluate it and put it on an open list;
- the open list holds at most ``max_stale`` subsets, best merit first; a new
  subset goes after the ones with equal merit, and is dropped when the list is
  full and it is no better than the last one;
- repeatedly take the head of the list and expand it: for every feature not
  in it, in index order, form the child subset; its merit comes from a
  visited-subset table if it was evaluated before (no new evaluation), else the
  evaluator is called and the result stored -- the table is emptied once it
  holds more than ``cache_size * (n_features + 1)`` entries (the +1 is Weka's
  class attribute); every child is put on the open list, seen before or not;
- a child is a new best only if its merit beats the best by more than 1e-5
  (so among equal merits the first one found wins); an expansion that gives no
  new best counts as stale, and the search stops after ``max_stale``
  consecutive stale expansions or when the open list is empty.
"""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["best_first_forward", "SearchResult"]


class SearchResult:
    """Outcome of a search: ``subset`` (sorted indices), ``merit``, ``n_evaluated``
    (evaluator calls after the start set, as Weka counts them)."""

    def __init__(self, subset: list[int], merit: float, n_evaluated: int) -> None:
        self.subset = subset
        self.merit = merit
        self.n_evaluated = n_evaluated

    def __repr__(self) -> str:  # pragma: no cover - debugging aid
        return f"SearchResult(subset={self.subset}, merit={self.merit:.6f}, n_evaluated={self.n_evaluated})"


def _add_to_list(open_list: list, item, merit: float, max_size: int) -> None:
    if not open_list:
        open_list.append((merit, item))
        return
    if merit > open_list[0][0]:
        if len(open_list) == max_size:
            open_list.pop()
        open_list.insert(0, (merit, item))
        return
    if len(open_list) == max_size and merit <= open_list[-1][0]:
        return
    for i, (m, _) in enumerate(open_list):
        if merit > m:
            if len(open_list) == max_size:
                open_list.pop()
            open_list.insert(i, (merit, item))
            return
    open_list.append((merit, item))


def best_first_forward(n_features: int, evaluate: Callable[[frozenset], float], max_stale: int = 5,
                       cache_size: int = 1) -> SearchResult:
    """Weka-style best-first forward search.

    Parameters
    ----------
    n_features : int
    evaluate : callable(frozenset of int) -> float, larger is better
    max_stale : int, default 5 (Weka's ``-N``)
    cache_size : int, default 1 (Weka's ``-S``)
    """
    n_attribs = n_features + 1  # Weka counts the class attribute too
    best_group: frozenset = frozenset()
    best_merit = evaluate(best_group)
    n_eval = 0  # Weka's "Total number of subsets evaluated" leaves out the start set
    open_list: list = []
    _add_to_list(open_list, best_group, best_merit, max_stale)
    lookup = {best_group: best_merit}
    insert_count = 0
    stale = 0
    while stale < max_stale:
        if not open_list:
            break
        _, group = open_list.pop(0)
        added = False
        for i in range(n_features):
            if i in group:
                continue
            child = group | {i}
            if child in lookup:
                merit = lookup[child]
            else:
                merit = evaluate(child)
                n_eval += 1
                if insert_count > cache_size * n_attribs:
                    lookup = {}
                    insert_count = 0
                lookup[child] = merit
                insert_count += 1
            _add_to_list(open_list, child, merit, max_stale)
            if merit - best_merit > 0.00001:
                added = True
                stale = 0
                best_merit = merit
                best_group = child
        if not added:
            stale += 1
    return SearchResult(sorted(best_group), best_merit, n_eval)

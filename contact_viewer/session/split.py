"""Train / validation splits by whole groups: one rule for ``dataset --split`` and ``train``.

A group is what must never be on both sides: overlapping windows of one recording share
audio, and the ``_split_N`` chunks of one robot recording (``tree1_leaf_split_1.bag``,
``tree1_leaf_split_2.bag``) are the same specimen touched in one session. ``group="bag"``
keeps each bag on one side, ``group="specimen"`` (:func:`specimen_of`) each specimen.

The rule (:func:`split_groups`): groups are stratified by their contact class (the most
frequent non-ambient class of their windows, ``ambient`` when they have none). Within each
class that has two or more groups, the groups are shuffled with ``seed`` and moved to
validation in that order while that brings the class's validation share of windows closer
to ``fraction``; the first always goes and at least one always stays. When that leaves
validation empty (every class has a single group) the same is done over all groups
together. With two or more groups each side gets at least one; one group is never split.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

from contact_viewer.bag.discover import bag_suffix
from contact_viewer.errors import ParameterError

Group = Literal["bag", "specimen"]

#: The groupings, in the order the command line lists them.
GROUPS: tuple[Group, ...] = ("bag", "specimen")

_SPLIT_SUFFIX = re.compile(r"[_\-.](?:split|part|chunk)[_\-.]?\d+$", re.IGNORECASE)
_INDEX_SUFFIX = re.compile(r"[_\-.]\d+$")


def specimen_of(bag: Path | str) -> str:
    """The specimen a bag records, from its file name, for ``group="specimen"``.

    Rule: the name without its ``.bag`` / ``.mcap`` / ``.db3`` suffix (any case), then without one
    trailing suffix: a split suffix (``_split_3``, ``-part2``, ``_chunk_1``) if there is
    one, else an index suffix of a separator and digits (``_2``, ``-04``, ``.4``). Digits
    glued to a word are part of the name, they number specimens::

        umass_tree1_robot_leaf2_split_3.bag -> umass_tree1_robot_leaf2
        umass_tree1_robot_leaf2.bag         -> umass_tree1_robot_leaf2
        letwig1.4.bag                       -> letwig1
        orchard_trunk3_02.bag               -> orchard_trunk3
    """
    name = Path(bag).name
    if bag_suffix(name) is not None:
        name = name[: -len(Path(name).suffix)]
    stripped = _SPLIT_SUFFIX.sub("", name)
    if stripped == name:
        stripped = _INDEX_SUFFIX.sub("", name)
    return stripped or name


def group_of(bag: Path | str, group: Group) -> str:
    """The split group of a bag: its file or folder name, or its specimen."""
    if group == "bag":
        return Path(bag).name
    if group == "specimen":
        return specimen_of(bag)
    raise ParameterError(f"group={group!r} must be one of {', '.join(GROUPS)}")


def split_groups(sizes: Mapping[str, int], fraction: float, seed: int = 0, *,
                 strata: Mapping[str, str] | None = None) -> set[str]:
    """The groups that go to validation (see the module docstring for the rule).

    Args:
        sizes: windows per group (the share of windows is what ``fraction`` aims at).
        fraction: wanted validation share of windows, in [0, 1); 0 = no validation.
        seed: seed of the shuffle; the same inputs and seed give the same split.
        strata: each group's contact class; None = one stratum.

    Raises:
        ParameterError: ``fraction`` outside [0, 1).
    """
    import numpy as np

    if not 0 <= fraction < 1:
        raise ParameterError(f"split fraction {fraction!r} must be in [0, 1)")
    groups = sorted(sizes)
    if fraction == 0 or len(groups) < 2:
        return set()
    rng = np.random.default_rng(seed)

    def pick(members: list[str]) -> set[str]:
        order = [members[i] for i in rng.permutation(len(members))]
        target = fraction * sum(sizes[g] for g in members)
        chosen: set[str] = set()
        n_val = 0
        for g in order:
            if len(chosen) == len(members) - 1:
                break  # keep one group for training
            if not chosen or abs(n_val + sizes[g] - target) < abs(n_val - target):
                chosen.add(g)
                n_val += sizes[g]
        return chosen

    by_stratum: dict[str, list[str]] = {}
    for g in groups:
        by_stratum.setdefault(strata.get(g, "") if strata is not None else "", []).append(g)
    val: set[str] = set()
    for key in sorted(by_stratum):
        if len(by_stratum[key]) >= 2:
            val |= pick(by_stratum[key])
    if not val:
        val = pick(groups)
    return val


def stratum_of(labels: Mapping[str, int], ambient: str = "ambient") -> str:
    """A group's contact class from its window counts per class (``ambient`` without contact).

    Ties go to the alphabetically first class, so the result does not depend on order.
    """
    contact = {c: n for c, n in labels.items() if c != ambient and n > 0}
    if not contact:
        return ambient
    return min(contact, key=lambda c: (-contact[c], c))

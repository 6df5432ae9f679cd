"""The one split rule of ``dataset --split`` and ``train``: whole groups, stratified by class."""

from __future__ import annotations

import pytest

from contact_viewer.errors import ParameterError
from contact_viewer.session.split import group_of, specimen_of, split_groups, stratum_of


def test_split_chunks_are_one_specimen() -> None:
    assert specimen_of("tree1_leaf_split_1.bag") == specimen_of("tree1_leaf_split_2.bag")
    assert specimen_of("TREE1_LEAF_SPLIT_2.BAG") == "TREE1_LEAF"  # suffixes in any case
    assert group_of("x/tree1_leaf_split_1.bag", "bag") == "tree1_leaf_split_1.bag"
    assert group_of("x/tree1_leaf_split_1.bag", "specimen") == "tree1_leaf"
    with pytest.raises(ParameterError):
        group_of("a.bag", "window")  # type: ignore[arg-type]


def test_every_class_with_two_groups_is_validated_and_trained() -> None:
    # Three classes with 2-4 specimens each, of unequal sizes.
    sizes = {"leaf_a": 40, "leaf_b": 10, "twig_a": 30, "twig_b": 30, "twig_c": 25,
             "trunk_a": 20, "trunk_b": 22, "trunk_c": 18, "trunk_d": 21}
    strata = {g: g.split("_")[0] for g in sizes}
    for seed in range(25):
        val = split_groups(sizes, 0.25, seed, strata=strata)
        for cls in ("leaf", "twig", "trunk"):
            members = {g for g in sizes if strata[g] == cls}
            assert members & val and members - val, (seed, cls, val)
        assert val == split_groups(sizes, 0.25, seed, strata=strata)  # deterministic


def test_single_group_classes_fall_back_to_one_pool() -> None:
    # One specimen per class: no class can be validated alone, yet validation is not empty.
    sizes = {"leaf": 10, "twig": 12, "trunk": 9}
    strata = {g: g for g in sizes}
    val = split_groups(sizes, 0.3, 0, strata=strata)
    assert len(val) == 1 and val < set(sizes)


def test_nothing_to_split() -> None:
    assert split_groups({"a": 5, "b": 5}, 0.0) == set()
    assert split_groups({"only": 50}, 0.5) == set()  # one group is never split
    with pytest.raises(ParameterError):
        split_groups({"a": 1, "b": 1}, 1.0)


def test_stratum_is_the_most_frequent_contact_class() -> None:
    assert stratum_of({"ambient": 50, "twig": 3, "leaf": 9}) == "leaf"
    assert stratum_of({"ambient": 50}) == "ambient"
    assert stratum_of({"twig": 4, "leaf": 4}) == "leaf"  # ties: alphabetical, order-free

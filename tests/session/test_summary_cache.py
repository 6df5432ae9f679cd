"""The summary cache: keyed by fingerprint, the fingerprint remembered by path, size and
modification time; an unreadable or foreign file is a miss, a save merges with what another
process wrote meanwhile, and an unwritable folder is skipped."""

from __future__ import annotations

import json
from pathlib import Path

from contact_viewer.bag.fingerprint import fingerprint
from contact_viewer.session.summary_cache import CACHE_NAME, SummaryCache, bag_key, cache_path


def _bag(tmp_path: Path, name: str, content: bytes) -> Path:
    path = tmp_path / name
    path.write_bytes(content)
    return path


def test_entries_survive_a_reload_and_merge_with_another_writer(tmp_path: Path) -> None:
    path = cache_path(tmp_path / "labels")
    assert path.name == CACHE_NAME and path.parent == tmp_path / "labels"
    a, b = _bag(tmp_path, "a.bag", b"a" * 100), _bag(tmp_path, "b.bag", b"b" * 200)
    one, two = SummaryCache(path), SummaryCache(path)
    fa = one.fingerprint(a)
    assert fa == fingerprint(a)
    one.put(fa, warnings=["w"], disagreement_s=0.5)
    assert one.save() and not one.save()  # nothing new: not written again
    fb = two.fingerprint(b)
    two.put(fb, duration_s=2.0)
    assert two.save()
    again = SummaryCache(path)
    assert again.get(fa) == {"warnings": ["w"], "disagreement_s": 0.5}
    assert again.get(fb) == {"duration_s": 2.0}
    assert again.get({"size": 1, "blake2b_sampled": "00"}) == {}
    assert bag_key(fa) == bag_key(fa.to_dict())


def test_a_bad_cache_file_is_a_miss(tmp_path: Path) -> None:
    path = tmp_path / CACHE_NAME
    a = _bag(tmp_path, "a.bag", b"a" * 10)
    for text in ("{", "[]", json.dumps({"version": 999, "bags": {"x": {}}})):
        path.write_text(text, encoding="utf-8")
        cache = SummaryCache(path)
        assert cache.get(fingerprint(a)) == {}
        cache.put(cache.fingerprint(a), duration_s=1.0)
        assert cache.save()
        assert SummaryCache(path).get(fingerprint(a)) == {"duration_s": 1.0}


def test_an_unwritable_folder_is_skipped(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    cache = SummaryCache(blocker / CACHE_NAME)  # its folder is a file
    a = _bag(tmp_path, "a.bag", b"a")
    cache.put(cache.fingerprint(a), duration_s=1.0)
    assert cache.save() is False

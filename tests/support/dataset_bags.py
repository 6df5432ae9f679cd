"""A folder of short bags for the dataset page's tests and benchmark: two embodiments, three
classes, written with ``contact_viewer.synthetic`` (audio with AudioInfo, force; a small
camera only where asked), most of them segmented first as a user would."""

from __future__ import annotations

from pathlib import Path

from contact_viewer.synthetic import BagSpec, write_bag

#: The classes bags cycle through.
LABELS = ("leaf", "twig", "trunk")


def dataset_names(n: int) -> list[str]:
    """``ds_probe_leaf00.bag``, ``ds_robot_twig01.bag``, ...: even bags probe, odd robot."""
    return [f"ds_{'probe' if i % 2 == 0 else 'robot'}_{LABELS[i % 3]}{i:02d}.bag"
            for i in range(n)]


def write_dataset(folder: Path, n: int, *, camera: bool = False) -> list[Path]:
    """``n`` bags of 4-6 s in ``folder`` (kept when already written: a benchmark's cache),
    one contact each at about 1.5-3 s (a second one in every third bag)."""
    folder.mkdir(parents=True, exist_ok=True)
    bags = []
    for i, name in enumerate(dataset_names(n)):
        path = folder / name
        bags.append(path)
        if path.exists():
            continue
        duration = 4.0 + (i % 3)
        contacts: tuple[tuple[float, float], ...] = ((1.5, 3.0),)
        if i % 3 == 2:
            contacts += ((4.0, 5.0),)
        spec = BagSpec(label=LABELS[i % 3], contacts=contacts, duration_s=duration,
                       embodiment="probe" if i % 2 == 0 else "robot", seed=i,
                       image_encoding="rgb8" if camera else None, width=64, height=48,
                       fps=5.0, wrench_rate=100.0)
        tmp = folder / ".writing" / name  # a half-written bag is never taken for a cached one
        tmp.parent.mkdir(exist_ok=True)
        tmp.unlink(missing_ok=True)
        write_bag(tmp, spec)
        tmp.rename(path)
    return bags

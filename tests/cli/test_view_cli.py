"""`contact-viewer BAG`: denoising, the no-display fallback, blueprint files, the demo."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from command_bags import audio_bins, waveform_bins
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.session.analysis import AnalysisSettings, analyze
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagTruth
from contact_viewer.synthetic.demo import write_noise_references

CLI = [sys.executable, "-m", "contact_viewer"]


def _run(*args: str | Path, cwd: Path, display: bool = False) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    if not display:
        env.pop("DISPLAY", None)
        env.pop("WAYLAND_DISPLAY", None)
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=180, check=False)


def _entities(rrd: Path) -> set[str]:
    store = RrdReader(rrd).stream().collect()
    return {str(p) for p in store.schema().entity_paths()}


def _rows(rrd: Path, entity: str) -> int:
    chunks = RrdReader(rrd).stream().filter(content=entity).to_chunks()
    return sum(c.to_record_batch().num_rows for c in chunks if not c.is_static)


def test_noise_reference_denoises_and_segments_the_denoised_signal(
        make_bag: Callable[..., BagTruth], tmp_path: Path) -> None:
    truth = make_bag(embodiment="robot", image_encoding=None, duration_s=8.0,
                     contacts=((2.0, 4.0), (5.5, 7.0)), label="twig")
    _, robot_ref = write_noise_references(tmp_path / "refs")
    data = read_bag(truth.path)
    plain = analyze(data)
    denoised = analyze(data, AnalysisSettings(noise_ref=robot_ref))
    assert plain.denoised is None and denoised.denoised is not None
    assert denoised.denoised.shape == plain.mono.shape
    # Denoising removes the robot's motor noise: the quiet parts get much quieter.
    quiet = slice(0, int(1.5 * truth.sample_rate))
    assert np.std(denoised.denoised[quiet]) < 0.5 * np.std(plain.mono[quiet])
    assert denoised.segmentation is not None and plain.segmentation is not None
    assert denoised.segmentation.f_noise < plain.segmentation.f_noise, "segmented the raw audio"
    contacts = [(s.start_s, s.end_s) for s in denoised.segments if s.contact]
    assert len(contacts) == len(truth.contacts_s)
    for (start, end), (t_start, t_end) in zip(contacts, truth.contacts_s, strict=True):
        assert abs(start - t_start) < 0.05 and abs(end - t_end) < 0.05

    out = tmp_path / "denoised.rrd"
    done = _run(truth.path, "--noise-ref", robot_ref, "--save", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert waveform_bins(out, truth, paths.AUDIO_DENOISED) == audio_bins(truth)
    assert waveform_bins(out, truth) == audio_bins(truth)


def test_without_a_display_it_says_so_and_saves_an_rrd(ros1_bag: BagTruth, tmp_path: Path) -> None:
    done = _run(ros1_bag.path, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "no display" in done.stderr
    saved = tmp_path / ros1_bag.path.with_suffix(".rrd").name
    assert saved.is_file()
    assert paths.SEGMENTS_AUTO in _entities(saved)


def test_blueprint_by_file_and_unknown_name(ros1_bag: BagTruth, tmp_path: Path) -> None:
    rbl = Path(__file__).resolve().parents[2] / "blueprints" / "audio.rbl"
    out = tmp_path / "with_rbl.rrd"
    done = _run(ros1_bag.path, "--blueprint", rbl, "--save", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert paths.AUDIO_ENVELOPE in _entities(out)
    stats = subprocess.run([str(Path(sys.executable).with_name("rerun")), "rrd", "stats", str(out)],
                           capture_output=True, text=True, check=True).stdout
    assert 'StoreId(Blueprint, "contact_viewer"' in stats, "the .rbl layout was not sent"
    bad = _run(ros1_bag.path, "--blueprint", "nonsense", "--save", tmp_path / "x.rrd",
               cwd=tmp_path)
    assert bad.returncode == 2
    assert "unknown blueprint 'nonsense'" in bad.stderr and "Traceback" not in bad.stderr


def test_demo_writes_a_bag_with_known_contacts_and_a_recording(tmp_path: Path) -> None:
    done = _run("demo", "--out", tmp_path / "demo", "--save", tmp_path / "demo.rrd", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    bags = list((tmp_path / "demo").glob("*.bag"))
    assert len(bags) == 1 and "leaf" in bags[0].name
    store = RrdReader(tmp_path / "demo.rrd").stream().collect()
    table = store.reader(index=paths.TIMELINE, contents=paths.SEGMENTS_AUTO).to_arrow_table()
    assert table.num_rows > 0
    times = table.column(paths.TIMELINE).cast(pa.int64()).to_pylist()
    assert len(times) >= 4, "two prods: a start and an end each"


def test_demo_as_sounddevice_ros_saves_its_audio_without_a_display(tmp_path: Path) -> None:
    done = _run("demo", "--recorder", "sounddevice_ros", "--out", tmp_path / "demo", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "no display found" in done.stdout + done.stderr
    (bag,) = (tmp_path / "demo").glob("*.bag")
    assert bag.name == "demo_sounddevice_ros_probe_leaf1.bag"
    (rrd,) = [Path(line.split()[1].rstrip(";")) for line in done.stdout.splitlines()
              if line.startswith("saved ")]
    assert _rows(rrd, paths.AUDIO_WAVEFORM) > 0
    assert _rows(rrd, paths.SEGMENTS_AUTO) >= 4, "two prods: a start and an end each"


def test_a_folder_of_ros1_bags_opens_every_bag(make_bag: Callable[..., BagTruth],
                                               tmp_path: Path) -> None:
    """`contact-viewer DIR --save OUT`: one .rrd per bag found, as `segment DIR` finds them."""
    folder = tmp_path / "session"
    planted: dict[str, BagTruth] = {}
    for name, where, label, seconds in (("probe_leaf1.bag", ".", "leaf", 4.0),
                                        ("probe_twig1.bag", "sub", "twig", 5.0),
                                        ("RUN_TRUNK1.BAG", "sub/deeper", "trunk", 6.0)):
        truth = make_bag(label=label, duration_s=seconds, contacts=((1.0, 2.5),),
                         image_encoding=None)
        target = folder / where / name  # RUN_TRUNK1.BAG: a copy renamed on a FAT stick
        target.parent.mkdir(parents=True, exist_ok=True)
        truth.path.rename(target)
        planted[target.name[: -len(".bag")]] = truth
    (folder / "notes.txt").write_text("not a bag")
    out = tmp_path / "out"
    done = _run(folder, "--save", out, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    saved = {p.stem: p for p in out.glob("*.rrd")}
    assert set(saved) == set(planted)
    for stem, truth in planted.items():
        assert waveform_bins(saved[stem], truth) == audio_bins(truth), stem

    empty = tmp_path / "empty"
    empty.mkdir()
    bad = _run(empty, "--save", tmp_path / "none", cwd=tmp_path)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert str(empty) in bad.stderr and "no bags found" in bad.stderr
    assert not (tmp_path / "none").exists()


def _contents(rrd: Path) -> dict[str, list[str]]:
    """Every column of every data entity (row ids and log times left out), as text."""
    out: dict[str, list[str]] = {}
    roots = ("/audio", "/camera", "/force", "/segments", "/events", "/info", "/strip")
    for chunk in RrdReader(rrd).stream().to_chunks():
        if not chunk.entity_path.startswith(roots):
            continue
        batch = chunk.to_record_batch()
        for name, column in zip(batch.schema.names, batch.columns, strict=True):
            if "RowId" not in name and name not in ("log_time", "log_tick"):
                key = f"{chunk.entity_path} {name} {'static' if chunk.is_static else ''}"
                out.setdefault(key, []).append(str(column.to_pylist()))
    return {k: sorted(v) for k, v in out.items()}


def test_the_command_leaves_pandas_out_and_writes_the_same_recording(
        ros1_bag: BagTruth, tmp_path: Path) -> None:
    """pyarrow would import pandas (installed here, by the test extra) at Rerun's first
    list; the command's process keeps it out (cli.view.keep_pandas_out), and the recording
    is the one a process with pandas writes. The command's process also imports with the
    collector off and ends with its objects frozen out of the exit's collections
    (cli.view.import_view_path, skip_collections_at_exit): the .rrd is still complete, and a
    library caller's collector is left alone."""
    import gc

    pytest.importorskip("pandas")
    child = tmp_path / "child.rrd"
    # a view without --model needs none of the model's training, prediction or settings
    unneeded = {f"contact_viewer.model.{m}" for m in ("train", "predict", "metrics", "config")}
    script = ("import gc, sys; from contact_viewer.cli import main; "
              f"sys.argv = ['contact-viewer', {str(ros1_bag.path)!r}, '--save', {str(child)!r}]; "
              f"rc = main(); print(sorted(set(sys.modules) & {unneeded!r})); "
              "print(gc.isenabled(), gc.get_freeze_count() > 0); "
              "print('pandas' in sys.modules); "
              "sys.exit(rc)")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          env=env, timeout=180, check=False, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "False", "pandas was imported"
    # the collector on while the bag was logged (a long bag's garbage collected), the imports'
    # objects and at the end all objects frozen out of it (cli.view.import_view_path)
    assert done.stdout.strip().splitlines()[-2] == "True True", "collector off or not frozen"
    assert done.stdout.strip().splitlines()[-3] == "[]", "model modules imported by view"
    assert "RerunWarning" not in done.stderr, done.stderr

    from contact_viewer.cli import main

    here = tmp_path / "here.rrd"
    frozen = gc.get_freeze_count()
    assert main([str(ros1_bag.path), "--save", str(here)]) == 0  # main(argv): pandas allowed
    assert importlib.util.find_spec("pandas") is not None, "a library caller keeps pandas"
    assert gc.get_freeze_count() == frozen, "a library caller's collector was changed"

    mine, theirs = _contents(child), _contents(here)
    assert mine.keys() == theirs.keys()
    different = [k for k in mine if mine[k] != theirs[k]]
    assert not different, different

"""``embed``: fill the embedding cache of a dataset, so ``train`` and ``evaluate`` only read.

The fusion kind's frozen stage (AST / CLAP / ViT over every window) is what costs; the head
trains and predicts in milliseconds. ``embed`` runs that stage once per bag, where the
executor says (this process, local worker processes or Dask: ``commands.executor``), and
stores each bag's embeddings under the keys the later commands look up:

- every window of the bag (what ``evaluate`` and ``view --model`` predict);
- the windows the window rule gives a class of the model (what ``train`` fits on).

The keys are content addresses (the bag's fingerprint, reading, window grid, noise
reference digest and the encoders' identity: ``model.predict.input_key`` plus
``FusionEncoders.embedding_id``), so workers on several machines can share one cache
folder, and a bag whose entries are already there is skipped. The encoders come from a
fusion model directory (``model``) or, before there is one, from the encoder paths and
config ``train`` would use (``encoders``, ``model_config``); the window grid from that
config unless ``window_s`` / ``stride_s`` say otherwise (they must then be given to
``train`` / ``evaluate`` too).

With ``augment`` (``embed --augment ...``, the options ``train`` takes) each bag's augmented
copies are embedded too, under the keys ``train --augment`` looks up (``model.frozen``: the
bag's key plus the ranges, noise WAVs' digests, seed, copy and bag id), so ``train`` with
the same augmentation and seed reads embeddings only. ``train`` augments its training bags
only, a split ``embed`` does not know: copies of every bag are stored, those of the
validation bags unused.

In this process (``--workers 1``), the bar (or, off a terminal, a line now and then) shows
the windows done within the bag being embedded; on workers, bags as they finish.

Ctrl-C stops the work; every cache entry is written atomically, so what was stored stays
valid and a second run goes on from there.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from contact_viewer.commands.common import discover
from contact_viewer.commands.executor import ExecutorSettings, map_bags
from contact_viewer.commands.failure import Failure, worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.errors import BagError, ContactViewerError, ModelError, OutputError
from contact_viewer.fsio import check_writable
from contact_viewer.model.device import EncoderRuntime
from contact_viewer.segments.windows import DEFAULT_WINDOW_RULE, WINDOW_RULES, WindowRule

if TYPE_CHECKING:
    from contact_viewer.model.augment import AugmentSettings
    from contact_viewer.model.bagpass import BagInput
    from contact_viewer.model.cache import ModelCache
    from contact_viewer.model.config import ModelConfig
    from contact_viewer.model.encoders import FusionEncoders
    from contact_viewer.session.settings import SessionSettings

ENCODERS = ("ast", "clap", "vit")


@dataclass(frozen=True)
class EmbedSettings:
    """What ``embed`` needs besides the bags.

    Attributes:
        model: a fusion model directory (its encoders, window and stride); or None and
            ``encoders`` / ``model_config`` as ``train`` takes them.
        encoders: encoder checkpoints, name (``ast``, ``clap``, ``vit``) -> path, replacing
            the model's or the config's.
        model_config: a starting fusion ``config.json`` (as ``train --model-config``).
        session: reading, segmentation, noise references, label files.
        window_s, stride_s: the window grid, seconds; None = the model's / config's.
        window_rule: which windows get a class (the windows ``train`` fits on).
        runtime: device, batch size, precision of the encoders.
        executor: where the per-bag work runs.
        cache_dir: the cache folder; None = ``$CONTACT_VIEWER_CACHE`` or
            ``~/.cache/contact-viewer``.
        augment: also embed each bag's augmented copies (``train --augment``'s); None: off.
            Its ``noise`` WAVs go into every bag; without them, each bag gets its
            embodiment's from ``augment_noise``.
        augment_noise: motor-noise WAVs per embodiment (the config's ``[augment.noise]``).
        augment_seed: the seed ``train`` will draw with (its ``--augment-seed``, else its
            ``--seed``; both default 0).
    """

    model: Path | None = None
    encoders: Mapping[str, Path] = field(default_factory=lambda: MappingProxyType({}))
    model_config: Path | None = None
    session: BagSettings = field(default_factory=BagSettings)
    window_s: float | None = None
    stride_s: float | None = None
    window_rule: WindowRule = DEFAULT_WINDOW_RULE
    runtime: EncoderRuntime = field(default_factory=EncoderRuntime)
    executor: ExecutorSettings = field(default_factory=ExecutorSettings)
    cache_dir: Path | None = None
    augment: AugmentSettings | None = None
    augment_noise: Mapping[str, tuple[Path, ...]] = field(
        default_factory=lambda: MappingProxyType({}))
    augment_seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "encoders", MappingProxyType(
            {n: Path(p).expanduser().resolve() for n, p in self.encoders.items()}))
        unknown = sorted(set(self.encoders) - set(ENCODERS))
        if unknown:
            raise ModelError(f"unknown encoder(s) {', '.join(unknown)}; known: "
                             f"{', '.join(ENCODERS)}")
        if self.window_rule not in WINDOW_RULES:
            raise ModelError(f"window rule {self.window_rule!r} is unknown; known: "
                             f"{', '.join(WINDOW_RULES)}")
        if self.model is not None and self.model_config is not None:
            raise ModelError("give --model or --model-config, not both")
        if self.model is None and self.model_config is None and not self.encoders:
            raise ModelError("embed needs encoders: --model DIR (a fusion model), or "
                             "--ast / --clap / --vit (and optionally --model-config)")


@dataclass(frozen=True)
class EmbedJob:
    """One bag's work (picklable: it may run in another process)."""

    bag: Path
    session: SessionSettings
    config: dict[str, Any]
    paths: dict[str, Path]
    runtime: EncoderRuntime
    window_rule: WindowRule
    cache_dir: Path | None
    augment: AugmentSettings | None = None
    augment_seed: int = 0
    clash: bool = False  # another bag of the same name came first: train's id adds a hash


@dataclass(frozen=True)
class EmbedBagResult:
    """What ``embed`` did with one bag.

    Attributes:
        bag: the bag.
        windows: its windows.
        labelled: those with a class of the model (the ones ``train`` fits on).
        augmented: windows of its augmented copies (0 without ``augment``).
        status: ``embedded``, ``cached`` (every entry was there) or ``error``.
        seconds: wall time of the encoders on it (0 when cached), s.
        failure: why it failed, or None.
        warnings: what was noticed while reading it.
    """

    bag: Path
    windows: int = 0
    labelled: int = 0
    augmented: int = 0
    status: str = "error"
    seconds: float = 0.0
    failure: Failure | None = None
    warnings: tuple[str, ...] = ()


@dataclass
class EmbedRun:
    """What ``embed`` made: one result per bag, the bags that failed, the cache folder."""

    results: list[EmbedBagResult]
    failures: list[Failure]
    cache_dir: Path

    @property
    def exit_status(self) -> int:
        return worst_status(self.failures)


def embed_config(settings: EmbedSettings) -> tuple[ModelConfig, dict[str, Path]]:
    """The fusion config and encoder paths whose embeddings ``embed`` stores.

    Raises:
        ModelError: the model is not a fusion model, a config or encoder path is unusable.
    """
    from dataclasses import replace

    from contact_viewer.commands.train import TrainSettings, model_config
    from contact_viewer.model.config import ModelConfig
    from contact_viewer.model.encoders import check_encoder_paths

    if settings.model is not None:
        model_dir = Path(settings.model).expanduser()
        cfg = ModelConfig.load(model_dir)
        if cfg.kind != "fusion":
            raise ModelError(f"a {cfg.kind} model has no encoders to embed with (its features "
                             "cost milliseconds a bag): embed is for fusion models",
                             path=model_dir)
        paths = {n: p for n in ENCODERS if (p := cfg.resolve_encoder(n, model_dir)) is not None}
    else:
        cfg = model_config(TrainSettings(kind="fusion", out=Path(),
                                         model_config=settings.model_config,
                                         encoders=settings.encoders))
        paths = {n: p.resolve() for n in ENCODERS
                 if (p := cfg.resolve_encoder(n, None)) is not None}
    paths |= dict(settings.encoders)
    if settings.window_s is not None:
        cfg = replace(cfg, window_s=settings.window_s)
    if settings.stride_s is not None:
        cfg = replace(cfg, stride_s=settings.stride_s)
    problems = cfg.validate()
    if problems:
        raise ModelError("invalid model config: " + "; ".join(problems))
    # train records absolute encoder paths: the same identity here
    cfg = replace(cfg, encoders=cfg.encoders.with_refs(
        {n: str(paths[n]) if n in paths else None for n in ENCODERS}))
    check_encoder_paths(paths)
    return cfg, paths


def embed(bags: Sequence[Path], settings: EmbedSettings,
          progress: Progress | None = None) -> EmbedRun:
    """Compute and cache the fusion embeddings of every window of ``bags`` (folders: every
    bag found in them).

    Raises:
        ModelError: the model extra is missing, the model or encoders are unusable (all
            before any bag is read).
        OutputError: the cache folder cannot be written (before any work).
        BagError: no bag at all.
        KeyboardInterrupt: Ctrl-C (the entries stored so far stay valid).
    """
    from contact_viewer.model.base import require_model_extra
    from contact_viewer.model.cache import ENV_VAR, ModelCache

    progress = progress or Progress()
    require_model_extra("the fusion model")
    cache_dir = ModelCache(settings.cache_dir).directory
    try:
        check_writable(cache_dir, folder=True)  # the one thing embed makes, before any work
    except OutputError as err:
        raise OutputError(f"{err.message} (the embedding cache; choose another with "
                          f"${ENV_VAR})", path=err.path) from err
    cfg, paths = embed_config(settings)
    found, failures = discover(bags, progress)
    if not found:
        raise BagError("no bags to work on")
    if settings.augment is not None:
        from contact_viewer.model.augment import check_noise_files

        check_noise_files([*settings.augment.noise,
                           *(p for ps in settings.augment_noise.values() for p in ps)])
    jobs, results, names = [], [], set()
    for bag in found:
        try:
            session = settings.session.session_for(bag)
        except ContactViewerError as err:
            failures.append(progress.fail(bag, err))
            continue
        jobs.append(EmbedJob(bag, session, cfg.to_dict(), paths, settings.runtime,
                             settings.window_rule, cache_dir, _augment_for(settings, bag),
                             settings.augment_seed, clash=bag.name in names))
        names.add(bag.name)
    progress.begin(len(jobs), "embedding")

    def finished(i: int, r: EmbedBagResult) -> None:
        for w in r.warnings:
            progress.warn(w if str(r.bag) in w else f"{r.bag}: {w}")
        if r.failure is not None:
            progress.error(r.failure.message)
        else:
            copies = f", {r.augmented} augmented" if r.augmented else ""
            progress.note(f"{r.bag}: {r.windows} windows ({r.labelled} labelled{copies}), "
                          f"{r.status}" + (f" in {r.seconds:.1f} s" if r.seconds else ""))
        progress.advance(r.bag.name, r.status)

    ex = settings.executor
    here = ex.kind == "local" and (ex.n_workers <= 1 or len(jobs) <= 1)

    def named_job(job: EmbedJob) -> EmbedBagResult:  # in this process: the bag on the bar
        progress.start(job.bag.name)
        return run_embed_job(job)

    from contact_viewer.model.encoders import observe_batches

    try:
        with observe_batches(progress.windows):
            results = map_bags(named_job if here else run_embed_job, jobs, ex,
                               on_result=finished, on_error=_job_error)
    finally:
        progress.close()
    failures += [r.failure for r in results if r.failure is not None]
    return EmbedRun(results=results, failures=failures, cache_dir=cache_dir)


def _augment_for(settings: EmbedSettings, bag: Path) -> AugmentSettings | None:
    """The bag's augmentation, as ``TrainSettings.augment_for`` gives it."""
    from dataclasses import replace

    from contact_viewer.session.analysis import embodiment_from_filename

    if settings.augment is None or settings.augment.noise:
        return settings.augment
    return replace(settings.augment,
                   noise=tuple(settings.augment_noise.get(embodiment_from_filename(bag), ())))


def _job_error(job: EmbedJob, err: Exception) -> EmbedBagResult:
    return EmbedBagResult(job.bag, failure=Failure(job.bag, f"{job.bag}: {err}",
                                                   getattr(err, "exit_code", 1)))


#: Encoders loaded in this process, by identity (a worker keeps them between its bags).
_LOADED: dict[str, FusionEncoders] = {}


def _encoders(job: EmbedJob) -> FusionEncoders:
    from contact_viewer.model.config import ModelConfig
    from contact_viewer.model.encoders import FusionEncoders

    ident = json.dumps([job.config, {n: str(p) for n, p in job.paths.items()},
                        repr(job.runtime)], sort_keys=True, default=str)
    if ident not in _LOADED:
        _LOADED.clear()  # one set of encoders at a time (each is ~1 GB at base size)
        _LOADED[ident] = FusionEncoders(ModelConfig.from_dict(job.config), job.paths,
                                        job.runtime)
    return _LOADED[ident]


def run_embed_job(job: EmbedJob) -> EmbedBagResult:
    """Embed one bag and store its two entries (module level: it runs on workers)."""
    import numpy as np

    from contact_viewer.model.bagpass import prepare_session
    from contact_viewer.model.cache import ModelCache
    from contact_viewer.model.predict import input_key
    from contact_viewer.session.bag_session import BagSession

    try:
        enc = _encoders(job)
        cfg = enc.config
        prepared = prepare_session(BagSession.open(job.bag, job.session),
                                   window_s=cfg.window_s, stride_s=cfg.stride_s,
                                   window_rule=job.window_rule, needs_images=enc.uses_images)
        wins = prepared.windows
        keep = [i for i, w in enumerate(wins) if w.truth is not None and w.truth in cfg.classes]
        has_frames = prepared.frame_at is not None
        cache = ModelCache(job.cache_dir)
        keys = [{**input_key(prepared.cache_key, wins, prepared.sr, prepared.noise_ref,
                             has_frames), "embedder": enc.embedding_id}]
        if keep:
            keys.append({**input_key(prepared.cache_key, [wins[i] for i in keep], prepared.sr,
                                     prepared.noise_ref, has_frames),
                         "embedder": enc.embedding_id})
        warnings = tuple(prepared.warnings)
        started = time.perf_counter()
        embedded = False
        if wins and any(cache.get("embeddings", k) is None for k in keys):
            emb = enc.embed(prepared.audio, prepared.sr, wins, frame_at=prepared.frame_at,
                            noise_ref=prepared.noise_ref)
            cache.put("embeddings", keys[0], emb)
            if keep:
                cache.put("embeddings", keys[1], {n: np.ascontiguousarray(v[keep])
                                                   for n, v in emb.items()})
            embedded = True
        augmented, computed = _embed_copies(job, enc, prepared, cache) if keep else (0, 0)
        embedded = embedded or computed > 0
        return EmbedBagResult(job.bag, len(wins), len(keep), augmented,
                              "embedded" if embedded else "cached",
                              time.perf_counter() - started if embedded else 0.0,
                              warnings=warnings)
    except ContactViewerError as err:
        return EmbedBagResult(job.bag, failure=Failure.of(job.bag, err))


def _embed_copies(job: EmbedJob, enc: FusionEncoders, prepared: BagInput, cache: ModelCache
                  ) -> tuple[int, int]:
    """Embed the bag's augmented copies as ``train --augment`` would (its bag id, seed and
    keys; ``model.frozen``); returns (their windows, those the encoders computed)."""
    from contact_viewer.model.bagpass import training_examples
    from contact_viewer.model.frozen import EmbedStats, augmented_bags, embedder

    if job.augment is None:
        return 0, 0
    bag_id = job.bag.name if not job.clash else \
        f"{job.bag.name}-{prepared.fingerprint.sha[:8]}"
    b = training_examples(prepared, bag_id)
    copies = augmented_bags(b, job.augment, job.augment_seed, enc.config.classes,
                            prepared.cache_key)
    stats = EmbedStats()
    embed = embedder(enc.config, cache, {c.bag_id: k for c, k in copies if k is not None},
                     encoders=enc, stats=stats)
    for c, _ in copies:
        embed(c, list(c.windows))
    return stats.computed + stats.cached, stats.computed

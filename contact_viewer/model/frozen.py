"""The frozen stage of training: a bag's labelled windows (:class:`BagExamples`) embedded
once (features, or the fusion encoders through the content-addressed cache), and the
augmented copies of a bag with their cache keys.

An augmented copy's cache key is its bag's key (fingerprint, reading, window grid) plus the
augmentation's identity (:func:`~.augment.augment_identity`: the ranges, the noise WAVs'
BLAKE2b digests, the seed, the copy and the bag id its draws are seeded with), so ``train``
and ``contact-viewer embed --augment`` store and find the same entries, and a second
``train`` with the same augmentation runs no encoder.

What ran is counted in :class:`EmbedStats` (windows computed, windows read from the cache).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError
from contact_viewer.model.base import Embeddings, FrameSource
from contact_viewer.model.cache import ModelCache
from contact_viewer.model.config import ModelConfig
from contact_viewer.model.device import EncoderRuntime
from contact_viewer.segments.windows import Window

if TYPE_CHECKING:
    from contact_viewer.model.augment import AugmentSettings
    from contact_viewer.model.encoders import FusionEncoders


class BagExamples(NamedTuple):
    """The labelled windows of one bag (a plain tuple in this order works too).

    Attributes:
        bag_id: unique name of the bag (the split unit).
        audio: mono samples, shape (n,).
        sr: sample rate of ``audio`` and ``noise_ref``, Hz.
        windows: windows with ``truth``; those with None or a class the model lacks are
            skipped. Train on ``majority`` windows (``plan_windows``' default): a model
            that only saw windows wholly inside one class (``rule="inside"``) did far worse
            on generated robot bags, macro F1 0.480 against 0.969
            (``benchmarks/window_rule.py``, see ``segments.windows.DEFAULT_WINDOW_RULE``).
        frame_at: camera frame at a time in seconds, or None (no camera).
        noise_ref: noise-only recording of the bag's embodiment, shape (m,), or None.
        group: what must stay on one side of the validation split with this bag (its
            specimen); None = ``specimen_of(bag_id)``.
    """

    bag_id: str
    audio: npt.NDArray[np.floating]
    sr: float
    windows: Sequence[Window]
    frame_at: FrameSource | None = None
    noise_ref: npt.NDArray[np.floating] | None = None
    group: str | None = None

    @property
    def split_group(self) -> str:
        """The bag's split group: :attr:`group`, else the specimen of its id."""
        from contact_viewer.session.split import specimen_of

        return self.group if self.group is not None else specimen_of(self.bag_id)


#: (bag id, windows done, windows of the call) after each encoder batch.
EmbedObserver = Callable[[str, int, int], None]


@dataclass
class EmbedStats:
    """Windows of a training run's frozen stage: ``computed`` by the encoders (or the
    features), ``cached`` read back from the cache."""

    computed: int = 0
    cached: int = 0


def augmented_bags(b: BagExamples, settings: AugmentSettings, seed: int, classes: tuple[str, ...],
                   key: Mapping[str, Any] | None) -> list[tuple[BagExamples, dict[str, Any] | None]]:
    """The augmented copies of one bag (``BAG_ID#augK``) as :class:`BagExamples`, each with
    its cache key (None when ``key``, the bag's, is None). Draws are seeded by ``seed``, the
    copy and ``b.bag_id``."""
    from contact_viewer.model.augment import augment_copies, augment_identity, load_noises

    out: list[tuple[BagExamples, dict[str, Any] | None]] = []
    for copy_id, a in augment_copies(b.bag_id, b.audio, b.sr, b.windows, settings, seed,
                                     classes=classes, noises=load_noises(settings, b.sr),
                                     noise_ref=b.noise_ref, frame_at=b.frame_at):
        copy = int(copy_id.rsplit("#aug", 1)[1])
        copy_key = None if key is None else \
            {**key, **augment_identity(settings, seed, copy, b.bag_id)}
        out.append((b._replace(bag_id=copy_id, audio=a.audio, windows=a.windows,
                               frame_at=a.frame_at, noise_ref=a.noise_ref), copy_key))
    return out


def embedder(cfg: ModelConfig, cache: ModelCache | None,
             cache_keys: Mapping[str, Mapping[str, Any]] | None,
             runtime: EncoderRuntime | None = None, *,
             encoders: FusionEncoders | None = None, on_embed: EmbedObserver | None = None,
             stats: EmbedStats | None = None) -> Callable[[BagExamples, list[Window]], Embeddings]:
    """A function (bag, windows) -> embeddings of the config's kind.

    Args:
        cfg: the model config (its kind; for fusion its encoders, read from the working
            folder when relative: ``ModelConfig.with_absolute_encoders``).
        cache, cache_keys: the cache and each bag id's key; a bag without a key is embedded
            and not stored (None: no bag has one).
        runtime: device, batch size and precision of the fusion encoders.
        encoders: fusion encoders already loaded (default: built from ``cfg``).
        on_embed: hears each encoder batch (bag id, windows done, windows of the bag).
        stats: counts the windows computed and read from the cache.
    """
    stats = stats if stats is not None else EmbedStats()
    if cfg.kind == "features":
        from contact_viewer.model.features import window_features

        def embed_features(b: BagExamples, wins: list[Window]) -> Embeddings:
            stats.computed += len(wins)
            return {"features": window_features(b.audio, b.sr, wins, config=cfg,
                                                noise_ref=b.noise_ref, frame_at=b.frame_at)}
        return embed_features

    from contact_viewer.model.encoders import FusionEncoders, observe_batches
    from contact_viewer.model.predict import input_key

    enc = encoders
    if enc is None:
        paths = {n: p.resolve() for n in ("ast", "clap", "vit")
                 if (p := cfg.resolve_encoder(n, None)) is not None}
        enc = FusionEncoders(cfg, paths, runtime)
    fusion = enc

    def embed_fusion(b: BagExamples, wins: list[Window]) -> Embeddings:
        if fusion.uses_images and b.frame_at is None:
            raise ModelError(f"bag {b.bag_id} has no camera frames; this fusion model uses ViT")
        key = None
        if cache_keys is not None and b.bag_id in cache_keys:
            key = {**input_key(cache_keys[b.bag_id], wins, b.sr, b.noise_ref,
                               b.frame_at is not None), "embedder": fusion.embedding_id}
            hit = (cache or ModelCache()).get("embeddings", key)
            if hit is not None:
                stats.cached += len(wins)
                return {k: v.astype(np.float32) for k, v in hit.items()}

        def observe(done: int, total: int) -> None:
            if on_embed is not None:
                on_embed(b.bag_id, done, total)

        with observe_batches(observe):
            emb = fusion.embed(b.audio, b.sr, wins, frame_at=b.frame_at, noise_ref=b.noise_ref)
        stats.computed += len(wins)
        if key is not None:
            (cache or ModelCache()).put("embeddings", key, emb)
        return emb
    return embed_fusion

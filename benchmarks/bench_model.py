"""Timings of the model pass on this machine's CPU.

Run::

    .venv/bin/python benchmarks/bench_model.py            # everything (minutes: base fusion)
    .venv/bin/python benchmarks/bench_model.py --no-fusion

Measures (median of repeats, after a warm-up run):

1. the handcrafted-feature pass over a 15 s signal at 22.05 kHz (and 44.1 kHz, resampled);
2. a features model predicting that bag, and the same call served from the cache;
3. the fusion kind with *base-size random* encoders (AST base, CLAP HTSAT-base, ViT-B/16,
   the paper's fusion head): per window and per 15 s bag, and a cached re-run;
4. ``before`` against ``after`` on that bag in the same run: before = the code path as it
   was (AST padded to the checkpoint's 1024 frames, CLAP through its extractor's per-frame
   loop, one window a forward pass); after = AST on the window's frames, the vectorised
   CLAP mel, batches of ``--batch-size``.

``--device cuda`` (or ``auto`` on a machine with a GPU) times the after path there as well
(``--half`` in float16): ms per window on the GPU. ``--gpu-only`` times only that (the
base-size encoders built, a warm-up, then the median of ``--repeat`` passes over the 15 s
bag, float32 and, with ``--half``, float16): a few minutes. Without a GPU, ``--device
cuda`` and ``--gpu-only`` stop at once, before any CPU work, with one line and exit 2.

Weights are random (no checkpoint is downloadable here): the timings are those of the real
architectures, the predictions are meaningless.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from contact_viewer.model import (
    ModelCache,
    ModelConfig,
    load_model,
    predict_windows,
    train_model,
)
from contact_viewer.model.features import window_features
from contact_viewer.segments.segment import Segment
from contact_viewer.segments.windows import plan_windows

DURATION_S = 15.0


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn()`` in seconds over ``repeats`` runs (after one warm-up)."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def signal(sr: int, seed: int = 0) -> tuple[np.ndarray, list[Segment]]:
    """15 s of probe-like noise with two leaf contacts (synthetic generator when present)."""
    rng = np.random.default_rng(seed)
    n = round(DURATION_S * sr)
    segs = [Segment(0.0, 3.0, False, "ambient"), Segment(3.0, 5.5, True, "leaf"),
            Segment(5.5, 9.0, False, "ambient"), Segment(9.0, 11.0, True, "leaf"),
            Segment(11.0, DURATION_S, False, "ambient")]
    try:
        from contact_viewer.synthetic.sounds import background_noise, contact_sound

        y = background_noise(n, sr, embodiment="probe", rng=rng)
        for s in segs:
            if s.contact:
                a, b = round(s.start_s * sr), round(s.end_s * sr)
                y[a:b] += contact_sound("leaf", b - a, sr, rng)
    except ImportError:
        y = (0.004 * rng.standard_normal(n)).astype(np.float32)
    return np.asarray(y, dtype=np.float32), segs


def bench_features(results: dict[str, Any], tmp: Path) -> None:
    cfg = ModelConfig()
    for sr in (22050, 44100):
        y, segs = signal(sr)
        wins = plan_windows(DURATION_S, segs)
        t = median_time(lambda y=y, sr=sr, wins=wins: window_features(y, sr, wins, config=cfg), 9)
        results[f"features_pass_15s_{sr}Hz_ms"] = round(t * 1000, 1)
        results[f"features_per_window_{sr}Hz_ms"] = round(t * 1000 / len(wins), 2)
    results["windows_per_15s_bag"] = len(wins)

    y, segs = signal(22050)
    wins = plan_windows(DURATION_S, segs)
    train_model("features", [("b", y, 22050, wins)], out_dir=tmp / "features", epochs=5,
                val_fraction=0.0)
    model = load_model(tmp / "features")
    t = median_time(lambda: predict_windows(model, y, 22050, wins), 7)
    results["features_model_predict_15s_ms"] = round(t * 1000, 1)
    cache = ModelCache(tmp / "cache")
    key = {"bag": "bench"}
    predict_windows(model, y, 22050, wins, cache_key=key, cache=cache)
    t = median_time(lambda: predict_windows(model, y, 22050, wins, cache_key=key, cache=cache),
                    21)
    results["features_model_cached_rerun_15s_ms"] = round(t * 1000, 2)


def base_encoders(root: Path) -> dict[str, Path]:
    """Base-size random AST, CLAP HTSAT-base and ViT-B/16, saved like real checkpoints."""
    import timm
    import torch
    from transformers import (
        ASTConfig,
        ASTFeatureExtractor,
        ASTModel,
        ClapAudioConfig,
        ClapAudioModelWithProjection,
        ClapFeatureExtractor,
    )
    from transformers.utils import logging as hf_logging

    hf_logging.disable_progress_bar()
    torch.manual_seed(0)
    ASTModel(ASTConfig()).save_pretrained(root / "ast")
    ASTFeatureExtractor().save_pretrained(root / "ast")
    ClapAudioModelWithProjection(ClapAudioConfig(
        patch_embeds_hidden_size=128, hidden_size=1024, depths=[2, 2, 12, 2])
    ).save_pretrained(root / "clap")
    ClapFeatureExtractor().save_pretrained(root / "clap")
    vit = timm.create_model("vit_base_patch16_224", pretrained=False, num_classes=0)
    timm.models.save_for_hf(vit, root / "vit", safe_serialization=True)
    return {"ast": root / "ast", "clap": root / "clap", "vit": root / "vit"}


class BeforeEncoders:
    """The encoder path as it was: CLAP's mel through the checkpoint's own extractor."""

    @staticmethod
    def make(cfg: ModelConfig, paths: dict[str, Path], runtime: Any) -> Any:
        from contact_viewer.model.encoders import FusionEncoders

        class Before(FusionEncoders):
            def _clap_input(self, clips: list[np.ndarray]) -> Any:
                x = self._extractors["clap"](clips, sampling_rate=48000,
                                             truncation="rand_trunc", return_tensors="pt")
                return x["input_features"]

        return Before(cfg, paths, runtime)


def bench_before_after(results: dict[str, Any], paths: dict[str, Path],
                       batch_size: int) -> None:
    """The 15 s bag's embeddings by the old path and the new one, same weights, one run."""
    from contact_viewer.model.device import EncoderRuntime
    from contact_viewer.model.encoders import FusionEncoders

    y, segs = signal(22050)
    wins = plan_windows(DURATION_S, segs)
    frame = np.random.default_rng(0).integers(0, 256, size=(480, 640, 3), dtype=np.uint8)
    out: dict[str, Any] = {}
    for label in ("before", "after"):
        cfg = ModelConfig(kind="fusion")
        if label == "before":
            cfg = replace(cfg, fusion=replace(cfg.fusion, ast_frames="checkpoint"))
            enc = BeforeEncoders.make(cfg, paths, EncoderRuntime(device="cpu", batch_size=1))
        else:
            enc = FusionEncoders(cfg, paths, EncoderRuntime(device="cpu",
                                                            batch_size=batch_size))
        enc.load()
        enc.embed(y, 22050, wins[:2], frame_at=lambda t_s: frame)  # warm-up
        by_encoder = {}
        for name in paths:
            only = FusionEncoders.__new__(type(enc))
            only.__dict__.update(enc.__dict__)
            only.paths = {name: paths[name]}
            t = time.perf_counter()
            only.embed(y, 22050, wins, frame_at=lambda t_s: frame)
            by_encoder[name] = round((time.perf_counter() - t) / len(wins) * 1000, 1)
        out[label] = {"per_window_ms_by_encoder": by_encoder,
                      "bag_15s_s": round(sum(by_encoder.values()) * len(wins) / 1000, 1),
                      "batch_size": enc.runtime.batch_size,
                      "ast_frames": cfg.fusion.ast_frames}
        print(label, json.dumps(out[label]), flush=True)
    out["windows"] = len(wins)
    out["speedup"] = round(out["before"]["bag_15s_s"] / out["after"]["bag_15s_s"], 1)
    results["fusion_before_after_cpu"] = out


def bench_gpu(results: dict[str, Any], paths: dict[str, Path], device: Any, half: bool,
              batch_size: int, repeat: int = 3) -> None:
    """ms per window of the after path on a GPU (skipped, with a note, when there is none)."""
    import torch

    from contact_viewer.model.device import EncoderRuntime
    from contact_viewer.model.encoders import FusionEncoders

    if not torch.cuda.is_available():
        results["gpu"] = "no GPU seen by torch: not measured"
        return
    y, segs = signal(22050)
    wins = plan_windows(DURATION_S, segs)
    frame = np.random.default_rng(0).integers(0, 256, size=(480, 640, 3), dtype=np.uint8)
    out: dict[str, Any] = {"device": torch.cuda.get_device_name(0), "batch_size": batch_size,
                           "windows": len(wins), "repeat": repeat}
    for precision in ("float32", "float16") if half else ("float32",):
        enc = FusionEncoders(ModelConfig(kind="fusion"), paths,
                             EncoderRuntime(device=device, batch_size=batch_size,
                                            half=precision == "float16"))
        enc.load()
        enc.embed(y, 22050, wins, frame_at=lambda t_s: frame)  # warm-up

        def one_pass(enc: FusionEncoders = enc) -> None:
            enc.embed(y, 22050, wins, frame_at=lambda t_s: frame)
            torch.cuda.synchronize()

        seconds = median_time(one_pass, repeat)
        out[f"{precision}_per_window_ms"] = round(seconds / len(wins) * 1000, 2)
        out[f"{precision}_15s_bag_s"] = round(seconds, 3)
        del enc
        torch.cuda.empty_cache()
    results["gpu"] = out


def require_gpu(flag: str) -> None:
    """Stop at once (one line, exit 2) when torch sees no GPU."""
    import torch

    if not torch.cuda.is_available():
        print(f"bench_model.py: {flag}: torch sees no GPU here (torch.cuda.is_available() "
              "is False: no NVIDIA driver, or a CPU-only torch build); nothing was measured",
              file=sys.stderr)
        sys.exit(2)


def bench_fusion(results: dict[str, Any], tmp: Path, batch_size: int = 8,
                 device: str = "cpu", half: bool = False) -> None:
    import resource

    import torch
    from safetensors.torch import save_file

    from contact_viewer.model.device import EncoderRuntime
    from contact_viewer.model.encoders import FusionEncoders
    from contact_viewer.model.heads import FusionHead, token_groups
    from contact_viewer.model.predict import input_key

    t = time.perf_counter()
    paths = base_encoders(tmp / "encoders")
    results["fusion_build_random_base_encoders_s"] = round(time.perf_counter() - t, 1)
    bench_before_after(results, paths, batch_size)

    # A fusion model directory with the paper's head (random weights, untrained).
    cfg = ModelConfig(kind="fusion")
    cfg = replace(cfg, encoders=cfg.encoders.with_refs({n: str(p) for n, p in paths.items()}))
    enc = FusionEncoders(cfg, paths, EncoderRuntime(device="cpu", batch_size=batch_size))
    t = time.perf_counter()
    enc.load()
    results["fusion_load_encoders_s"] = round(time.perf_counter() - t, 1)
    cfg = replace(cfg, fusion=replace(cfg.fusion, input_dims=enc.dims()))
    f = cfg.fusion
    head = FusionHead(f.input_dims, token_groups(list(paths), f.tokens), len(cfg.classes),
                      d_model=f.d_model, n_layers=f.n_layers, n_heads=f.n_heads,
                      ff_dim=f.ff_dim, dropout=f.dropout)
    model_dir = tmp / "fusion"
    cfg.save(model_dir)
    save_file({k: v.contiguous() for k, v in head.state_dict().items()},
              str(model_dir / "model.safetensors"))
    results["fusion_dims"] = cfg.fusion.input_dims
    model = load_model(model_dir)
    model.encoders = enc  # type: ignore[attr-defined]  # reuse the loaded encoders

    y, segs = signal(22050)
    wins = plan_windows(DURATION_S, segs)
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, size=(480, 640, 3), dtype=np.uint8)

    def frame_at(t_s: float) -> np.ndarray:
        return frame

    predict_windows(model, y, 22050, wins[:2], frame_at=frame_at)  # warm-up
    per_encoder = {}
    for name in paths:
        only = FusionEncoders(cfg, {name: paths[name]})
        only._models[name] = enc._models[name]
        only._extractors = enc._extractors
        only._vit_transform = enc._vit_transform
        t = time.perf_counter()
        only.embed(y, 22050, wins[:4], frame_at=frame_at)
        per_encoder[name] = round((time.perf_counter() - t) / 4 * 1000, 1)
    results["fusion_per_window_ms_by_encoder"] = per_encoder

    # The whole bag once, filling the cache (embeddings and predictions) on the way.
    cache = ModelCache(tmp / "cache")
    key = {"bag": "bench"}
    t = time.perf_counter()
    predict_windows(model, y, 22050, wins, frame_at=frame_at, cache_key=key, cache=cache)
    bag_s = time.perf_counter() - t
    results["fusion_15s_bag_s"] = round(bag_s, 1)
    results["fusion_per_window_ms"] = round(bag_s / len(wins) * 1000, 1)
    emb = cache.get("embeddings", {**input_key(key, wins, 22050, None, True),
                                   "embedder": model.embedding_id})
    assert emb is not None
    t = time.perf_counter()
    for _ in range(20):
        model.classify(emb)
    results["fusion_head_per_bag_ms"] = round((time.perf_counter() - t) / 20 * 1000, 2)
    t = median_time(lambda: predict_windows(model, y, 22050, wins, frame_at=frame_at,
                                            cache_key=key, cache=cache), 21)
    results["fusion_cached_rerun_15s_ms"] = round(t * 1000, 2)
    results["peak_rss_gb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20, 2)
    results["torch_threads"] = torch.get_num_threads()
    if device != "cpu":
        bench_gpu(results, paths, device, half, batch_size)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-fusion", action="store_true", help="skip the base fusion run")
    parser.add_argument("--batch-size", type=int, default=8, help="windows per forward pass")
    parser.add_argument("--device", choices=("cpu", "auto", "cuda"), default="cpu",
                        help="also time the encoders on a GPU (auto: when torch sees one)")
    parser.add_argument("--half", action="store_true", help="float16 encoders on the GPU")
    parser.add_argument("--gpu-only", action="store_true",
                        help="only ms per window on the GPU (minutes); needs a GPU")
    parser.add_argument("--repeat", type=int, default=3, help="GPU passes (median)")
    args = parser.parse_args()
    if args.gpu_only or args.device == "cuda":
        require_gpu("--gpu-only" if args.gpu_only else "--device cuda")
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        if args.gpu_only:
            t = time.perf_counter()
            paths = base_encoders(tmp / "encoders")
            results["fusion_build_random_base_encoders_s"] = round(time.perf_counter() - t, 1)
            bench_gpu(results, paths, "cuda", args.half, args.batch_size, args.repeat)
            print(json.dumps(results, indent=2))
            return
        bench_features(results, tmp)
        print(json.dumps(results, indent=2), flush=True)
        if not args.no_fusion:
            bench_fusion(results, tmp, args.batch_size, args.device, args.half)
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()

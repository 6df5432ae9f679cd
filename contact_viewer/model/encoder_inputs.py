"""The encoders' inputs made fast: AST on the window's own frames, CLAP's mel vectorised.

- AST (``fusion.ast_frames = "window"``): the checkpoint's feature extractor pads every clip
  to ``max_length`` frames (1024, 10.24 s); a 0.8 s window has 78 real frames, so 1212 of
  AST-base's 1214 tokens are padding. Here the extractor's ``max_length`` becomes the
  window's frame count and the model keeps the position embeddings of the patches those
  frames fill (AST's patch grid is frequency-major: patch (f, t) is token ``2 + f * T + t``),
  so every real patch gets the token and position it has in the padded input; only the
  padding patches are gone. 86 tokens instead of 1214 for 0.8 s.
- CLAP (``truncation="rand_trunc"``, ``padding="repeatpad"``): the extractor's log-mel in
  numpy over a whole batch at once (one strided rFFT) instead of its per-frame Python loop,
  equal to it within float32 rounding.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from contact_viewer.errors import ModelError

#: Kaldi fbank framing of ASTFeatureExtractor: 25 ms frames, 10 ms hop (snip_edges).
_AST_FRAME_S = 0.025
_AST_HOP_S = 0.010


def ast_frame_count(n_samples: int, sample_rate: int) -> int:
    """Frames the AST extractor computes for ``n_samples`` samples at ``sample_rate`` Hz."""
    frame, hop = round(sample_rate * _AST_FRAME_S), round(sample_rate * _AST_HOP_S)
    return 0 if n_samples < frame else 1 + (n_samples - frame) // hop


def ast_patch_grid(config: Any, max_length: int) -> tuple[int, int]:
    """(frequency, time) patches of an AST config for ``max_length`` frames."""
    f = (config.num_mel_bins - config.patch_size) // config.frequency_stride + 1
    t = (max_length - config.patch_size) // config.time_stride + 1
    return f, t


def trim_ast_to_frames(model: Any, extractor: Any, n_frames: int) -> int:
    """Make ``model`` and ``extractor`` take ``n_frames`` frames instead of ``max_length``.

    Keeps the position embeddings of the first ``T'`` patch columns (in place). Does nothing
    when the checkpoint takes no more frames than that already.

    Returns:
        the frame count both now use.

    Raises:
        ModelError: fewer frames than one patch (a window shorter than ~0.17 s).
    """
    import torch

    cfg = model.config
    if n_frames >= cfg.max_length:
        return int(cfg.max_length)
    if n_frames < cfg.patch_size:
        raise ModelError(f"an AST window needs at least {cfg.patch_size} frames "
                         f"({cfg.patch_size * _AST_HOP_S + 0.015:.2f} s), this one has {n_frames}")
    f_dim, t_full = ast_patch_grid(cfg, cfg.max_length)
    _, t_new = ast_patch_grid(cfg, n_frames)
    pos = model.embeddings.position_embeddings.data
    hidden = pos.shape[-1]
    grid = pos[:, 2:].reshape(1, f_dim, t_full, hidden)[:, :, :t_new].reshape(1, -1, hidden)
    new = torch.cat([pos[:, :2], grid], dim=1).contiguous()
    model.embeddings.position_embeddings = torch.nn.Parameter(new, requires_grad=False)
    cfg.max_length = n_frames
    extractor.max_length = n_frames
    return n_frames


def clap_log_mel(clips: list[npt.NDArray[np.float32]], extractor: Any) -> npt.NDArray[np.float32]:
    """What ``ClapFeatureExtractor(clips, truncation="rand_trunc")`` gives, for clips no longer
    than its ``nb_max_samples``: shape (B, 1, frames, mel bins) float32.

    Each clip is repeated a whole number of times and zero-padded to ``nb_max_samples``
    (``repeatpad``), framed with a reflect-padded periodic Hann window, and turned into a
    power mel spectrogram in dB (Slaney filters, floor 1e-10).
    """
    from transformers.audio_utils import window_function

    n_max = int(extractor.nb_max_samples)
    if extractor.padding != "repeatpad":
        raise ModelError(f"CLAP extractor padding {extractor.padding!r} is not handled here")
    frame, hop = int(extractor.fft_window_size), int(extractor.hop_length)
    batch = np.zeros((len(clips), n_max), dtype=np.float64)
    for i, c in enumerate(clips):
        c = np.asarray(c, dtype=np.float64)
        if len(c) > n_max or len(c) == 0:
            raise ModelError(f"a CLAP clip of {len(c)} samples is outside 1..{n_max}")
        reps = n_max // len(c)
        batch[i, :reps * len(c)] = np.tile(c, reps)
    padded = np.pad(batch, ((0, 0), (frame // 2, frame // 2)), mode="reflect")
    frames = np.lib.stride_tricks.sliding_window_view(padded, frame, axis=1)[:, ::hop]
    window = window_function(frame, "hann").astype(np.float64)
    spec = np.abs(np.fft.rfft(frames * window, axis=-1)) ** 2
    mel = np.maximum(1e-10, spec @ extractor.mel_filters_slaney)
    db: npt.NDArray[np.float32] = (10.0 * np.log10(np.maximum(mel, 1e-10)))[:, None].astype(
        np.float32)
    return db

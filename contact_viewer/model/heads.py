"""The trainable parts of both model kinds, as torch modules.

This module imports torch at the top: import it only where a model is trained or the fusion
kind runs (``contact_viewer.model`` itself never imports it). The features kind's MLP also
has a numpy forward pass (``base.mlp_forward``), so a trained features model predicts
without torch.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import torch
from torch import nn


class MLPHead(nn.Module):
    """Linear -> ReLU -> Dropout per hidden size, then Linear to the classes.

    State-dict keys: ``linears.{i}.weight`` (out, in) and ``linears.{i}.bias`` (out,).
    """

    def __init__(self, n_in: int, hidden: Sequence[int], n_classes: int, dropout: float) -> None:
        super().__init__()
        sizes = [n_in, *hidden, n_classes]
        self.linears = nn.ModuleList(nn.Linear(a, b) for a, b in itertools.pairwise(sizes))
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (B, n_classes) of standardised features x (B, n_in)."""
        for linear in self.linears[:-1]:
            x = self.dropout(torch.relu(linear(x)))
        out: torch.Tensor = self.linears[-1](x)
        return out


def token_groups(encoders: Sequence[str], tokens: str) -> list[list[str]]:
    """Which encoder embeddings are concatenated into each token.

    ``per_encoder``: one token per encoder (the paper's text). ``per_modality``: the audio
    encoders (AST, CLAP) concatenated into one token and the image another (the authors' code).
    """
    if tokens == "per_encoder":
        return [[e] for e in encoders]
    audio = [e for e in encoders if e != "vit"]
    return [g for g in (audio, [e for e in encoders if e == "vit"]) if g]


class FusionHead(nn.Module):
    """Projections to tokens, learned positions, a TransformerEncoder, mean-pool, MLP head.

    Args:
        input_dims: embedding size per encoder name (taken from the loaded encoders).
        groups: encoder names per token (:func:`token_groups`).
        n_classes: outputs.
        d_model, n_layers, n_heads, ff_dim, dropout: the fusion transformer (GELU).
    """

    def __init__(self, input_dims: Mapping[str, int], groups: Sequence[Sequence[str]],
                 n_classes: int, *, d_model: int, n_layers: int, n_heads: int, ff_dim: int,
                 dropout: float) -> None:
        super().__init__()
        self.groups = [list(g) for g in groups]
        self.proj = nn.ModuleDict({
            "+".join(g): nn.Linear(sum(input_dims[n] for n in g), d_model) for g in self.groups
        })
        self.pos = nn.Parameter(torch.zeros(1, len(self.groups), d_model))
        nn.init.trunc_normal_(self.pos, std=0.02)
        layer = nn.TransformerEncoderLayer(d_model, n_heads, ff_dim, dropout, activation="gelu",
                                           batch_first=True)
        # Nested tensors only help with padding masks, which two or three tokens never need.
        self.encoder = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)
        self.head = nn.Sequential(nn.Linear(d_model, d_model), nn.LayerNorm(d_model), nn.GELU(),
                                  nn.Dropout(dropout), nn.Linear(d_model, n_classes))

    def forward(self, embeddings: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Logits (B, n_classes) from embeddings {encoder: (B, dim)}."""
        tokens = [self.proj["+".join(g)](torch.cat([embeddings[n] for n in g], dim=1))
                  for g in self.groups]
        x = torch.stack(tokens, dim=1) + self.pos
        out: torch.Tensor = self.head(self.encoder(x).mean(dim=1))
        return out

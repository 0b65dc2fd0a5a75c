"""A decoder-only causal transformer with rotary positions and a KV cache for generation.

Pre-norm blocks (RMSNorm -> attention, RMSNorm -> GELU MLP), rotary position
embeddings (RoPE) on queries and keys, untied input and output embeddings. ``forward``
takes an optional ``KVCache`` and returns it extended, so a prompt can be prefilled once
and tokens then fed one at a time; the cached logits equal the full-sequence ones.

With ``n_spatial > 0`` the transformer also has a learned spatial embedding (one
``d_model`` vector per grid position, added to the input embedding of the tokens given a
spatial id) and a saliency head (logits over the grid positions from one chosen hidden
state): a compact view's codes are conditioned on their positions without spending
tokens on them (see ``sequence``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from occbench.policies.univiewvla.errors import UniviewVLAError

Constraint = Callable[[int, torch.Tensor], torch.Tensor]
"""``constraint(step, generated)`` -> ``(B, V)`` bool mask of the tokens allowed next,
given the ``(B, step)`` tokens generated so far."""


@dataclass(frozen=True)
class TransformerConfig:
    """Size of the transformer.

    Attributes:
        vocab_size: number of token ids.
        d_model: width of the residual stream.
        n_layers: number of blocks.
        n_heads: attention heads (``d_model`` must divide evenly, head size even for RoPE).
        mlp_ratio: hidden width of the MLP over ``d_model``.
        max_len: longest sequence (prompt plus generated tokens) the RoPE table covers.
        rope_base: RoPE frequency base.
        dropout: dropout on attention output and MLP (0 for exact cache equality in train mode).
        n_spatial: grid positions of the spatial input embedding and the saliency head
            (0: neither, and no such parameters in the state dict).
    """

    vocab_size: int
    d_model: int = 64
    n_layers: int = 2
    n_heads: int = 4
    mlp_ratio: int = 4
    max_len: int = 4096
    rope_base: float = 10000.0
    dropout: float = 0.0
    n_spatial: int = 0


class KVCache:
    """Keys and values of every layer for the tokens seen so far, ``(B, H, length, head_dim)``.

    Storage is preallocated and grown by doubling, so a decoding step writes in place
    instead of concatenating the whole history.
    """

    def __init__(self, n_layers: int) -> None:
        self._keys: list[torch.Tensor | None] = [None] * n_layers
        self._values: list[torch.Tensor | None] = [None] * n_layers
        self._lengths = [0] * n_layers

    @property
    def length(self) -> int:
        """Number of cached positions."""
        return self._lengths[0]

    @property
    def batch(self) -> int:
        """Rows cached (0 while empty)."""
        return 0 if self._keys[0] is None else self._keys[0].shape[0]

    def repeat(self, batch: int, reserve: int = 0) -> KVCache:
        """A copy of this one-row cache for ``batch`` rows, with room for ``reserve`` more
        positions; extending the copy leaves this cache as it is (a shared prefix)."""
        if self.batch != 1:
            raise UniviewVLAError(
                f"only a one-row cache can be repeated, this one has {self.batch}"
            )
        out = KVCache(len(self._keys))
        for i, n in enumerate(self._lengths):
            for src, dst in ((self._keys, out._keys), (self._values, out._values)):
                k = src[i]
                dst[i] = k.new_empty((batch, k.shape[1], n + reserve, k.shape[3]))
                dst[i][:, :, :n] = k[:, :, :n]
        out._lengths = list(self._lengths)
        return out

    def layer(self, layer: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The cached keys and values of ``layer`` (views, not copies)."""
        n = self._lengths[layer]
        return self._keys[layer][:, :, :n], self._values[layer][:, :, :n]

    def extend(
        self, layer: int, k: torch.Tensor, v: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Append new keys and values to ``layer`` and return the full ones."""
        old, n = self._lengths[layer], self._lengths[layer] + k.shape[2]
        buf = self._keys[layer]
        if buf is None or buf.shape[2] < n:
            cap = max(n, 2 * (buf.shape[2] if buf is not None else 0), 64)
            shape = (*k.shape[:2], cap, k.shape[3])
            new_k, new_v = k.new_empty(shape), v.new_empty(shape)
            if buf is not None:
                new_k[:, :, :old] = buf[:, :, :old]
                new_v[:, :, :old] = self._values[layer][:, :, :old]
            self._keys[layer], self._values[layer] = new_k, new_v
        self._keys[layer][:, :, old:n] = k
        self._values[layer][:, :, old:n] = v
        self._lengths[layer] = n
        return self.layer(layer)


def _rope_table(cfg: TransformerConfig) -> tuple[torch.Tensor, torch.Tensor]:
    head = cfg.d_model // cfg.n_heads
    inv = 1.0 / cfg.rope_base ** (torch.arange(0, head, 2, dtype=torch.float64) / head)
    angles = torch.arange(cfg.max_len, dtype=torch.float64)[:, None] * inv[None]
    angles = torch.cat([angles, angles], dim=-1)  # halves rotate together
    return angles.cos().float(), angles.sin().float()


def _rotate(x: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    x1, x2 = x.chunk(2, dim=-1)
    return x * cos + torch.cat([-x2, x1], dim=-1) * sin


class _Block(nn.Module):
    def __init__(self, cfg: TransformerConfig) -> None:
        super().__init__()
        self.n_heads = cfg.n_heads
        self.norm1 = nn.RMSNorm(cfg.d_model)
        self.qkv = nn.Linear(cfg.d_model, 3 * cfg.d_model, bias=False)
        self.proj = nn.Linear(cfg.d_model, cfg.d_model, bias=False)
        self.norm2 = nn.RMSNorm(cfg.d_model)
        hidden = cfg.mlp_ratio * cfg.d_model
        self.mlp = nn.Sequential(
            nn.Linear(cfg.d_model, hidden), nn.GELU(), nn.Linear(hidden, cfg.d_model)
        )
        self.drop = nn.Dropout(cfg.dropout)

    def forward(
        self,
        x: torch.Tensor,
        rope: tuple[torch.Tensor, torch.Tensor],
        cache: KVCache,
        layer: int,
        past: int,
    ) -> torch.Tensor:
        b, n, d = x.shape
        cos, sin = rope
        q, k, v = self.qkv(self.norm1(x)).view(b, n, 3, self.n_heads, -1).unbind(2)
        q, k, v = (t.transpose(1, 2) for t in (q, k, v))  # (B, H, n, head)
        q, k = _rotate(q, cos, sin), _rotate(k, cos, sin)
        k, v = cache.extend(layer, k, v)
        if past == 0:
            att = F.scaled_dot_product_attention(q, k, v, is_causal=n > 1)
        elif n == 1:  # one query: plain matmuls beat the fused kernel's overhead
            scores = (q @ k.transpose(-1, -2)) * q.shape[-1] ** -0.5
            att = scores.softmax(dim=-1) @ v
        else:
            rows = past + torch.arange(n, device=x.device)[:, None]
            mask = torch.arange(past + n, device=x.device)[None, :] <= rows
            att = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
        x = x + self.drop(self.proj(att.transpose(1, 2).reshape(b, n, d)))
        return x + self.drop(self.mlp(self.norm2(x)))


class CausalTransformer(nn.Module):
    """Token ids ``(B, L)`` to next-token logits ``(B, L, vocab_size)``, with a KV cache.

    With ``config.n_spatial`` it also holds ``spatial`` (the ``(n_spatial, d_model)``
    input embedding of grid positions) and ``saliency`` (hidden state -> ``n_spatial``
    position logits).
    """

    def __init__(self, config: TransformerConfig) -> None:
        super().__init__()
        if config.d_model % config.n_heads or (config.d_model // config.n_heads) % 2:
            raise UniviewVLAError("d_model / n_heads must be an even integer (RoPE pairs dims)")
        self.config = config
        self.embed = nn.Embedding(config.vocab_size, config.d_model)
        self.blocks = nn.ModuleList(_Block(config) for _ in range(config.n_layers))
        self.norm = nn.RMSNorm(config.d_model)
        self.head = nn.Linear(config.d_model, config.vocab_size, bias=False)
        cos, sin = _rope_table(config)
        self.register_buffer("rope_cos", cos, persistent=False)
        self.register_buffer("rope_sin", sin, persistent=False)
        nn.init.normal_(self.embed.weight, std=0.02)
        if config.n_spatial:
            self.spatial = nn.Embedding(config.n_spatial, config.d_model)
            self.saliency = nn.Linear(config.d_model, config.n_spatial)
            nn.init.normal_(self.spatial.weight, std=0.02)

    def forward(
        self,
        ids: torch.Tensor,
        cache: KVCache | None = None,
        last_only: bool = False,
        *,
        spatial: torch.Tensor | None = None,
        saliency_at: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, KVCache] | tuple[torch.Tensor, KVCache, torch.Tensor]:
        """Logits for every position of ``ids`` after the ``cache``'s tokens, and the cache.

        With ``last_only`` the logits are those of the last position only, ``(B, 1, V)``
        (a prefill needs no more). ``spatial`` ``(B, L)``: the grid position whose
        spatial embedding is added to each token's input embedding (``-1``: none).
        ``saliency_at`` ``(B,)``: an index into ``ids`` per row (``-1``: none, logits
        of index 0 returned); when given, the position logits ``(B, n_spatial)`` of
        those hidden states are returned third.
        """
        cache = cache if cache is not None else KVCache(self.config.n_layers)
        start, n = cache.length, ids.shape[1]
        if start + n > self.config.max_len:
            raise UniviewVLAError(
                f"sequence of {start + n} tokens exceeds max_len={self.config.max_len}; "
                "raise TransformerConfig.max_len"
            )
        cos, sin = self.rope_cos[start : start + n], self.rope_sin[start : start + n]
        x = self.embed(ids)
        if spatial is not None:
            self._require_spatial()
            x = x + self.spatial(spatial.clamp(min=0)) * (spatial >= 0).unsqueeze(-1)
        for i, block in enumerate(self.blocks):
            x = block(x, (cos, sin), cache, i, start)
        saliency = None
        if saliency_at is not None:
            self._require_spatial()
            rows = torch.arange(x.shape[0], device=x.device)
            saliency = self.saliency(self.norm(x[rows, saliency_at.clamp(min=0)]))
        if last_only:
            x = x[:, -1:]
        logits = self.head(self.norm(x))
        return (logits, cache) if saliency is None else (logits, cache, saliency)

    def _require_spatial(self) -> None:
        if not self.config.n_spatial:
            raise UniviewVLAError(
                "this transformer has no spatial embedding or saliency head (n_spatial=0)"
            )


@dataclass(frozen=True)
class Generation:
    """What ``generate`` produced.

    Attributes:
        tokens: ``(B, N)`` generated ids; after a row's ``eos`` it holds ``pad``.
        logits: ``(B, N, V)`` the constrained logits each token was chosen from
            (``-inf`` where the constraint forbade a token).
        lengths: ``(B,)`` tokens per row up to and including its ``eos`` (``N`` if none).
        cache: the KV cache after the prompt and all tokens but the last.
    """

    tokens: torch.Tensor
    logits: torch.Tensor
    lengths: torch.Tensor
    cache: KVCache

    def probabilities(self) -> torch.Tensor:
        """``(B, N, V)`` next-token distributions (softmax of the constrained logits)."""
        return self.logits.softmax(dim=-1)


@torch.inference_mode()
def generate(
    model: CausalTransformer,
    prompt: torch.Tensor,
    max_new_tokens: int,
    *,
    constraint: Constraint | None = None,
    eos_id: int | None = None,
    pad_id: int = 0,
    temperature: float = 0.0,
    generator: torch.Generator | None = None,
    cache: KVCache | None = None,
    spatial: torch.Tensor | None = None,
) -> Generation:
    """Greedy (``temperature=0``) or sampled continuation of ``prompt`` ``(B, L)`` with the cache.

    Rows stop at ``eos_id``; the loop ends when every row has stopped or after
    ``max_new_tokens``. ``cache``: tokens already prefilled before ``prompt``.
    ``spatial`` ``(B, L + max_new_tokens)``: the spatial input ids of the prompt tokens,
    then of each generated token as it is fed back (``-1``: none).
    """
    n = prompt.shape[1]
    if spatial is not None and spatial.shape != (prompt.shape[0], n + max_new_tokens):
        raise UniviewVLAError(
            f"spatial ids must be (B, L + max_new_tokens) = "
            f"{(prompt.shape[0], n + max_new_tokens)}, got {tuple(spatial.shape)}"
        )
    logits, cache = model(prompt, cache, last_only=True,
                          spatial=None if spatial is None else spatial[:, :n])  # fmt: skip
    last = logits[:, -1]
    b, v = last.shape
    tokens = torch.full((b, 0), pad_id, dtype=torch.long, device=prompt.device)
    done = torch.zeros(b, dtype=torch.bool, device=prompt.device)
    lengths = torch.full((b,), max_new_tokens, dtype=torch.long, device=prompt.device)
    kept = []
    for step in range(max_new_tokens):
        allowed = torch.ones(b, v, dtype=torch.bool, device=prompt.device)
        if constraint is not None:
            allowed = constraint(step, tokens).clone()
        allowed[done] = False
        allowed[done, pad_id] = True
        last = last.masked_fill(~allowed, float("-inf"))
        kept.append(last)
        if temperature > 0:
            probs = (last / temperature).softmax(-1)
            nxt = torch.multinomial(probs, 1, generator=generator)[:, 0]
        else:
            nxt = last.argmax(-1)
        tokens = torch.cat([tokens, nxt[:, None]], dim=1)
        if eos_id is not None:
            ended = (nxt == eos_id) & ~done
            lengths[ended] = step + 1
            done |= ended
        if bool(done.all()) or step == max_new_tokens - 1:
            break
        fed = None if spatial is None else spatial[:, n + step : n + step + 1]
        logits, cache = model(nxt[:, None], cache, spatial=fed)
        last = logits[:, -1]
    stacked = torch.stack(kept, dim=1) if kept else torch.zeros(b, 0, v)
    return Generation(tokens=tokens, logits=stacked, lengths=lengths, cache=cache)

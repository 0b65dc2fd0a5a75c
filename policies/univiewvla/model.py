"""``UniviewVLA``: one causal transformer for the world model (Stage 1) and the policy (Stage 2).

Inputs are VQ codes (``vq.VQVAE.encode``) of the input cameras at ``t-1`` and ``t``; the
token layouts are in ``sequence``. The three policy families differ only in
``view_inputs``: ``two_camera`` (agentview + wrist), ``three_camera`` (plus a physical
side view) and ``univiewvla`` (agentview + wrist, plus a generated auxiliary view whose
compact MITC tokens precede the action tokens). All three train both stages.

A compact view is ``K`` generated tokens: the saliency head picks its ``K`` positions
from the prefix (prefilled without ``<view>``), then ``<view>`` and each code are fed
with the spatial embedding of the next code's position (``sequence``, ``saliency``).
Only ``univiewvla`` models have the spatial embedding and saliency head.

A policy query prefills its image context once (``encode_context``: ``<bos>`` .. ``<sep>``,
some 2.5k tokens); each candidate view then prefills only its prompt words and
``<view>`` on a copy of that KV cache (views whose prompts have the same length share
one batch), so one more view costs its ~10 prompt tokens and its generated tokens, not
the whole prompt. ``predict_view`` and ``action_distributions`` take the cache as
``cache=`` (shared across calls) or encode the context themselves when it is omitted.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from occbench.policies.univiewvla.compression import CompactTokens
from occbench.policies.univiewvla.config import DEFAULT_INTERVAL, VIEW_INPUTS
from occbench.policies.univiewvla.errors import AuxViewError, UniviewVLAError
from occbench.policies.univiewvla.fast import FASTTokenizer
from occbench.policies.univiewvla.saliency import saliency_loss, top_positions
from occbench.policies.univiewvla.selection import mean_entropy
from occbench.policies.univiewvla.sequence import (
    IGNORE,
    ActionExample,
    Batch,
    Context,
    SequenceLayout,
    ViewGrammar,
    WorldExample,
)
from occbench.policies.univiewvla.transformer import (
    CausalTransformer,
    Generation,
    KVCache,
    TransformerConfig,
    generate,
)
from occbench.policies.univiewvla.vocab import Vocabulary

LIBERO_VIEWS = ("ring_060", "ring_120", "ring_240", "ring_300", "overhead")


@dataclass(frozen=True)
class UniviewVLAConfig:
    """Model size and what the model sees.

    Attributes:
        d_model: transformer width.
        n_layers: transformer blocks.
        n_heads: attention heads.
        mlp_ratio: MLP hidden width over ``d_model``.
        max_len: longest token sequence (prefix + generated).
        dropout: dropout rate in training.
        view_inputs: ``two_camera``, ``three_camera`` or ``univiewvla``.
        side_view: the physical third camera of ``three_camera`` (``manual``: a slot fed,
            per task, that task's best fixed view; see ``side_views``).
        side_views: with ``side_view="manual"``: ``(task id, ring camera)`` per task the
            model was trained on (each task's best fixed view of its look, from
            ``suite.json``); the policy feeds the same camera per task.
        aux_views: candidate auxiliary views (world-model targets, prompted views).
        grid: VQ token grid side (``grid**2`` tokens per view).
        compact_k: MITC tokens kept per generated view.
        max_action_tokens: the most FAST tokens generated per chunk.
        interval: control steps from a frame to the "next" frame the world model predicts
            and MITC compares it with (``t -> t+k``; ``config.DEFAULT_INTERVAL``).
    """

    d_model: int = 512
    n_layers: int = 8
    n_heads: int = 8
    mlp_ratio: int = 4
    max_len: int = 5120
    dropout: float = 0.0
    view_inputs: str = "univiewvla"
    side_view: str = "ring_120"
    side_views: tuple[tuple[str, str], ...] = ()
    aux_views: tuple[str, ...] = LIBERO_VIEWS
    grid: int = 25
    compact_k: int = 16
    max_action_tokens: int = 70
    interval: int = DEFAULT_INTERVAL

    def __post_init__(self) -> None:
        if self.view_inputs not in VIEW_INPUTS:
            raise UniviewVLAError(f"view_inputs {self.view_inputs!r} is not one of {VIEW_INPUTS}")
        if self.interval < 1:
            raise UniviewVLAError(f"interval must be at least 1 control step, got {self.interval}")

    @classmethod
    def tiny(cls, **overrides: Any) -> UniviewVLAConfig:
        """2 layers, width 64, 4 heads: a policy query in tens of milliseconds on one CPU core."""
        return replace(cls(d_model=64, n_layers=2, n_heads=4), **overrides)

    @classmethod
    def base(cls, **overrides: Any) -> UniviewVLAConfig:
        """8 layers, width 512, 8 heads."""
        return replace(cls(), **overrides)

    @property
    def input_cameras(self) -> tuple[str, ...]:
        """The physical cameras encoded into the prefix."""
        extra = (self.side_view,) if self.view_inputs == "three_camera" else ()
        return ("agentview", "wrist", *extra)

    @property
    def generated_aux(self) -> bool:
        """Whether Stage 2 generates an auxiliary view before the actions."""
        return self.view_inputs == "univiewvla"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields."""
        return {**asdict(self), "aux_views": list(self.aux_views),
                "side_views": [list(p) for p in self.side_views]}  # fmt: skip

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> UniviewVLAConfig:
        """Inverse of ``to_dict``."""
        pairs = tuple((str(t), str(c)) for t, c in data.get("side_views", ()))
        return cls(**{**data, "aux_views": tuple(data["aux_views"]), "side_views": pairs})


@dataclass(frozen=True)
class ViewPrediction:
    """A generated auxiliary view.

    Attributes:
        view: the camera.
        codes: ``(K,)`` compact codes, or ``(grid**2,)`` full codes.
        positions: ``(K,)`` spatial indices of compact codes (the saliency head's top K,
            ascending); ``arange(grid**2)`` when full.
        generation: the raw generation (tokens, logits, cache) after ``<view>``.
    """

    view: str
    codes: torch.Tensor
    positions: torch.Tensor
    generation: Generation


@dataclass(frozen=True)
class ActionPrediction:
    """An action chunk and how sure the model was of it.

    Attributes:
        view: the prompted auxiliary view (``None`` without one).
        chunk: ``(T, D)`` decoded actions (FAST decode, padded/truncated if malformed,
            clipped to the FAST normaliser's quantile range).
        action_ids: the generated FAST ids.
        probs: ``(N_a, fast vocab)`` distributions the action tokens were drawn from,
            renormalised over the FAST block.
        entropy: mean Shannon entropy (nats) of ``probs``.
        compact: the generated view tokens preceding the actions (``None`` without a view).
        clipped: decoded values outside the quantile range (clipped, never refused).
    """

    view: str | None
    chunk: np.ndarray
    action_ids: list[int]
    probs: torch.Tensor
    entropy: float
    compact: CompactTokens | None
    clipped: int = 0


@dataclass(frozen=True)
class ContextCache:
    """The image context of one policy query, prefilled once (``UniviewVLA.encode_context``).

    Attributes:
        context: the context it encodes (a cache is only used with this same object).
        cache: the one-row KV cache after ``<bos>`` .. ``<sep>``; never extended in place
            (each use extends a copy).
    """

    context: Context
    cache: KVCache

    @property
    def length(self) -> int:
        """Tokens prefilled."""
        return self.cache.length


class UniviewVLA(nn.Module):
    """World model and policy over one vocabulary; see ``sequence`` for the layouts."""

    def __init__(self, config: UniviewVLAConfig, vocab: Vocabulary, fast: FASTTokenizer) -> None:
        super().__init__()
        if vocab.n_positions != config.grid**2:
            raise UniviewVLAError(
                f"vocabulary has {vocab.n_positions} positions, config grid {config.grid} "
                f"needs {config.grid**2}"
            )
        if vocab.action_vocab_size != fast.vocab_size:
            raise UniviewVLAError("vocabulary and FAST tokenizer disagree on the action vocab size")
        self.config, self.vocab, self.fast = config, vocab, fast
        self.transformer = CausalTransformer(
            TransformerConfig(
                vocab_size=vocab.size,
                d_model=config.d_model,
                n_layers=config.n_layers,
                n_heads=config.n_heads,
                mlp_ratio=config.mlp_ratio,
                max_len=config.max_len,
                dropout=config.dropout,
                n_spatial=config.grid**2 if config.generated_aux else 0,
            )
        )
        self.layout = SequenceLayout(
            vocab, config.input_cameras, config.compact_k, config.max_action_tokens
        )

    # -- training -------------------------------------------------------------------------

    def loss(self, batch: Batch, transformer: nn.Module | None = None) -> torch.Tensor:
        """Mean next-token cross-entropy over the target tokens of ``batch``, plus (for
        ``univiewvla``) the saliency loss over its rows with a compact view.

        ``transformer``: run this wrapper of the model's transformer instead (torch's
        ``DistributedDataParallel`` around it, in multi-process training). A
        ``univiewvla`` forward always runs the spatial embedding and saliency head (with
        ``-1`` ids where a batch has none) so every parameter is in every step's graph.
        """
        net = transformer or self.transformer
        if not self.config.generated_aux:
            logits, _ = net(batch.ids)
            return self._token_loss(logits, batch.labels)
        b, length = batch.ids.shape
        none = torch.full((b,), -1, dtype=torch.long, device=batch.ids.device)
        spatial = batch.spatial if batch.spatial is not None else none[:, None].expand(b, length)
        at = batch.saliency_at if batch.saliency_at is not None else none
        logits, _, positions = net(batch.ids, spatial=spatial, saliency_at=at)
        targets = batch.saliency if batch.saliency is not None else torch.zeros_like(positions)
        return self._token_loss(logits, batch.labels) + saliency_loss(positions, targets, at >= 0)

    @staticmethod
    def _token_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        return F.cross_entropy(
            logits[:, :-1].reshape(-1, logits.shape[-1]),
            labels[:, 1:].reshape(-1),
            ignore_index=IGNORE,
        )

    def world_batch(self, examples: Sequence[WorldExample]) -> Batch:
        """Stage-1 batch: full next-frame tokens of the prompted view."""
        for ex in examples:
            self._check_view(ex.view)
        return self.layout.collate([self.layout.world(ex) for ex in examples])

    def action_batch(self, examples: Sequence[ActionExample]) -> Batch:
        """Stage-2 batch: compact tokens (``univiewvla``), then FAST tokens and ``<eos>``."""
        for ex in examples:
            if self.config.generated_aux:
                self._check_view(ex.view)
            elif ex.view is not None:
                raise AuxViewError(
                    f"{self.config.view_inputs} has no generated view; got {ex.view!r}"
                )
        return self.layout.collate([self.layout.action(ex) for ex in examples])

    def world_loss(self, examples: Sequence[WorldExample]) -> torch.Tensor:
        """Stage-1 loss (``L_world``, mean per target token)."""
        return self.loss(self.world_batch(examples))

    def action_loss(self, examples: Sequence[ActionExample]) -> torch.Tensor:
        """Stage-2 loss (``L_act``, mean per target token)."""
        return self.loss(self.action_batch(examples))

    # -- inference ------------------------------------------------------------------------

    @torch.inference_mode()
    def encode_context(self, context: Context) -> ContextCache:
        """Prefill the image context shared by every prompted view of ``context``."""
        ids = self._ids([self.layout.context_ids(context)])
        was_training = self.training
        self.eval()
        try:
            _, cache = self.transformer(ids, last_only=True)[:2]
        finally:
            self.train(was_training)
        return ContextCache(context=context, cache=cache)

    @torch.inference_mode()
    def predict_view(
        self,
        context: Context,
        view: str,
        full: bool = False,
        cache: ContextCache | None = None,
    ) -> ViewPrediction:
        """Generate ``view`` at ``t+1``: ``K`` compact tokens (at the saliency head's top-K
        positions), or (``full``) all ``grid**2`` tokens and ``<eos>``.

        ``cache``: ``encode_context(context)``, already prefilled (the marginal cost of
        one more view); without it the context is prefilled first (end-to-end latency).
        """
        self._check_view(view)
        shared = self._shared(context, cache)
        grammar = self.layout.view_constraint(full=full, then_actions=not full)
        steps = grammar.view_len + (1 if full else 0)
        gen, chosen = self._generate(shared, [self.layout.suffix(context, view)], grammar, steps)
        codes, positions = self._view_tokens(
            gen.tokens[0], full, None if chosen is None else chosen[0]
        )
        return ViewPrediction(view=view, codes=codes, positions=positions, generation=gen)

    @torch.inference_mode()
    def action_distributions(
        self,
        context: Context,
        views: Sequence[str | None],
        full: bool = False,
        cache: ContextCache | None = None,
    ) -> dict[str | None, ActionPrediction]:
        """Per prompted view: generate its view tokens and the action chunk (greedy).

        The context is prefilled once (or taken from ``cache``); views whose prompts have
        the same length are generated as one batch on copies of it, the others in their
        own batches. For models without a generated view pass ``views=[None]``.
        """
        if not views:
            raise AuxViewError("no views to generate; pass the candidate views (or [None])")
        suffixes = [self._suffix(context, v) for v in views]
        shared = self._shared(context, cache)
        grammar = ViewGrammar(self.layout, full=full if views[0] is not None else None,
                              then_actions=True)  # fmt: skip
        groups: dict[int, list[int]] = {}
        for i, s in enumerate(suffixes):
            groups.setdefault(len(s), []).append(i)
        gens: dict[int, tuple[tuple[Generation, torch.Tensor | None], int]] = {}
        for rows in groups.values():
            batched = self._generate(shared, [suffixes[i] for i in rows], grammar, grammar.max_len)
            gens.update({i: (batched, r) for r, i in enumerate(rows)})
        return {v: self._prediction(v, *gens[i], grammar) for i, v in enumerate(views)}

    @torch.inference_mode()
    def actions_given_views(
        self,
        context: Context,
        views: Mapping[str, CompactTokens | torch.Tensor],
        cache: ContextCache | None = None,
    ) -> dict[str, ActionPrediction]:
        """Per view, the action chunk (greedy) after the given view tokens instead of
        generated ones (the paper's oracle: a real camera's tokens in their place).

        A view is given as ``CompactTokens`` (K codes at ascending positions, fed with
        their spatial embeddings exactly as in training) or as its ``(grid**2,)`` full
        codes; then ``<act>`` is fed and only the action tokens are generated.
        """
        if not self.config.generated_aux:
            raise AuxViewError(f"{self.config.view_inputs} has no auxiliary view to be given")
        if not views:
            raise AuxViewError("no views given; pass {view: tokens}")
        shared = self._shared(context, cache)
        grammar = ViewGrammar(self.layout, full=None, then_actions=True)
        steps = grammar.max_len
        out = {}
        for view, given in views.items():
            words = self._suffix(context, view)  # prompt words and <view>
            if isinstance(given, CompactTokens):
                codes, positions = self.layout.compact_ids(given)
                # <view> carries j1, code s carries j(s+1), the last code and <act> none
                spatial = [-1] * (len(words) - 1) + positions + [-1, -1]
            else:
                codes = self.vocab.vq(self.layout.full_codes(given)).tolist()
                spatial = None
            ids = self._ids([[*words, *codes, self.layout.act]])
            cache_ = shared.cache.repeat(1, reserve=ids.shape[1] + steps)
            row = (spatial or [-1] * ids.shape[1]) + [-1] * steps
            sp = torch.tensor([row], dtype=torch.long, device=ids.device)
            was_training = self.training
            self.eval()
            try:
                gen = generate(self.transformer, ids, steps, cache=cache_, spatial=sp,
                               constraint=grammar, eos_id=self.vocab.eos,
                               pad_id=self.vocab.pad)  # fmt: skip
            finally:
                self.train(was_training)
            pred = self._prediction(None, (gen, None), 0, grammar)
            if isinstance(given, CompactTokens):
                compact = given
            else:
                full = torch.as_tensor(given).reshape(-1)
                compact = CompactTokens(codes=full, positions=torch.arange(full.numel()))
            out[view] = replace(pred, view=view, compact=compact)
        return out

    @torch.inference_mode()
    def saliency(self, context: Context, view: str) -> torch.Tensor:
        """``(grid**2,)`` the saliency head's position logits for ``view`` (compact mode)."""
        if not self.config.generated_aux:
            raise AuxViewError(f"{self.config.view_inputs} has no generated view")
        self._check_view(view)
        _, _, logits = self._prefill(self._ids([self.layout.prefix(context, view)]))
        return logits[0]

    @torch.inference_mode()
    def act(
        self, context: Context, view: str | None = None, full: bool = False
    ) -> ActionPrediction:
        """The action chunk for ``context`` prompted with ``view`` (``None`` for the baselines)."""
        if self.config.generated_aux and view is None:
            raise AuxViewError("univiewvla needs a prompted auxiliary view; pass view=")
        return self.action_distributions(context, [view], full=full)[view]

    # -- internals ------------------------------------------------------------------------

    def _check_view(self, view: str | None) -> None:
        if view not in self.config.aux_views:
            raise AuxViewError(f"view {view!r} is not a candidate; one of {self.config.aux_views}")

    def _suffix(self, context: Context, view: str | None) -> list[int]:
        """The prompt after the shared context: words and ``<view>`` (or ``<act>``)."""
        if view is None and self.config.generated_aux:
            raise AuxViewError("univiewvla needs a prompted auxiliary view, got None")
        if view is not None and not self.config.generated_aux:
            raise AuxViewError(f"{self.config.view_inputs} has no generated view; got {view!r}")
        if view is not None:
            self._check_view(view)
        return self.layout.suffix(context, view)

    def _shared(self, context: Context, cache: ContextCache | None) -> ContextCache:
        if cache is None:
            return self.encode_context(context)
        if cache.context is not context:
            raise UniviewVLAError(
                "the context cache was encoded from another context; pass "
                "cache=model.encode_context(context) for this one"
            )
        return cache

    def _ids(self, prompts: list[list[int]]) -> torch.Tensor:
        device = self.transformer.embed.weight.device
        return torch.tensor(prompts, dtype=torch.long, device=device)

    def _prefill(
        self, prefix: torch.Tensor, cache: KVCache | None = None
    ) -> tuple[torch.Tensor, KVCache, torch.Tensor]:
        """Prefill ``prefix`` (the prompt without ``<view>``, after ``cache``'s tokens) and
        read the saliency head at its last token (in eval mode)."""
        was_training = self.training
        self.eval()
        try:
            at = torch.full((prefix.shape[0],), prefix.shape[1] - 1, device=prefix.device)
            return self.transformer(prefix, cache, last_only=True, saliency_at=at)
        finally:
            self.train(was_training)

    def _generate(
        self, shared: ContextCache, suffixes: list[list[int]], grammar: ViewGrammar, steps: int
    ) -> tuple[Generation, torch.Tensor | None]:
        """Generate after the shared context and ``suffixes`` (one length, each ending in
        ``<view>`` or ``<act>``), each row on its own copy of the context's cache; with a
        compact view also the ``(B, K)`` positions the saliency head chose (else ``None``)."""
        ids = self._ids(suffixes)
        cache = shared.cache.repeat(ids.shape[0], reserve=ids.shape[1] + steps)
        kw = dict(constraint=grammar, eos_id=self.vocab.eos, pad_id=self.vocab.pad)
        was_training = self.training
        self.eval()
        try:
            if grammar.full is not False:
                return generate(self.transformer, ids, steps, cache=cache, **kw), None
            _, cache, logits = self._prefill(ids[:, :-1], cache)
            positions = top_positions(logits, self.config.compact_k)
            # <view> carries j1, code s carries j(s+1), the last code and what follows none
            spatial = torch.full((ids.shape[0], 1 + steps), -1, device=ids.device)
            spatial[:, : positions.shape[1]] = positions
            gen = generate(self.transformer, ids[:, -1:], steps, cache=cache, spatial=spatial,
                           **kw)  # fmt: skip
            return gen, positions
        finally:
            self.train(was_training)

    def _view_tokens(
        self, tokens: torch.Tensor, full: bool, positions: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        v = self.vocab
        if full:
            codes = v.unshift(tokens[: v.n_positions], "vq")
            return codes, torch.arange(v.n_positions)
        codes = v.unshift(tokens[: self.config.compact_k].cpu(), "vq")
        return codes, positions.cpu()

    def _prediction(
        self,
        view: str | None,
        generated: tuple[Generation, torch.Tensor | None],
        row: int,
        grammar: ViewGrammar,
    ) -> ActionPrediction:
        gen, positions = generated
        tokens = gen.tokens[row].cpu()
        stop = int(gen.lengths[row])
        ended = stop <= tokens.shape[0] and int(tokens[stop - 1]) == self.vocab.eos
        end = stop - 1 if ended else tokens.shape[0]
        start, stop_act = self.vocab.block("act")
        act_tokens = tokens[grammar.action_start : end]
        fast_ids = self.vocab.unshift(act_tokens, "act").tolist()
        logits = gen.logits[row, grammar.action_start : end, start:stop_act].cpu()
        probs = logits.softmax(-1)
        compact = None
        if view is not None:
            chosen = None if positions is None else positions[row]
            codes, where = self._view_tokens(tokens, grammar.full, chosen)
            compact = CompactTokens(codes=codes, positions=where)
        chunk, clipped = self.fast.decode_counted(fast_ids, strict=False)
        return ActionPrediction(
            view=view,
            chunk=chunk,
            action_ids=fast_ids,
            probs=probs,
            entropy=mean_entropy(probs),
            compact=compact,
            clipped=clipped,
        )

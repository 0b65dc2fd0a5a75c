"""Token sequence layouts of the two training stages, and the grammar generation follows.

Every sequence starts with the same prefix (``N = grid**2`` VQ tokens per frame)::

    <bos> [<img> c(cam, t-1)] per input cam  [<img> c(cam, t)] per input cam <sep> prompt words

The image context (``<bos>`` .. ``<sep>``, ``context_ids``) comes first and does not
depend on the prompt, so one prefill of it serves every candidate view of a policy query
(``UniviewVLA.encode_context``); only the prompt words, ``predict {view} view and
{instruction}`` when an auxiliary view is predicted, else the bare instruction, differ
per view. Then:

* Stage 1 (world):  ``<view> c(v, t+1)_1 .. c(v, t+1)_N <eos>``
* Stage 2 (action), generated auxiliary view (``univiewvla``):
  ``<view> c_j1 .. c_jK <act> a_1 .. a_Na <eos>``: the K MITC codes in ascending
  spatial order ``j1 < .. < jK``, with no position tokens. Their positions travel as
  spatial input ids (``Row.spatial``): the token before each code gets the spatial
  embedding of that code's position (``<view>`` gets ``j1``, ``c_js`` gets ``j(s+1)``,
  ``c_jK`` none), so the hidden state predicting ``c_js`` knows ``js``. The positions
  themselves are the saliency head's targets, read at the last prefix token (just
  before ``<view>``; see ``saliency``). With ``full=True`` the view block is the N full
  tokens instead (latency comparison), without spatial ids or saliency target.
* Stage 2 (action), no generated view (``two_camera``, ``three_camera``):
  ``<act> a_1 .. a_Na <eos>``.

Loss targets are every token after the prefix's last token (``<view>``/``<act>`` itself
is part of the prompt for generation). ``labels`` hold ``-100`` elsewhere.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import torch

from occbench.policies.univiewvla.compression import CompactTokens
from occbench.policies.univiewvla.errors import UniviewVLAError
from occbench.policies.univiewvla.prompts import task_prompt
from occbench.policies.univiewvla.saliency import saliency_targets
from occbench.policies.univiewvla.vocab import Vocabulary

IGNORE = -100


@dataclass(frozen=True)
class Context:
    """What the policy conditions on at time ``t``.

    Attributes:
        instruction: the task's language instruction.
        frames: per input camera, ``(2, grid**2)`` VQ codes of frames ``t-1`` and ``t``.
    """

    instruction: str
    frames: Mapping[str, torch.Tensor]


@dataclass(frozen=True)
class WorldExample:
    """One Stage-1 example: predict the full next frame of ``view``.

    Attributes:
        context: instruction and input frames.
        view: the auxiliary camera predicted (``ring_060``...).
        target: ``(grid**2,)`` VQ codes of ``view`` at ``t+1``.
    """

    context: Context
    view: str
    target: torch.Tensor


@dataclass(frozen=True)
class ActionExample:
    """One Stage-2 example: (compact view tokens, then) the FAST tokens of the action chunk.

    Attributes:
        context: instruction and input frames.
        actions: FAST ids of the chunk starting at ``t``.
        view: the prompted auxiliary camera, ``None`` for baselines without one.
        compact: MITC tokens of ``view`` at ``t+1`` (when ``view`` is set and not ``full``).
        full: ``(grid**2,)`` codes of ``view`` at ``t+1`` instead of ``compact``.
    """

    context: Context
    actions: Sequence[int]
    view: str | None = None
    compact: CompactTokens | None = None
    full: torch.Tensor | None = None


@dataclass(frozen=True)
class Row:
    """One sequence before padding.

    Attributes:
        ids: the token ids.
        start: index of the first target token.
        spatial: per token, the grid position whose spatial embedding its input gets
            (``-1``: none); ``None`` when no token gets one.
        positions: the K positions the saliency head is trained to pick (compact
            views only), read at ``saliency_at``; ``None`` without a target.
        saliency_at: index of the last prefix token, just before ``<view>``
            (``-1`` without a saliency target).
    """

    ids: list[int]
    start: int
    spatial: list[int] | None = None
    positions: list[int] | None = None
    saliency_at: int = -1


@dataclass(frozen=True)
class Batch:
    """Right-padded rows.

    Attributes:
        ids: ``(B, L)`` token ids (``<pad>`` after each row).
        labels: ``(B, L)`` target ids, ``-100`` off-target.
        spatial: ``(B, L)`` spatial input ids (``-1``: none), or ``None`` when no row has any.
        saliency_at: ``(B,)`` index of each row's saliency hidden state (``-1``: none),
            or ``None`` when no row has a saliency target.
        saliency: ``(B, grid**2)`` multi-hot saliency targets (zeros where
            ``saliency_at`` is ``-1``), or ``None`` with ``saliency_at``.
    """

    ids: torch.Tensor
    labels: torch.Tensor
    spatial: torch.Tensor | None = None
    saliency_at: torch.Tensor | None = None
    saliency: torch.Tensor | None = None

    def to(self, device: torch.device | str) -> Batch:
        """The batch with every tensor on ``device``."""
        move = lambda t: None if t is None else t.to(device)  # noqa: E731
        return Batch(*(move(t) for t in (self.ids, self.labels, self.spatial,
                                         self.saliency_at, self.saliency)))  # fmt: skip


class SequenceLayout:
    """Builds the stage sequences and the generation grammar for one vocabulary."""

    def __init__(
        self,
        vocab: Vocabulary,
        cameras: Sequence[str],
        compact_k: int,
        max_action_tokens: int,
    ) -> None:
        self.vocab = vocab
        self.cameras = tuple(cameras)
        self.n_tokens = vocab.n_positions
        self.k = compact_k
        self.max_action_tokens = max_action_tokens
        self.sep, self.img = vocab.special("<sep>"), vocab.special("<img>")
        self.view, self.act = vocab.special("<view>"), vocab.special("<act>")

    # -- prompts ------------------------------------------------------------------------

    def context_ids(self, context: Context) -> list[int]:
        """``<bos>``, each input camera's frames ``t-1`` then ``t``, ``<sep>``: the part of
        the prefix that every prompted view shares."""
        v = self.vocab
        ids = [v.bos]
        for cam in self.cameras:
            if cam not in context.frames:
                raise UniviewVLAError(
                    f"input camera {cam!r} missing from the context (has {sorted(context.frames)})"
                )
            codes = torch.as_tensor(context.frames[cam])
            if codes.shape != (2, self.n_tokens):
                raise UniviewVLAError(
                    f"frames of {cam!r} must be (2, {self.n_tokens}) codes (t-1, t), "
                    f"got {tuple(codes.shape)}"
                )
        for frame in range(2):
            for cam in self.cameras:
                ids += [self.img, *v.vq(context.frames[cam][frame]).tolist()]
        return [*ids, self.sep]

    def words(self, context: Context, view: str | None) -> list[int]:
        """The prompt words after the context: view-prefixed, or the bare instruction."""
        return self.vocab.encode_text(task_prompt(view, context.instruction))

    def prefix(self, context: Context, view: str | None) -> list[int]:
        """The context, then the prompt words (everything before ``<view>``/``<act>``)."""
        return [*self.context_ids(context), *self.words(context, view)]

    def suffix(self, context: Context, view: str | None) -> list[int]:
        """What follows the shared context in a prompt: the words and ``<view>`` (or
        ``<act>`` when ``view`` is ``None``)."""
        return [*self.words(context, view), self.act if view is None else self.view]

    def view_prompt(self, context: Context, view: str) -> list[int]:
        """The prompt a generated view continues: the prefix and ``<view>``."""
        return [*self.context_ids(context), *self.suffix(context, view)]

    def action_prompt(self, context: Context) -> list[int]:
        """The prompt action tokens continue when there is no generated view."""
        return [*self.context_ids(context), *self.suffix(context, None)]

    # -- training sequences -------------------------------------------------------------

    def world(self, example: WorldExample) -> Row:
        """The Stage-1 row (no spatial ids, no saliency target)."""
        head = self.view_prompt(example.context, example.view)
        body = [*self.vocab.vq(self.full_codes(example.target)).tolist(), self.vocab.eos]
        return Row(head + body, len(head))

    def action(self, example: ActionExample) -> Row:
        """The Stage-2 row; a compact view brings its spatial ids and saliency target."""
        v = self.vocab
        acts = [*v.act(torch.as_tensor(list(example.actions), dtype=torch.long)).tolist(), v.eos]
        if not example.actions:
            raise UniviewVLAError("an action example needs at least one FAST token")
        if example.view is None:
            head = self.action_prompt(example.context)
            return Row(head + acts, len(head))
        head = self.view_prompt(example.context, example.view)
        if example.full is not None:
            aux = v.vq(self.full_codes(example.full)).tolist()
            return Row(head + aux + [self.act] + acts, len(head))
        if example.compact is None:
            raise UniviewVLAError(f"view {example.view!r} is prompted but no view tokens given")
        codes, positions = self.compact_ids(example.compact)
        ids = head + codes + [self.act] + acts
        # the input before code s (``<view>`` for s = 1) carries the position of code s
        spatial = [-1] * (len(head) - 1) + positions + [-1] * (len(ids) - len(head) - self.k + 1)
        return Row(ids, len(head), spatial=spatial, positions=positions,
                   saliency_at=len(head) - 2)  # fmt: skip

    def compact_ids(self, compact: CompactTokens) -> tuple[list[int], list[int]]:
        """The vocabulary ids of MITC codes and their positions (``k``, strictly ascending)."""
        pos = torch.as_tensor(compact.positions).reshape(-1)
        if pos.numel() != self.k or (pos.numel() > 1 and bool((pos.diff() <= 0).any())):
            raise UniviewVLAError(f"compact tokens must be {self.k} strictly ascending positions")
        if pos.min() < 0 or pos.max() >= self.n_tokens:
            raise UniviewVLAError(f"compact positions must lie in [0, {self.n_tokens})")
        return self.vocab.vq(compact.codes.reshape(-1)).tolist(), pos.tolist()

    def collate(self, rows: Sequence[Row]) -> Batch:
        """Right-pad rows, mark target tokens (from each start index on) in labels, and
        gather spatial ids and saliency targets when any row has them."""
        longest = max(len(r.ids) for r in rows)
        ids = torch.full((len(rows), longest), self.vocab.pad, dtype=torch.long)
        labels = torch.full_like(ids, IGNORE)
        spatial = at = targets = None
        if any(r.spatial is not None for r in rows):
            spatial = torch.full_like(ids, -1)
        if any(r.positions is not None for r in rows):
            at = torch.full((len(rows),), -1, dtype=torch.long)
            targets = torch.zeros(len(rows), self.n_tokens)
        for i, r in enumerate(rows):
            ids[i, : len(r.ids)] = torch.as_tensor(r.ids)
            labels[i, r.start : len(r.ids)] = torch.as_tensor(r.ids[r.start :])
            if r.spatial is not None:
                spatial[i, : len(r.spatial)] = torch.as_tensor(r.spatial)
            if r.positions is not None:
                at[i] = r.saliency_at
                targets[i] = saliency_targets(torch.tensor([r.positions]), self.n_tokens)[0]
        return Batch(ids=ids, labels=labels, spatial=spatial, saliency_at=at, saliency=targets)

    # -- generation grammar -------------------------------------------------------------

    def view_constraint(self, full: bool, then_actions: bool = True) -> ViewGrammar:
        """The grammar after ``<view>``: compact (or full) tokens, then actions or ``<eos>``."""
        return ViewGrammar(self, full=full, then_actions=then_actions)

    def full_codes(self, codes: torch.Tensor) -> torch.Tensor:
        """A full view's codes, flat, checked to be ``grid**2``."""
        codes = torch.as_tensor(codes).reshape(-1)
        if codes.numel() != self.n_tokens:
            raise UniviewVLAError(f"a full view has {self.n_tokens} codes, got {codes.numel()}")
        return codes


class ViewGrammar:
    """The allowed-token mask per generation step (a ``transformer.Constraint``).

    Compact: ``K`` VQ tokens (their positions come from the saliency head, as spatial
    inputs, not as tokens). Full: ``N`` VQ tokens. Then ``<act>`` and
    1..``max_action_tokens`` FAST tokens and ``<eos>`` (or ``<eos>`` right away for the
    world model). With ``full=None`` the grammar is the action part alone.
    """

    def __init__(self, layout: SequenceLayout, full: bool | None, then_actions: bool) -> None:
        self.layout = layout
        self.full = full
        self.then_actions = then_actions
        if full is None:
            self.view_len = 0
        else:
            self.view_len = layout.n_tokens if full else layout.k
        self.action_start = self.view_len + (1 if full is not None else 0)
        self.max_len = self.action_start + (layout.max_action_tokens + 1 if then_actions else 0)
        if full is not None and not then_actions:
            self.max_len = self.view_len + 1

    def __call__(self, step: int, tokens: torch.Tensor) -> torch.Tensor:
        """``(B, V)`` mask of tokens allowed at ``step`` after ``tokens`` ``(B, step)``."""
        lay, vocab = self.layout, self.layout.vocab
        mask = torch.zeros(tokens.shape[0], vocab.size, dtype=torch.bool)
        if step < self.view_len:
            start, stop = vocab.block("vq")
            mask[:, start:stop] = True
            return mask
        if step == self.view_len and self.full is not None:
            mask[:, lay.act if self.then_actions else vocab.eos] = True
            return mask
        a = step - self.action_start
        start, stop = vocab.block("act")
        if a < lay.max_action_tokens:
            mask[:, start:stop] = True
        if a >= 1:
            mask[:, vocab.eos] = True
        return mask

"""Policies that misbehave on purpose, for the runner's failure-mode tests.

Loaded by import path (``fake_policies:Raising``) in spawned worker processes.
"""

import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from occbench.policies.base import Needs

OPEN = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0])


class _Base:
    @dataclass(frozen=True)
    class Config:
        """Options.

        Attributes:
            at_step: the policy step at which it misbehaves.
            only_episode: misbehave only in this episode (-1: every episode).
        """

        at_step: int = 2
        only_episode: int = -1

    needs = Needs()

    def __init__(self, config=None):
        self.config = config or self.Config()
        self.t = 0
        self.episode = None

    def reset(self, task):
        self.t = 0
        self.episode = task.init_index
        self.view = task.view

    def bad(self):
        self.t += 1
        hit = self.t == self.config.at_step
        return hit and self.config.only_episode in (-1, self.episode)


class Raising(_Base):
    def act(self, obs):
        if self.bad():
            raise RuntimeError("boom")
        return OPEN


class ReturnsNaN(_Base):
    def act(self, obs):
        return np.full(7, np.nan) if self.bad() else OPEN


class WrongShape(_Base):
    def act(self, obs):
        return np.zeros(6) if self.bad() else OPEN


class Sleeps(_Base):
    def act(self, obs):
        if self.bad():
            time.sleep(30)
        return OPEN


class Dies(_Base):
    def act(self, obs):
        if self.bad():
            os._exit(3)
        return OPEN


class TooBig(_Base):
    def act(self, obs):
        return np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3.0])


class Explodes(_Base):
    needs = Needs(privileged=True)

    def act(self, obs):
        if self.bad():
            self.view.data.qvel[:] = 1e12  # privileged access abused: the physics blows up
        return OPEN


class Chunks(_Base):
    """Returns a chunk of 3 actions at a time."""

    def act(self, obs):
        return np.stack([OPEN] * 3)


class Minimal:
    """The least a third-party policy can be: reset and act, nothing declared."""

    def reset(self, task):
        self.task = task

    def act(self, observation):
        assert observation["agentview"].shape == (128, 128, 3)
        return OPEN


class FailsToStart:
    """A policy whose constructor raises."""

    def __init__(self):
        raise RuntimeError("no weights here")

    def reset(self, task):
        pass

    def act(self, observation):
        return OPEN


class ExitsInInit(FailsToStart):
    """A constructor that calls ``sys.exit(0)``."""

    def __init__(self):
        sys.exit(0)


class NeedsMissingCamera(_Base):
    """Asks for a camera no scene has."""

    needs = Needs(cameras=("agentview", "the_moon"))

    def act(self, observation):
        return OPEN


class NeedsADict(_Base):
    """Declares its needs as a dict instead of a Needs."""

    needs = {"cameras": ("agentview",)}

    def act(self, observation):
        return OPEN


class NeedsOneString(_Base):
    """Names its camera as a string, not a tuple of names."""

    needs = Needs(cameras="agentview")

    def act(self, observation):
        return OPEN


class UnsupportedRaises(_Base):
    """Its ``unsupported()`` raises instead of answering."""

    def unsupported(self, task):
        raise RuntimeError("cannot tell")

    def act(self, observation):
        return OPEN


not_a_class = print


class TellsItsPrompt(_Base):
    """Writes the instruction it was given (``task.problem.language``) into its episode."""

    def reset(self, task):
        super().reset(task)
        self.prompt = task.problem.language

    def act(self, obs):
        return OPEN

    def episode_extra(self):
        return {"prompt": self.prompt}

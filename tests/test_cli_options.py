"""Every command's options come from its config dataclass: one default, shown by ``--help``.

Also: one name per error class across the packages, and ``cli.main`` as the one place a
user-facing error becomes a line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
from pathlib import Path

import pytest

from occbench.cli import build_parser, main
from occbench.options import add_options, from_options

ROOT = Path(__file__).resolve().parent.parent


def _commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> dict:
    """``(command, subcommand...) -> parser`` for every leaf command of ``parser``."""
    found = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found.update(_commands(sub, (*prefix, name)) or {(*prefix, name): sub})
    return found


def _configs() -> dict[tuple[str, ...], type]:
    from occbench import catalog
    from occbench.collect.session import CollectConfig
    from occbench.demo import DemoConfig
    from occbench.eval.leaderboard import AddConfig, BuildConfig
    from occbench.eval.score import ScoreConfig
    from occbench.eval.verify import VerifyConfig
    from occbench.policies.registry import PoliciesConfig
    from occbench.policies.univiewvla.config import TrainConfig
    from occbench.replay.run import ReplayConfig
    from occbench.suite.calibrate import InitStatesConfig
    from occbench.suite.certify import CertifyConfig
    from occbench.suite.check import CheckConfig
    from occbench.view.command import ViewConfig

    return {
        ("check",): CheckConfig,
        ("tasks",): catalog.TasksConfig,
        ("init-states",): InitStatesConfig,
        ("certify",): CertifyConfig,
        ("policies",): PoliciesConfig,
        ("score",): ScoreConfig,
        ("leaderboard", "add"): AddConfig,
        ("leaderboard", "build"): BuildConfig,
        ("leaderboard", "verify"): VerifyConfig,
        ("collect",): CollectConfig,
        ("replay",): ReplayConfig,
        ("train",): TrainConfig,
        ("view",): ViewConfig,
        ("demo",): DemoConfig,
    }


def test_every_command_has_a_config_dataclass():
    assert set(_commands(build_parser())) == set(_configs())


def _fields_on_the_command_line(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.metadata.get("cli", True)]


@pytest.mark.parametrize("command", list(_configs()), ids=" ".join)
def test_each_option_is_a_field_of_the_command_s_config(command):
    """Every option of the command (bar -h) is one of its fields (replay: and CALVIN's)."""
    cls = _configs()[command]
    parser = _commands(build_parser())[command]
    dests = {a.dest for a in parser._actions if not isinstance(a, argparse._HelpAction)}
    fields = {f.name for f in _fields_on_the_command_line(cls)}
    if command == ("replay",):
        from occbench.calvin.cli import CalvinOptions

        fields |= {f.name for f in dataclasses.fields(CalvinOptions)}
    assert dests == fields


def _required_argv(cls: type) -> list[str]:
    """The least command line the config takes: its fields without defaults."""
    argv = []
    for f in _fields_on_the_command_line(cls):
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            value = "scene2_bowl" if f.name in ("task", "target", "policy", "targets") else "x"
            if f.name in ("policy", "stage"):
                value = {"policy": "scripted", "stage": "tokenizer"}[f.name]
            argv += [value] if f.metadata.get("positional") else [f.metadata.get(
                "flag", "--" + f.name.replace("_", "-")), value]  # fmt: skip
    return argv


@pytest.mark.parametrize(
    "command",
    [c for c in _configs() if c not in (("score",), ("collect",), ("replay",), ("train",))],
    ids=" ".join,
)
def test_the_parser_s_defaults_are_the_dataclass_defaults(command, tmp_path, monkeypatch):
    """Parsing no options gives the dataclass's own defaults, field by field."""
    monkeypatch.chdir(tmp_path)
    cls = _configs()[command]
    parsed = build_parser().parse_args([*command, *_required_argv(cls)])
    config = from_options(cls, parsed)
    for f in _fields_on_the_command_line(cls):
        if f.default is not dataclasses.MISSING:
            assert getattr(config, f.name) == f.default, f.name


@pytest.mark.parametrize("command", list(_commands(build_parser())), ids=" ".join)
def test_every_help_shows_every_default(command):
    parser = _commands(build_parser())[command]
    text = " ".join(parser.format_help().split())
    for action in parser._actions:
        default = action.default
        if action.help and default not in (None, False, "", [], (), argparse.SUPPRESS):
            assert "default" in parser.formatter_class("x")._get_help_string(action), action.dest
            assert str(default) in text, (action.dest, default)


def test_replay_s_calvin_options_default_to_their_dataclass():
    from occbench.calvin.cli import CalvinOptions

    parsed = build_parser().parse_args(["replay", "in", "--out", "out"])
    assert from_options(CalvinOptions, parsed) == CalvinOptions()
    parsed = build_parser().parse_args(["replay", "in", "--out", "o", "--calvin-env", "c"])
    assert from_options(CalvinOptions, parsed).calvin_env == Path("c")


def test_init_states_help_shows_the_library_count():
    from occbench.init_states import DEFAULT_COUNT

    text = " ".join(_commands(build_parser())[("init-states",)].format_help().split())
    assert f"init states per task. (default: {DEFAULT_COUNT})" in text


def test_certify_defaults_are_the_library_constants():
    from occbench.suite import certify, twins

    parsed = build_parser().parse_args(["certify"])
    assert (parsed.size, parsed.every) == (certify.SIZE, certify.EVERY) == (128, 4)
    sig = inspect.signature(certify.certify_task).parameters
    assert (sig["size"].default, sig["every"].default) == (certify.SIZE, certify.EVERY)
    sig = inspect.signature(twins.visible_check).parameters
    assert (sig["size"].default, sig["every"].default, sig["states"].default) == (
        certify.SIZE, certify.EVERY, twins.STATES)  # fmt: skip


def test_init_states_keeps_blanks_out_of_its_task_list():
    from occbench.suite.calibrate import InitStatesConfig

    parsed = build_parser().parse_args(["init-states", "--tasks", " a, b ,,c"])
    assert from_options(InitStatesConfig, parsed).tasks == ("a", "b", "c")


def test_the_step_timeout_is_declared_once():
    from occbench import protocol
    from occbench.eval.episode import run_episode
    from occbench.eval.runner import RunSettings
    from occbench.eval.score import ScoreConfig

    parsed = build_parser().parse_args(["score", "--policy", "noop"])
    assert parsed.step_timeout == protocol.STEP_TIMEOUT_S == 60.0
    assert RunSettings("noop").step_timeout == protocol.STEP_TIMEOUT_S
    assert inspect.signature(run_episode).parameters["step_timeout"].default == 60.0
    assert dataclasses.fields(ScoreConfig)[
        [f.name for f in dataclasses.fields(ScoreConfig)].index("step_timeout")
    ].default == protocol.STEP_TIMEOUT_S


def test_the_viewer_port_is_declared_once():
    from occbench import view
    from occbench.collect import live
    from occbench.collect.session import CollectConfig
    from occbench.collectors.web import WebDevice
    from occbench.view.page import ScenePage

    assert view.PORT == 8080
    parsed = build_parser().parse_args(["view", "scene2_bowl"])
    assert (parsed.port, parsed.host) == (view.PORT, view.HOST)
    parsed = build_parser().parse_args(["collect", "--task", "scene2_bowl", "--out", "x"])
    assert parsed.view_port == view.PORT
    assert {f.name: f.default for f in dataclasses.fields(CollectConfig)}["view_port"] == 8080
    assert (WebDevice.Config().port, WebDevice.Config().host) == (view.PORT, view.HOST)
    for fn in (live.open_view, live.ViserView.__init__, ScenePage.__init__):
        assert inspect.signature(fn).parameters["port"].default == view.PORT, fn


def test_leaderboard_subcommands_each_have_their_own_help():
    commands = _commands(build_parser())
    pages = {c: commands[("leaderboard", c)].format_help() for c in ("add", "build", "verify")}
    assert len(set(pages.values())) == 3
    assert "--replace" in pages["add"] and "--replace" not in pages["build"]
    assert "--seed" in pages["verify"] and "--seed" not in pages["add"]
    assert "(default: 5)" in " ".join(pages["verify"].split())


def test_leaderboard_build_takes_no_run_folder(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["leaderboard", "build", "some_run"])
    assert exc.value.code == 2 and "unrecognized arguments: some_run" in capsys.readouterr().err


def test_positional_tuple_fields_take_several_values():
    from occbench.suite.check import CheckConfig

    parser = argparse.ArgumentParser()
    add_options(parser, CheckConfig)
    assert from_options(CheckConfig, parser.parse_args(["a", "b"])).targets == ("a", "b")
    with pytest.raises(SystemExit):
        parser.parse_args([])  # at least one target


def _error_classes() -> dict[str, list[str]]:
    """Class name -> where, for every class deriving from an ``...Error`` or ``Exception``."""
    found: dict[str, list[str]] = {}
    for folder in ("occbench", "policies", "collectors"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(), filename=str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.ClassDef) and any(
                    ast.unparse(b).split(".")[-1].endswith(("Error", "Exception", "Errors"))
                    for b in node.bases
                ):
                    where = f"{path.relative_to(ROOT)}:{node.lineno}"
                    found.setdefault(node.name, []).append(where)
    return found


def test_one_name_per_error_class():
    classes = _error_classes()
    assert "ViewError" in classes and "OccbenchError" in classes  # the scan sees them
    twice = {name: where for name, where in classes.items() if len(where) > 1}
    assert twice == {}


SIGNALS = {"StepTimeout", "PolicyFailed", "PolicyUnavailable"}
"""Exceptions that are messages between occbench's own parts, never shown as errors."""


def test_every_error_class_lives_in_its_package_s_errors_py():
    outside = {
        name: where
        for name, where in _error_classes().items()
        if name not in SIGNALS and any(not w.split(":")[0].endswith("/errors.py") for w in where)
    }
    assert outside == {}


def test_the_old_homes_of_the_errors_still_name_them():
    """Moved into errors.py, each class is still reachable where it used to be defined."""
    from occbench import catalog, options
    from occbench.collectors import base
    from occbench.errors import OptionError, TaskNotFoundError
    from occbench.eval import runner
    from occbench.scene import cameras
    from occbench.scene.errors import CameraError

    assert (catalog.TaskNotFoundError, options.OptionError) == (TaskNotFoundError, OptionError)
    assert cameras.CameraError is CameraError
    assert runner.RunError.__module__ == "occbench.eval.errors"
    assert base.DeviceError.__module__ == "occbench.collectors.errors"


def _catches_that_print(path: Path) -> list[int]:
    """Lines of ``except`` handlers that print to stderr and return the bad-input status."""
    tree = ast.parse(path.read_text(), filename=str(path))
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ExceptHandler):
            body = "\n".join(ast.unparse(s) for s in node.body)
            if "sys.stderr" in body and ("return 2" in body or "EXIT_BAD_INPUT" in body):
                lines.append(node.lineno)
    return lines


def test_only_cli_main_turns_an_error_into_exit_2():
    """No command module catches its own errors and prints them (``python -m`` tools aside)."""
    own_main = {"occbench/libero/export.py", "occbench/libero/data.py"}  # their own `main`
    offenders = {
        str(p.relative_to(ROOT)): _catches_that_print(p)
        for folder in ("occbench", "policies", "collectors")
        for p in (ROOT / folder).rglob("*.py")
        if str(p.relative_to(ROOT)) not in own_main | {"occbench/cli.py"}
    }
    assert {k: v for k, v in offenders.items() if v} == {}


def test_calvin_errors_reach_cli_main(tmp_path, capsys):
    pytest.importorskip("pybullet")
    argv = ["replay", str(tmp_path / "split"), "--out", str(tmp_path / "out"), "--format", "calvin"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == "--format calvin needs --calvin-env PATH (your calvin_env checkout)\n"
    assert not (tmp_path / "out").exists()


def test_calvin_command_raises_instead_of_printing(tmp_path):
    pytest.importorskip("pybullet")
    from occbench.calvin.cli import command
    from occbench.calvin.errors import CalvinError

    args = build_parser().parse_args(
        ["replay", str(tmp_path), "--out", str(tmp_path / "o"), "--format", "calvin"]
    )
    with pytest.raises(CalvinError, match="needs --calvin-env"):
        command(args)


def test_view_errors_reach_cli_main_as_one_line(monkeypatch, capsys):
    from occbench.view import command

    def broken(*args, **kwargs):
        raise OSError("no such file: meta/episodes.jsonl")

    monkeypatch.setattr(command, "open_viewer", broken)
    assert main(["view", "scene2_bowl"]) == 2
    assert capsys.readouterr().err == "scene2_bowl: no such file: meta/episodes.jsonl\n"


def test_view_run_raises_a_view_error(tmp_path):
    from occbench.view.command import ViewConfig, run
    from occbench.view.page import ViewError

    with pytest.raises(ViewError, match="not a LeRobot dataset"):
        run(ViewConfig(str(tmp_path)))

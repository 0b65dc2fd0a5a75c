"""Terminal output that reads well in a log: no carriage-return redraws, no escape codes."""

import io
import os
import select

import numpy as np

from occbench.collect.live import StatusLine
from occbench.collect.recorder import StepInfo
from occbench.collectors.base import DeviceInput
from occbench.progress import LineWriter, is_terminal, tqdm
from occbench.protocol import WARMUP_ACTION


def test_a_bar_in_a_log_is_whole_lines():
    out = io.StringIO()
    with tqdm(total=30, desc="replay", unit="ep", file=out, mininterval=0) as bar:
        for i in range(30):
            bar.update(1)
            bar.set_postfix(ok=i)
    text = out.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert len(lines) > 10 and all(line.startswith("replay:") for line in lines)
    assert "30/30" in lines[-1] and "ok=29" in lines[-1]
    assert len(set(lines)) == len(lines)  # no line repeated


def _counts(text: str) -> list[int]:
    return [int(line.split("|")[2].split("/")[0]) for line in text.splitlines()]


def test_a_bar_in_a_log_writes_a_line_per_five_percent():
    out = io.StringIO()
    for _ in tqdm(range(1000), desc="fast", file=out):
        pass
    assert _counts(out.getvalue()) == list(range(0, 1001, 50))  # the start, each 5 %, the end


def test_a_bar_in_a_log_writes_its_steps_however_it_is_updated():
    out = io.StringIO()
    with tqdm(total=100, desc="jump", file=out) as bar:
        for n in (3, 4, 50, 1, 42):
            bar.update(n)
    assert _counts(out.getvalue()) == [0, 7, 57, 100]  # 3 and 58 are under 5 more than shown


def test_a_postfix_in_a_log_waits_for_the_next_line():
    out = io.StringIO()
    with tqdm(total=40, desc="score", unit="ep", file=out) as bar:
        for i in range(40):
            bar.update(1)
            bar.set_postfix(success=f"{i + 1}/{bar.n}")
    lines = out.getvalue().splitlines()
    # 40 updates, 40 postfixes: a line per 2 (with the postfix of the update before), and
    # the end again with its own postfix
    assert _counts(out.getvalue()) == [0, *range(2, 41, 2), 40]
    assert "success=40/40" in lines[-1] and "success=3/3" in lines[2]


def test_a_bar_of_no_known_total_in_a_log_writes_at_most_every_interval():
    out = io.StringIO()
    for _ in tqdm((i for i in range(1000)), desc="stream", file=out):
        pass
    lines = out.getvalue().splitlines()
    assert len(lines) == 2  # the start and the end: the loop took far less than 10 s
    assert "1000" in lines[-1]


def test_a_small_bar_in_a_log_writes_every_item():
    out = io.StringIO()
    for _ in tqdm(range(3), desc="few", file=out):
        pass
    assert _counts(out.getvalue()) == [0, 1, 2, 3]


def test_a_bar_that_does_not_stay_still_reports_its_end_in_a_log():
    out = io.StringIO()
    for _ in tqdm(range(7), desc="decode", file=out, leave=False):
        pass
    assert "7/7" in out.getvalue().splitlines()[-1]


def test_a_bar_on_a_terminal_is_tqdm_redrawing_in_place(monkeypatch):
    monkeypatch.setenv("TERM", "xterm")
    master, slave = os.openpty()
    with os.fdopen(slave, "w") as tty:
        assert is_terminal(tty)
        with tqdm(total=3, file=tty, mininterval=0) as bar:
            assert not isinstance(bar.fp, LineWriter)
            bar.update(3)
        tty.flush()
        data = ""
        while "3/3" not in data and select.select([master], [], [], 2.0)[0]:
            data += os.read(master, 65536).decode()
    os.close(master)
    assert "3/3" in data
    assert "|" in data.split("3/3")[0].split("\r")[-1]  # the final redraw after a carriage return


def test_status_line_in_a_log_is_plain_lines():
    out = io.StringIO()
    line = StatusLine(out, every=5, log_every=20)
    goals = {"(On akita_black_bowl_1 plate_1)": False}
    for n in range(1, 61):
        obs = {"agentview": np.zeros((4, 4, 3), np.uint8)}
        line.on_step(StepInfo(n, DeviceInput(WARMUP_ACTION), WARMUP_ACTION, obs, goals, 0, 10))
    line.status("kept as episode 0")
    line.close()
    text = out.getvalue()
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    assert [ln.split()[1] for ln in lines[:3]] == ["20", "40", "60"]
    assert lines[-1] == "kept as episode 0"

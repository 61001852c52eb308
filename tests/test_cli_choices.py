"""The command line lists and checks its choices, has shell completion and --version, and
long commands show progress (a bar on a terminal, plain lines otherwise)."""

from __future__ import annotations

import fcntl
import io
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from testbed import cli
from testbed.progress import Progress

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, COLUMNS="200", NO_COLOR="1")

# (arguments with a bad choice, the option, the allowed values the error must list)
BAD_CHOICES = [
    (["replay", "--thrust", "t.csv", "--duration", "1", "--out", "o.csv", "--plant", "lake"], "--plant",
     ["nominal", "field"]),
    (["replay", "--thrust", "t.csv", "--duration", "1", "--out", "o.csv", "--plant", "field",
      "--field-effects", "wind,rain"], "--field-effects", ["current", "wind", "thrusters"]),
    (["excite", "--out", "e.csv", "--kind", "chirp"], "--kind", ["multisine", "prbs"]),
    (["identify", "log.csv", "--options", "cubic"], "--options", ["quadratic", "thrust-gain"]),
    (["render", "run.mcap", "--camera", "side"], "--camera", ["overview", "top", "chase:VESSEL"]),
    (["sweep", "study.yaml", "--out", "o", "--scheduler", "ssh://x"], "--scheduler", ["local", "tcp://HOST:PORT"]),
    (["export", "run.mcap", "--format", "xlsx"], "--format", ["csv", "parquet", "mat"]),
    (["reproduce", "--only", "S1,S9", "--out", "o"], "--only", ["S1", "S6", "E2", "E6"]),
]


def _cli(*args, cwd=ROOT, timeout=300):
    """The CLI in a subprocess, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "testbed", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=ENV)


def _invoke(*args):
    """The CLI in this process (typer's test runner: no terminal, stdout and stderr apart)."""
    return CliRunner().invoke(cli.app, [str(a) for a in args], env={"COLUMNS": "200", "NO_COLOR": "1"})


def _flat(text: str) -> str:
    """Help/error text without the box drawing, on one line."""
    return " ".join(re.sub(r"[\u2500-\u257f]", " ", text).split())


@pytest.mark.parametrize("args,option,allowed", BAD_CHOICES, ids=[b[1] for b in BAD_CHOICES])
def test_an_unknown_choice_exits_2_listing_the_allowed_values(args, option, allowed, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = _invoke(*args)
    assert res.exit_code == 2, res.output
    err = _flat(res.stderr)
    assert f"Invalid value for '{option}'" in err, err
    for a in allowed:
        assert a in err, (a, err)
    assert not any(tmp_path.iterdir())         # nothing written


@pytest.mark.parametrize("command,option,choices", [
    ("replay", "--plant", "nominal|field"), ("excite", "--kind", "multisine|prbs"),
    ("export", "--format", "csv|parquet|mat")])
def test_help_lists_the_choices(command, option, choices):
    res = _invoke(command, "--help")
    assert res.exit_code == 0
    assert choices in _flat(res.stdout), res.stdout


def test_pattern_choices_still_accept_their_forms():
    assert cli._check_camera("chase:leader") == "chase:leader"
    assert cli._check_camera("top") == "top"
    for ok in (None, "", "local", "tcp://127.0.0.1:8786", "tls://scheduler.example:8786"):
        assert cli._check_scheduler(ok) == ok
    for bad in ("chase:", "chase", "front"):
        with pytest.raises(typer.BadParameter, match="allowed overview, top or chase:VESSEL"):
            cli._check_camera(bad)
    for bad in ("tcp://host", "tcp://:8786", "localhost:8786"):
        with pytest.raises(typer.BadParameter, match="allowed local or a Dask scheduler address"):
            cli._check_scheduler(bad)
    assert cli._comma_choices(cli.FIELD_EFFECT_CHOICES)("wind, current") == "wind, current"
    from testbed.reports.reproduce import E_TESTS, S_TESTS

    assert cli.TEST_MATRIX == S_TESTS + E_TESTS


def test_shell_completion_is_on():
    res = _invoke("--help")
    assert "--install-completion" in res.stdout and "--show-completion" in res.stdout
    script = Path(sys.executable).with_name("testbed")          # completion runs the console script

    def complete(words: str, cword: int) -> set[str]:
        env = dict(ENV, _TESTBED_COMPLETE="complete_bash", COMP_WORDS=words, COMP_CWORD=str(cword))
        res = subprocess.run([str(script)], cwd=ROOT, capture_output=True, text=True, env=env, timeout=120)
        return set(res.stdout.split())

    assert {"S1", "S3", "S6"} <= complete("testbed run S", 2)
    assert complete("testbed export run.mcap --format ", 4) == {"csv", "parquet", "mat"}
    assert complete("testbed render run.mcap --camera ", 4) == {"overview", "top", "chase:"}


def test_version_names_package_commit_and_libraries():
    res = _cli("--version")
    assert res.returncode == 0, res.stderr
    out = res.stdout
    assert out.startswith("roboat-testbed 0.1.0\n")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert f"git commit: {head}" in out
    for lib in ("mujoco 4.0.0", "casadi ", "osqp ", "highspy ", "numpy ", "foxglove-sdk "):
        assert lib in out, lib


def test_progress_plain_lines_and_bar():
    buf = io.StringIO()
    p = Progress("render", 100, unit="frame", min_fraction=0.25, stream=buf, force_tty=False)
    for k in range(1, 101):
        p.step(k, 100)
    p.close()
    assert buf.getvalue().splitlines() == [f"render [{k}/100]" for k in (25, 50, 75, 100)]
    buf = io.StringIO()
    with Progress("regress", 2, unit="run", stream=buf, force_tty=True) as p:
        p.step(1, 2, "S1: pass")
        p.step(2, 2, "S2: pass")
    out = buf.getvalue()
    assert "\r" in out and "regress" in out and "2/2" in out and "100%" in out


def _run_in_pty(args, timeout=600) -> tuple[int, str]:
    """Run the CLI with stdout and stderr on a pseudo terminal; (exit code, output)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 160, 0, 0))   # a 160-column terminal
    proc = subprocess.Popen([sys.executable, "-m", "testbed", *args], cwd=ROOT, stdin=subprocess.DEVNULL,
                            stdout=slave, stderr=slave, env=ENV)
    os.close(slave)
    chunks, deadline = [], time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            r, _, _ = select.select([master], [], [], 0.5)
            if r:
                try:
                    data = os.read(master, 65536)
                except OSError:
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
        rc = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
    return rc, b"".join(chunks).decode("utf-8", "replace")


def test_regress_shows_a_bar_on_a_terminal_and_lines_otherwise(tmp_path):
    rc, out = _run_in_pty(["regress", "--only", "S4", "--out", str(tmp_path / "tty")])
    assert rc == 0, out
    assert re.search(r"regress: +\d+%\|", out) and "1/1" in out, out
    res = _invoke("regress", "--only", "S4", "--out", tmp_path / "plain")
    assert res.exit_code == 0, res.output
    assert "regress [1/1] S4: pass" in res.stderr.splitlines()
    assert "\r" not in res.stderr

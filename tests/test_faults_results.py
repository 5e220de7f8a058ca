"""Faults of writing results: disk errors, interrupts, kills and concurrent runs.

Each fault is injected under ``tmp_path``, deterministically: a full disk through a
file size limit (``RLIMIT_FSIZE``, SIGXFSZ ignored, so writes fail with EFBIG) or a
small tmpfs where one can be mounted; Ctrl-C and SIGKILL sent by the process to
itself at a chosen point (a function wrapped in a child ``python -c``); a second run
while another process holds the lock. The tests assert the exit code, the one line
of the message, and what is at ``--out`` afterwards: the previous result byte for
byte, or nothing, never a torn file; and no litter beside it after the next run.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from support.paths import PROBLEMS

from sphere_ocp import cli, schema
from sphere_ocp.errors import SphereOcpError
from sphere_ocp.outputs import staging

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- helpers
def _env(**extra: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1", **extra}


def _child(script: str, *args: object, preexec=None, timeout: float = 300):
    """Run ``script`` (dedented) in a fresh Python with ``args`` as sys.argv[1:]."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(script), *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=_env(),
                          preexec_fn=preexec)  # fmt: skip


#: A child that runs the CLI on sys.argv[1:] after HOOK (Python code that may patch
#: the package), and exits with its status.
CLI_AFTER = """
import os, signal, sys
from pathlib import Path
HOOK
from sphere_ocp import cli
sys.exit(cli.main(sys.argv[1:]))
"""


def _cli_with(hook: str, *args: object, preexec=None):
    return _child(CLI_AFTER.replace("HOOK", textwrap.dedent(hook)), *args, preexec=preexec)


def _messages(stderr: str) -> list[str]:
    """The CLI's own lines (the log's WARNING lines, e.g. of --no-compile, left out)."""
    assert "Traceback" not in stderr, stderr
    return [ln for ln in stderr.splitlines() if ln.startswith("sphere-ocp:")]


def _snapshot(d: Path) -> dict[str, bytes]:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def _beside(d: Path) -> list[str]:
    """What is in the folder of ``d`` besides ``d`` (staging, old copies, lock files)."""
    return sorted(p.name for p in d.parent.iterdir() if p.name != d.name)


def _main(args: list[str]) -> int:
    """``cli.main``; a Ctrl-C that escapes it fails the test instead of stopping pytest."""
    try:
        return cli.main(args)
    except KeyboardInterrupt:
        pytest.fail("KeyboardInterrupt escaped the CLI")


def _paper(out: Path, duration: str = "0.2") -> list[str]:
    return ["paper", "--out", str(out), "--duration", duration, "--no-compile"]


def _export(out: Path) -> list[str]:
    return ["export-c", "--out", str(out), "--no-compile"]


@pytest.fixture(scope="module")
def paper_template(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper_template") / "p"
    assert cli.main(_paper(out)) == 0
    return out


@pytest.fixture
def paper_result(tmp_path, paper_template) -> Path:
    """A good paper result at tmp_path/p (0.2 s: 21 rows, six figures), a copy of one run."""
    out = tmp_path / "p"
    shutil.copytree(paper_template, out)
    return out


@pytest.fixture
def export_result(tmp_path) -> Path:
    """A good result of the cheapest command, export-c --no-compile, at tmp_path/e."""
    out = tmp_path / "e"
    assert cli.main(_export(out)) == 0
    return out


def _file_limit(nbytes: int):
    """preexec_fn: files may grow to ``nbytes``; a write past it fails with EFBIG."""

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return limit


# ---------------------------------------------------------------- 1. disk errors
@pytest.mark.parametrize(
    ("limit", "where"),
    [(8_000, "the CSV"), (30_000, "a figure (PIL)")],  # the CSV is 16 KB, a figure 50+ KB
    ids=["csv", "figure"],
)
@pytest.mark.slow
def test_a_disk_error_keeps_the_previous_result(paper_result, limit, where):
    before = _snapshot(paper_result)
    proc = _cli_with("", *_paper(paper_result, "0.3"), preexec=_file_limit(limit))
    assert proc.returncode == 1, proc.stderr
    (line,) = _messages(proc.stderr)
    assert line == (f"sphere-ocp: error: could not write {paper_result}: File too large; "
                    f"the previous result at {paper_result} is kept")  # fmt: skip
    assert ".staging-" not in line  # the staging directory is gone: it is not named
    assert _snapshot(paper_result) == before
    assert _beside(paper_result) == []  # no staging, no lock file


@pytest.mark.slow
def test_a_disk_error_on_a_new_directory_leaves_nothing(tmp_path):
    out = tmp_path / "new"
    proc = _cli_with("", *_paper(out), preexec=_file_limit(8_000))
    assert proc.returncode == 1, proc.stderr
    (line,) = _messages(proc.stderr)
    assert "could not write" in line and f"nothing was written to {out}" in line
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 2 MB tmpfs at tmp_path/fs, if this machine lets us mount one (root)."""
    where = tmp_path / "fs"
    where.mkdir()
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root and mount(8); the RLIMIT_FSIZE tests cover it")
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(where)],
                          capture_output=True, text=True)  # fmt: skip
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs ({proc.stderr.strip()}); RLIMIT_FSIZE covers it")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


@pytest.mark.slow
def test_a_full_disk_keeps_the_previous_result(small_tmpfs):
    out = small_tmpfs / "p"
    assert cli.main(_paper(out)) == 0
    before = _snapshot(out)
    free = shutil.disk_usage(small_tmpfs).free
    (small_tmpfs / "filler").write_bytes(b"\0" * (free - 40_000))  # room for the CSV only
    proc = _cli_with("", *_paper(out, "0.3"))
    assert proc.returncode == 1, proc.stderr
    (line,) = _messages(proc.stderr)
    assert "could not write" in line and "No space left on device" in line
    assert f"the previous result at {out} is kept" in line
    assert _snapshot(out) == before
    assert sorted(p.name for p in small_tmpfs.iterdir()) == ["filler", "p"]


@pytest.mark.slow
def test_a_disk_error_in_a_sweep_is_one_line_and_keeps_the_rows(tmp_path, monkeypatch, capsys):
    """The sweep's figure cannot be written: exit 1, one line; the table is intact and
    the same command finishes the job."""
    import sphere_ocp.outputs.sweep as sweep_out

    monkeypatch.setattr(points_mod(), "solve_point", toy_planner_point())
    real = sweep_out.requirements_figure

    def full(rows, axis, unit, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(sweep_out, "requirements_figure", full)
    out = tmp_path / "sw"
    args = ["sweep", str(_sweep_file(tmp_path)), "--out", str(out)]
    assert cli.main(args) == 1
    (line,) = _messages(capsys.readouterr().err)  # besides the progress lines
    assert line.startswith(f"sphere-ocp: error: could not write {out}: No space left on device")
    assert "the same command resumes" in line
    assert not list(out.glob(".*"))  # no temporary file of the figure is left
    monkeypatch.setattr(sweep_out, "requirements_figure", real)
    assert cli.main(args) == 0
    assert "0 computed, 2 already done" in capsys.readouterr().out
    assert (out / schema.SWEEP_REQUIREMENTS_PNG).is_file()


# ---------------------------------------------------------------- 2. Ctrl-C
@pytest.mark.slow
def test_ctrl_c_while_writing_keeps_the_previous_result(paper_result, monkeypatch, capsys):
    import sphere_ocp.outputs.paper as paper_out

    before = _snapshot(paper_result)
    real = paper_out.paper_figures

    def interrupted(run, out_dir):
        real(run, out_dir)  # the figures are written, then Ctrl-C
        raise KeyboardInterrupt

    monkeypatch.setattr(paper_out, "paper_figures", interrupted)
    assert _main(_paper(paper_result, "0.3")) == 130
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line == f"sphere-ocp: interrupted: the previous result at {paper_result} is kept"
    assert _snapshot(paper_result) == before
    assert _beside(paper_result) == []


def test_ctrl_c_on_a_new_directory_leaves_nothing(tmp_path, monkeypatch, capsys):
    import sphere_ocp.outputs.paper as paper_out

    def interrupted(run, out_dir):
        raise KeyboardInterrupt

    monkeypatch.setattr(paper_out, "paper_figures", interrupted)
    out = tmp_path / "p"
    assert _main(_paper(out)) == 130
    assert (
        capsys.readouterr().err.strip() == f"sphere-ocp: interrupted: nothing was written to {out}"
    )
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_real_sigint_while_writing_keeps_the_previous_result(paper_result):
    """SIGINT from the kernel, between two figures: exit 130, one line."""
    before = _snapshot(paper_result)
    hook = """
    import sphere_ocp.plots.figures as figures
    real, n = figures.save, []
    def save(fig, path, **kw):
        n.append(path)
        if len(n) == 3:
            os.kill(os.getpid(), signal.SIGINT)
        return real(fig, path, **kw)
    figures.save = save
    """
    proc = _cli_with(hook, *_paper(paper_result, "0.3"))
    assert proc.returncode == 130, proc.stderr
    assert _messages(proc.stderr) == [
        f"sphere-ocp: interrupted: the previous result at {paper_result} is kept"
    ]
    assert _snapshot(paper_result) == before
    assert _beside(paper_result) == []


@pytest.mark.slow
def test_sigint_during_the_swap_waits_for_the_swap(export_result):
    """Ctrl-C while the new result is being moved into place: the move finishes, then
    the interrupt; the new result is whole."""
    hook = """
    import sphere_ocp.outputs.staging as st
    real = st._move_into_place
    def move(work, target):
        os.kill(os.getpid(), signal.SIGINT)
        return real(work, target)
    st._move_into_place = move
    """
    (export_result / "stale.txt").write_text("from the previous run\n")
    proc = _cli_with(hook, *_export(export_result))
    assert proc.returncode == 130, proc.stderr
    assert _messages(proc.stderr) == [
        f"sphere-ocp: interrupted: the new result at {export_result} was written whole first"
    ]
    assert not (export_result / "stale.txt").exists()
    run = json.loads((export_result / schema.RUN_FILE).read_text())
    assert run["status"] == "complete"
    assert _beside(export_result) == []


def test_a_failed_computation_is_still_moved_into_place(paper_result, monkeypatch, capsys):
    """The other case: the computation fails, not the write (exit 1, marked failed)."""
    import sphere_ocp.outputs.paper as paper_out

    def figures(run, out_dir):
        raise SphereOcpError("the figures failed (injected)")

    monkeypatch.setattr(paper_out, "paper_figures", figures)
    assert cli.main(_paper(paper_result, "0.3")) == 1
    assert "injected" in capsys.readouterr().err
    run = json.loads((paper_result / schema.RUN_FILE).read_text())
    assert run["status"] == "failed" and "injected" in run["error"]
    summary = json.loads((paper_result / schema.SUMMARY_FILE).read_text())
    assert summary["success"] is False and summary["status"].endswith("(injected)")
    assert summary["duration_s"] == 0.3


SLOW_POINTS = """
import time
from support.sweep_toys import planner_toy_point

def slow_point(payload, point, warm):
    time.sleep(2.0)
    return planner_toy_point(payload, point, warm)
"""


@pytest.mark.slow
def test_ctrl_c_in_a_sweep_with_workers_is_one_line_and_it_resumes(tmp_path):
    """Ctrl-C from a terminal reaches the whole process group, workers included: the
    workers leave it to the parent, which stops them; one line; the rerun resumes."""
    import yaml

    (tmp_path / "slowpts.py").write_text(SLOW_POINTS)
    sweep_file = tmp_path / "sw.yaml"
    sweep_file.write_text(yaml.safe_dump({
        "name": "sw", "problem": str(PROBLEMS / "s_curve_sizing.yaml"),
        "axes": [{"name": "s_curve.speed", "values": [0.2, 0.3, 0.4]}],
        "discretisation": {"N": 40},
    }))  # fmt: skip
    out = tmp_path / "out"
    hook = """
    import slowpts
    import sphere_ocp.sweep.points as points
    points.solve_point = slowpts.slow_point
    """
    script = CLI_AFTER.replace("HOOK", textwrap.dedent(hook))
    env = _env(PYTHONPATH=os.pathsep.join(map(str, (ROOT, ROOT / "tests", tmp_path))))
    argv = [sys.executable, "-c", script, "sweep", str(sweep_file), "--out", str(out),
            "--workers", "2", "--no-compile"]  # fmt: skip
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)  # fmt: skip
    csv = out / schema.SWEEP_RESULTS_CSV
    deadline = time.monotonic() + 120
    while not (csv.is_file() and len(csv.read_text().splitlines()) >= 2):  # a header, a row
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no point finished"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C does
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert _messages(err) == [
        f"sphere-ocp: interrupted: the finished points are kept in {csv}; the same command "
        "resumes the sweep"
    ]
    done = len(csv.read_text().splitlines()) - 1
    assert 1 <= done < 3
    again = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"{3 - done} computed, {done} already done" in again.stdout


# ---------------------------------------------------------------- 3. kills and the swap
def test_the_swap_is_one_step_on_this_file_system(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "from_a").touch()
    (b / "from_b").touch()
    if not staging.exchange(a, b):
        pytest.skip("renameat2(RENAME_EXCHANGE) is not available here; the fallback is tested")
    assert [p.name for p in a.iterdir()] == ["from_b"]
    assert [p.name for p in b.iterdir()] == ["from_a"]


def _kill_at(module: str, name: str, *, after: bool) -> str:
    """A hook that SIGKILLs the child just before or just after ``module.name`` runs."""
    call = "r = real(*a, **k); os.kill(os.getpid(), signal.SIGKILL)" if after else (
        "os.kill(os.getpid(), signal.SIGKILL)")  # fmt: skip
    return f"""
    import {module} as m
    real = m.{name}
    def wrapped(*a, **k):
        {call}
    m.{name} = wrapped
    """


@pytest.mark.slow
def test_a_kill_while_writing_keeps_the_old_result_and_the_next_run_cleans_up(
    export_result,
):
    """SIGKILL with every file of the new result written, before it is moved into place."""
    before = _snapshot(export_result)
    hook = _kill_at("sphere_ocp.outputs.staging", "_write_run_file", after=False)
    proc = _cli_with(hook, *_export(export_result))
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert _snapshot(export_result) == before
    left = _beside(export_result)
    assert any(n.startswith(".e.staging-") for n in left), left
    assert cli.main(_export(export_result)) == 0  # removes what the killed run left
    assert _beside(export_result) == []


@pytest.mark.slow
def test_a_kill_right_after_the_swap_leaves_the_new_result_whole(export_result):
    (export_result / "stale.txt").write_text("from the previous run\n")
    proc = _cli_with(_kill_at("sphere_ocp.outputs.staging", "exchange", after=True),
                     *_export(export_result))  # fmt: skip
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert not (export_result / "stale.txt").exists()
    assert json.loads((export_result / schema.RUN_FILE).read_text())["status"] == "complete"
    left = _beside(export_result)
    assert any(n.startswith(".e.staging-") for n in left), left  # holding the old result
    assert cli.main(_export(export_result)) == 0
    assert _beside(export_result) == []


@pytest.mark.slow
def test_fallback_a_kill_between_the_two_renames_puts_the_old_result_back(
    export_result, monkeypatch, capsys
):
    """Without renameat2 the old result is renamed aside, then the new one into place;
    a kill between them leaves no --out; the next run puts the old one back."""
    before = _snapshot(export_result)
    hook = """
    import sphere_ocp.outputs.staging as st
    st.exchange = lambda a, b: False
    real = os.rename
    def rename(a, b):
        real(a, b)
        if Path(b).parent.name.startswith(".e.old-"):
            os.kill(os.getpid(), signal.SIGKILL)
    os.rename = rename
    """
    proc = _cli_with(hook, *_export(export_result))
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert not export_result.exists()
    assert any(n.startswith(".e.old-") for n in _beside(export_result))
    # a run that writes nothing: the old result is back, and nothing else is left
    import sphere_ocp.export_c as export_mod

    def boom(*args, **kwargs):
        raise SphereOcpError("injected failure before any file")

    monkeypatch.setattr(export_mod, "export_c", boom)
    assert cli.main(_export(export_result)) == 1
    assert _snapshot(export_result) == before
    assert _beside(export_result) == []


def test_fallback_replaces_the_result_whole(export_result, monkeypatch):
    monkeypatch.setattr(staging, "exchange", lambda a, b: False)
    (export_result / "stale.txt").write_text("from the previous run\n")
    assert cli.main(_export(export_result)) == 0
    assert not (export_result / "stale.txt").exists()
    assert (export_result / "sphere.h").is_file()
    assert _beside(export_result) == []


@pytest.mark.slow
def test_leftovers_of_another_target_are_not_touched(export_result, tmp_path):
    """Only NAME's own leftovers go: not those of a target whose name starts alike."""
    other = tmp_path / ".e.staging-.staging-abcdefgh"  # the staging of a target "e.staging-"
    other.mkdir()
    mine = tmp_path / ".e.staging-abcd1234"
    (mine / "e").mkdir(parents=True)
    assert cli.main(_export(export_result)) == 0
    assert other.is_dir() and not mine.exists()


def _fake_cc(directory: Path) -> Path:
    """A compiler that writes its process id and then hangs (answers --version)."""
    directory.mkdir(parents=True, exist_ok=True)
    script = directory / "slow-cc"
    script.write_text(
        '#!/bin/sh\ncase "$1" in --version) echo slow-cc 1.0; exit 0;; esac\n'
        f"echo $$ > {directory / 'cc.pid'}\nexec sleep 120\n"
    )
    script.chmod(0o755)
    return script


def _gone(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return True
    return "State:\tZ" in status  # killed, not reaped yet


COMPILE_ONE = """
import sys
import casadi as ca
from sphere_ocp.codegen import compile_function
x = ca.SX.sym("x", 3)
f = ca.Function(sys.argv[1], [x], [ca.sin(x) * ca.exp(x[0])], ["x"], ["y"])
compile_function(f)  # no fallback: an error if it fails
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
@pytest.mark.slow
def test_a_killed_compile_kills_its_compiler_and_the_next_compile_cleans_up(tmp_path):
    from sphere_ocp.codegen import compiler_available

    cache = tmp_path / "cache"
    cc = _fake_cc(tmp_path / "bin")
    child = subprocess.Popen([sys.executable, "-c", COMPILE_ONE, "killed_f"],
                             env=_env(SPHERE_OCP_CACHE=str(cache), CC=str(cc)),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    pid_file = tmp_path / "bin" / "cc.pid"
    try:
        deadline = time.monotonic() + 120
        while not pid_file.is_file() or not pid_file.read_text().strip():
            assert child.poll() is None, child.communicate()
            assert time.monotonic() < deadline, "the compiler never started"
            time.sleep(0.05)
        cc_pid = int(pid_file.read_text())
        child.send_signal(signal.SIGKILL)
        child.communicate()
        deadline = time.monotonic() + 30
        while not _gone(cc_pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _gone(cc_pid), "the compiler outlived the process that ran it"
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    temps = sorted(p.name for p in cache.iterdir() if p.name.startswith("."))
    assert any(n.endswith(".c") for n in temps), temps  # what SIGKILL left behind
    if not compiler_available():
        pytest.skip("no C compiler for the next compile")
    env = _env(SPHERE_OCP_CACHE=str(cache))
    proc = subprocess.run([sys.executable, "-c", COMPILE_ONE, "next_f"], capture_output=True,
                          text=True, env=env, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in cache.iterdir() if p.name.startswith(".")) == []


def test_stale_temps_of_a_held_lock_are_kept(tmp_path):
    """A compile in progress (its lock held) keeps its temporary files."""
    import fcntl

    from sphere_ocp.codegen.compile_run import remove_stale_temps

    (tmp_path / ".lib-abc.123-0badf00d.c").write_text("int x;")
    (tmp_path / ".dead-abc.456-0badf00d.so.tmp").write_bytes(b"\x7fELF")
    with open(tmp_path / "lib-abc.lock", "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        assert remove_stale_temps(tmp_path) == [".dead-abc.456-0badf00d.so.tmp"]
    assert remove_stale_temps(tmp_path) == [".lib-abc.123-0badf00d.c"]


# ---------------------------------------------------------------- 4. concurrent runs
HOLD = """
import sys
from sphere_ocp.outputs.lock import output_lock
with output_lock(sys.argv[1], "sweep"):
    print("held", flush=True)
    sys.stdin.read()
"""


@pytest.fixture
def holder():
    """Start a process that holds the lock of a target; yields a function doing that."""
    procs: list[subprocess.Popen] = []

    def hold(target: Path) -> subprocess.Popen:
        argv = [sys.executable, "-c", HOLD, str(target)]
        proc = subprocess.Popen(argv, env=_env(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                text=True)  # fmt: skip
        procs.append(proc)
        assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
        return proc

    yield hold
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()


def points_mod():
    from sphere_ocp.sweep import points

    return points


def toy_planner_point():
    from support.sweep_toys import planner_toy_point

    return planner_toy_point


def _sweep_file(tmp_path: Path) -> Path:
    import yaml

    data = {
        "name": "sw",
        "problem": str(PROBLEMS / "s_curve_sizing.yaml"),
        "motors": str(PROBLEMS / "motors.yaml"),
        "axes": [{"name": "s_curve.speed", "values": [0.2, 0.3]}],
        "discretisation": {"N": 40},
    }
    path = tmp_path / "inputs" / "sw.yaml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.slow
def test_a_second_sweep_on_the_same_out_is_refused_naming_the_holder(
    tmp_path, monkeypatch, capsys, holder
):
    monkeypatch.setattr(points_mod(), "solve_point", toy_planner_point())
    out = tmp_path / "runs" / "sw"
    args = ["sweep", str(_sweep_file(tmp_path)), "--out", str(out)]
    other = holder(out)
    assert cli.main(args) == 2
    (line,) = _messages(capsys.readouterr().err)
    assert str(out) in line and "--out" in line
    assert f"another sphere-ocp run (process {other.pid}, sphere-ocp sweep)" in line
    assert not out.exists()  # nothing was written, not even a header
    assert _beside(out) == [".sw.lock"]  # the holder's
    # the kernel releases the lock of a killed run
    other.kill()
    other.communicate()
    assert cli.main(args) == 0
    rows = (out / schema.SWEEP_RESULTS_CSV).read_text().splitlines()
    assert len(rows) == 3 and rows.count(rows[0]) == 1  # one header, two rows
    assert _beside(out) == []


@pytest.mark.slow
def test_two_sweeps_at_once_never_corrupt_the_table(tmp_path):
    """Two real sweeps started together: one runs, the other is refused (exit 2)."""
    sweep_file = _sweep_file(tmp_path)
    out = tmp_path / "sw"
    hook = """
    import time
    from support.sweep_toys import planner_toy_point
    import sphere_ocp.outputs.sweep as sweep_out
    import sphere_ocp.sweep.points as points
    points.solve_point = planner_toy_point
    real = sweep_out.write_sweep_outputs
    def slow(*a, **k):  # holds the lock a while, so that the two runs overlap
        time.sleep(3.0)
        return real(*a, **k)
    sweep_out.write_sweep_outputs = slow
    """
    script = CLI_AFTER.replace("HOOK", textwrap.dedent(hook))
    env = _env(PYTHONPATH=f"{ROOT}{os.pathsep}{ROOT / 'tests'}")
    argv = [sys.executable, "-c", script, "sweep", str(sweep_file), "--out", str(out)]
    procs = [subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]  # fmt: skip
    results = [(p.wait(timeout=300), *p.communicate()) for p in procs]
    codes = sorted(r[0] for r in results)
    assert codes in ([0, 2], [0, 0]), results  # [0, 0]: the second started after the first
    for code, _, err in results:
        if code == 2:
            assert "another sphere-ocp run (process" in err and "Traceback" not in err
    rows = (out / schema.SWEEP_RESULTS_CSV).read_text().splitlines()
    assert len(rows) == 3 and rows.count(rows[0]) == 1


@pytest.mark.slow
def test_a_second_paper_run_is_refused_and_the_result_kept(paper_result, capsys, holder):
    before = _snapshot(paper_result)
    other = holder(paper_result)
    assert cli.main(_paper(paper_result)) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert f"process {other.pid}" in line and str(paper_result) in line
    assert _snapshot(paper_result) == before
    assert not any(".staging-" in n for n in _beside(paper_result))


# ---------------------------------------------------------------- 8. --out checked first
def _no_work(monkeypatch) -> None:
    import sphere_ocp.analysis.sizing as sizing
    import sphere_ocp.outputs.animate as animate_out
    import sphere_ocp.sweep as sweep_pkg

    def work(*args, **kwargs):
        raise AssertionError("the work ran before --out was checked")

    monkeypatch.setattr(sweep_pkg, "run_sweep", work)
    monkeypatch.setattr(points_mod(), "solve_point", work)
    monkeypatch.setattr(sizing, "size_motors", work)
    monkeypatch.setattr(animate_out, "render_animation", work)


def _command(name: str, res: Path, out: Path, tmp_path: Path) -> list[str]:
    return {
        "sweep": ["sweep", str(_sweep_file(tmp_path)), "--out", str(out)],
        "size": ["size", str(res), "--motors", str(PROBLEMS / "motors.yaml"), "--out", str(out)],
        "animate": ["animate", str(res), "--out", str(out)],
    }[name]


@pytest.mark.parametrize("command", ["sweep", "size", "animate"])
@pytest.mark.parametrize("fault", ["a regular file", "under a regular file"])
def test_a_bad_out_exits_2_before_any_work(
    paper_result, tmp_path, monkeypatch, capsys, command, fault
):
    _no_work(monkeypatch)
    blocker = tmp_path / "taken.gif"
    blocker.write_text("keep me\n")
    out = blocker if fault == "a regular file" else blocker / "sub" / "a.gif"
    if command == "animate" and fault == "a regular file":
        out = tmp_path / "a_dir.gif"  # a file is replaced; a directory is not a file
        out.mkdir()
    assert cli.main(_command(command, paper_result, out, tmp_path)) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(out) in line and "--out" in line
    assert blocker.read_text() == "keep me\n"


def test_size_refuses_a_directory_that_is_not_a_result_unless_force(paper_result, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious\n")
    args = ["size", str(paper_result), "--motors", str(PROBLEMS / "motors.yaml"),
            "--out", str(mine), "--no-figures"]  # fmt: skip
    assert cli.main(args) == 2
    assert "--force" in capsys.readouterr().err
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    assert cli.main([*args, "--force"]) == 0
    assert sorted(p.name for p in mine.iterdir()) == [
        schema.RUN_FILE,
        "size_verdicts.csv",
        "size_verdicts.json",
    ]
    assert cli.main(args) == 0  # a sizing is a result now: it is replaced


def test_size_refuses_to_replace_the_result_it_reads(paper_result, capsys):
    before = _snapshot(paper_result)
    args = ["size", str(paper_result), "--motors", str(PROBLEMS / "motors.yaml")]
    for out in (paper_result, paper_result.parent):
        assert cli.main([*args, "--out", str(out), "--force"]) == 2
        assert "which it reads" in capsys.readouterr().err
    assert _snapshot(paper_result) == before


def test_animate_writes_its_file_whole(paper_result, tmp_path, monkeypatch, capsys):
    import sphere_ocp.outputs.animate as animate_out

    out = tmp_path / "a.gif"
    out.write_bytes(b"GIF89a previous")
    real = animate_out.render_animation

    def interrupted(traj, params, path, **kw):
        Path(path).write_bytes(b"GIF89a half")
        raise KeyboardInterrupt

    monkeypatch.setattr(animate_out, "render_animation", interrupted)
    assert _main(["animate", str(paper_result), "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip() == (
        f"sphere-ocp: interrupted: the previous file {out} is kept"
    )
    assert out.read_bytes() == b"GIF89a previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "p"]
    monkeypatch.setattr(animate_out, "render_animation", real)
    args = ["animate", str(paper_result), "--out", str(out), "--fps", "5", "--dpi", "30"]
    assert cli.main(args) == 0
    assert f"wrote {out}:" in capsys.readouterr().out
    assert out.read_bytes()[:6] == b"GIF89a" and out.stat().st_size > 1000
    assert (out.stat().st_mode & 0o777) == 0o666 & ~_umask()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "p"]


# ---------------------------------------------------------------- 14. a CSV cut short
def _cut(res: Path, keep: int) -> Path:
    csv = res / schema.PAPER_CSV
    lines = csv.read_text().splitlines(keepends=True)
    csv.write_text("".join(lines[: keep + 1]))  # the header and ``keep`` whole rows
    return csv


@pytest.mark.parametrize("command", ["report", "size", "animate"])
def test_a_csv_cut_at_a_row_boundary_exits_2(paper_result, tmp_path, capsys, command):
    csv = _cut(paper_result, 10)  # 10 of 21 rows
    out = tmp_path / "o"
    args = {
        "report": ["report", str(paper_result), "--out", str(out)],
        "size": ["size", str(paper_result), "--motors", str(PROBLEMS / "motors.yaml"), "--out",
                 str(out)],
        "animate": ["animate", str(paper_result), "--out", str(out / "a.gif")],
    }[command]  # fmt: skip
    assert cli.main(args) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str(csv) in line and "cut short" in line
    assert "holds 10 rows up to t = 0.09 s" in line and "21 rows" in line
    assert not out.exists()


def test_a_solution_csv_cut_short_is_refused(tmp_path):
    """A solve's summary records its final time (its last row), not a sample count."""
    import numpy as np

    from sphere_ocp.errors import ConfigError
    from sphere_ocp.results import check_complete

    t = np.arange(0, 501) / 100.0
    summary = {"success": True, "final_time_s": 10.0}
    with pytest.raises(ConfigError, match=r"holds 501 rows up to t = 5 s.*t = 10 s.*cut short"):
        check_complete(tmp_path / schema.SOLUTION_CSV, {"t": t}, summary)
    full = np.append(np.arange(0, 1000) / 100.0, 10.0)
    check_complete(tmp_path / schema.SOLUTION_CSV, {"t": full}, summary)
    check_complete(tmp_path / schema.SOLUTION_CSV, {"t": t}, {})  # nothing to compare


# ---------------------------------------------------------------- 17, 18. small
def test_export_c_with_a_failing_compiler_names_out(tmp_path, monkeypatch, capsys):
    cc = tmp_path / "bin" / "bad-cc"
    cc.parent.mkdir()
    cc.write_text("#!/bin/sh\necho 'bad-cc: cannot compile' >&2\nexit 1\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    out = tmp_path / "c"
    assert cli.main(["export-c", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"building the C export in {out} failed" in err and "cannot compile" in err
    assert ".staging-" not in err
    assert json.loads((out / schema.RUN_FILE).read_text())["status"] == "failed"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@pytest.mark.parametrize("mask", [0o022, 0o027], ids=["umask 022", "umask 027"])
@pytest.mark.slow
def test_report_html_has_the_mode_of_every_other_output(paper_result, mask):
    old = os.umask(mask)
    try:
        assert cli.main(["report", str(paper_result), "--out", str(paper_result)]) == 0
        assert cli.main(_export(paper_result.parent / "e")) == 0
    finally:
        os.umask(old)
    report = paper_result / schema.REPORT_FILE
    csv = paper_result.parent / "e" / "sphere.h"
    assert (report.stat().st_mode & 0o777) == 0o666 & ~mask == (csv.stat().st_mode & 0o777)

"""The transcriptions by name: every name the problem file allows is registered, a
problem builds the one it names, and IPOPT runs through the entry of the built one."""

from __future__ import annotations

import pytest
from support.paths import PROBLEMS

from sphere_ocp.ocp.problem.ocp_problem import load_problem
from sphere_ocp.ocp.problem.sections import TRANSCRIPTIONS as NAMES
from sphere_ocp.ocp.transcriptions import registry
from sphere_ocp.ocp.transcriptions.lifted import Transcription


def test_every_name_is_registered():
    assert tuple(registry.TRANSCRIPTIONS) == NAMES
    for name, kind in registry.TRANSCRIPTIONS.items():
        assert kind.name == name and issubclass(kind.build, Transcription)


@pytest.mark.parametrize("name", NAMES)
def test_a_problem_builds_and_runs_the_transcription_it_names(monkeypatch, name):
    pb = load_problem(PROBLEMS / "s_curve_tracking.yaml").with_N(4)
    pb = pb.with_solver(transcription=name)
    tr = registry.make_transcription(pb)
    assert type(tr) is registry.TRANSCRIPTIONS[name].build
    calls = []
    kind = registry.TRANSCRIPTIONS[name]
    monkeypatch.setitem(registry.TRANSCRIPTIONS, name,
                        registry.TranscriptionKind(name, kind.build,
                                                   lambda *a: calls.append(a) or {}))  # fmt: skip
    assert registry.run_ipopt(tr, tr.lbx, {}) == {} and calls[0][0] is tr


def test_an_unregistered_transcription_is_refused():
    class Other(Transcription):
        pass

    tr = Other.__new__(Other)
    with pytest.raises(TypeError, match="Other is not a registered transcription"):
        registry.run_ipopt(tr, None, {})  # type: ignore[arg-type]

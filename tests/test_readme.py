"""The README's library example runs as written (the long runs it starts are checked, not run:
their own tests run them)."""

from __future__ import annotations

import inspect
import re

import vacts_design
from tests.support import ROOT


def _library_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## As a library") :]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README: no python block under 'As a library'"
    return match.group(1)


def test_the_library_example_runs(monkeypatch):
    calls: dict[str, tuple] = {}

    def checked(name, load):
        real = getattr(vacts_design, name)

        def stand_in(path, **kw):
            inspect.signature(real).bind(path, **kw)  # the call is valid for the real function
            load(ROOT / path)  # and its study file loads
            calls[name] = (path, kw)
            return ROOT / "results" / "not-run"

        return stand_in

    from vacts_design.optimize.spec import load_optimization
    from vacts_design.study.spec import load_study

    monkeypatch.setattr(vacts_design, "run_study", checked("run_study", load_study))
    monkeypatch.setattr(
        vacts_design, "run_optimization", checked("run_optimization", load_optimization)
    )
    monkeypatch.chdir(ROOT)
    namespace: dict = {}
    exec(compile(_library_example(), "README.md", "exec"), namespace)
    assert set(calls) == {"run_study", "run_optimization"}
    assert namespace["res"].capacity_margin.shape == (10,)
    assert namespace["res"].tension.hi.shape == (10, 3)


def test_every_public_name_the_readme_lists_exists():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    para = text[text.index("The top-level names") :].split("are the\npublic API")[0]
    names = re.findall(r"`([A-Za-z_]+)`", para)
    assert len(names) >= 10
    for name in names:
        assert name in vacts_design.__all__, name
        assert getattr(vacts_design, name) is not None


def test_the_vacts_point_example_is_what_the_command_prints(capsys, monkeypatch):
    """The README's `$ vacts point ...` block, line for line (the time it took aside)."""
    from vacts_design.cli import main

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"```\n\$ vacts point (\S+)\n(.*?)```", text, re.S)
    assert block, "README: no '$ vacts point' example"
    monkeypatch.chdir(ROOT)  # the example names the config relative to the repository
    assert main(["point", block.group(1)]) == 0
    printed = capsys.readouterr().out.rstrip("\n").splitlines()
    assert re.fullmatch(r"\(\d+ ms\)", printed[-1])
    assert printed[:-2] == block.group(2).rstrip("\n").splitlines()

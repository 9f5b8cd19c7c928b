"""The text of the command lines: every argument has help, progress goes to terminals only.

Every command's parser is taken as its ``main`` builds it: ``argparse``'s
``parse_known_args`` is replaced for the call by one that stops the command
and hands back the parser, so nothing of the command runs.
"""

import argparse
import importlib
import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "ros2_ws" / "src"


def _command_modules() -> list[str]:
    """Every module of scripts/, studies/ and the packages that builds an ArgumentParser."""
    found = []
    for f in sorted((ROOT / "scripts").glob("*.py")):
        if "ArgumentParser(" in f.read_text():
            found.append(f.stem)
    for f in sorted((ROOT / "studies").rglob("*.py")):
        if "test" not in f.relative_to(ROOT).parts and "ArgumentParser(" in f.read_text():
            found.append(".".join(f.relative_to(ROOT).with_suffix("").parts))
    for pkg in sorted(p.parent for p in SRC.glob("*/package.xml")):
        for f in sorted((pkg / pkg.name).rglob("*.py")):
            if "ArgumentParser(" in f.read_text():
                found.append(".".join(f.relative_to(pkg).with_suffix("").parts))
    return found


class _Parsed(Exception):
    """Raised instead of parsing: carries the parser the command built."""


def _parser_of(module_name: str, monkeypatch) -> argparse.ArgumentParser:
    monkeypatch.syspath_prepend(str(ROOT / "scripts"))
    monkeypatch.syspath_prepend(str(ROOT))
    module = importlib.import_module(module_name)

    def stop(self, args=None, namespace=None):
        raise _Parsed(self)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_known_args", stop)
    with pytest.raises(_Parsed) as got:
        module.main([])
    return got.value.args[0]


def arguments_without_help(parser: argparse.ArgumentParser, where: str = "") -> list[str]:
    """``"[verb ]--option"`` of every argument (and sub-command) whose help is empty or hidden."""
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        if isinstance(action, argparse._SubParsersAction):
            helps = {choice.dest: choice.help for choice in action._choices_actions}
            for name, sub in action.choices.items():
                if not helps.get(name) or helps[name] == argparse.SUPPRESS:
                    missing.append(f"{where}{name} (the sub-command)")
                missing += arguments_without_help(sub, f"{where}{name} ")
            continue
        if not (action.help or "").strip() or action.help == argparse.SUPPRESS:
            missing.append(where + ("/".join(action.option_strings) or action.dest))
    return missing


def test_the_help_walker_finds_an_argument_without_help():
    p = argparse.ArgumentParser()
    p.add_argument("--fine", help="has help")
    p.add_argument("--bare")
    verbs = p.add_subparsers()
    v = verbs.add_parser("go", help="a verb")
    v.add_argument("target")
    v.add_argument("--hidden", help=argparse.SUPPRESS)
    assert arguments_without_help(p) == ["--bare", "go target", "go --hidden"]


def test_every_command_is_found():
    mods = _command_modules()
    for expected in ("simulate", "reproduce_paper", "ftc_tools.param_client", "ftc_tools.analyze_bag",
                     "ftc_tools.play_cli", "ftc_tools.launcher", "studies.robustness", "studies.timing_study",
                     "studies.bench.run"):
        assert expected in mods, f"{expected} not found among {mods}"


@pytest.mark.parametrize("module_name", _command_modules())
def test_every_argument_of_every_command_has_help(module_name, monkeypatch):
    parser = _parser_of(module_name, monkeypatch)
    missing = arguments_without_help(parser)
    assert not missing, f"{module_name}: these arguments have no help text: {', '.join(missing)}"


def test_analyze_bag_help_names_the_controller_replay():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "analyze_bag.py"), "--help"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    for option in ("--replay-controller", "--params", "--set", "--replay-out", "--no-figures"):
        assert option in proc.stdout, f"analyze_bag.py --help does not mention {option}"


# --- progress -----------------------------------------------------------------------------------

class _Terminal(io.StringIO):
    """A text stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def test_progress_draws_a_bar_on_a_terminal_and_nothing_elsewhere():
    from ftc_tools.progress import bar, step_reporter

    tty, log = _Terminal(), io.StringIO()
    for stream in (tty, log):
        report = step_reporter("sim", stream=stream)
        for k in range(0, 101, 10):
            report(k, 100)
        with bar(3, "runs", unit="run", stream=stream) as b:
            b.update(3)
    assert "sim" in tty.getvalue() and "runs" in tty.getvalue() and "\r" in tty.getvalue()
    assert log.getvalue() == ""


def test_a_study_written_to_a_file_has_no_carriage_returns(tmp_path):
    out = tmp_path / "robustness.log"
    env = dict(os.environ)
    with out.open("w") as f:
        proc = subprocess.run([sys.executable, "-m", "studies.robustness", "--runs", "2", "--duration", "0.02",
                               "--controllers", "robust_1khz,pd"],
                              cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, env=env, timeout=300)
    text = out.read_text()
    assert proc.returncode == 0, text[-2000:]
    assert "NPFTCSC robust_1khz" in text and "computed-torque PD" in text, text[-2000:]
    assert "\r" not in text, f"carriage returns in a log: {text[:500]!r}"

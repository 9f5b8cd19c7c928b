"""One pinned dependency list: requirements.txt pins exactly, docker/Dockerfile installs the same versions."""

import re
import shlex
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
REQUIREMENTS = ROOT / "requirements.txt"
DOCKERFILE = ROOT / "docker" / "Dockerfile"

# PEP 508 name, optional extras, "==" and a PEP 440 version; nothing else on the line
_PIN_RE = re.compile(r"^(?P<name>[A-Za-z0-9](?:[A-Za-z0-9._-]*[A-Za-z0-9])?)(?:\[(?P<extras>[A-Za-z0-9._,-]+)\])?"
                     r"==(?P<version>[0-9][A-Za-z0-9.+!_-]*)$")
# pip options that take a value (the next token)
_PIP_VALUE_OPTIONS = {"-r", "--requirement", "-c", "--constraint", "-i", "--index-url", "--extra-index-url",
                      "-f", "--find-links", "-t", "--target", "--prefix", "--root", "--platform",
                      "--python-version", "--implementation", "--abi", "--progress-bar", "--src", "-e",
                      "--editable", "--trusted-host", "--cache-dir", "--log", "--timeout", "--retries"}
# provided by apt in the image (shared/spec/system.md: ROS 2 Jazzy; colcon from apt there)
_FROM_APT = re.compile(r"^(ros-jazzy-.*|colcon-common-extensions)$")


def _norm(name: str) -> str:
    """PEP 503 normalised project name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirement_lines() -> list[str]:
    lines = []
    for raw in REQUIREMENTS.read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if line:
            lines.append(line)
    return lines


def pins() -> dict[str, str]:
    out = {}
    for line in requirement_lines():
        m = _PIN_RE.match(line)
        assert m, line
        out[_norm(m["name"])] = m["version"]
    return out


def dockerfile_instructions() -> list[tuple[str, str]]:
    """``(INSTRUCTION, arguments)`` with line continuations joined and comments dropped."""
    out, buf = [], ""
    for raw in DOCKERFILE.read_text().splitlines():
        stripped = raw.strip()
        if not buf and (not stripped or stripped.startswith("#")):
            continue
        if buf and stripped.startswith("#"):  # comment lines inside a continued instruction
            continue
        if stripped.endswith("\\"):
            buf += stripped[:-1] + " "
            continue
        buf += stripped
        word, _, rest = buf.partition(" ")
        out.append((word.upper(), rest.strip()))
        buf = ""
    assert not buf, "Dockerfile ends inside a continued line"
    return out


def pip_installs() -> list[list[str]]:
    """The argument lists of every ``pip install`` in a RUN instruction."""
    installs = []
    for word, rest in dockerfile_instructions():
        if word != "RUN":
            continue
        for command in re.split(r"&&|\|\||;", rest):
            tokens = shlex.split(command)
            while tokens and re.match(r"^[A-Za-z_][A-Za-z0-9_]*=", tokens[0]):  # VAR=value prefixes
                tokens = tokens[1:]
            if tokens[:1] and re.search(r"(^|/)pip3?$", tokens[0]):
                args = tokens[1:]
            elif len(tokens) >= 3 and re.search(r"(^|/)python3?(\.\d+)?$", tokens[0]) and tokens[1:3] == ["-m", "pip"]:
                args = tokens[3:]
            else:
                continue
            if args[:1] == ["install"]:
                installs.append(args[1:])
    return installs


def pip_specs(args: list[str]) -> tuple[list[str], list[str]]:
    """``(package specs, options)`` of one pip install argument list."""
    specs, options = [], []
    it = iter(args)
    for tok in it:
        if tok.startswith("-"):
            options.append(tok)
            if tok in _PIP_VALUE_OPTIONS:
                options.append(next(it, ""))
        else:
            specs.append(tok)
    return specs, options


def test_every_requirement_is_an_exact_pin():
    lines = requirement_lines()
    assert lines, "requirements.txt is empty"
    for line in lines:
        assert _PIN_RE.match(line), f"requirements.txt: {line!r} is not an exact 'name==version' pin"
    names = [_norm(_PIN_RE.match(line)["name"]) for line in lines]
    assert len(names) == len(set(names)), f"requirements.txt names a project twice: {names}"


def test_pin_parser_rejects_loose_specifiers():
    for bad in ("numpy", "numpy>=2", "numpy==2.*,<3", "numpy ~= 2.4", "numpy==2.4.6; python_version<'3.12'",
                "-r other.txt", "git+https://example.org/x.git", "numpy===2.4.6"):
        assert not _PIN_RE.match(bad), bad


def test_dockerfile_installs_the_pinned_versions_of_every_non_ros_requirement():
    want = {name: v for name, v in pins().items() if not _FROM_APT.match(name)}
    installs = pip_installs()
    assert installs, "docker/Dockerfile has no pip install"
    got: dict[str, str] = {}
    for args in installs:
        specs, options = pip_specs(args)
        assert not {"-r", "--requirement", "-e", "--editable"} & set(options), \
            f"docker/Dockerfile: name the pinned versions instead of {options}"
        for spec in specs:
            m = _PIN_RE.match(spec)
            assert m, f"docker/Dockerfile: pip install {spec!r} is not an exact pin"
            name = _norm(m["name"])
            assert name in want, f"docker/Dockerfile installs {name}, which requirements.txt does not pin " \
                                 "(or which comes from apt)"
            assert m["version"] == want[name], \
                f"docker/Dockerfile: {name}=={m['version']} but requirements.txt pins {want[name]}"
            got[name] = m["version"]
    missing = sorted(set(want) - set(got))
    assert not missing, f"docker/Dockerfile does not install {missing} (pinned in requirements.txt)"


def test_dockerfile_takes_ros_and_colcon_from_apt_on_jazzy():
    instr = dockerfile_instructions()
    froms = [rest for word, rest in instr if word == "FROM"]
    assert froms and froms[0].split()[0] == "ros:jazzy-ros-base"
    runs = " ".join(rest for word, rest in instr if word == "RUN")
    apt = [c for c in re.split(r"&&|;", runs) if "apt-get install" in c]
    assert apt, "no apt-get install"
    apt_pkgs = {t for c in apt for t in shlex.split(c) if not t.startswith("-")}
    assert "ros-jazzy-common-interfaces" in apt_pkgs and "python3-colcon-common-extensions" in apt_pkgs
    assert "colcon build" in runs


def test_dockerfile_environment_and_default_command():
    instr = dockerfile_instructions()
    env = " ".join(rest for word, rest in instr if word == "ENV")
    assert re.search(r"\bFTC_NO_VENV=1\b", env)
    assert re.search(r"\bROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST\b", env)
    cmds = [rest for word, rest in instr if word == "CMD"]
    assert cmds and "scripts/start_system.py" in cmds[-1] and cmds[-1].lstrip().startswith("[")
    entry = [rest for word, rest in instr if word == "ENTRYPOINT"]
    assert entry and (ROOT / "docker" / "entrypoint.sh").exists()


@pytest.mark.parametrize("text,expected", [
    ("RUN python3 -m pip install --ignore-installed numpy==2.4.6 \\\n      pyyaml==6.0.4\n",
     [["--ignore-installed", "numpy==2.4.6", "pyyaml==6.0.4"]]),
    ("RUN apt-get update && pip3 install -q mcap==1.6.0; echo done\n", [["-q", "mcap==1.6.0"]]),
    ("RUN echo pip install x\n", []),
])
def test_pip_install_parser(tmp_path, monkeypatch, text, expected):
    f = tmp_path / "Dockerfile"
    f.write_text("FROM scratch\n# comment\n" + text)
    monkeypatch.setattr(sys.modules[__name__], "DOCKERFILE", f)
    assert pip_installs() == expected

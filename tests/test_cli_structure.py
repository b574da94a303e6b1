"""The command line's structure: libraries name their own arguments, studio shows the flags,
one plant resolver, one method table, help text for users."""

import ast
import pickle
import re
import subprocess
import sys
from pathlib import Path

import pytest

from periodic import InvalidArgumentError
from studio.cli import FLAGS, _build_parser, main

ROOT = Path(__file__).resolve().parents[1]
LIBRARIES = ("periodic", "plants", "lmi", "robustness")
COMMANDS = ("analyze", "design", "sweep", "bound", "identify", "bo105", "demo")


def _error_arguments(path: Path):
    """(line, first argument) of every ``InvalidArgumentError("...", ...)`` with a literal name."""
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) == "InvalidArgumentError":
            if node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
                yield node.lineno, node.args[0].value


def test_library_errors_name_no_command_line_flag():
    """Only studio/ knows flags (DESIGN.md): no library error names one, nor tells the user to pass one."""
    found = []
    for pkg in LIBRARIES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            for line, name in _error_arguments(path):
                if name.startswith("-") or name in ("PLANT", "DATA.npz", "METHOD"):
                    found.append(f"{path.relative_to(ROOT)}:{line}: {name!r}")
            text = path.read_text()
            for m in re.finditer(r"InvalidArgumentError\([^)]*?(--[a-z][a-z-]+)", text, flags=re.S):
                found.append(f"{path.relative_to(ROOT)}: message mentions {m.group(1)}")
    assert not found, "library errors naming flags:\n" + "\n".join(found)


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["sweep", "mathieu", "--grid", "q=0:1:2", "--workers", "0"], "--workers"),
        (["sweep", "mathieu", "--grid", "q=0:1:2", "--chunk-size", "0"], "--chunk-size"),
        (["sweep", "mathieu", "--grid", "q=0:1:2", "--atol", "-1"], "--atol"),
        (["sweep", "mathieu", "--grid", "q=0:1:2", "--param", "q=1", "--open-loop"], "--param"),
        (["sweep", "mathieu", "--grid", "q=0:1:2", "--grid", "q=0:1:2", "--open-loop"], "--grid"),
        (["bound", "rotor-blade", "--rho0", "0"], "--rho0"),
        (["sweep", "nomodule_xyz:f", "--grid", "q=0:1:2"], "PLANT"),
    ],
)
def test_library_argument_names_become_flags_in_error_lines(tmp_path, capsys, argv, flag):
    code = main([*argv, "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1 and lines[0].startswith(f"error: {flag}:"), err


def test_flag_table_names_real_flags():
    parser = _build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(FLAGS) <= set(sub.choices) and set(COMMANDS) == set(sub.choices)
    for command, table in FLAGS.items():
        p = sub.choices[command]
        flags = {s for a in p._actions for s in a.option_strings} | {a.metavar for a in p._actions if not a.option_strings}
        for argument, flag in table.items():
            assert flag in flags, f"{command}: {argument} -> {flag} is not a flag of the sub-command"


def _help(*argv) -> str:
    exe = Path(sys.executable).with_name("pstudio")
    res = subprocess.run([str(exe), *argv, "--help"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return res.stdout


@pytest.mark.parametrize("command", [(), *((c,) for c in COMMANDS)])
def test_help_reads_without_internal_words(command):
    text = _help(*command)
    assert "seed" not in text.lower()
    assert not re.search(r"\b(periodic|plants|robustness|studio|lmi)\.[a-z_]", text), text
    if command == ("design",):
        from studio.commands.design import METHODS

        for name in METHODS:
            assert re.search(rf"^\s+{re.escape(name)}\s", text, flags=re.M), name


def test_one_method_table():
    """Every method, its options and its parameter ranges in one table; the LMI options are lmi's own."""
    from studio.commands.design import DESIGN_OPTIONS, METHODS
    from studio.methods.lmi_methods import LMI_METHODS

    assert list(METHODS) == ["riccati", "h2-output", "pof", "lmi", "lmi-lifted", "pof-lmi", "robust-lmi", "hinf", "h2-hinf", "hinf-output"]
    for name, options in LMI_METHODS.items():
        assert METHODS[name].lmi and (set(options) - {"vertices"}) <= METHODS[name].options
    assert "vertices" not in DESIGN_OPTIONS and DESIGN_OPTIONS == frozenset().union(*(m.options for m in METHODS.values()))
    assert [m for m in METHODS if METHODS[m].ranges] == ["pof-lmi", "robust-lmi"]


def test_one_plant_resolver_and_picklable_references():
    """plants.loader resolves names and module:function for the command line and for sweep workers."""
    import plants.loader as loader
    import robustness.sweep as sweep
    import studio.plant_loader as plant_loader
    from plants import mathieu
    from robustness.sweep import SweepSpec

    assert loader.resolve("mathieu") is loader.resolve("plants.mathieu:system") is mathieu.system
    assert loader.reference_of(mathieu.system) == "plants.mathieu:system" == plant_loader.plant_reference("mathieu")
    assert sweep.resolve is loader.resolve and not hasattr(plant_loader, "importlib")
    for bad, fragment in [("nomodule_xyz:f", "cannot import"), ("plants.mathieu:nope", "no callable"), ("nope", "unknown")]:
        with pytest.raises(InvalidArgumentError, match=fragment) as err:
            loader.resolve(bad)
        assert err.value.argument == "reference"
    spec = SweepSpec("plants.mathieu:system", ("q",), None, fixed=(("damping", 0.0),))
    again = pickle.loads(pickle.dumps(spec))
    assert again.key() == spec.key() and again.open_loop

"""The command line: version, devices, eval, and bad input → message on stderr, exit 2."""

import subprocess
import sys
from pathlib import Path

import pytest

from brdfgen import __version__
from brdfgen.cli import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test01_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"brdfgen {__version__}"


def test02_devices(capsys):
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "* 0:0" in out and "Portable Computing Language" in out


def test03_eval_example(capsys):
    assert main(["eval", str(EXAMPLES / "scene.toml"), "--material", "brushed_gold",
                 "--theta-i", "30", "--theta-o", "30", "--phi-o", "180"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if not ln.startswith("#")]
    vals = [float(x) for x in lines[0].split()]
    assert vals[:4] == [30.0, 0.0, 30.0, 180.0] and all(v > 0 for v in vals[4:])


def _scene(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("args,needle", [
    (["eval", "{scene}", "--material", "m", "--theta-i", "95"], "theta_i: angles must be"),
    (["eval", "{scene}", "--material", "nope"], "materials.nope: no such material"),
    (["eval", "{bad}", "--material", "m"], "m.layers[0].alpha: -0.2 is out of range"),
    (["--device", "no-such-gpu", "eval", "{scene}", "--material", "m"], "device: 'no-such-gpu'"),
    (["eval", "/no/such/file.toml", "--material", "m"], "file not found"),
])
def test04_bad_input_exits_2(tmp_path, args, needle):
    scene = _scene(tmp_path, '[materials.m]\nlayers = [{ type = "dielectric", ior = 1.5 }]\n')
    bad = str(tmp_path / "bad.toml")
    Path(bad).write_text('[materials.m]\nlayers = [{ type = "dielectric", ior = 1.5, '
                         'alpha = -0.2 }]\n')
    argv = [a.format(scene=scene, bad=bad) for a in args]
    r = subprocess.run([sys.executable, "-m", "brdfgen.cli", *argv], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr and r.stderr.startswith("brdfgen: error: ")
    assert r.stdout == ""

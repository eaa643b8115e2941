"""The command line: version, devices, eval, and bad input → message on stderr, exit 2."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from brdfgen import __version__
from brdfgen.cli import build_parser, main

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
    (["eval", "{scene}", "--material", "mm"], "no such material (did you mean 'm'?)"),
    (["eval", "{typo}", "--material", "m"],
     "m.layers[0].type: 'dielectirc' is not one of dielectric, conductor, medium (did you "
     "mean 'dielectric'?)"),
    (["eval", "{scene}", "--material", "m", "--option", "energy=fdg"],
     "options.energy: 'fdg' is not one of"),
    (["eval", "{scene}", "--material", "m", "--option", "enrgy=fgd"], "options.enrgy: unknown"),
    (["eval", "{scene}", "--material", "m", "--option", "energy"], "option: 'energy': expected"),
])
def test04_bad_input_exits_2(tmp_path, args, needle):
    scene = _scene(tmp_path, '[materials.m]\nlayers = [{ type = "dielectric", ior = 1.5 }]\n')
    bad = str(tmp_path / "bad.toml")
    Path(bad).write_text('[materials.m]\nlayers = [{ type = "dielectric", ior = 1.5, '
                         'alpha = -0.2 }]\n')
    typo = str(tmp_path / "typo.toml")
    Path(typo).write_text('[materials.m]\nlayers = [{ type = "dielectirc", ior = 1.5 }]\n')
    argv = [a.format(scene=scene, bad=bad, typo=typo) for a in args]
    r = subprocess.run([sys.executable, "-m", "brdfgen.cli", *argv], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr and r.stderr.startswith("brdfgen: error: ")
    assert r.stdout == ""


def test05_eval_takes_model_options(capsys):
    """--option KEY=VALUE (repeatable) reaches the model: energy=fgd changes the coated
    material's values; the options used are printed."""
    base = ["eval", str(EXAMPLES / "scene.toml"), "--material", "car_paint", "--theta-i", "30",
            "--theta-o", "20", "60", "--phi-o", "180"]

    def values(extra):
        assert main(base + extra) == 0
        out = capsys.readouterr().out
        rows = [[float(x) for x in ln.split()] for ln in out.splitlines()
                if not ln.startswith("#")]
        return np.array(rows), out

    plain, _ = values([])
    fgd, out = values(["--option", "lobes=statistical", "--option", "s_mode=angular",
                       "--option", "energy=fgd", "--option", "exact_top=false"])
    assert "# options: lobes=statistical" in out and "energy=fgd" in out
    assert "exact_top=False" in out
    assert not np.allclose(plain[:, 4:], fgd[:, 4:], rtol=1e-6)
    import brdfgen
    m = brdfgen.Material.from_toml(EXAMPLES / "scene.toml", "car_paint")
    from brdfgen.conventions import spherical_to_direction
    wi = spherical_to_direction(np.radians(30.0), 0.0)
    wo = spherical_to_direction(np.radians(60.0), np.radians(180.0))
    want = brdfgen.evaluate(m, wi, wo, options={"lobes": "statistical", "s_mode": "angular",
                                                "energy": "fgd", "exact_top": False})
    np.testing.assert_allclose(fgd[1, 4:], want, rtol=1e-5)


def test06_bench_workloads_have_their_own_help(capsys):
    for workload, needle in (("perf", "table cells"), ("lut", "interpolation test"),
                             ("accuracy", "--quick")):
        with pytest.raises(SystemExit) as exc:
            main(["bench", workload, "--help"])
        assert exc.value.code == 0
        out = capsys.readouterr().out
        assert f"usage: brdfgen bench {workload}" in out and needle in out
        # -n's default is printed, unless the workload reads it as its own count and says
        # which (then the shared number would contradict the help)
        if workload == "accuracy":
            flat = " ".join(out.split())          # argparse wraps the help's lines
            assert "the default means" in flat and "(default 1048576)" not in flat
        else:
            assert "(default 1048576)" in out
    with pytest.raises(SystemExit):
        main(["bench", "perf", "--help"])
    out = capsys.readouterr().out
    assert "-o [DIR]" in out and "-o alone:" in out


def test07_bench_report_default_is_outside_the_checkout():
    from brdfgen.commands.bench import default_report_dir
    d = default_report_dir("perf").resolve()
    repo = Path(__file__).resolve().parent.parent
    assert repo not in d.parents and d.name == "perf"
    args = build_parser().parse_args(["bench", "perf", "-o"])
    assert args.output == "" and args.workload == "perf"
    args = build_parser().parse_args(["bench", "perf", "-o", "somewhere"])
    assert args.output == "somewhere"
    assert build_parser().parse_args(["bench", "perf"]).output is None
    ignored = (repo / ".gitignore").read_text().split()
    assert "/perf/" in ignored

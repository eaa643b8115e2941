"""``brdfgen plot lobe|slice|figures`` and ``brdfgen preview``: files of the requested
size; bad input → message naming the parameter on stderr, exit status 2, no file."""

import math
import subprocess
import sys

import numpy as np
import pytest

import brdfgen.io
from brdfgen.cli import main
from brdfgen.io import Axis, Dataset
from brdfgen.plot import read_png

SCENE = """
[materials.gold]
layers = [{ type = "conductor", ior = "Au", alpha = [0.3, 0.08], rotation_deg = 20 }]

[materials.coated]
layers = [
  { type = "dielectric", ior = 1.5, alpha = [0.05, 0.01] },
  { type = "conductor", ior = "Cu", alpha = 0.2 },
]
"""


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(SCENE)
    return str(p)


@pytest.fixture
def table(tmp_path):
    axes = [Axis.regular("theta_h", 0.0, math.pi / 2, 8, warp="sqrt"),
            Axis.regular("theta_d", 0.0, math.pi / 2, 8),
            Axis.regular("phi_d", 0.0, math.pi, 16, periodic=True)]
    th = axes[0].values[:, None, None, None]
    data = np.broadcast_to(np.exp(-th / 0.2) * np.array([1.0, 0.8, 0.5]) + 0.05,
                           (8, 8, 16, 3)).copy()
    p = tmp_path / "t.brdf4d"
    brdfgen.io.write(p, Dataset(data, axes, ("R", "G", "B"),
                                {"table": {"folds": ["isotropy", "reciprocity"]}}))
    return str(p)


def test01_lobe(scene, tmp_path, capsys):
    out = tmp_path / "lobe.png"
    assert main(["plot", "lobe", scene, "--material", "gold", "coated", "--theta-i", "30",
                 "70", "--frames", "--scale", "log", "--resolution", "31", "61",
                 "--size", "160", "150", "-o", str(out)]) == 0
    img = read_png(out)
    assert img.shape == (2 * 150, 2 * 160 + 110, 3)
    text = capsys.readouterr().out
    assert "gold (analytic): theta_i 30" in text and f"wrote {out}" in text


def test02_slice_and_preview_of_a_table(table, tmp_path):
    s = tmp_path / "s.png"
    assert main(["plot", "slice", table, "--kind", "hd", "--phi-d", "90", "--size", "160",
                 "-o", str(s)]) == 0
    assert read_png(s).shape[0] > 160
    h = tmp_path / "h.png"
    assert main(["plot", "slice", table, "--kind", "hemisphere", "--theta-i", "40",
                 "--size", "96", "-o", str(h)]) == 0
    p = tmp_path / "p.png"
    assert main(["preview", table, "--size", "40", "--plane", "--environment", "0.3",
                 "--env-samples", "8", "--exr", str(tmp_path / "p.exr"), "-o", str(p)]) == 0
    assert read_png(p).shape == (40, 80, 3)
    assert (tmp_path / "p.exr").is_file()


def test03_preview_of_a_material(scene, tmp_path, capsys):
    p = tmp_path / "m.exr"
    assert main(["preview", scene, "--material", "coated", "--size", "24", "-o", str(p)]) == 0
    assert p.is_file() and "mean radiance" in capsys.readouterr().out


def test04_figures(tmp_path, monkeypatch, capsys):
    """The command's wiring: with no --only it plans both figures on their full default
    grids (5 x 5, figure_materials' defaults), and what it renders reaches the files.
    Only a 1 x 2 corner of each grid is rendered here (the full grids are test07, slow)."""
    import brdfgen.plot.figures as figures
    planned = {}
    real_render = figures._render_figure

    def corner(name, mats, rows, cols, *rest):
        planned[name] = [[m.to_dict() for m in row] for row in mats]
        return real_render(name, [mats[0][:2]], rows[:1], cols[:2], *rest)
    monkeypatch.setattr(figures, "_render_figure", corner)
    assert main(["plot", "figures", "-o", str(tmp_path / "f"), "--size", "16",
                 "--samples", "4", "--no-progress"]) == 0
    assert list(planned) == list(figures.FIGURES)
    for name in figures.FIGURES:
        want = [[m.to_dict() for m in row] for row in figures.figure_materials(name)[0]]
        assert len(want) == 5 and all(len(row) == 5 for row in want)
        assert planned[name] == want
        assert read_png(tmp_path / "f" / f"{name}.png").shape[1] > 3 * 2 * 16
    out = capsys.readouterr().out
    assert "rotation: 1 x 2 cells" in out and "coat_roughness: 1 x 2 cells" in out


@pytest.mark.parametrize("args,needle", [
    (["plot", "lobe", "{scene}", "--material", "nope", "--theta-i", "30", "-o", "{out}"],
     "materials.nope: no such material"),
    (["plot", "lobe", "{scene}", "--material", "gold", "--theta-i", "90", "-o", "{out}"],
     "theta_i: 90.0 degrees is out of range"),
    (["plot", "lobe", "{scene}", "--theta-i", "30", "-o", "{out}"], "material: "),
    (["plot", "slice", "{bogus}", "-o", "{out}"], "source: x.dat: unknown file type"),
    (["plot", "slice", "{scene}", "--material", "gold", "--kind", "hemisphere",
      "--theta-i", "-5", "-o", "{out}"], "theta_i: -5.0 degrees"),
    (["preview", "{scene}", "--material", "gold", "--size", "4", "-o", "{out}"], "size: "),
    (["preview", "{scene}", "--material", "gold", "--environment", "sky.hdr", "-o", "{out}"],
     "environment: "),
    (["preview", "{scene}", "--material", "gold", "-o", "{tiff}"], "output: "),
    (["plot", "lobe", "{scene}", "--material", "gold", "--theta-i", "30", "--option",
      "energy=magic", "-o", "{out}"], "options.energy"),
])
def test05_bad_input_exits_2(scene, tmp_path, capsys, args, needle):
    bogus = tmp_path / "x.dat"
    bogus.write_bytes(b"\x00" * 100)
    out = tmp_path / "out.png"
    argv = [a.format(scene=scene, out=out, bogus=bogus, tiff=tmp_path / "o.tiff")
            for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("brdfgen: error: ") and needle in err, err
    assert not out.exists() and not (tmp_path / "o.tiff").exists()


def test06_subprocess_exit_status(scene, tmp_path):
    r = subprocess.run([sys.executable, "-m", "brdfgen.cli", "plot", "lobe", scene,
                        "--material", "gold", "--theta-i", "120", "-o",
                        str(tmp_path / "x.png")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "theta_i" in r.stderr and r.stdout == ""


@pytest.mark.slow
def test07_default_figures(tmp_path):
    """The full default grids (5 × 5 each, 48 px, 256 walks): a couple of minutes."""
    assert main(["plot", "figures", "-o", str(tmp_path / "f"), "--exr"]) == 0
    for name in ("coat_roughness", "rotation"):
        assert read_png(tmp_path / "f" / f"{name}.png").shape[1] > 3 * 5 * 48

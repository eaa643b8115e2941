"""``brdfgen lut``: bakes to every format; bad input prints the parameter, exits 2 and
writes nothing."""

import subprocess
import sys

import numpy as np
import pytest

from brdfgen import io
from brdfgen.cli import main


@pytest.mark.parametrize("args,suffix,dtype,shape", [
    (["kulla_conty", "--resolution", "4", "6"], ".exr", np.float32, (4, 6, 1)),
    (["dfg", "--resolution", "5", "--dtype", "float16"], ".exr", np.float16, (5, 5, 2)),
    (["tir", "--resolution", "4", "3", "3", "--samples", "6"], ".npy", np.float64, (4, 3, 3, 1)),
    (["dfg_multiscatter", "--resolution", "4", "5", "--row-order", "top_down", "--nov", "sqrt",
      "--roughness", "alpha", "--sampling", "nodes", "--dtype", "float16"], ".inc", np.float16,
     (4, 5, 2)),
    (["kulla_conty_dielectric", "--resolution", "2", "3", "4", "--side", "exit"], ".h",
     np.float32, (2, 3, 4, 1)),
    (["fgd", "--resolution", "3", "3", "3", "3", "--samples", "6"], ".glsl", np.float32,
     (3, 3, 3, 3, 1)),
])
def test01_bakes_to_a_file(runtime, tmp_path, capsys, args, suffix, dtype, shape):
    path = tmp_path / f"lut{suffix}"
    assert main(["lut", *args, "-o", str(path)]) == 0
    out = capsys.readouterr().out
    assert str(path) in out and "spec" in out
    ds = io.read(path)
    assert ds.data.dtype == dtype and ds.data.shape == shape
    # the printed dtype is the file's, not the bake's (a header of float64 data is float32)
    assert f") {np.dtype(dtype).name}" in out
    assert ds.meta["lut"]["name"] == args[0]


def test02_switches_reach_the_spec(runtime, tmp_path):
    path = tmp_path / "d.npy"
    assert main(["lut", "dfg", "--resolution", "3", "4", "--nov", "sqrt", "--row-order",
                 "top_down", "-o", str(path)]) == 0
    lut = io.read(path).meta["lut"]
    assert lut["switches"]["nov"] == "sqrt" and lut["axes"][0]["order"] == "descending"


def test03_list(capsys):
    assert main(["lut", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("fgd", "tir", "dfg", "dfg_multiscatter", "kulla_conty", "kulla_conty_avg",
                 "kulla_conty_dielectric", "kulla_conty_dielectric_avg"):
        assert f"\n{name} " in "\n" + out
    # the switches docs/luts.md promises, with their values and defaults
    dfg = out.split("\ndfg ", 1)[1].split("\ndfg_multiscatter ", 1)[0]
    for line in ("--nov        linear (default), sqrt",
                 "--roughness  perceptual (default), alpha",
                 "--sampling   centers (default), nodes",
                 "--row-order  bottom_up (default), top_down",
                 "--precision  float64 (default), float32",
                 "--dtype      float32 (default), float16, float64"):
        assert line in dfg, (line, dfg)
    assert "--side" in out.split("\nkulla_conty_dielectric ", 1)[1]


def test03b_format_list_matches_help(capsys):
    with pytest.raises(SystemExit):
        main(["lut", "--help"])
    assert "exr | npy | header" in capsys.readouterr().out


@pytest.mark.parametrize("args,needle", [
    (["nope", "-o", "{out}.exr"], "name: 'nope' is not a LUT"),
    (["dfg", "--resolution", "4", "4", "4", "-o", "{out}.exr"], "resolution:"),
    (["dfg", "--resolution", "0", "-o", "{out}.exr"], "resolution:"),
    (["dfg", "--nov", "cubic", "-o", "{out}.exr"], "nov: 'cubic'"),
    (["dfg", "--side", "exit", "-o", "{out}.exr"], "side: 'side' is not a switch"),
    (["dfg", "--samples", "99", "-o", "{out}.exr"], "samples:"),
    (["dfg", "--format", "png", "-o", "{out}.exr"], "format: 'png' is not one of exr, npy, header"),
    (["dfg", "--format", "merl", "-o", "{out}.exr"], "format: 'merl' is not one of exr, npy, header"),
    (["dfg", "-o", "{out}.binary"], "give --format exr|npy|header"),
    (["dfg", "-o", "{out}.png"], "output: cannot tell the format"),
    (["dfg"], "output: give the output file"),
    (["dfg", "--pixel-type", "double", "-o", "{out}.exr"], "pixel_type:"),
])
def test04_bad_input_exits_2(tmp_path, args, needle):
    out = str(tmp_path / "lut")
    argv = [a.format(out=out) for a in args]
    r = subprocess.run([sys.executable, "-m", "brdfgen.cli", "lut", *argv], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert r.stderr.startswith("brdfgen: error: ") and needle in r.stderr
    assert r.stdout == "" and list(tmp_path.iterdir()) == []

"""``brdfgen bake --scheduler`` (issue 8 §5): a scene baked over a local Dask cluster of two
worker processes gives the manifest of a local bake (same spec and data hashes, same
files), with the table chunks spread over both workers — written by the workers into the
shared temporary files, or returned to the coordinator (OpenEXR) — and resumes a partial
file a local bake left."""

from __future__ import annotations

import json
import shutil

import pytest

from brdfgen.cli import main
from brdfgen.io.atomic import TEMP_PREFIX
from scene_files import scene

distributed = pytest.importorskip("distributed")

SCENE = scene("dask", "brushed", "brushed_copy", "coated_cu", "rough")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


def _manifest(d):
    return json.loads((d / "scene.manifest.json").read_text())["outputs"]


def test01_cluster_bake_equals_local_bake(tmp_path, cluster, capsys):
    local, dist = tmp_path / "local", tmp_path / "dist"
    for d in (local, dist):
        d.mkdir()
        (d / "scene.toml").write_text(SCENE)
    assert main(["bake", str(local / "scene.toml"), "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["bake", str(dist / "scene.toml"), "--no-progress", "--chunk-mb", "2",
                 "--scheduler", cluster.scheduler_address]) == 0
    out, err = capsys.readouterr()
    assert out.count("cells on the cluster") == 3 and "copied from outputs[0]" in out
    assert "outputs[4]: LUT kulla_conty -> out/kc.exr baked" in out
    # an RGL file is made whole by a worker, like a LUT, and written by the coordinator
    assert "outputs[5]: brushed -> out/brushed.bsdf baked (rgl" in out
    a, b = _manifest(local), _manifest(dist)
    assert sorted(a) == sorted(b) and len(a) == 6
    for key in a:
        for field in ("data_hash", "spec_hash", "summary", "shape", "device_id", "precision"):
            assert a[key][field] == b[key][field], (key, field)
        # same bytes too: headers and sidecars record the same device and metadata
        assert (local / key).read_bytes() == (dist / key).read_bytes(), key
    assert (local / "out/coated.npy.json").read_bytes() == \
        (dist / "out/coated.npy.json").read_bytes()
    # the work was spread over both worker processes; the file-backed tables were written
    # by the workers themselves (shared file system), the OpenEXR chunks came back
    split = err.split("chunk tasks per worker: ")[1]
    workers = dict(part.rsplit(" ", 1) for part in split.split(" (")[0].split(", "))
    assert set(workers) == set(cluster.workers[n].worker_address for n in cluster.workers)
    assert all(int(n) > 0 for n in workers.values())
    total = sum(int(n) for n in workers.values())
    shared = int(split.split(" (")[1].split()[0])
    assert 0 < shared < total
    assert not list(dist.rglob(TEMP_PREFIX + "*"))
    # an unchanged re-run on the cluster does nothing
    assert main(["bake", str(dist / "scene.toml"), "--no-progress",
                 "--scheduler", cluster.scheduler_address]) == 0
    assert "baked 0, copied 0, skipped 6" in capsys.readouterr().err


def test02_cluster_resumes_a_local_partial_file(tmp_path, cluster, capsys, monkeypatch):
    from brdfgen.tables import bake as tbake
    (tmp_path / "scene.toml").write_text(SCENE)
    real, calls = tbake.TableBake.write, []

    class Stop(Exception):
        pass

    def failing(bake, start, planes, **kw):
        if len(calls) == 3:
            raise Stop
        lease = real(bake, start, planes, **kw)
        bake.sync()
        calls.append(start)
        return lease
    monkeypatch.setattr(tbake.TableBake, "write", failing)
    with pytest.raises(Stop):
        main(["bake", str(tmp_path / "scene.toml"), "--no-progress", "--chunk-mb", "0.5"])
    monkeypatch.setattr(tbake.TableBake, "write", real)
    assert len(list(tmp_path.rglob(TEMP_PREFIX + "brushed.brdf4d.*.part"))) == 1
    capsys.readouterr()
    assert main(["bake", str(tmp_path / "scene.toml"), "--no-progress", "--chunk-mb", "0.5",
                 "--scheduler", cluster.scheduler_address]) == 0
    out = capsys.readouterr().out
    assert "outputs[0]: brushed -> out/brushed.brdf4d baked" in out and ", resumed " in out
    ref = tmp_path / "ref"
    ref.mkdir()
    shutil.copy(tmp_path / "scene.toml", ref / "scene.toml")
    assert main(["bake", str(ref / "scene.toml"), "--no-progress"]) == 0
    a, b = _manifest(tmp_path), _manifest(ref)
    assert {k: e["data_hash"] for k, e in a.items()} == {k: e["data_hash"] for k, e in b.items()}
    assert len(a) == 6


def test03_unreachable_scheduler_is_bad_input(tmp_path, capsys):
    (tmp_path / "scene.toml").write_text(SCENE)
    assert main(["bake", str(tmp_path / "scene.toml"), "--scheduler", "tcp://127.0.0.1:9",
                 "--scheduler-timeout", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("brdfgen: error: --scheduler: cannot reach a Dask scheduler at "
                          "'tcp://127.0.0.1:9'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.toml"]

"""kernels/layer_layout.h against its twin brdfgen/reference/layer_layout.py: the layer
accessors read the fields Material.pack() writes."""

import numpy as np

import brdfgen
from brdfgen.cl.device_call import call_device
from brdfgen.reference import layer_layout as L

STACK = {"layers": [
    {"type": "dielectric", "ior": 1.5, "alpha": [0.05, 0.01], "rotation_deg": 10},
    {"type": "medium", "thickness": 0.5, "sigma_a": [0.2, 0.5, 1.0], "sigma_s": 0.3, "g": 0.4},
    {"type": "conductor", "ior": [0.2, 0.45, 1.4], "k": [3.1, 2.4, 1.9], "alpha": 0.3}]}


def test01_accessors_match_twin(runtime, precision):
    rows = brdfgen.Material.from_dict(STACK).pack()
    got = call_device(runtime, ["layer_layout.h"],
                      "eta = layer_eta(layer); k = layer_k(layer); sa = layer_sigma_a(layer);",
                      {}, {"eta": "real3", "k": "real3", "sa": "real3"}, precision,
                      rows={"layer": rows})
    want = {"eta": L.layer_eta(rows), "k": L.layer_k(rows), "sa": L.layer_sigma_a(rows)}
    for name in want:
        np.testing.assert_array_equal(got[name], want[name].astype(precision), name)


def test02_accessors_read_what_pack_writes():
    m = brdfgen.Material.from_dict(STACK)
    rows = m.pack()
    np.testing.assert_array_equal(L.layer_eta(rows[0]), [1.5, 1.5, 1.5])
    np.testing.assert_array_equal(L.layer_k(rows[2]), m.interfaces[1].k)
    np.testing.assert_array_equal(L.layer_sigma_a(rows[1]), [0.2, 0.5, 1.0])
    assert rows.shape[1] == L.LAYER_STRIDE
    assert len(m.interfaces) <= L.MAX_INTERFACES

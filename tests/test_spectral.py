"""Conductor presets: published spectral (n, k) -> per-channel linear-sRGB (eta, k).

The colour-science reference path here is the documented one (sd_to_XYZ with
method="Integration", /100, XYZ_to_RGB to linear sRGB with D65's xy); brdfgen.spectral
uses an equivalent precomputed matrix, which test_matrix_matches_colour_science checks.
"""

from __future__ import annotations

import json
import math
import pathlib
import subprocess
import sys
import warnings

import numpy as np
import pytest

from brdfgen import spectral
from brdfgen.errors import InputError
from brdfgen.reference.fresnel import fresnel_conductor

OBSERVER = "CIE 1931 2 Degree Standard Observer"


@pytest.fixture(scope="module")
def colour():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour as colour_module
    return colour_module


@pytest.fixture(scope="module")
def colour_rgb(colour):
    """Reflectance spectrum on SPECTRAL_WAVELENGTHS_NM -> linear sRGB, via colour-science."""
    shape = colour.SpectralShape(380, 780, 5)
    cmfs = colour.MSDS_CMFS[OBSERVER].copy().align(shape)
    d65 = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    xy = colour.CCS_ILLUMINANTS[OBSERVER]["D65"]

    def to_rgb(values):
        sd = colour.SpectralDistribution(dict(zip(spectral.SPECTRAL_WAVELENGTHS_NM, values)))
        xyz = colour.sd_to_XYZ(sd, cmfs, d65, method="Integration") / 100.0
        return np.asarray(colour.XYZ_to_RGB(xyz, "sRGB", illuminant=xy), np.float64)

    return to_rgb


@pytest.fixture(scope="module")
def json_table():
    path = spectral._DATA / "conductors_rgb.json"
    return json.loads(path.read_text(encoding="utf-8"))


def spectral_f0(symbol):
    """Spectral normal-incidence reflectance on SPECTRAL_WAVELENGTHS_NM (n, k interpolated)."""
    wl, n, k = spectral.load_conductor_spectrum(symbol)
    grid = spectral.SPECTRAL_WAVELENGTHS_NM
    return fresnel_conductor(1.0, np.interp(grid, wl, n), np.interp(grid, wl, k))


def preset_f0(symbol):
    eta, k = spectral.conductor_preset(symbol)
    return fresnel_conductor(1.0, np.array(eta), np.array(k))


# --- data files ---------------------------------------------------------------------------

@pytest.mark.parametrize("symbol", spectral.CONDUCTOR_PRESETS)
def test_spectrum_files_cite_and_cover_visible(symbol):
    text = (spectral._DATA / "conductors" / f"{symbol}.csv").read_text(encoding="utf-8")
    lines = text.splitlines()
    assert lines[0].startswith("#")
    comments = [ln for ln in lines if ln.startswith("#")]
    assert any(ln.startswith("# Reference:") for ln in comments)
    assert any(ln.startswith("# Copied from:") for ln in comments)
    assert "wavelength_nm,n,k" in lines

    wl, n, k = spectral.load_conductor_spectrum(symbol)
    for a in (wl, n, k):
        assert a.dtype == np.float64 and a.shape == wl.shape
    assert np.all(np.diff(wl) > 0)
    assert wl[0] <= 380.0 and wl[-1] >= 780.0
    assert np.all(n > 0) and np.all(k > 0)
    assert "Phys. Rev. B" in spectral.conductor_source(symbol) or \
        "Appl. Opt." in spectral.conductor_source(symbol)


def test_preset_names():
    assert spectral.CONDUCTOR_PRESETS == ("Au", "Ag", "Cu", "Al", "Cr", "Ti")


# --- colour pipeline ----------------------------------------------------------------------

def test_matrix_matches_colour_science(colour_rgb):
    f0 = spectral_f0("Au")
    np.testing.assert_allclose(spectral.reflectance_to_rgb(f0), colour_rgb(f0), atol=1e-12)
    ramp = np.linspace(0.1, 0.9, spectral.SPECTRAL_WAVELENGTHS_NM.size)
    np.testing.assert_allclose(spectral.reflectance_to_rgb(ramp), colour_rgb(ramp), atol=1e-12)


def test_perfect_white_is_rgb_one(colour_rgb):
    white = np.ones(spectral.SPECTRAL_WAVELENGTHS_NM.size)
    np.testing.assert_allclose(spectral.reflectance_to_rgb(white), 1.0, atol=3e-3)
    np.testing.assert_allclose(colour_rgb(white), 1.0, atol=3e-3)


# --- the shipped table --------------------------------------------------------------------

def test_json_is_up_to_date(json_table):
    fresh = spectral.build_conductor_table("D65")
    assert list(json_table) == list(spectral.CONDUCTOR_PRESETS) == list(fresh)
    for symbol, new in fresh.items():
        old = json_table[symbol]
        for key in ("eta", "k", "f0_rgb", "fit_f0_rgb", "clip_rgb", "fit_residual_rgb"):
            np.testing.assert_allclose(new[key], old[key], rtol=0, atol=1e-6, err_msg=f"{symbol} {key}")
        assert abs(new["max_fit_residual"] - old["max_fit_residual"]) <= 1e-6
        assert new["source"] == old["source"]
        assert old["illuminant"] == "D65" and old["observer"] == OBSERVER


def test_all_positive_and_fit_residual_small(json_table):
    for symbol in spectral.CONDUCTOR_PRESETS:
        eta, k = spectral.conductor_preset(symbol)
        assert len(eta) == len(k) == 3
        assert all(isinstance(v, float) and math.isfinite(v) and v > 0 for v in eta + k)
        assert json_table[symbol]["max_fit_residual"] < 5e-3


def test_fitted_f0_matches_colour_science_f0(colour_rgb):
    """Fitted F(0°) vs the colour-science RGB of the spectral F0, channel by channel.

    A channel the sRGB cube cannot hold (value > 1, only gold's red) is gamut-clipped
    before fitting, to the spectrum's largest reflectance; it is checked against that.
    """
    clipped = []
    for symbol in spectral.CONDUCTOR_PRESETS:
        f0 = spectral_f0(symbol)
        reference = colour_rgb(f0)
        fitted = preset_f0(symbol)
        for c in range(3):
            if reference[c] > f0.max():
                clipped.append((symbol, "RGB"[c]))
                assert reference[c] > 1.0
                assert abs(fitted[c] - f0.max()) < 2e-3
            else:
                assert abs(fitted[c] - reference[c]) < 2e-3, (symbol, "RGB"[c])
    assert clipped == [("Au", "R")]


def test_colours_of_known_metals():
    au = preset_f0("Au")
    assert au[0] > au[1] > au[2]                     # gold is reddish/yellow
    ag = preset_f0("Ag")
    assert np.all(ag > 0.9) and np.ptp(ag) < 0.02     # silver: bright, nearly neutral
    assert np.all(preset_f0("Al") > 0.85)
    cu = preset_f0("Cu")
    assert cu[0] > cu[1] and cu[0] > cu[2]


# --- lookup -------------------------------------------------------------------------------

def test_case_insensitive_lookup():
    assert spectral.conductor_preset("au") == spectral.conductor_preset("Au")
    assert spectral.conductor_preset("AG") == spectral.conductor_preset("Ag")


def test_unknown_preset_raises_input_error():
    with pytest.raises(InputError) as info:
        spectral.conductor_preset("unobtainium")
    assert info.value.parameter == "ior"
    message = str(info.value)
    assert message.startswith("ior:")
    for symbol in spectral.CONDUCTOR_PRESETS:
        assert symbol in message
    with pytest.raises(InputError):
        spectral.load_conductor_spectrum("Fe")


def test_reduce_rejects_short_spectrum():
    wl = np.array([400.0, 700.0])
    with pytest.raises(InputError):
        spectral.reduce_conductor_to_rgb(wl, np.ones(2), np.ones(2))


def test_reduce_returns_rgb_pairs():
    eta, k = spectral.reduce_conductor_to_rgb(*spectral.load_conductor_spectrum("Ag"))
    assert np.allclose(eta, spectral.conductor_preset("Ag")[0], atol=1e-6)
    assert np.allclose(k, spectral.conductor_preset("Ag")[1], atol=1e-6)


def test_preset_lookup_does_not_import_colour():
    code = ("import sys; from brdfgen.spectral import conductor_preset; "
            "conductor_preset('Cu'); print('colour' in sys.modules, 'scipy' in sys.modules)")
    repo_root = pathlib.Path(spectral.__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=repo_root).stdout.split()
    assert out == ["False", "False"]

"""Material stacks: interfaces and media, validated at the boundary (docs/design.md §2, §5, §7).

A material is a stack, top to bottom, of :class:`Interface` (dielectric or conductor,
anisotropic GGX α along the layer's own tangent, rotated by ``rotation_deg``) and optional
:class:`Medium` entries between interfaces.  IORs are absolute (outside is air); a medium
takes the IOR of the dielectric above it.  Build one with :meth:`Material.from_dict` (the
shape of one ``[materials.NAME]`` table of a scene file) or :meth:`Material.from_toml`.

Every invalid value raises :class:`brdfgen.errors.InputError` naming the parameter
(e.g. ``layers[1].alpha``), the value and the allowed range.
"""

from __future__ import annotations

import json
import math
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .conventions import ALPHA_MAX, ALPHA_MIN
from .errors import InputError, did_you_mean, external_stacklevel
# the packed layout of pack() and the interface limit: kernels/layer_layout.h, read there
from .reference.layer_layout import (LAYER_ALPHA_X, LAYER_ALPHA_Y, LAYER_COS_PHI,  # noqa: F401
                                     LAYER_ETA, LAYER_HG_G, LAYER_K, LAYER_KIND,
                                     LAYER_KIND_CONDUCTOR, LAYER_KIND_DIELECTRIC,
                                     LAYER_KIND_MEDIUM, LAYER_SIGMA_A, LAYER_SIGMA_S,
                                     LAYER_SIN_PHI, LAYER_STRIDE, LAYER_THICKNESS,
                                     MAX_INTERFACES)

__all__ = ["Interface", "Medium", "Material", "BrdfgenWarning", "LAYER_STRIDE"]



class BrdfgenWarning(UserWarning):
    """A legal but ill-conditioned input was adjusted (e.g. α clamped to ALPHA_MIN)."""


_INTERFACE_KEYS = {
    "dielectric": ("type", "ior", "alpha", "rotation_deg"),
    "conductor": ("type", "ior", "k", "alpha", "rotation_deg"),
    "medium": ("type", "thickness", "sigma_a", "sigma_s", "g"),
}
_MATERIAL_KEYS = ("layers", "description")


def _reject_unknown(d: dict, valid, where: str):
    for key in d:
        if key not in valid:
            raise InputError(f"{where}.{key}" if where else str(key),
                             f"unknown key{did_you_mean(key, valid)}; valid keys: "
                             f"{', '.join(valid)}")


def _real(value, name: str, lo=None, hi=None, lo_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(name, f"expected a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise InputError(name, f"must be finite, got {v}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise InputError(name, f"{v} is out of range: must be {'>' if lo_open else '>='} {lo}"
                         + (f" and <= {hi}" if hi is not None else ""))
    if hi is not None and v > hi:
        raise InputError(name, f"{v} is out of range: must be <= {hi}"
                         + (f" and {'>' if lo_open else '>='} {lo}" if lo is not None else ""))
    return v


def _rgb(value, name: str, lo=None, lo_open=False) -> tuple[float, float, float]:
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != 3:
            raise InputError(name, f"expected a number or 3 numbers (R, G, B), got {len(value)}")
        return tuple(_real(v, f"{name}[{i}]", lo, lo_open=lo_open) for i, v in enumerate(value))
    v = _real(value, name, lo, lo_open=lo_open)
    return (v, v, v)


def _alpha(value, name: str) -> tuple[float, float]:
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) != 2:
            raise InputError(name, f"expected alpha or [alpha_x, alpha_y], got {len(value)} values")
        pair = [_real(v, f"{name}[{i}]", 0.0, ALPHA_MAX) for i, v in enumerate(value)]
    else:
        a = _real(value, name, 0.0, ALPHA_MAX)
        pair = [a, a]
    out = []
    for a in pair:
        if a < ALPHA_MIN:
            warnings.warn(f"{name}: alpha {a} clamped to {ALPHA_MIN} (the model's floor)",
                          BrdfgenWarning, stacklevel=external_stacklevel())
            a = ALPHA_MIN
        out.append(a)
    return tuple(out)


@dataclass(frozen=True)
class Interface:
    """One rough interface.

    type: ``"dielectric"`` or ``"conductor"``.  eta, k: absolute complex IOR per RGB channel
    (dielectric: eta equal on all channels, k = 0).  alpha_x, alpha_y: GGX α along the
    layer's tangent / bitangent, in [1e-4, 1].  rotation_deg: the layer tangent's angle from
    the surface tangent x toward y, degrees.  preset: conductor preset name, if one was used.
    """

    type: str
    eta: tuple[float, float, float]
    k: tuple[float, float, float] = (0.0, 0.0, 0.0)
    alpha_x: float = 0.1
    alpha_y: float = 0.1
    rotation_deg: float = 0.0
    preset: str | None = None

    @property
    def is_conductor(self) -> bool:
        return self.type == "conductor"

    @property
    def is_isotropic(self) -> bool:
        return self.alpha_x == self.alpha_y

    def to_dict(self) -> dict:
        d = {"type": self.type}
        if self.is_conductor:
            if self.preset:
                d["ior"] = self.preset
            else:
                d["ior"], d["k"] = list(self.eta), list(self.k)
        else:
            d["ior"] = self.eta[0]
        d["alpha"] = [self.alpha_x, self.alpha_y]
        d["rotation_deg"] = self.rotation_deg
        return d


@dataclass(frozen=True)
class Medium:
    """A slab between two interfaces: thickness (arbitrary length unit), absorption
    sigma_a per unit thickness (RGB, ≥ 0), forward-scattering sigma_s ≥ 0 with
    Henyey–Greenstein g ∈ [0, 1)."""

    thickness: float
    sigma_a: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma_s: float = 0.0
    g: float = 0.0
    type: str = field(default="medium", init=False)

    def to_dict(self) -> dict:
        return {"type": "medium", "thickness": self.thickness, "sigma_a": list(self.sigma_a),
                "sigma_s": self.sigma_s, "g": self.g}


def _parse_layer(d, where: str):
    if not isinstance(d, dict):
        raise InputError(where, f"each layer must be a table/dict, got {type(d).__name__}")
    kind = d.get("type")
    if kind not in _INTERFACE_KEYS:
        raise InputError(f"{where}.type", f"{kind!r} is not one of "
                         f"{', '.join(_INTERFACE_KEYS)}{did_you_mean(kind, _INTERFACE_KEYS)}")
    _reject_unknown(d, _INTERFACE_KEYS[kind], where)
    if kind == "medium":
        if "thickness" not in d:
            raise InputError(f"{where}.thickness", "a medium needs a thickness")
        return Medium(thickness=_real(d["thickness"], f"{where}.thickness", 0.0),
                      sigma_a=_rgb(d.get("sigma_a", 0.0), f"{where}.sigma_a", 0.0),
                      sigma_s=_real(d.get("sigma_s", 0.0), f"{where}.sigma_s", 0.0),
                      g=_real(d.get("g", 0.0), f"{where}.g", 0.0, 0.999))
    if "ior" not in d:
        raise InputError(f"{where}.ior", f"a {kind} needs an ior")
    alpha = _alpha(d.get("alpha", 0.1), f"{where}.alpha")
    rotation = _real(d.get("rotation_deg", 0.0), f"{where}.rotation_deg")
    if kind == "dielectric":
        eta = _real(d["ior"], f"{where}.ior", 0.0, lo_open=True)
        return Interface("dielectric", (eta, eta, eta), (0.0, 0.0, 0.0), *alpha, rotation)
    ior = d["ior"]
    if isinstance(ior, str):
        if "k" in d:
            raise InputError(f"{where}.k", f"k must not be given with the preset ior {ior!r}")
        from .spectral import conductor_preset
        try:
            eta, k = conductor_preset(ior)
        except InputError as exc:
            raise InputError(f"{where}.ior", str(exc).split(": ", 1)[-1]) from None
        return Interface("conductor", tuple(eta), tuple(k), *alpha, rotation, preset=ior)
    if "k" not in d:
        raise InputError(f"{where}.k", "a conductor with an explicit ior needs k "
                         "(or use a preset name such as 'Au')")
    eta = _rgb(ior, f"{where}.ior", 0.0, lo_open=True)
    k = _rgb(d["k"], f"{where}.k", 0.0)
    return Interface("conductor", eta, k, *alpha, rotation)


class Material:
    """A validated stack of layers, top to bottom.  Immutable once built."""

    def __init__(self, layers, name: str = "material", description: str = ""):
        self.layers = tuple(layers)
        self.name = name
        self.description = description
        self._validate_stack()

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_dict(cls, d: dict, name: str = "material") -> "Material":
        """Build from ``{"layers": [...], "description": "..."}`` (a scene material table)."""
        if not isinstance(d, dict):
            raise InputError(name, f"a material must be a table/dict, got {type(d).__name__}")
        _reject_unknown(d, _MATERIAL_KEYS, name)
        layers = d.get("layers")
        if not isinstance(layers, (list, tuple)) or not layers:
            raise InputError(f"{name}.layers", "must be a non-empty list of layers")
        parsed = [_parse_layer(layer, f"{name}.layers[{i}]") for i, layer in enumerate(layers)]
        desc = d.get("description", "")
        if not isinstance(desc, str):
            raise InputError(f"{name}.description", "must be a string")
        return cls(parsed, name=name, description=desc)

    @classmethod
    def coerce(cls, material) -> "Material":
        """A Material as it is, or a dict of its fields (``from_dict``); else InputError
        naming ``material``."""
        if isinstance(material, dict):
            return cls.from_dict(material)
        if not isinstance(material, cls):
            raise InputError("material", f"expected a brdfgen.Material or a dict, got "
                             f"{type(material).__name__}")
        return material

    @classmethod
    def from_toml(cls, path, name: str) -> "Material":
        """Read material ``name`` from the ``[materials.NAME]`` tables of a TOML file."""
        from .errors import display_path
        path = Path(path)
        where = display_path(path)
        try:
            doc = tomllib.loads(path.read_bytes().decode("utf-8"))
        except FileNotFoundError:
            raise InputError(where, "file not found") from None
        except IsADirectoryError:
            raise InputError(where, "is a folder, not a scene file") from None
        except OSError as exc:
            raise InputError(where, f"cannot be read ({exc.strerror})") from None
        except UnicodeDecodeError as exc:
            raise InputError(where, f"not UTF-8 text ({exc.reason} at byte {exc.start})") \
                from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(where, f"malformed TOML: {exc}") from None
        mats = doc.get("materials", {})
        if not isinstance(mats, dict):
            raise InputError(f"{where}: materials", "must be tables [materials.NAME], got "
                             f"{type(mats).__name__} {mats!r}")
        if name not in mats:
            raise InputError(f"{path}: materials.{name}", "no such material"
                             f"{did_you_mean(name, mats)}; the file has: "
                             + (", ".join(mats) or "none"))
        return cls.from_dict(mats[name], name=name)

    def _validate_stack(self):
        where = f"{self.name}.layers"
        if not self.layers:
            raise InputError(where, "a material needs at least one interface")
        n_interfaces = sum(isinstance(x, Interface) for x in self.layers)
        if n_interfaces > MAX_INTERFACES:
            raise InputError(where, f"{n_interfaces} interfaces; at most {MAX_INTERFACES} "
                             "are supported (kernels/layer_layout.h MAX_INTERFACES)")
        for i, layer in enumerate(self.layers):
            if isinstance(layer, Interface) and layer.is_conductor and i != len(self.layers) - 1:
                raise InputError(f"{where}[{i}]", "a conductor must be the last layer "
                                 "(nothing is transmitted through it)")
            if isinstance(layer, Medium):
                if i == 0 or i == len(self.layers) - 1:
                    raise InputError(f"{where}[{i}]", "a medium must sit between two interfaces")
                if not isinstance(self.layers[i - 1], Interface) or \
                        not isinstance(self.layers[i + 1], Interface):
                    raise InputError(f"{where}[{i}]", "a medium must sit between two interfaces")

    # -- queries ------------------------------------------------------------------------
    @property
    def interfaces(self) -> tuple[Interface, ...]:
        return tuple(x for x in self.layers if isinstance(x, Interface))

    @property
    def is_single_interface(self) -> bool:
        return len(self.layers) == 1

    @property
    def is_isotropic(self) -> bool:
        """Every interface has alpha_x == alpha_y, so rotations are irrelevant."""
        return all(x.is_isotropic for x in self.interfaces)

    def to_dict(self) -> dict:
        d = {"layers": [x.to_dict() for x in self.layers]}
        if self.description:
            d["description"] = self.description
        return d

    def canonical_json(self) -> str:
        """Stable JSON of the physical parameters (for hashing and file metadata)."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))

    def pack(self) -> np.ndarray:
        """Layers as a (n_layers, LAYER_STRIDE) float64 array (kernels/layer_layout.h)."""
        out = np.zeros((len(self.layers), LAYER_STRIDE), np.float64)
        for i, layer in enumerate(self.layers):
            row = out[i]
            if isinstance(layer, Medium):
                row[LAYER_KIND] = LAYER_KIND_MEDIUM
                row[LAYER_THICKNESS] = layer.thickness
                row[LAYER_SIGMA_A:LAYER_SIGMA_A + 3] = layer.sigma_a
                row[LAYER_SIGMA_S] = layer.sigma_s
                row[LAYER_HG_G] = layer.g
                continue
            row[LAYER_KIND] = LAYER_KIND_CONDUCTOR if layer.is_conductor else LAYER_KIND_DIELECTRIC
            row[LAYER_ETA:LAYER_ETA + 3] = layer.eta
            row[LAYER_K:LAYER_K + 3] = layer.k
            row[LAYER_ALPHA_X] = layer.alpha_x
            row[LAYER_ALPHA_Y] = layer.alpha_y
            phi = math.radians(layer.rotation_deg)
            row[LAYER_COS_PHI] = math.cos(phi)
            row[LAYER_SIN_PHI] = math.sin(phi)
        return out

    def __repr__(self) -> str:
        return f"Material({self.name!r}, {len(self.layers)} layers)"

    def __eq__(self, other) -> bool:
        return isinstance(other, Material) and self.layers == other.layers

    def __hash__(self) -> int:
        return hash(self.layers)

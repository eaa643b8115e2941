"""The house rule of kernels/ and brdfgen/reference/: every device function of a header has
a same-named float64 twin in the header's own reference module, in the header's order, and
every constant a header defines is the one its Python side uses (read from the header)."""

import ast
import importlib
import re

import pytest

from brdfgen.cl.headers import header_defines
from brdfgen.cl.runtime import kernels_dir

#: brdfgen_real.h is the precision switch (real = float or double): its helpers (sqr,
#: safe_sqrt, clamp01) and constants are NumPy's own in float64.
NOT_TWINNED = {"brdfgen_real.h"}
#: headers whose constants live in a module other than their reference twin
CONSTANTS_HOME = {"model_options.h": "brdfgen.options"}

HEADERS = sorted(p.name for p in kernels_dir().glob("*.h") if p.name not in NOT_TWINNED)


def _device_functions(header: str) -> list:
    text = re.sub(r"/\*.*?\*/", " ", (kernels_dir() / header).read_text(), flags=re.S)
    return re.findall(r"^(?:inline|BRDFGEN_INLINE)\s+[\w\s\*]+?\b(\w+)\s*\(", text, flags=re.M)


def _module_functions(module) -> list:
    tree = ast.parse(open(module.__file__).read())
    return [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]


def test01_parser_reads_every_literal_define():
    """header_defines finds the defines a plain scan of the file sees (ints and R(x))."""
    for header in HEADERS + sorted(NOT_TWINNED):
        text = (kernels_dir() / header).read_text()
        plain = re.findall(r"^#define ([A-Z][A-Z0-9_]*) +(-?\d+u?|R\([-0-9.e]+\))(?:\s|$)",
                           text, flags=re.M)
        got = header_defines(header)
        assert {n for n, _ in plain} <= set(got), header
        for name, raw in plain:
            want = float(raw[2:-1]) if raw.startswith("R(") else int(raw.rstrip("u"))
            assert got[name] == want and type(got[name]) is type(want), (header, name)


@pytest.mark.parametrize("header", [h for h in HEADERS if _device_functions(h)])
def test02_every_device_function_has_a_twin_in_order(header):
    module = importlib.import_module(f"brdfgen.reference.{header[:-2]}")
    c_names = _device_functions(header)
    py_names = _module_functions(module)
    missing = [n for n in c_names if n not in py_names]
    assert not missing, f"{header}: no twin in {module.__name__} for {missing}"
    order = sorted(c_names, key=py_names.index)
    assert order == c_names, f"{module.__name__} defines the twins of {header} in the " \
        f"order {order}, the header in {c_names}"


@pytest.mark.parametrize("header", [h for h in HEADERS if header_defines(h)])
def test03_python_side_exposes_every_constant(header):
    """Each literal #define is importable from the header's Python side with its value:
    a constant added to a header reaches Python without a second definition."""
    home = CONSTANTS_HOME.get(header, f"brdfgen.reference.{header[:-2]}")
    module = importlib.import_module(home)
    for name, value in header_defines(header).items():
        assert getattr(module, name, None) == value, f"{home}.{name} != {header}'s {value}"

"""The analytic model's hard requirements (issue 13 §1) for the defaults and for every option
set the accuracy benchmark compares (brdfgen.accuracy.optionsets), PAPER_DEFAULTS among
them:

- energy: the directional albedo ∫ f(wi, wo) cos θo dωo ≤ 1 + 1e-3 for random lossless and
  absorbing stacks (κ up to 1000, α 1e-3…1, IOR up to 3) at incident angles up to 89.99°
  (a hypothesis draw; the albedo by tests/albedo_quadrature.py at ALBEDO_N);
- limits: an IOR-1.0 coat without a medium equals the stack below it to 1e-6 relative; an
  opaque medium leaves the coat alone; a single interface is the exact microfacet BRDF;
- reciprocity wherever ``options.reciprocal`` says so.

The paper's statistical lobes (Belcour 2018 with Yamaguchi et al. 2019's covariances)
create energy at grazing light by themselves (the issue's stack: 1.23 … 1.59 at 89° over
their 24 sets); every statistical set meets the bound through their energy cap
(kernels/statistical_cap.h), as the refracted sets through theirs.  The index-matched coat
holds for every set:
brdfgen.model.optical_stack removes optically absent interfaces before any model sees the
stack (docs/accuracy.md "Energy and limits").
"""

from __future__ import annotations

import json
import os
import time
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

import brdfgen
from albedo_quadrature import directional_albedos, escalating_albedos
from brdfgen.accuracy.optionsets import all_option_sets
from brdfgen.material import BrdfgenWarning, Material
from brdfgen.model import optical_stack
from brdfgen.options import PAPER_DEFAULTS, ModelOptions
from brdfgen.reference.microfacet_interface import interface_reflection_rgb
from conftest import random_directions

#: every distinct option set of the benchmark (precision does not change the model)
OPTION_SETS = list(dict.fromkeys(s.options for s in all_option_sets(precisions=("float64",))))
assert ModelOptions() in OPTION_SETS and PAPER_DEFAULTS in OPTION_SETS

ENERGY_TOL = 1e-3
#: quadrature points per component and axis (albedo_quadrature): 64 resolved the hardest
#: draw seen first (an anisotropic coat over an anisotropic base at normal incidence) to
#: 4e-4 against 128 (32 was 3 % high there); over scripts/energy_two_level.py's validation
#: draw n = 64 is within 1.1e-4 of n = 128 on the drawn stacks, median 5e-5, but 2.1e-2
#: below it on its narrowest crossed anisotropic stack at grazing light (and n = 128 within
#: 1e-2 of n = 192 … 256 there: scripts/energy_two_level.py convergence): the slow draw
#: escalates such cases (SLOW_LEVELS)
ALBEDO_N = 64


def _oid(o: ModelOptions) -> str:
    if o.lobes == "refracted":
        return f"refracted-{o.energy}-{o.s_mode}-{o.trapped}"
    return f"statistical-{o.energy}-{o.s_mode}-{o.cosine}-{'top' if o.exact_top else 'stat'}"


# -- energy --------------------------------------------------------------------------------
alphas = st.floats(-3.0, 0.0).map(lambda e: 10.0 ** e)
rotations = st.floats(-180.0, 180.0)


@st.composite
def interfaces(draw, last):
    alpha = [draw(alphas), draw(alphas)]
    if last and draw(st.booleans()):
        return {"type": "conductor", "ior": [draw(st.floats(0.05, 3.0)) for _ in range(3)],
                "k": [draw(st.floats(-1.0, 3.0).map(lambda e: 10.0 ** e)) for _ in range(3)],
                "alpha": alpha, "rotation_deg": draw(rotations)}
    return {"type": "dielectric", "ior": draw(st.floats(1.0, 3.0)), "alpha": alpha,
            "rotation_deg": draw(rotations)}


@st.composite
def stacks(draw):
    n = draw(st.integers(2, 3))
    layers = []
    for i in range(n):
        layers.append(draw(interfaces(last=i == n - 1)))
        if i < n - 1 and draw(st.booleans()):
            # lossless (σ_a = 0) or absorbing
            layers.append({"type": "medium",
                           "thickness": draw(st.floats(-3, 0).map(lambda e: 10.0 ** e)),
                           "sigma_a": [draw(st.sampled_from([0.0, 0.0, 0.3, 3.0]))] * 3})
    return layers


#: θ drawn towards the horizon (up to 89.99°) as often as elsewhere
thetas = st.one_of(st.floats(0.0, 89.99), st.sampled_from([85.0, 89.0, 89.9, 89.99]))
#: the issue's example (coat 1.5 α 0.01 over n = 1, k = 1000, α 0.3): every statistical
#: set exceeded 1 there at 89° without the statistical lobes' energy cap (measured 1.23 …
#: 1.59; 1.29 … 1.69 at 89.99°)
ISSUE_STACK = [{"type": "dielectric", "ior": 1.5, "alpha": 0.01},
               {"type": "conductor", "ior": [1.0] * 3, "k": [1000.0] * 3, "alpha": 0.3}]


def _incident(theta_deg, phi):
    t = np.radians(np.asarray(theta_deg, np.float64))
    phi = np.asarray(phi, np.float64)
    return np.stack([np.sin(t) * np.cos(phi), np.sin(t) * np.sin(phi), np.cos(t)], -1)


def max_albedos(layers, wi, options, n=ALBEDO_N) -> np.ndarray:
    """Largest channel of the directional albedo (K,) for incident directions wi (K, 3)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BrdfgenWarning)
        m = Material.from_dict({"layers": layers}, name="energy")
    return directional_albedos(m, np.atleast_2d(wi), options, n=n).max(axis=-1)


def _energy_case(options, layers, wi):
    a = max_albedos(layers, wi, options)
    assert np.all(a <= 1.0 + ENERGY_TOL), (layers, wi[np.argmax(a)].tolist(), float(a.max()))


@pytest.mark.parametrize("options", OPTION_SETS, ids=_oid)
@settings(max_examples=10, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(layers=stacks(), theta=thetas, phi=st.floats(0.0, 2 * np.pi))
@example(layers=ISSUE_STACK, theta=89.0, phi=0.3)
def test01_directional_albedo_at_most_one(options, layers, theta, phi):
    _energy_case(options, layers, _incident(theta, phi)[None])


#: the statistical set that created the most energy on the issue's stack before the cap
#: (1.592 at 89°, 1.666 at 89.9°: scripts/energy_limits.py issue on 544a331)
WORST_STATISTICAL = ModelOptions(lobes="statistical", energy="fresnel", s_mode="normal",
                                 cosine="view", exact_top=True)


@pytest.mark.parametrize("options", [ModelOptions(), PAPER_DEFAULTS, WORST_STATISTICAL],
                         ids=["defaults", "paper", "worst-statistical"])
def test02_the_issue_example_is_bounded(options):
    """The issue's example (1.36 at 89° under the paper's lobes before their energy cap)
    stays below 1 at every angle under the defaults, PAPER_DEFAULTS and the statistical set
    that exceeded it most."""
    wi = _incident([0.0, 60.0, 89.0, 89.9, 89.99], 0.3)
    a = max_albedos(ISSUE_STACK, wi, options)
    assert np.all(a <= 1.0 + ENERGY_TOL), a.tolist()


#: the first slow draw's counterexample under the defaults (albedo 1.029 at 89.59° with
#: the cap tabulated as a ratio on 25 × 8 (√cos θ, φ) nodes): a coat α 0.972 × 0.00138 whose
#: top-lobe albedo peaks within ~3° of its smooth axis at grazing light
SLOW_DRAW_STACK = [
    {"type": "dielectric", "ior": 1.25, "alpha": [0.972, 0.00138]},
    {"type": "dielectric", "ior": 1.195, "alpha": [0.0117, 0.029], "rotation_deg": -173.9},
    {"type": "conductor", "ior": [1.80, 0.05, 0.05], "k": [1.0] * 3, "alpha": [0.0126, 0.1]}]


def test02b_the_slow_draws_counterexample_is_bounded_under_the_defaults():
    """The slow draw's counterexample at its direction and around the coat's smooth axis
    (φ 90° … 96°, θ 89° … 89.99°)."""
    wi = np.concatenate([[[-0.0557, 0.9984, 0.00716]],
                         _incident(np.repeat([89.0, 89.59, 89.99], 3),
                                   np.radians(np.tile([90.0, 93.2, 96.0], 3)))])
    wi /= np.linalg.norm(wi, axis=-1, keepdims=True)
    a = max_albedos(SLOW_DRAW_STACK, wi, ModelOptions())
    assert np.all(a <= 1.0 + ENERGY_TOL), (wi[np.argmax(a)].tolist(), float(a.max()))


#: the slow draw (test03): cases (stacks × SLOW_DIRECTIONS incident directions) per option
#: set -- the defaults and PAPER_DEFAULTS 2^17 each, every other set 2^15: 1 179 648 cases
#: in all over the 30 sets.  BRDFGEN_ENERGY_SLOW_STACKS caps the stacks per set for a
#: smaller draw (the closing notes and docs/accuracy.md say which ran).
SLOW_DIRECTIONS = 64
SLOW_CASES_MAIN = 2 ** 17
SLOW_CASES_OTHER = 2 ** 15
SLOW_CASES = {o: SLOW_CASES_MAIN if o in (ModelOptions(), PAPER_DEFAULTS) else SLOW_CASES_OTHER
              for o in OPTION_SETS}
assert sum(SLOW_CASES.values()) >= 10 ** 6
SLOW_STACKS_CAP = int(os.environ.get("BRDFGEN_ENERGY_SLOW_STACKS", "0")) or None
#: a file the slow draw appends one JSON line per stack to (set, stack, its largest albedo,
#: the cases each level judged, seconds): the record of what ran, even of a run cut short
SLOW_LOG = os.environ.get("BRDFGEN_ENERGY_SLOW_LOG")

#: the slow draw's escalating rule (albedo_quadrature.escalating_albedos): every case by
#: the cheap quadrature (CHEAP_N, without the per-direction lobe components, f in
#: float32), every case whose cheap albedo exceeds 1 + ENERGY_TOL − CHEAP_MARGIN by the
#: full one (ALBEDO_N, the default suite's, float64), and every case whose full albedo
#: exceeds 1 + ENERGY_TOL − FULL_MARGIN by REFERENCE_N (float64).  Each margin is SAFETY
#: × that level's largest under-estimate against n = 128 over scripts/energy_two_level.py's
#: validation draw (5 option sets × 4 hard stacks -- SLOW_DRAW_STACK, ISSUE_STACK, two
#: anisotropic coats over anisotropic bases -- and 12 drawn ones, 0°–89.99°): the cheap
#: level 2.23e-2, the full one 2.14e-2 (both on the first anisotropic stack at 89.9°–89.99°
#: under statistical sets; median 2e-4 / 5e-5).  n = 192 is within 6e-4 of n = 256 there
#: (convergence) and on the slow draw's counterexamples (counterexamples).
#: float32 evaluations move the full level's albedo by up to 1.3e-4 (median 3e-8), so the
#: levels that judge evaluate in float64; the cheap level's float32 is inside its margin.
CHEAP_N = 24
REFERENCE_N = 192
CHEAP_UNDER_ESTIMATE = 2.23e-2
FULL_UNDER_ESTIMATE = 2.14e-2
SAFETY = 2.0
CHEAP_MARGIN = SAFETY * CHEAP_UNDER_ESTIMATE
FULL_MARGIN = SAFETY * FULL_UNDER_ESTIMATE
SLOW_LEVELS = ((CHEAP_N, False, "float32", 1.0 + ENERGY_TOL - CHEAP_MARGIN),
               (ALBEDO_N, True, "float64", 1.0 + ENERGY_TOL - FULL_MARGIN),
               (REFERENCE_N, True, "float64", None))


def slow_albedos(layers, wi, options):
    """:func:`max_albedos` by the slow draw's escalating rule: (K,) and the level that
    judged each case (K,): 0 cheap, 1 full, 2 reference."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BrdfgenWarning)
        m = Material.from_dict({"layers": layers}, name="energy")
    return escalating_albedos(m, np.atleast_2d(wi), options, SLOW_LEVELS)


def slow_directions(seed, issue=False):
    """SLOW_DIRECTIONS incident directions (a quarter of them within 1° of the horizon,
    down to 89.99°), drawn from ``seed``; the first at 89° for the issue's stack."""
    rng = np.random.default_rng(seed)
    theta = np.concatenate([rng.uniform(0.0, 89.0, 3 * SLOW_DIRECTIONS // 4),
                            89.99 - rng.uniform(0.0, 0.99, SLOW_DIRECTIONS // 4)])
    theta[0] = 89.0 if issue else theta[0]
    return _incident(theta, rng.uniform(0, 2 * np.pi, theta.size))


@pytest.mark.slow
@pytest.mark.parametrize("options", OPTION_SETS, ids=_oid)
def test03_directional_albedo_large_draw(options):
    """SLOW_CASES[options] / SLOW_DIRECTIONS stacks (hypothesis, derandomized; capped by
    BRDFGEN_ENERGY_SLOW_STACKS) + the issue's example, SLOW_DIRECTIONS directions each,
    every case ≤ 1 + ENERGY_TOL by the escalating rule (SLOW_LEVELS); prints the stacks,
    the cases, how many each level judged, the largest albedo and the rate."""
    count = SLOW_CASES[options] // SLOW_DIRECTIONS
    count = min(count, SLOW_STACKS_CAP) if SLOW_STACKS_CAP else count
    seen = {"stacks": 0, "cases": 0, "levels": [0] * len(SLOW_LEVELS), "max": 0.0,
            "where": None}
    done = set()
    start = time.perf_counter()

    # no shrinking: each step would be a quadrature; a counterexample is reported as drawn
    @settings(max_examples=count, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck), phases=(Phase.explicit, Phase.generate))
    @given(layers=stacks(), seed=st.integers(0, 2 ** 32 - 1))
    @example(layers=ISSUE_STACK, seed=0)
    def draw(layers, seed):
        wi = slow_directions(seed, layers is ISSUE_STACK)
        a, level = slow_albedos(layers, wi, options)
        i = int(np.argmax(a))
        case = json.dumps([layers, seed])
        if case not in done:    # hypothesis runs a failing example again to report it
            done.add(case)
            seen["stacks"] += 1
            seen["cases"] += a.size
            for j in range(len(SLOW_LEVELS)):
                seen["levels"][j] += int(np.sum(level == j))
            if a[i] > seen["max"]:
                seen.update(max=float(a[i]), where=(layers, wi[i].tolist(), int(level[i])))
            if SLOW_LOG:
                with open(SLOW_LOG, "a") as log:
                    log.write(json.dumps({
                        "set": _oid(options), "stack": layers, "max": float(a[i]),
                        "wi": wi[i].tolist(), "levels": np.bincount(level, minlength=len(
                            SLOW_LEVELS)).tolist(), "t": time.perf_counter() - start}) + "\n")
        assert np.all(a <= 1.0 + ENERGY_TOL), (layers, wi[i].tolist(), float(a[i]),
                                               f"level {level[i]}")

    try:
        draw()
    finally:
        wall = time.perf_counter() - start
        judged = ", ".join(f"{c} at n = {lv[0]}" for c, lv in zip(seen["levels"], SLOW_LEVELS))
        print(f"\n[test03 {_oid(options)}] {seen['stacks']} stacks, {seen['cases']} cases "
              f"judged {judged}; largest albedo {seen['max']:.5f} at {seen['where']}; "
              f"{wall:.0f} s, {seen['cases'] / max(wall, 1e-9):.2f} cases/s", flush=True)


@pytest.mark.parametrize("options", [ModelOptions(), PAPER_DEFAULTS, WORST_STATISTICAL],
                         ids=["defaults", "paper", "worst-statistical"])
def test03b_the_escalating_rule_escalates_the_hard_cases(options):
    """On the hard stacks' hard directions (the slow draw's counterexample, the issue's
    example at grazing light) the slow draw's cheap level stays within its measured
    under-estimate of the full level, so a case above the bound cannot pass on the cheap
    level alone; each level passes a case on exactly when its albedo exceeds its
    threshold; no case within the cheap margin of the bound stays on the cheap level (the
    issue's example at 89.99° under PAPER_DEFAULTS and the worst statistical set, ≈ 0.99,
    is one); and the full level's value is the default suite's (max_albedos)."""
    for layers, wi in ((SLOW_DRAW_STACK, np.concatenate(
            [[[-0.0557, 0.9984, 0.00716]], _incident([0.0, 89.0, 89.99], np.radians(93.2))])),
                       (ISSUE_STACK, _incident([0.0, 89.0, 89.9, 89.99], 0.3))):
        wi = wi / np.linalg.norm(wi, axis=-1, keepdims=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BrdfgenWarning)
            m = Material.from_dict({"layers": layers}, name="energy")
        cheap = directional_albedos(m, wi, options, CHEAP_N, SLOW_LEVELS[0][2],
                                    follow_lobes=False).max(-1)
        full = max_albedos(layers, wi, options)
        assert np.all(full - cheap <= CHEAP_UNDER_ESTIMATE), (full - cheap).tolist()
        a, level = slow_albedos(layers, wi, options)
        np.testing.assert_array_equal(level >= 1, cheap > SLOW_LEVELS[0][3])
        np.testing.assert_array_equal(level >= 2, (level >= 1) & (full > SLOW_LEVELS[1][3]))
        np.testing.assert_allclose(a[level == 1], full[level == 1], rtol=1e-9, atol=0)
        # no case whose (full) albedo is within the cheap margin of the bound stays on the
        # cheap level: under PAPER_DEFAULTS and the worst statistical set the issue's
        # example at 89.9°–89.99° (≈ 0.99) is such a case
        near = full > SLOW_LEVELS[0][3]
        assert np.all(level[near] >= 1), (full.tolist(), cheap.tolist())
        if layers is ISSUE_STACK and options != ModelOptions():
            assert near[3], full.tolist()


# -- limits --------------------------------------------------------------------------------
BASE = {"type": "conductor", "ior": "Cu", "alpha": [0.25, 0.08], "rotation_deg": 33}


@pytest.mark.parametrize("options", OPTION_SETS, ids=_oid)
def test04_index_matched_coat_vanishes(options, rng):
    """An IOR-1.0 coat (rough, rotated, no medium) over a stack equals the stack alone, on
    the twin and the device: brdfgen.model.optical_stack removes it before any model sees
    it (before that, the statistical sets with the exact top lobe other than fresnel +
    half missed it by 0.37 … 18 relative)."""
    below = [{"type": "dielectric", "ior": 1.6, "alpha": [0.05, 0.2], "rotation_deg": 70},
             BASE]
    coat = {"type": "dielectric", "ior": 1.0, "alpha": [0.2, 0.05], "rotation_deg": -10}
    wi, wo = random_directions(rng, 3000), random_directions(rng, 3000)
    for stack in ([BASE], below):
        for backend in ("numpy", "opencl"):
            a = brdfgen.evaluate(Material.from_dict({"layers": [coat] + stack}), wi, wo,
                                 backend=backend, options=options)
            b = brdfgen.evaluate(Material.from_dict({"layers": stack}), wi, wo,
                                 backend=backend, options=options)
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-300)


def test04b_which_interfaces_are_optically_absent():
    """optical_stack removes an index-matched dielectric (to REFR_MATCHED, against the
    medium above it) and nothing else: not a near-match, not the last layer, not one
    beside a medium (media sit between interfaces)."""
    base = {"type": "conductor", "ior": "Au", "alpha": 0.2}

    def kept(layers):
        m = Material.from_dict({"layers": layers})
        return [layer.to_dict() for layer in optical_stack(m).layers]

    def d(ior):
        return {"type": "dielectric", "ior": ior, "alpha": [0.3, 0.1], "rotation_deg": 20}
    medium = {"type": "medium", "thickness": 0.1, "sigma_a": [1.0] * 3}
    full = Material.from_dict({"layers": [base]}).layers
    assert kept([d(1.0), base]) == [x.to_dict() for x in full]
    assert kept([d(1.0 + 5e-7), base]) == [x.to_dict() for x in full]
    assert len(kept([d(1.0 + 2e-6), base])) == 2
    assert len(kept([d(1.5), d(1.5), base])) == 2          # matched to the coat above
    assert len(kept([d(1.5), d(1.5), d(1.5), base])) == 2  # one after the other
    assert len(kept([d(1.0), medium, base])) == 3
    assert len(kept([d(1.5), medium, d(1.5), base])) == 4
    assert len(kept([d(1.5), d(1.5)])) == 2                 # the last layer stays
    m = Material.from_dict({"layers": [d(1.5), base]})
    assert optical_stack(m) is m


@pytest.mark.parametrize("options", [ModelOptions(), PAPER_DEFAULTS,
                                     ModelOptions.from_dict({**PAPER_DEFAULTS.to_dict(),
                                                             "cosine": "view"})],
                         ids=_oid)
def test04c_lobes_and_tables_see_the_optical_stack(options):
    """brdfgen.lobes and the table baker's choice of evaluation see the stack without an
    index-matched coat, as evaluate does: the lobes are the stack's below (numbered by
    the original interfaces, the coat's with zero energy), and a coat over one interface
    bakes by rows (before: the coat's lobe was drawn from the model's own, discontinuous
    matched limit, and a view-driven set baked cells)."""
    from brdfgen.tables import table_spec
    from brdfgen.tables.kernel import table_evaluation
    coat = {"type": "dielectric", "ior": 1.0, "alpha": [0.2, 0.05], "rotation_deg": -10}
    w = np.array([0.4, -0.2, np.sqrt(0.8)])
    coated = Material.from_dict({"layers": [coat, BASE]})
    alone = Material.from_dict({"layers": [BASE]})
    a, b = brdfgen.lobes(coated, w, options), brdfgen.lobes(alone, w, options)
    assert [x.interface for x in a] == [0, 1]
    np.testing.assert_array_equal(a[0].energy, 0.0)
    assert (a[0].alpha_u, a[0].alpha_v, a[0].orientation_deg) == (0.2, 0.05, -10.0)
    np.testing.assert_array_equal(a[1].energy, b[0].energy)
    assert (a[1].alpha_u, a[1].alpha_v, a[1].orientation_deg) == \
        (b[0].alpha_u, b[0].alpha_v, b[0].orientation_deg)
    spec = table_spec(coated, (4, 8, 4, 8), options=options, format="merl4d")
    assert table_evaluation(coated, spec, options, 64) == \
        table_evaluation(alone, spec, options, 64) == "rows"


@pytest.mark.parametrize("options", OPTION_SETS, ids=_oid)
def test05_opaque_medium_leaves_the_coat(options, rng):
    coat = {"type": "dielectric", "ior": 1.5, "alpha": [0.1, 0.3], "rotation_deg": 15}
    m = Material.from_dict({"layers": [
        coat, {"type": "medium", "thickness": 1.0, "sigma_a": [500.0] * 3},
        {"type": "conductor", "ior": "Au", "alpha": 0.2}]})
    top = Material.from_dict({"layers": [coat]})
    wi, wo = random_directions(rng, 2000), random_directions(rng, 2000)
    a = brdfgen.evaluate(m, wi, wo, backend="numpy", options=options)
    b = brdfgen.evaluate(top, wi, wo, backend="numpy", options=options)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("options", [o for o in OPTION_SETS if o.exact_top], ids=_oid)
def test06_single_interface_is_the_exact_microfacet_brdf(options, rng):
    """Every option set with the exact top lobe (all but the statistical top-lobe sets,
    whose single interface is Belcour's lobe by definition) on the device and the twin."""
    m = Material.from_dict({"layers": [{"type": "conductor", "ior": "Au",
                                        "alpha": [0.3, 0.05], "rotation_deg": 20}]})
    wi, wo = random_directions(rng, 3000), random_directions(rng, 3000)
    p = m.pack()[0]
    want = interface_reflection_rgb(wi, wo, p[7], p[8], p[9], p[10], p[1:4], p[4:7])
    np.testing.assert_allclose(brdfgen.evaluate(m, wi, wo, backend="numpy", options=options),
                               want, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(brdfgen.evaluate(m, wi, wo, options=options), want,
                               rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("options", [o for o in OPTION_SETS if o.reciprocal], ids=_oid)
def test07_reciprocal_where_promised(options, rng):
    from layered_stacks import random_stack
    for _ in range(4):
        m = random_stack(rng, 4)
        wi, wo = random_directions(rng, 800), random_directions(rng, 800)
        a = brdfgen.evaluate(m, wi, wo, backend="numpy", options=options)
        b = brdfgen.evaluate(m, wo, wi, backend="numpy", options=options)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test08_which_sets_promise_reciprocity():
    assert ModelOptions().reciprocal and PAPER_DEFAULTS.reciprocal
    assert not ModelOptions(lobes="statistical", s_mode="angular", cosine="view").reciprocal

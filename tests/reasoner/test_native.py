"""The compiled core against the pure-Python engine: the same tags, the same proof order, the
same explanations, on random theories in all eight variants, the benchmark families and the
pouring theory's control cycles.

Exact equality (not only the tags): explanations cite earlier proof steps by their order, so a
port that tags right but in another order would explain differently.
"""

from __future__ import annotations

import itertools
import random
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reasoner import Options, load_theory, parse_theory_text
from reasoner.bench import clutter_facts, clutter_scene, family_lines, pouring_facts, pouring_theory
from reasoner.native import available, chosen

VARIANTS = list(itertools.product(("blocking", "propagating"), (True, False), (True, False)))
ATOMS = [f"a{i}" for i in range(8)]

needs_native = pytest.mark.skipif(not available(), reason="the native engine is not built here")


def test_the_native_engine_is_built_wherever_cargo_is() -> None:
    """scripts/setup.sh builds the core where a Rust toolchain is present; a silent fallback
    there would leave the compiled engine untested."""
    if shutil.which("cargo") is None:
        pytest.skip("no Rust toolchain here: the pure-Python engine runs")
    assert available(), "cargo is here but kbs_native is not installed: run scripts/setup.sh"


def test_the_core_built_is_the_version_this_python_calls() -> None:
    import tomllib

    from reasoner.native import CORE_VERSION

    cargo = tomllib.loads((Path(__file__).parents[2] / "native" / "Cargo.toml").read_text())
    assert cargo["package"]["version"] == CORE_VERSION
    if available():
        import kbs_native

        assert kbs_native.__version__ == CORE_VERSION


def test_auto_is_native_where_built_and_python_is_always_there() -> None:
    assert chosen(Options(engine="python")) == "python"
    assert chosen(Options()) == ("native" if available() else "python")
    with pytest.raises(ValueError, match="engine must be"):
        Options(engine="fast")


def same(theory, facts, opts: Options) -> None:
    """Both engines on the same ground theory: every array equal, every explanation equal."""
    py = theory.reason(facts, options=Options(**{**opts.__dict__, "engine": "python"}))
    nat = theory.reason(facts, options=Options(**{**opts.__dict__, "engine": "native"}))
    a, b = py.concl, nat.concl
    assert nat.stats()["engine"] == "native" and py.stats()["engine"] == "python"
    assert bytes(a.D) == bytes(b.D)
    assert bytes(a.d) == bytes(b.d)
    assert bytes(a.S) == bytes(b.S)
    assert list(a.stamp) == list(b.stamp)
    assert list(a.dstamp) == list(b.dstamp)
    assert bytes(a.unfounded) == bytes(b.unfounded)
    assert a.rounds == b.rounds
    assert [list(x or ()) for x in a.rules_for] == [list(x or ()) for x in b.rules_for]
    assert [list(x) for x in a.sup_over] == [list(x) for x in b.sup_over]
    assert [list(x) for x in a.sup_under] == [list(x) for x in b.sup_under]
    assert py.to_json()["+d"] == nat.to_json()["+d"]
    for lit in (py.to_json()["+d"] + py.to_json()["-d"])[:12]:
        assert py.explain(lit).to_text() == nat.explain(lit).to_text()


literal = st.builds(lambda a, n: ("-" if n else "") + a, st.sampled_from(ATOMS), st.booleans())
rule = st.tuples(
    st.sampled_from(["->", "=>", "=>", "=>", "~>"]),
    st.lists(literal, max_size=3, unique=True),
    literal,
)


@st.composite
def theories(draw) -> str:
    rules = draw(st.lists(rule, min_size=1, max_size=30))
    n = len(rules)
    lines = [f"r{i}: {', '.join(b)} {arrow} {h}" for i, (arrow, b, h) in enumerate(rules)]
    lines += [f">> {f}" for f in draw(st.lists(literal, max_size=3, unique=True))]
    pairs = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=10))
    lines += sorted({f"r{i} > r{j}" for i, j in pairs if i != j})
    return "\n".join(lines) + "\n"


@needs_native
@pytest.mark.parametrize(("ambiguity", "td", "wf"), VARIANTS)
@settings(
    max_examples=300, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(theories())
def test_random_theories_the_same_in_every_variant(ambiguity, td, wf, text) -> None:
    theory = parse_theory_text(text, "random.dfl")
    same(theory, [], Options(ambiguity=ambiguity, team_defeat=td, well_founded=wf))


@needs_native
@pytest.mark.parametrize("family", ["chain", "circle", "levels", "teams", "tree", "dag"])
@pytest.mark.parametrize("ambiguity", ["blocking", "propagating"])
def test_benchmark_families_the_same(family, ambiguity) -> None:
    theory = parse_theory_text("\n".join(family_lines(family, 2000)) + "\n", f"{family}.dfl")
    same(theory, [], Options(ambiguity=ambiguity))


@needs_native
def test_the_pouring_theory_and_a_cluttered_scene_cycle_by_cycle_the_same() -> None:
    """Templates grounded on each cycle's facts (the whole grounding and the goal-directed one)."""
    rng = random.Random(5)
    theory = parse_theory_text(pouring_theory(), "pouring.dfl")
    for _ in range(20):
        same(theory, pouring_facts(rng), Options())
    pour = load_theory([str(Path(__file__).parents[2] / "theories" / "pour.dfl")])
    scene = clutter_scene(12, rng)
    for _ in range(3):
        same(pour, clutter_facts(scene, rng), Options())

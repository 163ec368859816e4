"""Every public class's docstring names every keyword its constructor accepts, with its
default, and states the sense (maximise by default, ``minimize=True``); the Rust config
docs the docstrings are generated from are those of the Rust sources."""

import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest

import empowered as em
from empowered import _core

REPO = Path(__file__).resolve().parents[2]
PUBLIC_CLASSES = [vars(em)[n] for n in em.__all__ if inspect.isclass(vars(em).get(n))]
ALGORITHMS = list(em.ALGORITHMS)


def default_instance(cls):
    g = em.Gaussian.isotropic([0.0], 1.0)
    if cls is em.CmaEs:
        return cls([0.0], 0.5)
    if cls in (em.EmpoweredSkills, em.MixtureEmpoweredSkills):
        return cls(g, [-1.0], [1.0])
    if cls is em.ContextualReps:
        return cls(g, 1)
    if cls is em.ContextualEmpoweredSkills:
        return cls(g, 1, [-1.0], [1.0])
    return cls(g)


def test_every_algorithm_is_public_and_every_public_algorithm_is_listed():
    algorithms = {c for c in PUBLIC_CLASSES if issubclass(c, (em.SearchAlgorithm, em.ContextualSearchAlgorithm))}
    assert algorithms - {em.SearchAlgorithm, em.ContextualSearchAlgorithm} == set(ALGORITHMS)


@pytest.mark.parametrize("cls", PUBLIC_CLASSES, ids=lambda c: c.__name__)
def test_every_public_class_has_a_docstring(cls):
    assert cls.__doc__ and len(cls.__doc__.strip()) > 40, cls


@pytest.mark.parametrize("cls", ALGORITHMS, ids=lambda c: c.__name__)
def test_docstring_names_every_keyword_with_its_default(cls):
    doc = cls.__doc__
    alg = default_instance(cls)
    named = set(re.findall(r"^(\w+) : default (.+)$", doc, flags=re.M))
    names = {n for n, _ in named}
    # Every field of the Rust config, every Python-layer keyword, every constructor argument.
    expected = set(alg.config) | {"minimize"} | set(alg.stop_options)
    params = inspect.signature(cls.__init__).parameters
    expected |= {p for p, v in params.items() if v.kind is v.KEYWORD_ONLY}
    expected -= {"sigma0"}  # CmaEs: positional, documented as such
    assert expected <= names, f"{cls.__name__} docstring misses {sorted(expected - names)}"
    for p, v in params.items():
        if v.kind is v.POSITIONAL_OR_KEYWORD and p != "self":
            assert re.search(rf"^{p}\b", doc, flags=re.M) or f"{p}," in doc or f", {p}" in doc, p
    # The documented defaults are the run-time ones.
    defaults = dict(named)
    for key, value in alg.config.items():
        if key == "population_size" and cls in (em.Reps, em.EmpoweredSkills, em.MixtureEmpoweredSkills):
            assert defaults[key] == "max(50, 3·(d + 1))"
            assert value == em.default_population_size(1)
        elif key == "sigma0":
            assert "sigma0" in doc
        elif key != "features" or not cls.__name__.startswith("Contextual"):
            assert defaults[key] in (repr(value), f"{value:g}" if isinstance(value, float) else None), key
    assert "maximised by default" in doc and "minimize=True" in doc


@pytest.mark.parametrize(
    "cls", [em.EmpoweredSkills, em.MixtureEmpoweredSkills, em.ContextualEmpoweredSkills], ids=lambda c: c.__name__
)
def test_beta_guidance(cls):
    assert "Choosing β" in cls.__doc__ and "reward units" in cls.__doc__


def test_default_population_grows_with_the_dimension():
    for d in (1, 16, 30, 100):
        g = em.Gaussian.isotropic([0.0] * d, 1.0)
        assert em.Reps(g).population_size == max(50, 3 * (d + 1))
        assert em.EmpoweredSkills(g, [-1.0], [1.0]).population_size == max(50, 3 * (d + 1))
        assert em.MixtureEmpoweredSkills(g, [-1.0], [1.0]).population_size == max(50, 3 * (d + 1))
    assert em.Reps(em.Gaussian.isotropic([0.0] * 30, 1.0), population_size=12).population_size == 12


def test_the_config_docs_are_those_of_the_rust_sources():
    script = REPO / "scripts" / "gen_config_docs.py"
    if not script.exists():
        pytest.skip("needs the source tree")
    subprocess.run([sys.executable, str(script), "--check"], check=True)


def test_help_shows_the_keywords():
    text = inspect.getdoc(em.Reps)
    assert "epsilon : default 0.5" in text and "KL bound" in text
    assert _core.Reps.__doc__  # the Rust class keeps its own one-line doc

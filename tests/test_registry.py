"""The estimator registry and the three plug-in routes, installing nothing globally.

Routes proven here with the dead-reckoning estimator of ``plugin_example.py``:
(1) ``@register`` / ``register()``; (2) a ``"package.module:ClassName"`` string
given to ``make``; (3) an entry point in group ``filter_zoo.estimators`` of a
throwaway distribution (a ``*.dist-info`` directory) put on ``sys.path``.
"""

from __future__ import annotations

import importlib
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from filter_zoo import estimators
from filter_zoo.estimators import (
    Estimator,
    GaussianPrior,
    Model,
    UniformPrior,
    available,
    load,
    make,
    register,
    spec,
    unregister,
)
from filter_zoo.estimators.checks import check_estimator
from filter_zoo.estimators.registry import ENTRY_POINT_GROUP

TESTS_DIRECTORY = Path(__file__).resolve().parent
BUILT_INS = ("amcl", "ckf", "ekf", "enkf", "grid", "gsf", "iekf", "inekf", "pf", "pf-seed", "rpf", "ukf")
PLUGIN_PACKAGE = "filter_zoo_plugin_demo"


@pytest.fixture
def example_module(monkeypatch: pytest.MonkeyPatch):
    """``plugin_example`` importable by name (``tests`` is not a package), as a plug-in author's module is."""
    monkeypatch.syspath_prepend(str(TESTS_DIRECTORY))
    return importlib.import_module("plugin_example")


@pytest.fixture
def registered(monkeypatch: pytest.MonkeyPatch):
    """Names registered during a test are removed afterwards."""
    names: list[str] = []
    yield names
    for name in names:
        unregister(name)


@pytest.fixture
def plugin_site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, example_module):
    """A throwaway installed distribution: a package plus its ``.dist-info`` with an entry point.

    Returns the site directory; it is on ``sys.path`` only for this test.
    """
    site = tmp_path / "site"
    package = site / PLUGIN_PACKAGE
    package.mkdir(parents=True)
    (package / "__init__.py").write_text('"""A third-party filter-zoo plug-in for the tests."""\n')
    (package / "filters.py").write_text(
        textwrap.dedent(
            '''
            """Filters shipped by the demo plug-in."""
            from plugin_example import DeadReckoning

            class CautiousDeadReckoning(DeadReckoning):
                """Dead reckoning that doubles the assumed odometry noise."""

                description = "Dead reckoning with doubled odometry noise (demo plug-in)"

                def __init__(self, model, *, noise_scale=2.0):
                    super().__init__(model, noise_scale=noise_scale)

            NOT_AN_ESTIMATOR = 42
            '''
        )
    )
    info = site / "filter_zoo_plugin_demo-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: filter-zoo-plugin-demo\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\n"
        f"demo-cautious = {PLUGIN_PACKAGE}.filters:CautiousDeadReckoning\n"
        f"demo-broken = {PLUGIN_PACKAGE}.filters:NOT_AN_ESTIMATOR\n"
    )
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    yield site
    for name in [name for name in sys.modules if name == PLUGIN_PACKAGE or name.startswith(PLUGIN_PACKAGE + ".")]:
        del sys.modules[name]


def _run_briefly(estimator: Estimator) -> np.ndarray:
    estimator.reset(GaussianPrior([0.0, -1.0, 0.0], np.diag([1e-4, 1e-4, 1e-4])), np.random.default_rng(0))
    for _ in range(10):
        estimator.predict(0.1, 0.0, 0.1)
        estimator.update(np.full(estimator.model.rangefinder.beam_count, np.inf))
    return estimator.estimate().mean


# --------------------------------------------------------------------------- built-ins and listing
def test_available_lists_every_built_in_with_a_one_line_description():
    listing = available()
    assert set(BUILT_INS) <= set(listing)
    assert list(listing) == sorted(listing)
    for name in BUILT_INS:
        assert isinstance(listing[name], str) and listing[name]
        assert "\n" not in listing[name]


def test_the_listing_reads_each_built_ins_description_from_its_class():
    listing = available()
    for name in BUILT_INS:
        assert listing[name] == load(name).description
        assert spec(name).description == ""  # no second copy in the registry


def test_listing_built_ins_imports_no_pybullet_and_resolving_one_imports_only_its_module():
    code = (
        "import sys, filter_zoo.estimators as estimators; estimators.load('ekf'); "
        "print(sorted(m for m in sys.modules if m.startswith('filter_zoo.estimators.particle.'))); "
        "estimators.available(); print('pybullet' in sys.modules)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.split("\n")[:2] == ["[]", "False"]


def test_spec_of_a_built_in_names_its_module_without_importing_it():
    entry = spec("pf")
    assert entry.name == "pf"
    assert entry.entry_point == "filter_zoo.estimators.particle.sir:ParticleFilter"


# --------------------------------------------------------------------------- errors
def test_unknown_name_lists_the_available_ones():
    with pytest.raises(ValueError) as error:
        make("no-such-filter", Model())
    message = str(error.value)
    assert "'no-such-filter'" in message
    for name in BUILT_INS:
        assert name in message


def test_unknown_parameter_is_rejected_naming_it_and_the_accepted_ones(example_module, registered):
    register("dead-reckoning")(example_module.DeadReckoning)
    registered.append("dead-reckoning")
    with pytest.raises(ValueError, match=r"no parameter 'particles'.*\['noise_scale'\]"):
        make("dead-reckoning", Model(), particles=10)


def test_duplicate_name_is_rejected_unless_overwriting(example_module, registered):
    register("dead-reckoning", example_module.DeadReckoning)
    registered.append("dead-reckoning")
    with pytest.raises(ValueError, match="already registered"):
        register("dead-reckoning", "plugin_example:DeadReckoning")
    with pytest.raises(ValueError, match="already registered"):
        register("dead-reckoning")(example_module.DeadReckoning)
    register("dead-reckoning", "plugin_example:DeadReckoning", description="replaced", overwrite=True)
    assert available()["dead-reckoning"] == "replaced"
    assert load("dead-reckoning") is example_module.DeadReckoning


def test_built_in_names_are_protected_from_accidental_replacement():
    with pytest.raises(ValueError, match="already registered"):
        register("pf", "plugin_example:DeadReckoning")
    assert spec("pf").entry_point == "filter_zoo.estimators.particle.sir:ParticleFilter"


def test_non_estimator_targets_are_rejected(registered):
    with pytest.raises(ValueError, match="not a subclass of filter_zoo.estimators.Estimator"):
        register("not-a-filter")(dict)
    assert "not-a-filter" not in available()
    register("sqrt", "math:sqrt")
    registered.append("sqrt")
    with pytest.raises(ValueError, match="not a subclass of filter_zoo.estimators.Estimator"):
        make("sqrt", Model())
    assert available()["sqrt"].startswith("(cannot load:")
    with pytest.raises(ValueError, match="not a subclass of filter_zoo.estimators.Estimator"):
        make("math:pi", Model())


def test_unimportable_targets_name_the_module_or_attribute():
    with pytest.raises(
        ValueError,
        match=r"cannot import module 'no_such_package_xyz\.filters' \(No module named 'no_such_package_xyz'\)",
    ):
        make("no_such_package_xyz.filters:Filter", Model())
    with pytest.raises(ValueError, match="module 'filter_zoo.estimators.registry' has no attribute 'Missing'"):
        make("filter_zoo.estimators.registry:Missing", Model())


@pytest.mark.parametrize("bad_name", ["", "has space", "-leading-dash", "semi;colon", 3])
def test_bad_names_are_rejected(bad_name):
    with pytest.raises(ValueError, match="estimator name"):
        register(bad_name, "plugin_example:DeadReckoning")


@pytest.mark.parametrize("bad_target", ["plugin_example.DeadReckoning", "plugin_example:", ":DeadReckoning", "a b:C"])
def test_malformed_entry_point_strings_are_rejected(bad_target):
    with pytest.raises(ValueError, match="package.module:ClassName"):
        register("malformed", bad_target)
    assert "malformed" not in available()


# --------------------------------------------------------------------------- route 1: register
def test_route_register_decorator_on_a_class_defined_in_a_test_module(example_module, registered):
    @register("scaled-dead-reckoning")
    class ScaledDeadReckoning(example_module.DeadReckoning):
        """Dead reckoning trusting the odometry less: a plug-in defined inline."""

        def __init__(self, model, *, noise_scale: float = 4.0) -> None:
            super().__init__(model, noise_scale=noise_scale)

    registered.append("scaled-dead-reckoning")
    assert ScaledDeadReckoning.__name__ == "ScaledDeadReckoning"  # the decorator returns the class itself
    # A description comes from the class attribute (inherited here), else the docstring's first line.
    assert available()["scaled-dead-reckoning"] == example_module.DeadReckoning.description
    built = make("scaled-dead-reckoning", Model())
    assert type(built) is ScaledDeadReckoning
    assert built.get_params() == {"noise_scale": 4.0}
    # 10 noise-free predicts of 1 cm straight east from (0, -1, 0).
    np.testing.assert_allclose(_run_briefly(built), [0.1, -1.0, 0.0], atol=1e-12)


def test_route_register_call_with_a_class_and_a_docstring_description(example_module, registered):
    class Plain(example_module.DeadReckoning):
        """First line becomes the listing.

        Not this one.
        """

        description = ""

    register("plain-dead-reckoning", Plain)
    registered.append("plain-dead-reckoning")
    assert available()["plain-dead-reckoning"] == "First line becomes the listing."
    assert isinstance(make("plain-dead-reckoning", Model(), noise_scale=0.5), Plain)


# --------------------------------------------------------------------------- route 2: strings
def test_route_module_class_string_passed_to_make(example_module):
    built = make("plugin_example:DeadReckoning", Model(), noise_scale=2.0)
    assert type(built) is example_module.DeadReckoning
    assert built.get_params() == {"noise_scale": 2.0}
    np.testing.assert_allclose(_run_briefly(built), [0.1, -1.0, 0.0], atol=1e-12)
    # The string is accepted wherever a name is: spec, load, and the kit.
    assert load("plugin_example:DeadReckoning") is example_module.DeadReckoning
    assert spec("plugin_example:DeadReckoning").entry_point == "plugin_example:DeadReckoning"


def test_route_dotted_string_to_a_module_written_in_a_temporary_package(plugin_site):
    built = make(f"{PLUGIN_PACKAGE}.filters:CautiousDeadReckoning", Model())
    assert type(built).__name__ == "CautiousDeadReckoning"
    assert built.get_params() == {"noise_scale": 2.0}


def test_a_string_registered_under_a_name_is_imported_only_when_used(registered, example_module, monkeypatch):
    monkeypatch.delitem(sys.modules, "plugin_example")  # restored afterwards
    register("lazy-dead-reckoning", "plugin_example:DeadReckoning", description="lazy")
    registered.append("lazy-dead-reckoning")
    available()
    assert "plugin_example" not in sys.modules  # the description was given, so nothing was imported
    assert make("lazy-dead-reckoning", Model()).get_params() == {"noise_scale": 1.0}
    assert "plugin_example" in sys.modules


# --------------------------------------------------------------------------- route 3: entry points
def test_route_entry_point_of_an_installed_distribution(plugin_site):
    listing = available()
    assert listing["demo-cautious"] == "Dead reckoning with doubled odometry noise (demo plug-in)"
    assert spec("demo-cautious").entry_point == f"{PLUGIN_PACKAGE}.filters:CautiousDeadReckoning"
    built = make("demo-cautious", Model(), noise_scale=3.0)
    assert type(built).__name__ == "CautiousDeadReckoning"
    assert built.get_params() == {"noise_scale": 3.0}
    np.testing.assert_allclose(_run_briefly(built), [0.1, -1.0, 0.0], atol=1e-12)
    # The kit takes the plug-in's name like any built-in's.
    assert check_estimator("demo-cautious").passed


def test_entry_point_to_a_non_estimator_is_listed_as_unloadable_and_refused(plugin_site):
    assert available()["demo-broken"].startswith("(cannot load:")
    with pytest.raises(ValueError, match="demo-broken.*not a subclass of filter_zoo.estimators.Estimator"):
        make("demo-broken", Model())


def test_entry_points_vanish_with_the_distribution(plugin_site, monkeypatch):
    assert "demo-cautious" in available()
    monkeypatch.setattr(sys, "path", [entry for entry in sys.path if entry != str(plugin_site)])
    importlib.invalidate_caches()
    assert "demo-cautious" not in available()
    with pytest.raises(ValueError, match="unknown estimator 'demo-cautious'"):
        make("demo-cautious", Model())


def test_a_registered_name_takes_precedence_over_an_entry_point(plugin_site, registered, example_module):
    register("demo-cautious", example_module.DeadReckoning, description="local override")
    registered.append("demo-cautious")
    assert available()["demo-cautious"] == "local override"
    assert type(make("demo-cautious", Model())) is example_module.DeadReckoning


def test_package_exports_the_registry_functions():
    assert estimators.make is make and estimators.register is register and estimators.available is available


def test_a_plug_in_declares_its_constraints_and_the_registry_checks_them_up_front():
    from plugin_example import DeadReckoning

    with pytest.raises(ValueError, match=r"DeadReckoning: noise_scale must be a finite number >= 0, got -1\.0"):
        DeadReckoning.validate_params({"noise_scale": -1.0})
    instance = DeadReckoning(Model(), noise_scale=-1.0)  # the constructor only stores
    with pytest.raises(ValueError, match="noise_scale must be a finite number >= 0"):
        instance.reset(UniformPrior(), np.random.default_rng(0))

"""The one validation mechanism (robust_centroidal.validation) and the layout of the package."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from robust_centroidal.config.planner import config_from_dict, load_config
from robust_centroidal.errors import ConfigError
from robust_centroidal.validation import (
    Integer,
    Interval,
    Nested,
    Number,
    Section,
    Vector,
    check_keys,
    setting,
)


@dataclasses.dataclass(frozen=True)
class _Inner(Section):
    section = "outer.inner"

    gain: float = setting(1.0, Number(0.0, lo_open=True))


@dataclasses.dataclass(frozen=True)
class _Outer(Section):
    section = "outer"

    count: int = setting(2, Integer(1, 5))
    span: tuple[float, float] = setting((0.0, 1.0), Interval(0.0, 10.0))
    axes: tuple[float, float, float] = setting((1, 1, 1), Vector(3, Number(0.0), ("x", "y", "z")))
    inner: _Inner = setting(_Inner(), Nested(_Inner))


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"count": 0}, r"outer.count must be in \[1, 5\], got 0"),
        ({"count": True}, r"outer.count must be an integer in \[1, 5\], got True"),
        ({"span": [2.0, 1.0]}, r"outer.span must have min <= max, got \(2.0, 1.0\)"),
        ({"axes": [1, -1, 1]}, r"outer.axes\[y\] must be >= 0, got -1"),
        ({"axes": [1, 1]}, r"outer.axes must have 3 entries \(x, y, z\)"),
        ({"inner": {"gain": -0.3}}, r"outer.inner.gain must be > 0, got -0.3"),
        ({"inner": {"gian": 1.0}}, r"unknown key\(s\) in outer.inner: gian; valid keys: gain"),
        ({"cuont": 1}, r"unknown key\(s\) in outer: cuont; valid keys: count, span, axes, inner"),
        ([1, 2], r"outer must be a mapping, got list"),
    ],
)
def test_rules_name_the_field_and_what_it_accepts(data, message):
    with pytest.raises(ConfigError, match=message):
        _Outer.from_dict(data)


def test_from_dict_normalizes_and_keeps_the_base():
    base = _Outer(count=3, inner=_Inner(gain=2.0))
    out = _Outer.from_dict({"span": [1, "1e1"], "inner": {}}, base=base)
    assert out.count == 3 and out.inner.gain == 2.0  # not given: the base's
    assert out.span == (1, 10.0)  # a list becomes a tuple, a YAML exponent string a number
    assert _Outer.from_dict(None, base=base) is base
    assert _Outer.from_dict({"inner": None}, base=base).inner == base.inner
    with pytest.raises(ConfigError, match="outer.count"):
        dataclasses.replace(out, count=9)  # construction always validates
    with pytest.raises(ConfigError, match=r"unknown section\(s\) in x: b; valid sections: a"):
        check_keys({"a": 1, "b": 2}, ["a"], "x", kind="section")


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"uncertainty": {"colour": 1}}, r"unknown key\(s\) in uncertainty: colour"),
        ({"uncertainty": {"lqr_r": 0.0}}, r"uncertainty.lqr_r entries must be finite and > 0"),
        ({"wholebody": {"weights": {"swing": 1}}}, r"unknown key\(s\) in wholebody.weights"),
        ({"wholebody": {"settings": {"cone_facets": 5}}}, r"cone_facets must be even, got 5"),
        ({"wholebody": {"scp_reference": "warm"}}, r"wholebody.scp_reference must be one of"),
        ({"simulation": {"push_sigma": -1}}, r"simulation: scenario.push_sigma must be in"),
        ({"simulation": {"ice": {"kp": 1.0}}}, r"unknown key\(s\) in simulation: ice"),
        ({"uncertainty": [0.1]}, r"uncertainty must be a mapping, got list"),
    ],
)
def test_every_section_of_a_config_is_validated_when_it_loads(section, message):
    """Also in nominal mode and without the whole-body stage: before any planning."""
    with pytest.raises(ConfigError, match=message):
        config_from_dict({"gait": {"type": "trot"}, **section})
    trot = load_config("solo12_trot")
    with pytest.raises(ConfigError, match=message):
        dataclasses.replace(trot, sections={**trot.sections, **section})


def test_the_wholebody_weights_not_given_are_the_gaits_column():
    from robust_centroidal.wholebody import WholeBodyWeights

    config = config_from_dict({"gait": {"type": "bound"}, "wholebody": {"weights": {}}})
    assert config.wholebody.weights == WholeBodyWeights.for_gait("bound")
    config = config_from_dict({"gait": {"type": "bound"}, "wholebody": {"rounds": 2}})
    opts = config.wholebody
    assert opts.weights == WholeBodyWeights.for_gait("bound") and opts.rounds == 2


def _imported_modules(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", f"{code}\nimport sys\nprint(' '.join(sorted(sys.modules)))"],
        capture_output=True,
        text=True,
        check=True,
    )
    return set(out.stdout.split())


def test_configs_and_wholebody_settings_load_without_crocoddyl():
    modules = _imported_modules(
        "from robust_centroidal.config.planner import load_config\n"
        "import robust_centroidal.wholebody\n"
        "import robust_centroidal.pipeline, robust_centroidal.campaign\n"
        "load_config('solo12_trot').wholebody"
    )
    assert "robust_centroidal.config.wholebody" in modules
    assert "crocoddyl" not in modules and "pybullet" not in modules


@pytest.mark.slow
def test_no_library_module_imports_jax():
    """jax is a development dependency (one test compares with it), not a runtime one."""
    modules = _imported_modules(
        "import importlib, pkgutil, robust_centroidal\n"
        "for m in pkgutil.walk_packages(robust_centroidal.__path__, 'robust_centroidal.'):\n"
        "    importlib.import_module(m.name)"
    )
    assert "robust_centroidal.wholebody.solver" in modules  # every module was imported
    assert not any(m == "jax" or m.startswith("jax.") for m in modules)


def test_plan_hashes_are_those_of_earlier_databases():
    """A campaign reuses the plans in its store while a plan's config hash (config, mode,
    planner name) is unchanged, so reorganizing the code must not change it. The hashes below
    were computed for this config by the code before the package was reorganized (version
    0.1.0, which recorded e.g. 3c898ca2220178a6 for the paper's nominal trot)."""
    from robust_centroidal.campaign.runner import config_hash, default_planner, planner_id

    assert planner_id(default_planner) == "robust_centroidal.campaign.runner.default_planner"
    config = config_from_dict(
        {
            "name": "pinned",
            "robot": "solo12",
            "gait": {"type": "bound", "n_steps": 2, "step_length": 0.2},
            "cost": {"com": 10000, "force_y": "1e2"},  # an int and a YAML exponent string
            "constraints": {"mu": 0.6, "reach": [1, 1.0, 0.5]},
            "scp": {"max_iterations": 40, "qp": {"eps_abs": 1e-8}},
            "uncertainty": {"friction_risk": 0.05, "sigma_w": [0.01] * 9},
            "wholebody": {"rounds": 2, "weights": {"swing_foot": 1e5}},
        }
    )
    assert config_hash(config, "stochastic", default_planner) == "69aa345a236e7c48"
    assert config_hash(config, "nominal", default_planner) == "818d3da7abb5b822"

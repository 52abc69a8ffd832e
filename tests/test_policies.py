"""Policies (docs/policies.md), without SUMO: the observation, loading by name, module
and file, params, every error of the interface as one line, the scenario and study keys,
the ``hexbridge policies`` command and the example laws."""

from __future__ import annotations

import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hexbridge.cli import main
from hexbridge.errors import ConfigError, PolicyError
from hexbridge.model.config import load_scenario, scenario_from_dict
from hexbridge.model.costs import cell_costs, hold_first_arc_costs, scaled_u
from hexbridge.model.geometry import HexGrid
from hexbridge.model.kt import KtCurve
from hexbridge.model.policies import (
    FIELDS,
    Curve,
    Fixed,
    Observation,
    aircraft_rng,
    call_following,
    call_kt,
    following_costs,
    following_hold_costs,
    load_policy,
    shares,
)
from hexbridge.study.spec import load_study, study_from_dict

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "policies"


def obs(rho=0.01, prev=None, t=100.0, seed=1, idx=0):
    return Observation(t, "a7", "ownship", (0, 1), (1, -1, 2), 5, 4, 400.0, rho, 50.0, prev,
                       lambda: aircraft_rng(seed, idx))


def kt_of(mode="policy", **kw):
    data = {"kt": {"mode": mode, **kw}}
    return scenario_from_dict(data).kt


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# -- the observation ------------------------------------------------------------------

def test_observation_has_exactly_the_fields_and_is_read_only():
    o = obs()
    assert set(FIELDS) | {"rng"} == {"t_s", "aircraft", "fleet_class", "cell", "dest",
                                     "in_airspace", "n", "area_sq_mi", "rho", "range_miles",
                                     "prev_kt", "rng"}
    assert (o.t_s, o.aircraft, o.cell, o.dest, o.n, o.prev_kt) == (100.0, "a7", (0, 1),
                                                                    (1, -1, 2), 4, None)
    with pytest.raises(AttributeError, match="read-only"):
        o.rho = 1.0
    with pytest.raises(AttributeError):
        o.extra = 1


def test_the_generator_is_the_aircraft_s_own_and_seeded():
    a, b = obs(seed=3, idx=2).rng.random(3), obs(seed=3, idx=2).rng.random(3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, obs(seed=3, idx=1).rng.random(3))
    assert not np.array_equal(a, obs(seed=4, idx=2).rng.random(3))


# -- built-ins: the publication's laws through the same door ------------------------

def test_fixed_and_adaptive_modes_are_the_builtins():
    f = load_policy(kt_of("fixed", value=3.0))
    assert f.name == "fixed" and isinstance(f.instance, Fixed) and not f.uses_density
    assert f.record()["params"] == {"value": 3.0} and f.record()["source_sha256"]
    c = load_policy(kt_of("adaptive"))
    assert c.name == "curve" and isinstance(c.instance, Curve) and c.following is None
    for rho in (0.0, 0.004, 0.0076, 0.02):
        assert c.instance.kt(obs(rho)) == KtCurve()(rho)  # the same float
    by_name = load_policy(kt_of(policy="curve", params={"k_max": 3.0}))
    assert by_name.params == {"k_max": 3.0, "slope": 0.0005, "intercept": 15.193}


def test_the_plugin_curve_is_the_builtin_to_the_bit():
    from_file = load_policy(kt_of(policy=f"{EXAMPLES / 'curve.py'}:PaperCurve"))
    for rho in np.linspace(0.0, 0.03, 301):
        assert from_file.instance.kt(obs(float(rho))) == KtCurve()(float(rho))


# -- loading ----------------------------------------------------------------------------

def test_module_policy_and_effective_params(tmp_path, monkeypatch):
    write(tmp_path, "mylaws.py", '''
        class Half:
            """Half the density's thousandths."""
            def __init__(self, scale=0.5, *, floor=0.0):
                self.scale, self.floor = scale, floor
            def kt(self, obs):
                return max(self.floor, self.scale * obs.rho * 1000)
        ''')
    monkeypatch.syspath_prepend(str(tmp_path))
    p = load_policy(kt_of(policy="mylaws:Half", params={"floor": 1.0}))
    assert p.name == "mylaws:Half" and p.origin == "module mylaws:Half"
    assert p.params == {"scale": 0.5, "floor": 1.0}
    assert p.instance.kt(obs(0.01)) == 5.0
    sys.modules.pop("mylaws", None)


@pytest.mark.parametrize(("source", "params", "needle"), [
    ("class P:\n    pass\n", {}, "'p.py:P', kt: the class has no method kt(obs)"),
    ("class P:\n    def kt(self, obs):\n        return 1.0\n", {"alpha": 1},
     "'p.py:P', __init__: unknown param 'alpha' in kt.params; its params are none"),
    ("class P:\n    def __init__(self, a):\n        pass\n    def kt(self, obs):\n"
     "        return 1.0\n", {}, "__init__: param 'a' is required"),
    ("class P:\n    def __init__(self, a=1):\n        raise ValueError('no')\n"
     "    def kt(self, obs):\n        return 1.0\n", {}, "__init__: raised ValueError: no"),
    ("import nonexistent_pkg_xyz\n", {}, "'p.py:P', import:"),
    ("x = 1\n", {}, "import: hexbridge_policy_p_"),
])
def test_loading_errors_are_one_line_naming_policy_and_method(tmp_path, source, params,
                                                              needle):
    write(tmp_path, "p.py", source)
    with pytest.raises(PolicyError) as ei:
        load_policy(kt_of(policy=f"{tmp_path / 'p.py'}:P", params=params))
    msg = str(ei.value)
    assert needle in msg and "\n" not in msg


def test_unknown_names_and_modules_are_named(tmp_path):
    with pytest.raises(PolicyError, match="'nosuch', import: no policy of that name"):
        load_policy(kt_of(policy="nosuch"))
    with pytest.raises(PolicyError, match="'no_such_mod:X', import: cannot import"):
        load_policy(kt_of(policy="no_such_mod:X"))
    with pytest.raises(PolicyError, match="import: no such file"):
        load_policy(kt_of(policy=f"{tmp_path}/absent.py:X"))


# -- calls: kt and following checked -----------------------------------------------

@pytest.mark.parametrize(("ret", "needle"), [
    (math.nan, "kt: returned nan; k_t must be a finite number (aircraft a7, t = 100.00 s)"),
    (math.inf, "returned inf"), ("3", "returned str '3', not a number"),
    (None, "returned NoneType"),
])
def test_kt_results_are_checked(ret, needle):
    with pytest.raises(PolicyError) as ei:
        call_kt("mine", lambda o: ret, obs())
    assert needle in str(ei.value) and str(ei.value).startswith("policy 'mine', kt:")


def test_kt_that_raises_names_aircraft_and_time_and_keeps_the_cause():
    def bad(o):
        raise ZeroDivisionError("boom")
    with pytest.raises(PolicyError) as ei:
        call_kt("mine", bad, obs())
    assert str(ei.value) == ("policy 'mine', kt: raised ZeroDivisionError: boom (aircraft a7, "
                             "t = 100.00 s)")
    assert isinstance(ei.value.__cause__, ZeroDivisionError)
    assert call_kt("mine", lambda o: np.float32(-2.5), obs()) == -2.5  # negative is allowed


def test_following_results_are_checked():
    view = np.zeros((7, 6, 6))
    view[0, 1, 4] = 3.0
    with pytest.raises(PolicyError, match=r"following: returned shape \(6, 6\), the shares' "
                                          r"shape is \(7, 6, 6\) \(aircraft a1, t = 5.00 s\)"):
        call_following("p", lambda s, k: s[0], view, 1.0, "a1", 5.0)
    with pytest.raises(PolicyError, match="following: returned non-finite values"):
        call_following("p", lambda s, k: s * np.nan, view, 1.0, "a1", 5.0)
    with pytest.raises(PolicyError, match="following: raised ValueError"):
        call_following("p", lambda s, k: s.__setitem__(0, 1.0), view, 1.0, "a1", 5.0)


def test_publication_term_as_following_gives_the_builtin_costs():
    g = HexGrid(1, 2.5)
    U = scaled_u(g)
    rng = np.random.default_rng(5)
    view = rng.integers(0, 4, size=(7, 6, 6)).astype(float)
    F = call_following("p", lambda s, k: k * s, view, 4.5, "a", 0.0)
    # k * (T / s) against (k * T) / s: the same to rounding, not to the bit
    assert np.allclose(following_costs(U, F, 0.01), cell_costs(U, view, 4.5, 0.01),
                       rtol=1e-14, atol=1e-14)
    assert np.allclose(following_hold_costs(U[2], F[2], 1, 3, 0.01),
                       hold_first_arc_costs(U[2], view[2], 4.5, 1, 3, 0.01),
                       rtol=1e-14, atol=1e-14)
    assert np.allclose(shares(view).sum(axis=(1, 2))[view.sum(axis=(1, 2)) > 0], 1.0)


# -- scenario and study keys -------------------------------------------------------------

def test_kt_keys_are_checked():
    with pytest.raises(ConfigError, match="kt.policy: missing"):
        kt_of("policy")
    with pytest.raises(ConfigError, match='kt.policy: only with kt.mode = "policy"'):
        kt_of("adaptive", policy="curve")
    with pytest.raises(ConfigError, match="kt.params: only with"):
        kt_of("fixed", params={"value": 1.0})
    with pytest.raises(ConfigError, match="kt.params.1x: must be a Python identifier"):
        kt_of(policy="curve", params={"1x": 1})
    with pytest.raises(ConfigError, match="kt.mode: must be one of adaptive, fixed, policy"):
        kt_of("sigmoid")
    with pytest.raises(ConfigError, match="kt.policy: must be NAME"):
        kt_of(policy="mod:")


def test_file_paths_are_relative_to_the_scenario_and_the_study(tmp_path):
    sub = tmp_path / "scen"
    sub.mkdir()
    (sub / "s.toml").write_text('[kt]\nmode = "policy"\npolicy = "laws/p.py:P"\n'
                                '[kt.params]\nhigh = 2.0\n')
    sc = load_scenario(sub / "s.toml", {"kt.params.low": 1.0})
    assert sc.kt.policy == f"{(sub / 'laws' / 'p.py').resolve()}:P"
    assert sc.kt.params == {"high": 2.0, "low": 1.0}
    st = study_from_dict({"base": {}, "configs": {"mine": {
        "kt.mode": "policy", "kt.policy": "laws/q.py:Q", "kt.params": {"x": 1.5}}}},
        folder=tmp_path)
    over = st.config("mine").override_dict
    assert over["kt.policy"] == f"{(tmp_path / 'laws' / 'q.py').resolve()}:Q"
    assert st.scenario("mine", 1).kt.params == {"x": 1.5}


# -- the command --------------------------------------------------------------------------

def test_policies_command_lists_builtins_and_describes_files(capsys):
    assert main(["policies"]) == 0
    out = capsys.readouterr().out
    assert "fixed  (built-in hexbridge.model.policies.builtin:Fixed)" in out
    assert "params: k_max=6.024, slope=0.0005, intercept=15.193" in out
    assert "The publication's sigmoid of the density in range" in out
    assert main(["policies", str(EXAMPLES / "threshold.py") + ":Threshold"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("threshold.py:Threshold  (file ")
    assert "params: rho_switch=0.0171257" in out and "low=0.0, high=6.024" in out
    assert "k_t = `low` below the density `rho_switch`" in out
    assert main(["policies", "no_such_policy"]) == 2
    err = capsys.readouterr().err
    assert "policy 'no_such_policy', import: no policy of that name" in err


# -- the examples ---------------------------------------------------------------------------

def example(name, cls, **params):
    return load_policy(kt_of(policy=f"{EXAMPLES / name}:{cls}", params=params))


def test_threshold_law():
    p = example("threshold.py", "Threshold")
    crit = 30.6 / 1786.78
    assert p.instance.kt(obs(crit * 0.99)) == 0.0 and p.instance.kt(obs(crit)) == 6.024
    assert example("threshold.py", "Threshold", rho_switch=0.001).instance.kt(obs(0.002)) \
        == 6.024
    with pytest.raises(PolicyError, match="__init__: raised ValueError: rho_switch"):
        example("threshold.py", "Threshold", rho_switch=0.0)


def test_smoothed_curve_moves_at_most_a_step():
    p = example("smoothed.py", "SmoothedCurve", step=0.5).instance
    assert p.kt(obs(0.02)) == pytest.approx(KtCurve()(0.02))  # at entry: the curve
    assert p.kt(obs(0.02, prev=0.0)) == 0.5
    assert p.kt(obs(0.0, prev=6.0)) == 5.5
    assert p.kt(obs(0.0076, prev=3.0)) == pytest.approx(KtCurve()(0.0076))


def test_squared_share_follows_strong_pairs_only():
    p = example("squared.py", "SquaredShare")
    share = np.zeros((7, 6, 6))
    share[0, 1, 4], share[0, 2, 5] = 0.8, 0.1
    F = p.following(share, 5.0)
    assert F[0, 1, 4] == pytest.approx(3.2) and F[0, 2, 5] == pytest.approx(0.05)
    assert p.instance.kt(obs(0.02)) == pytest.approx(KtCurve()(0.02))


def test_the_shipped_policy_study_and_claims_are_planned():
    st = load_study(ROOT / "scenarios" / "studies" / "policies.toml")
    assert st.config_names == ["fixed0", "fixed6", "adaptive", "threshold", "smoothed",
                               "squared"] and len(st.seeds) == 15
    for name in ("threshold", "smoothed", "squared"):
        kt = st.scenario(name, 1).kt
        assert kt.mode == "policy" and Path(kt.policy.rpartition(":")[0]).is_file()
        load_policy(kt)
    assert st.scenario("smoothed", 1).kt.params == {"step": 1.0}
    claims = load_study(ROOT / "scenarios" / "claims" / "policies.toml")
    assert claims.kind == "claims" and len(claims.configs) == 12  # 6 configurations, 2 forms


def test_a_package_registers_its_policy_by_entry_point(tmp_path, monkeypatch, capsys):
    """What an installed package's ``[project.entry-points."hexbridge.policies"]`` gives:
    a dist-info with entry_points.txt (as pip writes it) on the path."""
    (tmp_path / "mylaws_pkg").mkdir()
    (tmp_path / "mylaws_pkg" / "__init__.py").write_text(
        'class Busy:\n    """Full following in busy airspace."""\n'
        '    def __init__(self, rho_min=0.03):\n        self.rho_min = rho_min\n'
        '    def kt(self, obs):\n        return 6.0 if obs.rho >= self.rho_min else 0.0\n')
    info = tmp_path / "mylaws_pkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mylaws-pkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[hexbridge.policies]\nbusy = mylaws_pkg:Busy\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    p = load_policy(kt_of(policy="busy", params={"rho_min": 0.05}))
    assert p.name == "busy" and p.origin == "entry point mylaws_pkg:Busy (mylaws-pkg 0.1)"
    assert p.instance.kt(obs(0.06)) == 6.0 and p.instance.kt(obs(0.04)) == 0.0
    assert main(["policies"]) == 0
    out = capsys.readouterr().out
    assert "busy  (entry point mylaws_pkg:Busy (mylaws-pkg 0.1))" in out
    assert "Full following in busy airspace." in out
    sys.modules.pop("mylaws_pkg", None)


def test_defaults_toml_cannot_hold_are_recorded_as_their_repr(tmp_path):
    write(tmp_path, "d.py", '''
        class D:
            def __init__(self, table=None, weights=(1.0, 2.0)):
                self.table = table
            def kt(self, obs):
                return 0.0
        ''')
    rec = load_policy(kt_of(policy=f"{tmp_path / 'd.py'}:D")).record()
    assert rec["params"] == {"table": "None", "weights": [1.0, 2.0]}

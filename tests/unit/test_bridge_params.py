"""Bridge parameters: checks of bad input, the shipped SSV files, and the assumed section."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from fmus.bridge.model import BridgeModel
from fmus.bridge.params import FIVE_SPAN_SECTION, FIVE_SPAN_SPANS, BridgeParams
from fmus.bridge.section import five_span_box

ROOT = Path(__file__).resolve().parents[2]
SSV_NS = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}


def read_ssv(path: Path) -> dict[str, object]:
    """Parameter name -> value of an SSP 1.0 parameter set (Real, Integer, Boolean, String)."""
    out: dict[str, object] = {}
    for p in ET.parse(path).getroot().iterfind("ssv:Parameters/ssv:Parameter", SSV_NS):
        (value,) = list(p)
        tag = value.tag.split("}")[1]
        raw = value.get("value")
        out[p.get("name")] = {"Real": float, "Integer": int, "String": str}.get(
            tag, lambda s: s == "true"
        )(raw)
    return out


# ----------------------------------------------------------------------------- bad input
BAD = [
    (dict(spans=(55.0, -70.0)), "span 2 length"),
    (dict(spans=(55.0, math.nan)), "span 2 length"),
    (dict(spans=()), "spans is empty"),
    (dict(E=0.0), "E = 0.0"),
    (dict(Iy=-1.0), "Iy = -1.0"),
    (dict(J=math.nan), "J = nan"),
    (dict(m=math.inf), "m = inf"),
    (dict(element_size=0.0), "element_size"),
    (dict(zeta=1.5), "zeta = 1.5"),
    (dict(damping="viscous"), "damping = 'viscous'"),
    (dict(f_cut=-1.0), "f_cut = -1.0"),
    (dict(f_cut=0.1), "keeps no mode"),
    (dict(f_cut=0.0, n_modes_max=0), "keep every mode"),
    (dict(supports="yzt,yzt,q,xyzt,yzt,yzt"), "support 3 code 'q'"),
    (dict(supports="yzt,xyzt"), "has 2 codes, expected 6"),
    (dict(supports="yzt,yzt,yzt,yzt,yzt,yzt"), "fix no support longitudinally"),
    (dict(spans=(30.0,), supports="xyzt,-"), "mechanism"),
    (dict(damping="rayleigh", rayleigh_f1=5.0, rayleigh_f2=2.0), "Rayleigh frequencies"),
]


@pytest.mark.parametrize(("overrides", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_parameters_raise_a_clear_error(overrides, message):
    with pytest.raises(ValueError, match="^Bridge: ") as info:
        BridgeModel.from_params(**overrides)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", ["x", "y", "Fz", "Fy"])
def test_non_finite_load_input_names_the_slot(name):
    m = BridgeModel.from_params(spans=(30.0,), f_cut=20.0)
    loads = {"x": np.array([5.0, 10.0]), "y": np.zeros(2), "Fz": np.ones(2), "Fy": np.zeros(2)}
    loads[name][1] = math.nan
    with pytest.raises(ValueError, match=rf"^Bridge: input slot\[2\]\.{name} = nan"):
        m.step(loads["x"], loads["y"], loads["Fz"], loads["Fy"], 0.01)
    with pytest.raises(ValueError, match="dt = 0.0"):
        m.step(5.0, 0.0, 1.0, 0.0, 0.0)


def test_default_supports_fix_the_pier_nearest_the_middle():
    assert BridgeParams().support_codes() == ["yzt", "yzt", "yzt", "xyzt", "yzt", "yzt"]
    assert BridgeParams(spans=(25.0,)).support_codes() == ["xyzt", "yzt"]


def test_the_default_supports_and_their_codes_spelt_out_share_one_fe_model():
    """A process builds one bridge once: the default supports ("") and the same codes
    written out (as the shipped SSV does) are the same FE model, each model keeping its
    parameters as given."""
    default = BridgeModel.from_params(spans=(30.0, 40.0), f_cut=20.0)
    spelt = BridgeModel.from_params(spans=(30.0, 40.0), f_cut=20.0, supports=" YZT, xyzt ,yzt")
    assert default.ops is spelt.ops and default.modes is spelt.modes
    assert (default.params.supports, spelt.params.supports) == ("", " YZT, xyzt ,yzt")
    other = BridgeModel.from_params(spans=(30.0, 40.0), f_cut=20.0, supports="xyzt,yzt,yzt")
    assert other.ops is not default.ops


def test_free_lateral_support_changes_the_lateral_response():
    """A support code acts: with no lateral restraint at pier 2 the lateral mode drops."""
    held = BridgeModel.from_params()
    free = BridgeModel.from_params(supports="yzt,z t,yzt,xyzt,yzt,yzt".replace(" ", ""))
    assert free.modes.first("lateral") < 0.9 * held.modes.first("lateral")
    assert free.first_vertical_frequency() == pytest.approx(held.first_vertical_frequency())


# ----------------------------------------------------------------------------- shipped data
def test_five_span_defaults_follow_the_assumed_section():
    derived = five_span_box().bridge_parameters()
    for key, value in FIVE_SPAN_SECTION.items():
        assert value == pytest.approx(derived[key], rel=5e-6), key


def test_box_section_properties_by_hand():
    """Independent arithmetic for the assumed box (docs/bridge.md): rectangles, Bredt."""
    box = five_span_box()
    area = 10 * 0.25 + 6 * 0.25 + 2 * 0.45 * 3.1
    assert box.area == pytest.approx(area, rel=1e-12)
    z = (2.5 * 3.475 + 1.5 * 0.125 + 2.79 * 1.8) / area
    assert box.centroid_height == pytest.approx(z, rel=1e-12)
    iy = (10 * 0.25**3 / 12 + 2.5 * (3.475 - z) ** 2 + 6 * 0.25**3 / 12
          + 1.5 * (0.125 - z) ** 2 + 2 * (0.45 * 3.1**3 / 12 + 1.395 * (1.8 - z) ** 2))  # fmt: skip
    assert box.Iy == pytest.approx(iy, rel=1e-12)
    bm, hm = 6 - 0.45, 3.6 - 0.25
    j = 4 * (bm * hm) ** 2 / (bm / 0.25 + bm / 0.25 + 2 * hm / 0.45) + 2 * 2 * 0.25**3 / 3
    assert box.J == pytest.approx(j, rel=1e-12)
    assert box.mass_per_length == pytest.approx(2600 * area + 0.1 * 9 * 2400 + 2 * 780, rel=1e-12)


def test_five_span_ssv_matches_the_defaults():
    values = read_ssv(ROOT / "ssp" / "params" / "bridge_5span.ssv")
    defaults = BridgeParams()
    for key in FIVE_SPAN_SECTION:
        assert values[key] == pytest.approx(getattr(defaults, key), rel=1e-12), key
    for key in ("zeta", "f_cut", "element_size"):
        assert values[key] == pytest.approx(getattr(defaults, key), rel=1e-12), key
    assert values["damping"] == defaults.damping
    assert values["rotary_inertia"] is True
    assert values["supports"].split(",") == defaults.support_codes()


def test_single_span_ssv_is_the_yang_yau_beam():
    values = read_ssv(ROOT / "ssp" / "params" / "bridge_single_25m.ssv")
    assert (values["E"], values["Iy"], values["m"]) == (2.87e9, 2.9, 2303.0)
    assert values["rotary_inertia"] is False
    p = BridgeParams(spans=(25.0,), **{k: values[k] for k in FIVE_SPAN_SECTION},
                     rotary_inertia=False, element_size=values["element_size"])  # fmt: skip
    f1 = BridgeModel.from_params(p).first_vertical_frequency()
    assert f1 == pytest.approx(4.78, abs=0.005)  # benchmarks.md
    assert FIVE_SPAN_SPANS == (55.0, 70.0, 90.0, 80.0, 55.0)


@pytest.mark.parametrize(("name", "spans"), [("bridge_5span", FIVE_SPAN_SPANS),
                                             ("bridge_single_25m", (25.0,))])  # fmt: skip
def test_ssv_supports_fit_the_spans_the_systems_give_the_bridge(name, spans):
    # the spans are the FMU's structure (set by the systems), not an SSV value: a parameter
    # set carries none, so editing one cannot silently disagree with the bridge that runs
    root = ET.parse(ROOT / "ssp" / "params" / f"{name}.ssv").getroot()
    assert not list(root.iter("Structure"))
    codes = read_ssv(ROOT / "ssp" / "params" / f"{name}.ssv")["supports"].split(",")
    assert len(codes) == len(spans) + 1

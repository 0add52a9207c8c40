"""bilateral.cosim start values: SSD ParameterBindings (inline, .ssv, prefix, mapping,
precedence), parameter sets by path or name, --set overrides, and refusals."""

from __future__ import annotations

import numpy as np
import pytest

from bilateral.cosim import CosimError, load_system, simulate_system
from cosim_fixtures import SSDBuilder, build_test_fmus, ssv_xml

R = "Real"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_test_fmus(tmp_path_factory.mktemp("fmus"), ["Source", "Gain", "Filter", "Types"])


def builder():
    b = SSDBuilder("params")
    b.component("src", "resources/Source.fmu", [("y", "output", R)])
    b.component("gain", "resources/Gain.fmu", [("u", "input", R), ("y", "output", R)])
    b.component("filt", "resources/Filter.fmu", [("u", "input", R), ("y", "output", R)])
    b.component("t", "resources/Types.fmu")
    b.connect("src", "y", "gain", "u").connect("gain", "y", "filt", "u")
    b.experiment(start=0.0, stop=1.0, step=0.5)
    return b


def files(fmus):
    return {f"resources/{n}.fmu": p for n, p in fmus.items()}


def start(system, name):
    comp, var = system.resolve(name)
    return comp.start[var][0]


def test_inline_and_ssv_bindings_with_prefix_are_applied(tmp_path, fmus):
    b = builder()
    b.binding(None, [("k", R, 3.0), ("slope", R, 99.0)], prefix="gain.")  # -> gain.k, gain.slope?
    d = b.write_dir(tmp_path / "bad", files(fmus))
    with pytest.raises(CosimError, match="component 'gain' has no variable 'slope'"):
        load_system(d)

    b = builder()
    b.binding(None, [("k", R, 3.0)], prefix="gain.")  # system level, names prefixed
    b.binding("filt", source="resources/filt.ssv")  # component level, bare names from an .ssv
    b.binding(None, source="resources/src.ssv", prefix="src.")  # system level, .ssv + prefix
    extra = {"resources/filt.ssv": ssv_xml([("a", R, 0.5), ("y0", R, 2.0)]),
             "resources/src.ssv": ssv_xml([("slope", R, -1.0), ("offset", R, 4.0)])}
    d = b.write_dir(tmp_path / "dir", files(fmus), extra)
    with load_system(d) as s:
        assert start(s, "gain.k") == 3.0
        assert start(s, "filt.a") == 0.5 and start(s, "filt.y0") == 2.0
        assert start(s, "src.slope") == -1.0 and start(s, "src.offset") == 4.0
        assert "filt.ssv" in s.component("filt").start["a"][1]  # origin is kept
        r = simulate_system(s, coupling="gauss-seidel")
    # the values reached the FMUs: src.y = 4 - t, gain.y = 3 src.y, filt.y0 = 2
    np.testing.assert_allclose(r["src.y"], 4.0 - r["time"])
    np.testing.assert_allclose(r["gain.y"], 3.0 * r["src.y"])
    assert r["filt.y"][0] == 2.0


def test_binding_precedence_system_over_component_and_later_over_earlier(tmp_path, fmus):
    b = builder()
    b.binding("gain", [("k", R, 2.0)]).binding("gain", [("k", R, 5.0)])  # later wins: 5
    b.binding("filt", [("b", R, 7.0)])
    b.binding(None, [("filt.b", R, 8.0)])  # system level wins over component level
    d = b.write_dir(tmp_path / "prec", files(fmus))
    with load_system(d) as s:
        assert start(s, "gain.k") == 5.0
        assert start(s, "filt.b") == 8.0


def test_inline_parameter_mapping_with_transformation(tmp_path, fmus):
    b = builder()
    b.binding("gain", [("gain_k", R, 1.5)])
    xml = b.xml().replace(
        "</ssd:ParameterValues>\n          </ssd:ParameterBinding>",
        "</ssd:ParameterValues>\n<ssd:ParameterMapping>"
        '<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping">'
        '<ssm:MappingEntry source="gain_k" target="k"><ssc:LinearTransformation factor="2" offset="1"/>'
        "</ssm:MappingEntry></ssm:ParameterMapping></ssd:ParameterMapping>\n          </ssd:ParameterBinding>")
    assert "MappingEntry" in xml
    d = b.write_dir(tmp_path / "map", files(fmus))
    (d / "SystemStructure.ssd").write_text(xml)
    with load_system(d) as s:
        assert start(s, "gain.k") == 4.0  # 2 * 1.5 + 1


def test_parameter_set_by_name_path_and_archive_and_overrides(tmp_path, fmus):
    fast = ssv_xml([("gain.k", R, 10.0), ("filt.a", R, 0.0), ("t.inc", "Integer", 3)], name="fast")
    b = builder()
    b.binding("gain", [("k", R, 2.0)])
    d = b.write_dir(tmp_path / "dir", files(fmus), {"parameters/fast.ssv": fast})
    with load_system(d, parameter_set="fast") as s:  # name -> parameters/fast.ssv
        assert start(s, "gain.k") == 10.0  # the parameter set wins over the SSD binding
        assert start(s, "t.inc") == 3 and isinstance(start(s, "t.inc"), int)
        assert s.parameter_set.endswith("parameters/fast.ssv")
    ssp = b.write_ssp(tmp_path / "a.ssp", files(fmus), {"resources/fast.ssv": fast})
    with load_system(ssp, parameter_set="fast.ssv", overrides=["gain.k=11", "t.inc=4"]) as s:
        assert start(s, "gain.k") == 11.0 and start(s, "t.inc") == 4  # --set wins over the set
        assert s.overrides == [("gain.k", 11.0), ("t.inc", 4)]
        r = simulate_system(s, record=["t.inc"])
        np.testing.assert_allclose(r["gain.y"], 11.0 * r["src.y"])
        assert r["t.inc"][-1] == 4
    p = tmp_path / "elsewhere.ssv"
    p.write_text(ssv_xml([("filt.y0", R, -1.0)]))
    with load_system(ssp, parameter_set=str(p), overrides={"filt.b": 0.0}) as s:
        assert start(s, "filt.y0") == -1.0 and start(s, "filt.b") == 0.0
    with pytest.raises(CosimError, match=r"parameter set 'slow'.*available: fast"):
        load_system(d, parameter_set="slow")


@pytest.mark.parametrize("override, message", [
    ("nope.k=1", "unknown component in 'nope.k'"),
    ("gain.kk=1", "component 'gain' has no variable 'kk' (did you mean: k?)"),
    ("gain.k=abc", "'abc' is not a valid Real value for k"),
    ("t.inc=1.5", "'1.5' is not a valid Integer value for inc"),
    ("gain.y=1", "cannot be given a start value (it is an output with initial=calculated)"),
    ("gain.u=1", "gain.u is connected (src.y -> gain.u); set the source instead"),
    ("gain", "expected component.variable=value"),
])
def test_bad_overrides_are_refused(tmp_path, fmus, override, message):
    d = builder().write_dir(tmp_path / "d", files(fmus))
    with pytest.raises(CosimError) as ei:
        load_system(d, overrides=[override])
    assert message in str(ei.value)
    assert "\n" not in str(ei.value)


def test_unknown_names_in_bindings_and_sets_are_errors_not_ignored(tmp_path, fmus):
    b = builder()
    b.binding("gain", [("kp", R, 1.0)])
    d = b.write_dir(tmp_path / "a", files(fmus))
    with pytest.raises(CosimError, match="inline ParameterBinding 1 of component 'gain'.*no variable 'kp'"):
        load_system(d)
    d = builder().write_dir(tmp_path / "b", files(fmus), {"parameters/x.ssv": ssv_xml([("ctrl.k", R, 1.0)])})
    with pytest.raises(CosimError, match=r"x\.ssv.*unknown component in 'ctrl\.k'"):
        load_system(d, parameter_set="x")
    d = builder().write_dir(tmp_path / "c", files(fmus),
                            {"parameters/u.ssv": ssv_xml([("gain.k", R, 1.0, "rad")])})
    with load_system(d, parameter_set="u") as s:  # gain.k declares no unit: accepted as is
        assert start(s, "gain.k") == 1.0
    d = builder().write_dir(tmp_path / "e", files(fmus),
                            {"parameters/v.ssv": ssv_xml([("src.y", R, 1.0, "deg")])})
    with pytest.raises(CosimError, match="cannot be given a start value"):
        load_system(d, parameter_set="v")
    d = builder().write_dir(tmp_path / "f", files(fmus),
                            {"parameters/w.ssv": ssv_xml([("filt.u", R, 1.0, "deg")])})
    with pytest.raises(CosimError, match="value in 'deg' but the variable is in 'rad'"):
        load_system(d, parameter_set="w")

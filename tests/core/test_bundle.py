"""The bundled wheels: every platform gets matplotlib and its dependencies, pinned, with licences."""

import re
import tomllib
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WHEEL = re.compile(r"^(?P<name>[^-]+)-(?P<ver>[^-]+)-(?P<py>[^-]+)-(?P<abi>[^-]+)-(?P<plat>.+)\.whl$")
PLATFORM_WHEELS = ("matplotlib", "contourpy", "kiwisolver", "pillow", "scipy", "mujoco_core")
PURE_WHEELS = ("cycler", "fonttools", "packaging", "pyparsing", "python_dateutil", "tzdata", "threadpoolctl",
               "myo_sim", "mujoco", "c3d")


def _wheels():
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    out = []
    for w in manifest["wheels"]:
        m = WHEEL.match(Path(w).name)
        assert m, w
        out.append(m.groupdict())
    return out


def _pins():
    pins = {}
    for ln in (ROOT / "requirements.txt").read_text().splitlines():
        if "==" in ln and not ln.lstrip().startswith("#"):
            name, ver = ln.split("#")[0].strip().split("==")
            pins[name.lower().replace("-", "_")] = ver
    return pins


def test_every_platform_and_python_gets_each_compiled_wheel():
    wheels = _wheels()
    for name in PLATFORM_WHEELS:
        for plat in ("linux_x86_64", "win_amd64", "macosx"):
            for py in ("cp311", "cp313"):
                hits = [w for w in wheels if w["name"] == name and w["py"] == py
                        and (plat in w["plat"] or (plat == "linux_x86_64" and "linux" in w["plat"]
                                                   and w["plat"].endswith("x86_64")))]
                assert len(hits) == 1, (name, plat, py, hits)
    for name in PURE_WHEELS:
        hits = [w for w in wheels if w["name"] == name]
        assert len(hits) == 1 and hits[0]["plat"] == "any", (name, hits)


def test_bundled_versions_are_the_pinned_and_installed_ones():
    pins = _pins()
    for w in _wheels():
        assert pins.get(w["name"]) == w["ver"], (w["name"], w["ver"], pins.get(w["name"]))
        assert metadata.version(w["name"].replace("_", "-")) == w["ver"], w["name"]
    # matplotlib's own requirements are all bundled
    names = {w["name"] for w in _wheels()}
    for req in metadata.requires("matplotlib") + metadata.requires("python-dateutil"):
        dist = re.split(r"[ ;<>=!~\[]", req, maxsplit=1)[0].lower().replace("-", "_")
        assert dist == "numpy" or dist in names, dist


def test_every_bundled_wheel_has_a_licence_line():
    text = (ROOT / "THIRD_PARTY_LICENSES.md").read_text()
    rows = {ln.split("|")[1].strip().replace("-", "_"): ln.split("|")[2].strip()
            for ln in text.splitlines() if ln.startswith("| ") and not ln.startswith("| package")}
    for w in _wheels():
        assert rows.get(w["name"]) == w["ver"], (w["name"], rows.get(w["name"]))

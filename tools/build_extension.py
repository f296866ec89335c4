"""`make build`: download the pinned wheels, then build and validate per-platform zips.

Uses Blender's own extension builder (``blender_ext.py`` from the bpy package's bl_pkg) with
``--split-platforms``; writes ``dist/synergist-<version>-<platform>.zip``.
"""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WHEELS = ROOT / "wheels"
DIST = ROOT / "dist"

# wheel file tag -> pip download --platform values (pip matches a compound tag such as
# manylinux2014_x86_64.manylinux_2_17_x86_64 by any one of its parts; a macOS version tag
# is matched by any later macOS)
_PLATFORM_ARGS = {
    "manylinux_2_27_x86_64.manylinux_2_28_x86_64": ("manylinux_2_28_x86_64",),
    "manylinux2014_x86_64.manylinux_2_17_x86_64": ("manylinux_2_17_x86_64", "manylinux2014_x86_64"),
    "win_amd64": ("win_amd64",),
    "macosx_11_0_arm64": ("macosx_15_0_arm64",),
    "macosx_14_0_arm64": ("macosx_15_0_arm64",),
}
_WHEEL = re.compile(r"^(?P<name>[^-]+)-(?P<ver>[^-]+)-(?P<py>[^-]+)-(?P<abi>[^-]+)-(?P<plat>.+)\.whl$")


def blender_ext():
    import importlib.util

    base = Path(importlib.util.find_spec("bpy").origin).parent  # without importing bpy
    hits = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not hits:
        sys.exit(f"build: blender_ext.py not found under {base}")
    return hits[-1]


def download(wheel_names):
    WHEELS.mkdir(exist_ok=True)
    for fname in wheel_names:
        if (WHEELS / fname).exists():
            continue
        m = _WHEEL.match(fname)
        if not m:
            sys.exit(f"build: {fname}: not a wheel file name")
        name = m["name"].replace("_", "-")
        cmd = [sys.executable, "-m", "pip", "download", "-q", "--disable-pip-version-check",
               "--no-deps", "--only-binary=:all:", "-d", str(WHEELS), f"{name}=={m['ver']}"]
        if m["plat"] != "any":
            if m["plat"] not in _PLATFORM_ARGS:
                sys.exit(f"build: {fname}: no pip platform arguments for tag {m['plat']} (add it to _PLATFORM_ARGS)")
            pyver = m["py"][2] + "." + m["py"][3:]
            for plat in _PLATFORM_ARGS[m["plat"]]:
                cmd += ["--platform", plat]
            cmd += ["--python-version", pyver, "--implementation", "cp"]
        else:  # the pure wheel, even where the index also serves binary builds (fonttools)
            cmd += ["--platform", "any", "--python-version", "3.11", "--implementation", "py"]
        print("build: downloading", fname, flush=True)
        subprocess.run(cmd, check=True)
        if not (WHEELS / fname).exists():
            sys.exit(f"build: pip did not produce {fname} (the index serves another build)")


def main():
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    download([Path(w).name for w in manifest["wheels"]])
    DIST.mkdir(exist_ok=True)
    for old in DIST.glob("*.zip"):
        old.unlink()
    tool = blender_ext()
    subprocess.run([sys.executable, str(tool), "build", "--source-dir", str(ROOT),
                    "--output-dir", str(DIST), "--split-platforms"], check=True)
    zips = sorted(DIST.glob("*.zip"))
    for z in zips:
        subprocess.run([sys.executable, str(tool), "validate", str(z)], check=True)
    expected = {f"{manifest['id']}-{manifest['version']}-{p.replace('-', '_')}.zip"
                for p in manifest["platforms"]}
    got = {z.name for z in zips}
    if expected - got:
        sys.exit(f"build: missing zips {sorted(expected - got)} (got {sorted(got)})")
    for z in zips:
        print(f"build: {z.relative_to(ROOT)} {z.stat().st_size / 1e6:.1f} MB validated")


if __name__ == "__main__":
    main()

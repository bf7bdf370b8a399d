"""Build the ROS 2 interface packages under msg_defs/ into the running venv.

Run with the venv's interpreter: ``.venv/bin/python tools/build_msgs.py``. It follows
../shared/ROS2_WHEELS.md: the PyPI wheels' exported CMake files hard-code the build machine's
Python and numpy include paths, so they are rewritten to this interpreter's first; then each
package is configured with plain cmake into the venv prefix, built and installed. A stamp file
holding a hash of the package sources makes a second run a no-op.
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ["insgps_msgs"]
# Paths the wheels' *.cmake files were generated with (the manylinux build image).
_FOREIGN_PY_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
_FOREIGN_NP_INCLUDE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include")


def patch_exported_cmake(prefix: Path) -> int:
    """Rewrite foreign include paths in ``prefix/share/**/*.cmake``; return files changed."""
    py_inc = sysconfig.get_paths()["include"]
    np_inc = numpy.get_include()
    changed = 0
    for path in (prefix / "share").rglob("*.cmake"):
        text = path.read_text()
        new = _FOREIGN_PY_INCLUDE.sub(py_inc, _FOREIGN_NP_INCLUDE.sub(np_inc, text))
        if new != text:
            path.write_text(new)
            changed += 1
    return changed


def source_hash(pkg_dir: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(pkg_dir.rglob("*")):
        if path.is_file():
            digest.update(str(path.relative_to(pkg_dir)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def build(pkg: str, prefix: Path) -> None:
    src = ROOT / "msg_defs" / pkg
    stamp = prefix / f".{pkg}.build-stamp"
    wanted = source_hash(src)
    if stamp.exists() and stamp.read_text() == wanted:
        print(f"{pkg}: up to date")
        return
    build_dir = ROOT / "build" / pkg
    build_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix))
    cmake_args = [
        "cmake", "-S", str(src), "-B", str(build_dir),
        f"-DCMAKE_PREFIX_PATH={prefix}", f"-DCMAKE_INSTALL_PREFIX={prefix}",
        f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF",
        "-DCMAKE_BUILD_TYPE=Release",
    ]
    subprocess.run(cmake_args, check=True, env=env, stdout=subprocess.DEVNULL)
    jobs = str(os.cpu_count() or 2)
    subprocess.run(["cmake", "--build", str(build_dir), "-j", jobs], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    subprocess.run(["cmake", "--install", str(build_dir)], check=True, env=env,
                   stdout=subprocess.DEVNULL)
    stamp.write_text(wanted)
    print(f"{pkg}: built and installed into {prefix}")


def main() -> int:
    prefix = Path(sys.prefix)
    if prefix == Path(sys.base_prefix):
        print("build_msgs.py must run inside the project's venv", file=sys.stderr)
        return 2
    patch_exported_cmake(prefix)
    for pkg in PACKAGES:
        build(pkg, prefix)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The firmware core compiles for the OpenCR's Cortex-M7 with the board's own C++ flags, warning
free, with no heap and no exceptions.

The whole sketch is built by test_arduino_build.py (which needs the vendored board
package); this check needs only the cross compiler and is stricter about warnings.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
from helpers.firmware import CORE, run

ARM_CXX = shutil.which("arm-none-eabi-g++")
ARM_NM = shutil.which("arm-none-eabi-nm")
# The OpenCR board package's compiler.cpp.flags (platform.txt) and boards.txt's cpu flags.
FLAGS = [
    "-std=gnu++11",
    "-mcpu=cortex-m7",
    "-mthumb",
    "-mfloat-abi=softfp",
    "-mfpu=fpv5-sp-d16",
    "-fno-exceptions",
    "-fno-rtti",
    "-O2",
    "-ffunction-sections",
    "-fdata-sections",
    "-Wall",
    "-Wextra",
    "-Werror",
]
# Symbols that would mean heap use, exceptions or RTTI in the core.
FORBIDDEN = (
    "malloc",
    "calloc",
    "realloc",
    "free",
    "_Znwj",  # operator new(unsigned int)
    "_Znaj",
    "_ZdlPv",  # operator delete
    "_ZdaPv",
    "__cxa_throw",
    "__cxa_allocate_exception",
    "__gxx_personality_v0",
    "__dynamic_cast",
)

INSTALL = "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib"


def core_sources() -> list[Path]:
    sources = sorted(CORE.glob("*.cpp"))
    assert len(sources) >= 4, f"core sources missing in {CORE}"
    return sources


@pytest.mark.parametrize("source", core_sources(), ids=lambda p: p.name)
def test_core_compiles_for_cortex_m7_without_heap_or_exceptions(
    source: Path, tmp_path: Path
) -> None:
    # Not a skip: this check is the only evidence that the board build can work.
    assert ARM_CXX is not None and ARM_NM is not None, f"no ARM cross compiler: {INSTALL}"
    obj = tmp_path / (source.stem + ".o")
    run([ARM_CXX, *FLAGS, "-c", str(source), "-o", str(obj)], timeout_s=120)
    undefined = run([ARM_NM, "-u", str(obj)], timeout_s=30).stdout.split()
    used = sorted(set(undefined) & set(FORBIDDEN))
    assert not used, f"{source.name} needs {used}"
    # It really is an ARM object.
    header = subprocess.run(
        ["arm-none-eabi-readelf", "-h", str(obj)], capture_output=True, text=True, check=True
    ).stdout
    assert "ARM" in header


def test_core_includes_only_standard_and_core_headers() -> None:
    allowed = {"stddef.h", "stdint.h", "string.h"}
    for path in [*CORE.glob("*.cpp"), *CORE.glob("*.hpp")]:
        for line in path.read_text().splitlines():
            match = re.match(r'\s*#\s*include\s*[<"]([^>"]+)[>"]', line)
            if match:
                name = match.group(1)
                assert name in allowed or (CORE / name).is_file(), f"{path.name}: {line}"

"""The sketch's glue compiles against stand-ins of the OpenCR package and Dynamixel2Arduino.

The real board package cannot be installed here. This check compiles ``opencr_mecanum.ino``,
for the Cortex-M7 and as C++17, against ``sketch_stubs/``: declarations of the ROBOTIS APIs the
sketch calls, written from the libraries' public headers. It catches mistakes in the glue itself
and in its use of the core. It cannot prove that the real libraries match the stand-ins: the
first build in the Arduino IDE does that.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from fw_build import FIRMWARE, run

STUBS = Path(__file__).resolve().parent / "sketch_stubs"
SKETCH = FIRMWARE / "opencr_mecanum" / "opencr_mecanum.ino"


def test_sketch_glue_compiles_against_the_stand_ins(tmp_path: Path) -> None:
    compiler = shutil.which("arm-none-eabi-g++")
    assert compiler is not None, "apt-get install gcc-arm-none-eabi libstdc++-arm-none-eabi-newlib"
    obj = tmp_path / "opencr_mecanum.o"
    run(
        [
            compiler,
            "-std=c++17",
            "-mcpu=cortex-m7",
            "-mthumb",
            "-fno-exceptions",
            "-fno-rtti",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-x",
            "c++",
            "-include",
            str(STUBS / "arduino_prelude.h"),
            f"-I{STUBS}",
            f"-I{SKETCH.parent}",
            "-c",
            str(SKETCH),
            "-o",
            str(obj),
        ],
        timeout_s=120,
    )
    assert obj.stat().st_size > 0

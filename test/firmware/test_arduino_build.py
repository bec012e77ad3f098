"""The sketch builds as the Arduino IDE builds it for the OpenCR board, and the image fits.

``firmware/tools/arduino_build.py`` runs the recipes of the real board package's
``platform.txt`` / ``boards.txt`` against the real Dynamixel2Arduino 0.8.0 (both in
``../shared/vendor/``), with Debian's arm-none-eabi-gcc. A clone without those folders skips
this test and says why; CI has them.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
import textwrap
from pathlib import Path
from types import ModuleType

import pytest
from helpers.firmware import BUILD, FIRMWARE


def _load() -> ModuleType:
    path = FIRMWARE / "tools" / "arduino_build.py"
    spec = importlib.util.spec_from_file_location("arduino_build", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["arduino_build"] = module
    spec.loader.exec_module(module)
    return module


ab = _load()


def test_preprocessing_adds_arduino_h_and_prototypes_as_arduino_cli_does(tmp_path: Path) -> None:
    ino = tmp_path / "demo.ino"
    ino.write_text(
        textwrap.dedent(
            """\
            #include <Foo.h>
            namespace {
            int helper(int x) { return x + 1; }  // in a namespace: no prototype
            }
            struct S { void m() {} };
            void setup() { later(helper(1)); }
            void loop() {}
            void later(int v) { (void)v; }
            """
        )
    )
    out = ab.preprocess_sketch([ino])
    lines = out.splitlines()
    assert lines[0] == "#include <Arduino.h>"
    protos = [ln for ln in lines if ln.endswith(");") and "(" in ln and "{" not in ln]
    assert protos == ["void setup();", "void loop();", "void later(int v);"]
    # The prototypes stand right before the first top-level function, line numbers kept.
    at = lines.index("void setup();")
    assert lines[at - 1].startswith("struct S")
    assert lines[at + 3] == f'#line 6 "{ino}"'
    assert lines[at + 4].startswith("void setup()")


def test_missing_board_package_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ab.BuildError, match=r"board package folder .* does not exist"):
        ab.build(board_package=tmp_path / "nowhere", build_dir=tmp_path / "b")


def test_sketch_builds_and_links_for_the_opencr_as_the_ide_does() -> None:
    missing = [p for p in (ab.BOARD_PACKAGE_DEFAULT, *ab.LIBRARIES_DEFAULT) if not p.is_dir()]
    if missing:
        pytest.skip(f"vendored sources absent (see ../shared/vendor/README.md): {missing}")
    assert shutil.which("arm-none-eabi-gcc"), "apt-get install gcc-arm-none-eabi"
    result = ab.build(build_dir=BUILD / "arduino", jobs=2)
    print(result.summary())
    assert set(result.libraries) == {"Dynamixel2Arduino", "IMU", "SPI"}
    assert result.binary.is_file() and result.binary.stat().st_size > 50_000
    assert result.flash_max_bytes == 786432
    assert 50_000 < result.flash_bytes < result.flash_max_bytes
    assert result.ram_max_bytes is not None
    assert 0 < result.ram_bytes < result.ram_max_bytes
    # The board's own flags were used, not the host's.
    cmd = ab.recipe(
        {**ab.read_properties(ab.BOARD_PACKAGE_DEFAULT / "platform.txt"), "compiler.path": ""},
        "recipe.cpp.o.pattern",
        **{"compiler.warning_flags": "", "includes": "", "source_file": "x", "object_file": "y"},
        **dict.fromkeys(
            [
                "build.mcu",
                "build.f_cpu",
                "runtime.ide.version",
                "build.board",
                "build.arch",
                "build.extra_flags",
                "build.common_flags",
                "build.variant",
                "build.variant.path",
                "build.inc1",
                "build.inc2",
                "build.inc3",
                "build.inc4",
                "build.inc5",
                "build.inc6",
                "build.inc7",
            ],
            "v",
        ),
    )
    assert {"-std=gnu++11", "-mfloat-abi=softfp", "-O2", "-fno-exceptions"} <= set(cmd)

#!/usr/bin/env python3
"""Build the OpenCR sketch as the Arduino IDE (arduino-cli) builds it, with any arm-none-eabi-gcc.

What the IDE does, and so this script:

1. **Sketch preprocessing.** The ``.ino`` files are joined into ``<sketch>.ino.cpp``:
   ``#include <Arduino.h>`` first, then each file behind a ``#line`` directive, with a
   prototype for every top-level function that has none, inserted before the first top-level
   function definition (arduino-cli gets these from ctags and skips functions inside a class,
   struct or namespace; so does this script). The sketch's other sources (the root and ``src/``,
   recursively) are copied beside it.
2. **Library detection.** A library is used when a source includes one of its headers (the
   sketch, then the used libraries' own sources, until nothing new turns up). A library with a
   ``src/`` folder (1.5 layout) is compiled recursively; a flat one, its root and ``utility/``.
3. **Compilation** of the sketch, the libraries, the variant and the core with the recipes of the
   board package's ``platform.txt`` (``recipe.c.o.pattern``, ``recipe.cpp.o.pattern``,
   ``recipe.S.o.pattern``) and the board's ``boards.txt`` entries, the core archived into
   ``core.a`` (``recipe.ar.pattern``).
4. **Linking** with ``recipe.c.combine.pattern`` (the board's linker script), then
   ``recipe.objcopy.hex.pattern`` (the ``.bin`` that is uploaded) and the size report of
   ``recipe.size.pattern`` with ``recipe.size.regex`` / ``recipe.size.regex.data``.

Only ``{compiler.path}`` (the package's own gcc 5.4 is not installable here) and
``{runtime.ide.version}`` are supplied from outside. Objects are reused while they are newer
than their sources and the headers they depend on (the ``-MMD`` files), as the IDE does.

Usage::

    python firmware/tools/arduino_build.py                 # the vendored board package and library
    python firmware/tools/arduino_build.py --board-package DIR --library DIR [--library DIR ...]
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SKETCH_DEFAULT = REPO / "firmware" / "opencr_mecanum"


def _vendor_dir() -> Path:
    """``$MECANUM_VENDOR_DIR``, else ``shared/vendor`` beside the clone (or beside its parent)."""
    override = os.environ.get("MECANUM_VENDOR_DIR")
    if override:
        return Path(override)
    for base in REPO.parents[:2]:
        if (base / "shared" / "vendor").is_dir():
            return base / "shared" / "vendor"
    return REPO.parent / "shared" / "vendor"


VENDOR = _vendor_dir()
BOARD_PACKAGE_DEFAULT = VENDOR / "opencr-arduino"
LIBRARIES_DEFAULT = (VENDOR / "Dynamixel2Arduino",)
BOARD_DEFAULT = "OpenCR"
IDE_VERSION_DEFAULT = "10819"  # Arduino IDE 1.8.19, what -DARDUINO says
# The architecture is the board package's folder name in an IDE install
# (.../packages/OpenCR/hardware/OpenCR/<version>/), so ARDUINO_ARCH_OPENCR; a vendored copy may
# sit in a folder of any name.
ARCH_DEFAULT = "OpenCR"
SOURCE_SUFFIXES = (".c", ".cpp", ".S")
HEADER_SUFFIXES = (".h", ".hpp", ".hh")


class BuildError(RuntimeError):
    """The build cannot start (missing folders or tools) or a recipe failed."""


# -- properties (platform.txt / boards.txt) ------------------------------------------------


def read_properties(path: Path) -> dict[str, str]:
    """``key=value`` lines of an Arduino properties file (comments and blank lines skipped)."""
    props: dict[str, str] = {}
    for raw in path.read_text(encoding="utf-8", errors="replace").splitlines():
        line = raw.strip()
        if not line or line.startswith("#") or "=" not in line:
            continue
        key, value = line.split("=", 1)
        props[key.strip()] = value.strip()
    return props


def board_properties(boards: Mapping[str, str], board: str) -> dict[str, str]:
    """The ``board.*`` entries of boards.txt without their prefix (menus at their first option)."""
    prefix = board + "."
    if not any(k.startswith(prefix) for k in boards):
        known = sorted({k.split(".", 1)[0] for k in boards if "." in k})
        raise BuildError(f"board {board!r} not in boards.txt (boards: {', '.join(known)})")
    props = {k[len(prefix) :]: v for k, v in boards.items() if k.startswith(prefix)}
    menus: dict[str, str] = {}
    for key in list(props):
        parts = key.split(".")
        if parts[0] == "menu" and len(parts) >= 3:
            menus.setdefault(parts[1], parts[2])  # the first option, as the IDE's default
    for menu, option in menus.items():
        option_prefix = f"menu.{menu}.{option}."
        for key, value in list(props.items()):
            if key.startswith(option_prefix):
                props[key[len(option_prefix) :]] = value
    return props


_REF = re.compile(r"\{([^{}]+)\}")


def expand(text: str, props: Mapping[str, str], *, depth: int = 0) -> str:
    """Replace ``{name}`` by its value, recursively; an unknown name is left as it is."""
    if depth > 20:
        raise BuildError(f"properties refer to themselves: {text}")

    def sub(match: re.Match[str]) -> str:
        name = match.group(1)
        return expand(props[name], props, depth=depth + 1) if name in props else match.group(0)

    return _REF.sub(sub, text)


def recipe(props: Mapping[str, str], name: str, **values: str) -> list[str]:
    """The command line of recipe ``name`` with ``values`` filled in, split as a shell would."""
    if name not in props:
        raise BuildError(f"platform.txt has no {name}")
    merged = {**props, **values}
    command = expand(props[name], merged)
    unresolved = _REF.findall(command)
    if unresolved:
        raise BuildError(f"{name}: no value for {', '.join(sorted(set(unresolved)))}")
    return [arg for arg in shlex.split(command) if arg]


# -- sketch preprocessing ---------------------------------------------------------------


def _blank_comments_and_strings(code: str) -> str:
    """``code`` with comments, string and character literals replaced by spaces (lines kept)."""
    out = []
    i, n = 0, len(code)
    while i < n:
        c = code[i]
        if code.startswith("//", i):
            j = code.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif code.startswith("/*", i):
            j = code.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", code[i:j]))
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and code[j] != c:
                j += 2 if code[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(c + " " * (j - i - 2) + (c if j - i >= 2 else ""))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


_FUNCTION_HEAD = re.compile(
    r"(?P<head>(?:[A-Za-z_][\w:<>,*&\s]*?[\s*&]+)(?P<name>[A-Za-z_]\w*)\s*\((?P<args>[^;{}()]*)\)"
    r"\s*(?:const\s*)?)$",
    re.S,
)
_NOT_FUNCTIONS = {"if", "for", "while", "switch", "return", "sizeof", "catch"}


@dataclass(frozen=True)
class TopLevelFunction:
    """A function defined at file scope of a ``.ino`` file."""

    name: str
    prototype: str
    line: int  # 1-based line of the definition's head


def top_level_functions(code: str) -> tuple[list[TopLevelFunction], set[str]]:
    """File-scope function definitions of ``code``, and the names declared there already.

    Functions inside a namespace, class or struct are not returned (arduino-cli skips them too).
    """
    clean = _blank_comments_and_strings(code)
    # Preprocessor lines are not code for this purpose.
    clean = "\n".join("" if ln.lstrip().startswith("#") else ln for ln in clean.split("\n"))
    found: list[TopLevelFunction] = []
    declared: set[str] = set()
    depth = 0
    statement_start = 0
    for i, c in enumerate(clean):
        if c == "{":
            if depth == 0:
                head = clean[statement_start:i].strip()
                match = _FUNCTION_HEAD.search(head)
                if match and match.group("name") not in _NOT_FUNCTIONS and "=" not in head:
                    words = head.split()
                    if words and words[0] not in {"namespace", "class", "struct", "union", "enum"}:
                        prototype = " ".join(match.group("head").split()) + ";"
                        head_at = clean.index(head, statement_start)
                        found.append(
                            TopLevelFunction(
                                match.group("name"), prototype, clean.count("\n", 0, head_at) + 1
                            )
                        )
            depth += 1
        elif c == "}":
            depth -= 1
            if depth == 0:
                statement_start = i + 1
        elif c == ";" and depth == 0:
            match = _FUNCTION_HEAD.search(clean[statement_start:i].strip())
            if match:
                declared.add(match.group("name"))
            statement_start = i + 1
    return found, declared


def preprocess_sketch(ino_files: Sequence[Path]) -> str:
    """The ``.ino.cpp`` arduino-cli makes of a sketch's ``.ino`` files (main file first)."""
    parts: list[str] = ["#include <Arduino.h>"]
    prototypes_done = False
    declared: set[str] = set()
    for path in ino_files:
        code = path.read_text(encoding="utf-8")
        functions, names = top_level_functions(code)
        declared |= names
        lines = code.split("\n")
        missing = [f for f in functions if f.name not in declared]
        if functions and not prototypes_done:
            at = functions[0].line - 1
            parts.append(f'#line 1 "{path}"')
            parts.extend(lines[:at])
            parts.extend(f.prototype for f in missing)
            parts.append(f'#line {at + 1} "{path}"')
            parts.extend(lines[at:])
            prototypes_done = True
        else:
            parts.append(f'#line 1 "{path}"')
            parts.extend(lines)
        declared |= {f.name for f in functions}
    return "\n".join(parts) + "\n"


# -- libraries ------------------------------------------------------------------------


@dataclass(frozen=True)
class Library:
    """An Arduino library folder."""

    name: str
    root: Path

    @property
    def source_dir(self) -> Path:
        """Where the headers and sources are (``src/`` in the 1.5 layout)."""
        src = self.root / "src"
        return src if src.is_dir() else self.root

    @property
    def recursive(self) -> bool:
        """1.5 layout: everything under ``src/`` is compiled."""
        return (self.root / "src").is_dir()

    def sources(self) -> list[Path]:
        """The files the IDE compiles for this library."""
        if self.recursive:
            return _sources_under(self.source_dir, recursive=True)
        found = _sources_under(self.root, recursive=False)
        if (self.root / "utility").is_dir():
            found += _sources_under(self.root / "utility", recursive=False)
        return found

    def headers(self) -> set[str]:
        """Header names a sketch may include to pull this library in."""
        return {p.name for p in self.source_dir.iterdir() if p.suffix in HEADER_SUFFIXES}


def _sources_under(folder: Path, *, recursive: bool) -> list[Path]:
    pattern = "**/*" if recursive else "*"
    return sorted(p for p in folder.glob(pattern) if p.suffix in SOURCE_SUFFIXES and p.is_file())


_INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]', re.M)


def includes_of(paths: Iterable[Path]) -> set[str]:
    """Base names of every header the files include."""
    names: set[str] = set()
    for path in paths:
        text = path.read_text(encoding="utf-8", errors="replace")
        names |= {Path(m).name for m in _INCLUDE.findall(text)}
    return names


def resolve_libraries(
    sketch_sources: Sequence[Path], candidates: Sequence[Library]
) -> list[Library]:
    """The candidate libraries the sketch uses, directly or through another library."""
    used: list[Library] = []
    pending = set(includes_of(sketch_sources))
    seen: set[str] = set()
    while pending:
        header = pending.pop()
        seen.add(header)
        for lib in candidates:
            if lib not in used and header in lib.headers():
                used.append(lib)
                more = includes_of([*lib.sources(), *lib.source_dir.glob("*.h")])
                pending |= more - seen
                break
    return used


# -- compile and link ---------------------------------------------------------------------


@dataclass
class BuildResult:
    """What a build made and how big it is."""

    elf: Path
    binary: Path
    flash_bytes: int
    ram_bytes: int
    flash_max_bytes: int | None
    ram_max_bytes: int | None
    libraries: list[str]
    compiled: int
    reused: int
    sketch_warnings: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """The IDE's two size lines."""

        def line(what: str, used: int, most: int | None) -> str:
            if most:
                return f"{what}: {used} bytes of {most} ({100.0 * used / most:.1f} %)"
            return f"{what}: {used} bytes"

        return "\n".join(
            [
                line("flash (program storage)", self.flash_bytes, self.flash_max_bytes),
                line("RAM (global variables)", self.ram_bytes, self.ram_max_bytes),
            ]
        )


def _up_to_date(obj: Path, source: Path) -> bool:
    dep = obj.with_suffix(".d")
    if not obj.is_file() or not dep.is_file():
        return False
    built = obj.stat().st_mtime
    text = dep.read_text(errors="replace").replace("\\\n", " ")
    _, _, deps = text.partition(":")
    for name in [source, *(Path(d) for d in deps.split())]:
        try:
            if Path(name).stat().st_mtime > built:
                return False
        except FileNotFoundError:
            return False
    return True


def _run(cmd: list[str], *, what: str) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise BuildError(f"{what} failed ({proc.returncode}):\n{shlex.join(cmd)}\n{proc.stderr}")
    return proc


def build(  # noqa: PLR0912, PLR0915 (the IDE's build steps, in order, read top to bottom)
    *,
    sketch_dir: Path = SKETCH_DEFAULT,
    board_package: Path = BOARD_PACKAGE_DEFAULT,
    libraries: Sequence[Path] = LIBRARIES_DEFAULT,
    build_dir: Path,
    board: str = BOARD_DEFAULT,
    toolchain_bin: Path | None = None,
    ide_version: str = IDE_VERSION_DEFAULT,
    arch: str = ARCH_DEFAULT,
    warnings: str = "default",
    jobs: int = 2,
) -> BuildResult:
    """Build the sketch for ``board``; see the module docstring.

    Raises:
        BuildError: A folder or the compiler is missing, or a recipe failed (its output attached).
    """
    for what, folder in [("sketch", sketch_dir), ("board package", board_package)]:
        if not folder.is_dir():
            raise BuildError(f"{what} folder {folder} does not exist")
    platform_txt, boards_txt = board_package / "platform.txt", board_package / "boards.txt"
    for path in (platform_txt, boards_txt):
        if not path.is_file():
            raise BuildError(f"{path} is missing: {board_package} is not an Arduino board package")
    if toolchain_bin is None:
        gcc = shutil.which("arm-none-eabi-gcc")
        if gcc is None:
            raise BuildError("arm-none-eabi-gcc not found (apt-get install gcc-arm-none-eabi)")
        toolchain_bin = Path(gcc).parent
    if warnings not in {"none", "default", "more", "all"}:
        raise BuildError(f"warnings must be none, default, more or all, got {warnings!r}")

    props = read_properties(platform_txt)
    board_props = board_properties(read_properties(boards_txt), board)
    props.update(board_props)  # the board's entries (build.*, upload.*) as the IDE merges them
    core = board_props.get("build.core", "arduino")
    variant = board_props["build.variant"]
    core_path = board_package / "cores" / core
    variant_path = board_package / "variants" / variant
    sketch_name = sketch_dir.name
    build_dir.mkdir(parents=True, exist_ok=True)
    props.update(
        {
            "compiler.path": str(toolchain_bin) + os.sep,
            "compiler.warning_flags": props.get(f"compiler.warning_flags.{warnings}", ""),
            "runtime.ide.version": ide_version,
            "runtime.platform.path": str(board_package),
            "runtime.hardware.path": str(board_package.parent),
            "build.arch": arch.upper(),
            "build.path": str(build_dir),
            "build.project_name": sketch_name + ".ino",
            "build.core.path": str(core_path),
            "build.variant.path": str(variant_path),
            "build.system.path": str(board_package / "system"),
            "archive_file": "core.a",
            "archive_file_path": str(build_dir / "core.a"),
        }
    )

    # 1. The sketch.
    sketch_out = build_dir / "sketch"
    if sketch_out.exists():
        shutil.rmtree(sketch_out)
    ino_files = sorted(sketch_dir.glob("*.ino"), key=lambda p: (p.stem != sketch_name, p.name))
    if not ino_files or ino_files[0].stem != sketch_name:
        raise BuildError(f"{sketch_dir} has no {sketch_name}.ino")
    shutil.copytree(sketch_dir, sketch_out, ignore=shutil.ignore_patterns("*.ino", "build", ".*"))
    main_cpp = sketch_out / (sketch_name + ".ino.cpp")
    main_cpp.write_text(preprocess_sketch(ino_files), encoding="utf-8")
    sketch_sources = [main_cpp, *_sources_under(sketch_out, recursive=True)]
    sketch_sources = list(dict.fromkeys(sketch_sources))

    # 2. Libraries: the board package's own, then the given ones (a given one wins a clash, as
    # a user-installed library does in the IDE).
    candidates = [Library(p.name, p) for p in libraries]
    platform_libs = board_package / "libraries"
    if platform_libs.is_dir():
        candidates += [Library(p.name, p) for p in sorted(platform_libs.iterdir()) if p.is_dir()]
    for lib in candidates:
        if not lib.root.is_dir():
            raise BuildError(f"library folder {lib.root} does not exist")
    used = resolve_libraries([*ino_files, *_sources_under(sketch_dir, recursive=True)], candidates)
    include_dirs = [core_path, variant_path, *(lib.source_dir for lib in used)]
    includes = " ".join(f'"-I{d}"' for d in include_dirs)

    # 3. Compile.
    jobs_list: list[tuple[Path, Path]] = []

    def plan(sources: Iterable[Path], base: Path, out: Path) -> list[Path]:
        objects = []
        for src in sources:
            obj = out / (str(src.relative_to(base)) + ".o")
            objects.append(obj)
            jobs_list.append((src, obj))
        return objects

    sketch_objects = plan(sketch_sources, sketch_out, build_dir / "sketch_obj")
    library_objects: list[Path] = []
    for lib in used:
        library_objects += plan(lib.sources(), lib.root, build_dir / "libraries" / lib.name)
    variant_objects = plan(
        _sources_under(variant_path, recursive=True), variant_path, build_dir / "variant"
    )
    core_objects = plan(_sources_under(core_path, recursive=True), core_path, build_dir / "core")

    kind = {".c": "recipe.c.o.pattern", ".cpp": "recipe.cpp.o.pattern", ".S": "recipe.S.o.pattern"}
    sketch_set = set(sketch_sources)
    warnings_seen: list[str] = []

    def compile_one(job: tuple[Path, Path]) -> bool:
        src, obj = job
        if _up_to_date(obj, src):
            return False
        obj.parent.mkdir(parents=True, exist_ok=True)
        cmd = recipe(
            props, kind[src.suffix], includes=includes, source_file=str(src), object_file=str(obj)
        )
        proc = _run(cmd, what=f"compiling {src}")
        if src in sketch_set and proc.stderr.strip():
            warnings_seen.append(proc.stderr.strip())
        return True

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        done = list(pool.map(compile_one, jobs_list))
    compiled = sum(done)

    archive = build_dir / "core.a"
    if compiled or not archive.is_file():
        archive.unlink(missing_ok=True)
        for obj in core_objects:
            _run(recipe(props, "recipe.ar.pattern", object_file=str(obj)), what="archiving core")

    # 4. Link, make the binary, measure.
    object_files = " ".join(f'"{o}"' for o in [*sketch_objects, *library_objects, *variant_objects])
    _run(recipe(props, "recipe.c.combine.pattern", object_files=object_files), what="linking")
    _run(recipe(props, "recipe.objcopy.hex.pattern"), what="objcopy")
    size_out = _run(recipe(props, "recipe.size.pattern"), what="size").stdout
    flash = _sum_sizes(size_out, props["recipe.size.regex"])
    ram = _sum_sizes(size_out, props.get("recipe.size.regex.data", r"^$"))
    elf = build_dir / (sketch_name + ".ino.elf")
    return BuildResult(
        elf=elf,
        binary=elf.with_suffix(".bin"),
        flash_bytes=flash,
        ram_bytes=ram,
        flash_max_bytes=_int_or_none(props.get("upload.maximum_size")),
        ram_max_bytes=_int_or_none(
            props.get("upload.maximum_data_size", props.get("upload.ram.maximum_size"))
        ),
        libraries=[lib.name for lib in used],
        compiled=compiled,
        reused=len(jobs_list) - compiled,
        sketch_warnings=warnings_seen,
    )


def _sum_sizes(size_output: str, regex: str) -> int:
    pattern = re.compile(regex)
    total = 0
    for line in size_output.splitlines():
        match = pattern.match(line)
        if match:
            total += int(match.group(1))
    return total


def _int_or_none(text: str | None) -> int | None:
    return int(text) if text and text.isdigit() else None


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; prints the size report, or the failing recipe's output."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sketch", type=Path, default=SKETCH_DEFAULT, help="sketch folder")
    parser.add_argument(
        "--board-package",
        type=Path,
        default=BOARD_PACKAGE_DEFAULT,
        help="the board package folder (platform.txt, boards.txt, cores/, variants/)",
    )
    parser.add_argument(
        "--library",
        type=Path,
        action="append",
        help="a library folder (repeatable; default: the vendored Dynamixel2Arduino)",
    )
    parser.add_argument("--board", default=BOARD_DEFAULT, help="board id in boards.txt")
    parser.add_argument("--arch", default=ARCH_DEFAULT, help="architecture (ARDUINO_ARCH_...)")
    parser.add_argument(
        "--build-dir", type=Path, default=REPO / "firmware" / "build" / "arduino", help="output"
    )
    parser.add_argument("--toolchain-bin", type=Path, help="folder of arm-none-eabi-gcc")
    parser.add_argument("--warnings", default="default", choices=["none", "default", "more", "all"])
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    try:
        result = build(
            sketch_dir=args.sketch.resolve(),
            board_package=args.board_package.resolve(),
            libraries=[p.resolve() for p in (args.library or LIBRARIES_DEFAULT)],
            build_dir=args.build_dir.resolve(),
            board=args.board,
            arch=args.arch,
            toolchain_bin=args.toolchain_bin,
            warnings=args.warnings,
            jobs=args.jobs,
        )
    except BuildError as err:
        print(f"arduino_build: {err}", file=sys.stderr)
        return 1
    for text in result.sketch_warnings:
        print(text, file=sys.stderr)
    print(f"libraries: {', '.join(result.libraries)}")
    print(f"compiled {result.compiled} files, reused {result.reused}")
    print(f"image: {result.binary}")
    print(result.summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())

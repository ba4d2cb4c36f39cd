"""What an FMU carries to run elsewhere: a binary per platform and the sources that build one anywhere.

Every platform's binary is compiled once by `make build` (the host's in build/, the cross targets'
in build-cross/<platform>/ with the toolchains of fmu_src/cmake/); `manip build` only packs them.
The sources (`sources/`) are the C core, the FMU layer, the FMI headers and the CVODE sources the
binaries link, laid out so that one include directory (sources/ itself) builds them with any C
compiler: SUNDIALS' public headers keep their folders (sources/sundials/, sources/cvode/, ...), its
private headers sit beside its .c files in sources/sundials_src/. FMI 3.0 lists them in
sources/buildDescription.xml, FMI 2.0 in modelDescription.xml's <SourceFiles>.
"""

from __future__ import annotations

import functools
import os
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository (an editable install's source tree)


@dataclass(frozen=True)
class Platform:
    fmi2: str  # binaries/<folder> in FMI 2.0
    fmi3: str  # ... and in FMI 3.0 (its platform tuple)
    suffix: str
    package: str  # the Debian package of its cross compiler ("" for the host)

    def folder(self, version: int) -> str:
        return self.fmi2 if version == 2 else self.fmi3


PLATFORMS = {
    "x86_64-linux": Platform("linux64", "x86_64-linux", ".so", ""),
    "aarch64-linux": Platform("aarch64-linux", "aarch64-linux", ".so", "gcc-aarch64-linux-gnu"),
    "x86_64-windows": Platform("win64", "x86_64-windows", ".dll", "gcc-mingw-w64-x86-64"),
}
SOURCE = "source"
KNOWN = (*PLATFORMS, SOURCE)


class PlatformError(RuntimeError):
    pass


def parse_platforms(text: str) -> tuple[str, ...]:
    """`--platform NAME[,NAME...]`: the names, checked; an unknown one is an error listing the known."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    unknown = [n for n in names if n not in KNOWN]
    if unknown or not names:
        what = ", ".join(map(repr, unknown)) or repr(text)
        raise PlatformError(f"unknown platform {what}: known are {', '.join(KNOWN)}")
    return names


def cross_dir() -> Path:
    return Path(os.environ.get("MANIP_CROSS_DIR", ROOT / "build-cross"))


def binary(version: int, platform: str, host_library: Path) -> Path:
    """The FMU binary of ``platform``, or a PlatformError naming what to install."""
    p = PLATFORMS[platform]
    if platform == "x86_64-linux":
        return host_library
    path = cross_dir() / platform / f"manip_fmi{version}{p.suffix}"
    if not path.exists():
        raise PlatformError(
            f"no {platform} binary ({path}): install {p.package} (`make deps` does, as root) and run `make build`, "
            f"or leave the platform out with --platform (known: {', '.join(KNOWN)})"
        )
    return path


# ---- sources/ -------------------------------------------------------------------------------

SUNDIALS_VERSION = "7.1.1"


def _sundials_dirs() -> tuple[Path, Path]:
    """The pinned SUNDIALS' source tree and a cross build's install (its archives and headers)."""
    base = Path(os.environ.get("SUNDIALS_BUILD_DIR", ROOT / "build-sundials"))
    src = base / f"sundials-{SUNDIALS_VERSION}"
    for target in ("x86_64-windows", "aarch64-linux", "host"):
        install = base / target / "install"
        if (install / "lib" / "libsundials_cvode.a").exists() and src.is_dir():
            return src, install
    raise PlatformError(
        f"no pinned SUNDIALS build in {base} for the source FMU: run `make build` (tools/sundials.sh), "
        "or leave the sources out with --platform"
    )


def _archive_members(archive: Path) -> list[str]:
    out = subprocess.run(["ar", "t", str(archive)], capture_output=True, text=True, check=True).stdout
    return [m for m in out.split() if m.endswith((".o", ".obj"))]


def _portable_config(text: str) -> str:
    """sundials_config.h as a cross build wrote it, made the same for every compiler and every build:
    POSIX timers except on Windows, the deprecation macro for MSVC and GCC alike, no time stamps."""
    # the profiler's clock: POSIX timers, or on Windows its own
    timers = "#if !defined(_WIN32)\n#define SUNDIALS_HAVE_POSIX_TIMERS\n#endif"
    text = re.sub(r"^(#define|/\* #undef) SUNDIALS_HAVE_POSIX_TIMERS( \*/)?$", timers, text, flags=re.M)
    text = re.sub(
        r"^#  define SUNDIALS_DEPRECATED_MSG\(msg\) .*\n",
        "#  if defined(_MSC_VER)\n#    define SUNDIALS_DEPRECATED_MSG(msg) __declspec(deprecated(msg))\n"
        "#  else\n#    define SUNDIALS_DEPRECATED_MSG(msg) __attribute__((__deprecated__(msg)))\n#  endif\n",
        text,
        flags=re.M,
    )
    for key in ("SUN_JOB_ID", "SUN_JOB_START_TIME", "SUN_C_COMPILER_VERSION", "SUN_C_COMPILER_FLAGS", "SUN_C_COMPILER"):
        text = re.sub(rf'#define {key} ".*"', f'#define {key} ""', text)
    return text


@functools.lru_cache(maxsize=2)
def source_tree(fmi_headers: Path) -> dict[str, bytes]:
    """sources/ as {relative path: bytes}, and the .c files among them are the build's sources."""
    files: dict[str, bytes] = {}
    for sub in ("core", "fmu"):
        for f in sorted((ROOT / "fmu_src" / sub).glob("*.[ch]")):
            files[f.name] = f.read_bytes()
    for f in sorted(fmi_headers.glob("fmi[23]*.h")):
        files[f.name] = f.read_bytes()
    src, install = _sundials_dirs()
    members = [m for lib in ("libsundials_cvode.a", "libsundials_core.a") if (install / "lib" / lib).exists()
               for m in _archive_members(install / "lib" / lib)]  # fmt: skip
    by_name = {p.name: p for p in sorted((src / "src").rglob("*.c"))}
    used_dirs = set()
    for m in members:
        name = m[: -len(".o")] if m.endswith(".o") else m[: -len(".obj")]
        if name not in by_name:
            raise PlatformError(f"{m} of the SUNDIALS archives has no source in {src}/src")
        files[f"sundials_src/{name}"] = by_name[name].read_bytes()
        used_dirs.add(by_name[name].parent)
    for d in sorted(used_dirs | {src / "src" / "sundials"}):  # private headers beside the .c files
        for h in sorted(d.glob("*.h")):
            files.setdefault(f"sundials_src/{h.name}", h.read_bytes())
    public = {h.relative_to(src / "include").as_posix(): h for h in sorted((src / "include").rglob("*.h"))}
    generated = install / "include"
    public.update({h.relative_to(generated).as_posix(): h for h in sorted(generated.rglob("*.h"))})
    for rel, h in sorted(public.items()):  # public headers in their folders (the generated ones from the build)
        data = h.read_bytes()
        if rel == "sundials/sundials_config.h":
            data = _portable_config(data.decode()).encode()
        files[rel] = data
    return files


def source_files(tree: dict[str, bytes]) -> list[str]:
    """The files to compile: every .c file of sources/ (the FMU's FMI layer of its own version only)."""
    return sorted(k for k in tree if k.endswith(".c"))


def licenses() -> dict[str, bytes]:
    src, _ = _sundials_dirs()
    out = {"manip-dynamics-LICENSE.txt": (ROOT / "LICENSE").read_bytes()}
    for name in ("LICENSE", "NOTICE"):
        if (src / name).exists():
            out[f"SUNDIALS-{name}.txt"] = (src / name).read_bytes()
    return out


def build_description(model_id: str, files: list[str]) -> str:
    """sources/buildDescription.xml (FMI 3.0): one source file set, C11, sources/ as include directory."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiBuildDescription fmiVersion="3.0">',
        f'  <BuildConfiguration modelIdentifier="{model_id}">',
        '    <SourceFileSet language="C11">',
        *(f'      <SourceFile name="{f}"/>' for f in files),
        '      <IncludeDirectory name="."/>',
        "    </SourceFileSet>",
        '    <Library name="m" external="true"',
        '             description="the C math library (-lm; part of the C runtime on Windows)"/>',
        "  </BuildConfiguration>",
        "</fmiBuildDescription>",
        "",
    ]
    return "\n".join(lines)

#!/usr/bin/env bash
# SUNDIALS CVODE for the FMU: the system's where it can serve, else CVODE built from its pinned source.
#
#   tools/sundials.sh choose [PREFIX]      print the prefix to build against ("" = the system's) and,
#                                          on stderr, one line saying which SUNDIALS and why
#   tools/sundials.sh probe PREFIX         exit 0 and print the version if PREFIX's SUNDIALS can serve,
#                                          else exit 1 and print why not
#   tools/sundials.sh fetch TARBALL        download the pinned source tarball (checked by SHA-256)
#   tools/sundials.sh build TARGET         build CVODE from it for TARGET (host, aarch64-linux,
#                                          x86_64-windows) into build-sundials/TARGET/install
#
# The FMU needs SUNDIALS >= 6 (SUNContext) and, for 7.x, one built without MPI: SUNDIALS 7's
# SUNComm is MPI_Comm and CVODE's logger calls MPI, so an FMU linked with Debian 13's MPI-enabled
# package would need libmpi at run time. The pinned build is static, position-independent, CVODE
# only and without MPI, the same for the host as for the cross targets.
#
# The source comes from the machine's configured Debian (or Ubuntu) mirror: its address is read
# from apt at run time (no registry host is written here), and the tarball is checked against
# its pinned SHA-256.
set -euo pipefail

SUNDIALS_VERSION=7.1.1
SUNDIALS_TARBALL="sundials_${SUNDIALS_VERSION}+dfsg1.orig.tar.xz"
SUNDIALS_SHA256=8ed409272af77e958d0ac02fd72199d8643063faf2aa61811e5c615d7db5cf8e
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
OUT="${SUNDIALS_BUILD_DIR:-$ROOT/build-sundials}"

probe() {  # PREFIX
    local cfg="$1/include/sundials/sundials_config.h" version
    if [ ! -f "$1/include/cvode/cvode.h" ] || [ ! -f "$cfg" ]; then
        echo "no SUNDIALS CVODE headers in $1/include"; return 1
    fi
    version=$(sed -n 's/^#define SUNDIALS_VERSION "\([0-9.]*\)".*/\1/p' "$cfg")
    if [ -z "$version" ]; then echo "$cfg names no SUNDIALS_VERSION"; return 1; fi
    if [ "${version%%.*}" -lt 6 ]; then
        echo "SUNDIALS $version in $1 is older than 6 (the FMU needs SUNContext)"; return 1
    fi
    if [ "${version%%.*}" -ge 7 ] && grep -q '^#define SUNDIALS_MPI_ENABLED 1' "$cfg"; then
        echo "SUNDIALS $version in $1 is built with MPI (an FMU linked with it would need libmpi)"; return 1
    fi
    if [ -z "$(find "$1"/lib* -maxdepth 2 -name libsundials_cvode.a -print -quit 2>/dev/null)" ]; then
        echo "SUNDIALS $version in $1 has no static libsundials_cvode.a"; return 1
    fi
    echo "$version"
}

choose() {  # [PREFIX]: a prefix given by the user wins where it can serve
    local why
    if [ -n "${1:-}" ]; then
        if why=$(probe "$1"); then
            echo "SUNDIALS: $why from $1 (given)" >&2; echo "$1"; return 0
        fi
        echo "SUNDIALS: skipping $1: $why" >&2
    elif why=$(probe /usr); then
        echo "SUNDIALS: the system's $why (/usr)" >&2; echo ""; return 0
    else
        echo "SUNDIALS: skipping the system's: $why" >&2
    fi
    echo "SUNDIALS: $SUNDIALS_VERSION built from its pinned source into $OUT/host/install" >&2
    echo "$OUT/host/install"
}

mirror_uris() { "$ROOT/tools/apt-mirror.sh"; }

fetch() {  # TARBALL
    local dest="$1" tmp="$1.part" base
    mkdir -p "$(dirname "$dest")"
    if [ -f "$dest" ] && echo "$SUNDIALS_SHA256  $dest" | sha256sum -c --quiet 2>/dev/null; then return 0; fi
    for base in $(mirror_uris | awk '!seen[$0]++'); do
        for component in main universe; do
            if curl -fsSL --retry 3 -o "$tmp" "$base/pool/$component/s/sundials/$SUNDIALS_TARBALL" 2>/dev/null; then
                if echo "$SUNDIALS_SHA256  $tmp" | sha256sum -c --quiet; then mv "$tmp" "$dest"; return 0; fi
                echo "sundials.sh: $SUNDIALS_TARBALL from $base fails its SHA-256 pin" >&2
            fi
        done
    done
    rm -f "$tmp"
    echo "sundials.sh: cannot fetch $SUNDIALS_TARBALL from the configured apt archives ($(mirror_uris | tr '\n' ' '))" >&2
    return 1
}

build() {  # TARGET
    local target="$1" toolchain=() src="$OUT/sundials-$SUNDIALS_VERSION"
    case "$target" in
        host) ;;
        aarch64-linux) toolchain=(-DCMAKE_TOOLCHAIN_FILE="$ROOT/fmu_src/cmake/aarch64-linux-gnu.cmake") ;;
        x86_64-windows) toolchain=(-DCMAKE_TOOLCHAIN_FILE="$ROOT/fmu_src/cmake/x86_64-w64-mingw32.cmake") ;;
        *) echo "sundials.sh: unknown target $target (host, aarch64-linux, x86_64-windows)" >&2; return 2 ;;
    esac
    if [ -f "$OUT/$target/install/include/cvode/cvode.h" ]; then return 0; fi
    fetch "$OUT/$SUNDIALS_TARBALL"
    [ -d "$src" ] || tar -xJf "$OUT/$SUNDIALS_TARBALL" -C "$OUT"
    # -ffp-contract=off as for the FMU itself (fmu_src/CMakeLists.txt): the same rounding on every target;
    # logging level 0: CVODE's logger would print warnings to the host's stderr (the FMU reports through
    # the importer's logger)
    cmake -S "$src" -B "$OUT/$target/build" "${toolchain[@]}" -DCMAKE_BUILD_TYPE=Release \
        -DCMAKE_C_FLAGS="-ffp-contract=off" -DSUNDIALS_LOGGING_LEVEL=0 \
        -DCMAKE_INSTALL_PREFIX="$OUT/$target/install" -DCMAKE_INSTALL_LIBDIR=lib \
        -DBUILD_SHARED_LIBS=OFF -DBUILD_STATIC_LIBS=ON -DCMAKE_POSITION_INDEPENDENT_CODE=ON -DENABLE_MPI=OFF \
        -DBUILD_CVODE=ON -DBUILD_ARKODE=OFF -DBUILD_CVODES=OFF -DBUILD_IDA=OFF -DBUILD_IDAS=OFF -DBUILD_KINSOL=OFF \
        -DEXAMPLES_ENABLE_C=OFF -DEXAMPLES_INSTALL=OFF -DBUILD_FORTRAN_MODULE_INTERFACE=OFF \
        >"$OUT/$target.log" 2>&1 || { tail -20 "$OUT/$target.log" >&2; return 1; }
    cmake --build "$OUT/$target/build" -j 2 >>"$OUT/$target.log" 2>&1 || { tail -20 "$OUT/$target.log" >&2; return 1; }
    cmake --install "$OUT/$target/build" >>"$OUT/$target.log" 2>&1 || { tail -20 "$OUT/$target.log" >&2; return 1; }
    echo "SUNDIALS: $SUNDIALS_VERSION built for $target in $OUT/$target/install" >&2
}

cmd="${1:-}"; shift || true
case "$cmd" in
    choose) choose "$@" ;;
    probe) probe "$@" ;;
    fetch) fetch "$@" ;;
    build) build "$@" ;;
    *) sed -n '2,12p' "$0" >&2; exit 2 ;;
esac

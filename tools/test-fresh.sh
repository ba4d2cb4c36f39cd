#!/usr/bin/env bash
# make test-fresh: the README's two commands on fresh Debian 12 and Debian 13 roots.
#
# Each root is made by debootstrap from this machine's configured apt archive (tools/apt-mirror.sh:
# read from apt at run time, never written here) with only git, python3, python3-venv, python3-pip
# and build-essential; the committed HEAD is cloned into it and `make demo && make test` run there
# as root, as a new user would. Times and the last lines of each log go to build-fresh/SUITE.log.
#
#   tools/test-fresh.sh [SUITE ...]        (default: bookworm trixie)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
OUT="${FRESH_DIR:-$ROOT/build-fresh}"
[ "$(id -u)" = 0 ] || { echo "test-fresh: run as root (debootstrap and chroot)" >&2; exit 2; }
command -v debootstrap >/dev/null || apt-get install -y -qq debootstrap >/dev/null
MIRROR="$("$ROOT/tools/apt-mirror.sh" | head -1)"
[ -n "$MIRROR" ] || { echo "test-fresh: no Debian archive configured for apt" >&2; exit 2; }
HEAD="$(git -C "$ROOT" rev-parse HEAD)"
mkdir -p "$OUT"
status=0
for suite in "${@:-bookworm trixie}"; do
  for s in $suite; do
    root="$OUT/$s"
    log="$OUT/$s.log"
    start=$(date +%s)
    if [ ! -x "$root/usr/bin/git" ]; then
      rm -rf "$root"
      debootstrap --variant=minbase --include=git,python3,python3-venv,python3-pip,build-essential,ca-certificates \
        "$s" "$root" "$MIRROR" >"$OUT/$s.debootstrap.log" 2>&1 || { echo "$s: debootstrap failed" >&2; status=1; continue; }
    fi
    boot=$(( $(date +%s) - start ))
    # the machine's network settings: its resolver, its pip settings and the local CA certificates
    # that every machine here trusts (a fresh machine of this kind has them too)
    cp /etc/resolv.conf "$root/etc/resolv.conf"
    [ -f /etc/pip.conf ] && cp /etc/pip.conf "$root/etc/pip.conf"
    if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
      mkdir -p "$root/usr/local/share/ca-certificates"
      cp /usr/local/share/ca-certificates/*.crt "$root/usr/local/share/ca-certificates/"
      chroot "$root" update-ca-certificates >/dev/null 2>&1 || true
    fi
    rm -rf "$root/work" && mkdir -p "$root/work"
    git clone -q "$ROOT" "$root/work/manip" && git -C "$root/work/manip" checkout -q "$HEAD"
    mount --bind /dev "$root/dev"; mount -t proc proc "$root/proc"; mount -t sysfs sys "$root/sys"
    mount -t tmpfs tmp "$root/tmp"
    t0=$(date +%s)
    set +e
    # the machine's environment, less what a fresh machine would not have
    chroot "$root" /usr/bin/env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
      LANG=C.UTF-8 CI=true bash -c 'cd /work/manip && make demo && t=$(date +%s) && make test && echo "make test: $(( $(date +%s) - t )) s"' \
      >"$log" 2>&1
    rc=$?
    set -e
    # what the run left behind inside the root (wineserver, a log writer): stopped before unmounting
    for p in /proc/[0-9]*; do
      [ "$(readlink "$p/root" 2>/dev/null)" = "$root" ] && kill -9 "${p#/proc/}" 2>/dev/null || true
    done
    sleep 1
    umount -l "$root/tmp" "$root/sys" "$root/proc" "$root/dev" || true
    total=$(( $(date +%s) - t0 ))
    echo "$s ($(. "$root/etc/os-release"; echo "$PRETTY_NAME")): rc=$rc, debootstrap ${boot} s, make demo + make test ${total} s, HEAD $HEAD" \
      | tee -a "$OUT/summary.txt"
    tail -5 "$log"
    [ $rc = 0 ] || status=1
  done
done
exit $status

#!/usr/bin/env bash
# The base URIs of this machine's configured Debian (or Ubuntu) archives, first the one apt itself
# downloads from, one per line. Nothing here names a registry: the addresses come from apt at run time.
set -euo pipefail
{
    apt-get -q --print-uris download libc6 2>/dev/null | sed -n "s#^'\([^']*\)/pool/.*#\1#p" | head -1 || true
    { cat /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null || true; } | sed -n 's/^deb \(\[[^]]*\] \)\?\([^ ]*\) .*/\2/p'
    { cat /etc/apt/sources.list.d/*.sources 2>/dev/null || true; } | sed -n 's/^URIs: *//p' | tr ' ' '\n'
} | grep -v '^$' | grep -v -- '-security' | awk '!seen[$0]++'

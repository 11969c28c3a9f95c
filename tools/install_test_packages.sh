#!/usr/bin/env bash
# The Debian packages the tests need beyond `make setup`'s, installed where missing (as root):
# nftables (the lossy-link tests impair a link between two network namespaces with nft), tcpdump
# (the operator link's test captures its veth to show nothing crosses in the clear) and
# chromium (the console's browser tests: headless, WebGL on SwiftShader, driven over DevTools).
# CI runs this before `make test`; on a workstation, run it once with sudo, or the tests
# that need a package skip, saying which.
set -euo pipefail
missing=()
command -v nft >/dev/null || [ -x /usr/sbin/nft ] || missing+=(nftables)
[ -x /usr/bin/chromium ] || missing+=(chromium)
command -v tcpdump >/dev/null || [ -x /usr/bin/tcpdump ] || missing+=(tcpdump)
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -ne 0 ]; then
    echo "install_test_packages: not root; the tests that need ${missing[*]} will skip (sudo $0)" >&2
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get -q -o DPkg::Lock::Timeout=60 install -y --no-install-recommends "${missing[@]}" \
    || { apt-get -q update && apt-get -q -o DPkg::Lock::Timeout=60 install -y --no-install-recommends "${missing[@]}"; }

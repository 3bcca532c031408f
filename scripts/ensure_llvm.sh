#!/usr/bin/env bash
# Dr.Jit's LLVM backend needs libLLVM >= 16 (LLVM 15 aborts with "Cannot select ... fminimum").
# Install Debian's libllvm19 when no suitable libLLVM is present and we can; otherwise warn once:
# nlos_render then falls back to Mitsuba's scalar_rgb variant.
set -u
have_llvm() {
    if [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && [ -f "$DRJIT_LIBLLVM_PATH" ]; then return 0; fi
    ldconfig -p 2>/dev/null | grep -qE 'libLLVM(-(1[6-9]|[2-9][0-9])|\.so\.(1[6-9]|[2-9][0-9]))'
}
have_llvm && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "ensure_llvm: libLLVM >= 16 missing; installing Debian's libllvm19" >&2
    export DEBIAN_FRONTEND=noninteractive
    if ! apt-get install -y -qq libllvm19 >/dev/null 2>&1; then
        apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq libllvm19 >/dev/null 2>&1
    fi
    have_llvm && exit 0
fi
echo "WARNING: no libLLVM >= 16 and it cannot be installed here (needs root + apt-get);" \
     "Mitsuba will run the slow scalar_rgb variant" >&2
exit 0

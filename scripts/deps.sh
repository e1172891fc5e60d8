#!/usr/bin/env bash
# Installs what rpar needs on Debian 12 when it is missing, and says so.
# Sourced by scripts/run.sh and scripts/test.sh. As root it runs apt-get itself; otherwise it
# prints the apt-get line to run and stops.

# Debian packages the current build needs: a C toolchain for build scripts; OpenCV 4.6 with its
# contrib modules (ArUco) plus clang for the opencv crate's bindings; the Vulkan loader and Mesa's
# CPU Vulkan driver (lavapipe) so `rpar screenshot` renders with no GPU; and the X11 and
# xkbcommon libraries the window opens with; and DejaVu Sans for the text of the plots.
RPAR_DEBIAN_PACKAGES=(gcc libc6-dev pkg-config ca-certificates clang libclang-dev libopencv-dev libopencv-contrib-dev fonts-dejavu-core
    libvulkan1 mesa-vulkan-drivers libx11-6 libxcursor1 libxrandr2 libxi6 libxkbcommon-x11-0)

rpar_ensure_packages() {
    local missing=()
    local p
    for p in "${RPAR_DEBIAN_PACKAGES[@]}"; do
        if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
            missing+=("$p")
        fi
    done
    if [ ${#missing[@]} -eq 0 ]; then
        return 0
    fi
    echo "rpar: installing missing Debian packages: ${missing[*]}" >&2
    if [ "$(id -u)" -eq 0 ]; then
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -q >&2 && apt-get install -y -q --no-install-recommends "${missing[@]}" >&2
    else
        echo "rpar: not root; run this first:" >&2
        echo "  sudo apt-get update && sudo apt-get install -y ${missing[*]}" >&2
        return 1
    fi
}

rpar_ensure_rust() {
    if [ -f "$HOME/.cargo/env" ]; then
        # shellcheck disable=SC1091
        . "$HOME/.cargo/env"
    fi
    if ! command -v cargo >/dev/null 2>&1; then
        echo "rpar: cargo is missing; install Rust 1.95 or newer (https://rustup.rs), then run this again" >&2
        return 1
    fi
    local v
    v=$(rustc --version | awk '{print $2}')
    case "$v" in
        1.[0-8][0-9].*|1.9[0-4].*) echo "rpar: rustc $v is too old; rpar needs 1.95 or newer" >&2; return 1 ;;
    esac
}

rpar_ensure_all() {
    rpar_ensure_packages && rpar_ensure_rust
}

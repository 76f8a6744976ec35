# Shared by scripts/test, scripts/demo, scripts/lcm-spy and scripts/lcm-spy-jar (sourced, not run).
# The Debian packages this repository needs, and a network namespace for LCM multicast.

# Debian packages: liblcm (C library, headers, lcm-gen/lcm-logger/lcm-logplayer, lcm.jar),
# libclang for bindgen, a C compiler for the lcm-gen interop test, iproute2 for the namespace,
# a JDK for the lcm-spy types jar, jchart2d for lcm-spy's field plots, cmake for the OSQP solver
# the osqp crate builds from its bundled C sources.
CHEETAH_DEBIAN_PACKAGES=(liblcm-dev liblcm-bin liblcm-java libclang-dev clang iproute2 util-linux default-jdk-headless libjchart2d-java cmake)

# lcm-spy's class path without the project's types jar: liblcm's lcm.jar and Debian's jchart2d.jar
# (lcm-spy's field plots; its own manifest brings jide-oss and xmlgraphics-commons).
LCM_SPY_CLASSPATH_JARS=/usr/share/java/lcm.jar:/usr/share/java/jchart2d.jar

# Installs missing packages when root (one apt-get update), otherwise says exactly what to run.
ensure_debian_packages() {
    local missing=() p
    for p in "$@"; do
        if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
            missing+=("$p")
        fi
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    if [ "$(id -u)" -eq 0 ]; then
        echo "installing Debian packages: ${missing[*]}" >&2
        DEBIAN_FRONTEND=noninteractive apt-get update -q
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
    else
        echo "missing Debian packages: ${missing[*]}" >&2
        echo "install them with:  sudo apt-get update && sudo apt-get install -y ${missing[*]}" >&2
        exit 1
    fi
}

# Runs "$@" in a new network namespace whose only interface is lo, with multicast on and a
# 224.0.0.0/4 route, so LCM's UDP multicast works and nothing can leave the namespace.
in_lcm_sandbox() {
    local unshare_args=(--net)
    # Without root, a user namespace gives the rights to configure the new network namespace.
    [ "$(id -u)" -eq 0 ] || unshare_args=(--user --map-root-user --net)
    unshare "${unshare_args[@]}" -- bash -c '
        ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo || {
            echo "could not set up multicast on lo in a new network namespace (needs root or user namespaces)" >&2
            exit 1
        }
        exec "$@"' lcm-sandbox "$@"
}

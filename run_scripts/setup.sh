#!/usr/bin/env bash
# Set up mps_petsc on Debian/Ubuntu: system packages (PETSc/petsc4py, Open MPI, h5py-mpi, ...),
# a venv at <repo>/.venv that sees the system packages, a .pth file that makes Debian's
# petsc4py importable without PETSC_DIR, and an editable install of the package.
#
# Idempotent: a stamp file records a hash of pyproject.toml, this script and the repo path;
# when it matches, the script does nothing.
#
#   run_scripts/setup.sh           set up (or do nothing if up to date)
#   run_scripts/setup.sh --check   exit 0 if up to date, 1 if not (changes nothing)
#   run_scripts/setup.sh --force   redo every step
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMP="$VENV/.mps_petsc_setup_done"
SYS_PY=/usr/bin/python3

PACKAGES=(
    python3-petsc4py-real python3-mpi4py python3-h5py-mpi openmpi-bin python3-venv
    python3-yaml python3-scipy python3-matplotlib python3-pytest python3-numpy
    python3-setuptools python3-numba
)

say() { echo "setup.sh: $*"; }
die() { echo "setup.sh: error: $*" >&2; exit 1; }

setup_hash() {
    { cat "$ROOT/pyproject.toml" "$ROOT/run_scripts/setup.sh"; echo "$ROOT"; } \
        | sha256sum | cut -d' ' -f1
}

is_current() {
    [[ -x "$VENV/bin/python" && -f "$STAMP" ]] && [[ "$(cat "$STAMP")" == "$(setup_hash)" ]]
}

force=0
case "${1:-}" in
    --check) is_current; exit $? ;;
    --force) force=1 ;;
    "") ;;
    *) die "unknown argument '$1' (use --check or --force)" ;;
esac

if [[ $force -eq 0 ]] && is_current; then
    exit 0
fi

# ---------------------------------------------------------------- 1. system packages
command -v dpkg-query >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1 \
    || die "this script supports Debian/Ubuntu (dpkg/apt) only; see README.md, 'Other systems'."

missing=()
for pkg in "${PACKAGES[@]}"; do
    status="$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)"
    [[ "$status" == *"install ok installed"* ]] || missing+=("$pkg")
done

if [[ ${#missing[@]} -gt 0 ]]; then
    if [[ $(id -u) -eq 0 ]]; then
        SUDO=()
    elif command -v sudo >/dev/null 2>&1; then
        SUDO=(sudo)
    else
        die "missing Debian packages (${missing[*]}); run as root or install sudo, or install them by hand: apt-get install ${missing[*]}"
    fi
    say "installing missing packages: ${missing[*]}"
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
        --no-install-recommends "${missing[@]}" </dev/null
fi

[[ -x "$SYS_PY" ]] || die "$SYS_PY not found (Debian package python3)."

# ---------------------------------------------------------------- 2. venv
# Built from Debian's interpreter (not a python3 earlier on PATH) with the system
# site-packages visible, so numpy/mpi4py/h5py/petsc4py are Debian's.
if [[ -d "$VENV" ]]; then
    cfg="$VENV/pyvenv.cfg"
    if [[ ! -x "$VENV/bin/python" || ! -f "$cfg" ]] \
        || ! grep -Eq '^include-system-site-packages *= *true' "$cfg" \
        || ! grep -Eq '^home *= */usr/bin *$' "$cfg"; then
        say "existing $VENV is not a /usr/bin/python3 venv with system site-packages; recreating it"
        rm -rf "$VENV"
    fi
fi
if [[ ! -d "$VENV" ]]; then
    say "creating $VENV"
    "$SYS_PY" -m venv --system-site-packages "$VENV"
fi
VPY="$VENV/bin/python"

# ---------------------------------------------------------------- 3. petsc4py .pth
# Debian's petsc4py.pth reads PETSC_DIR (or the /usr/lib/petsc link of petsc-dev) at
# interpreter start; a .pth of our own makes it importable with neither.
multiarch="$("$SYS_PY" -c 'import sysconfig; print(sysconfig.get_config_var("MULTIARCH") or "")')"
petsc_py_dir=""
while IFS= read -r d; do
    if [[ -d "$d/lib/python3/dist-packages/petsc4py" ]]; then
        petsc_py_dir="$d/lib/python3/dist-packages"   # sorted ascending: keep the newest
    fi
done < <(ls -d /usr/lib/petscdir/petsc*/"${multiarch:-*}"-real 2>/dev/null | sort -V)
[[ -n "$petsc_py_dir" ]] \
    || die "no petsc4py found under /usr/lib/petscdir/petsc*/${multiarch:-*}-real (package python3-petsc4py-real)."

site_dir="$("$VPY" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"
[[ "$site_dir" == "$VENV"/* ]] || die "unexpected venv site-packages dir: $site_dir"
mkdir -p "$site_dir"
echo "$petsc_py_dir" > "$site_dir/mps_petsc_petsc4py.pth"

# ---------------------------------------------------------------- 4. editable install
# --no-deps and --no-build-isolation: pip touches nothing but mps_petsc itself, needs no
# network, and uses Debian's setuptools.
say "installing mps_petsc (editable) into $VENV"
"$VPY" -m pip install -q --no-deps --no-build-isolation --no-input \
    --disable-pip-version-check --root-user-action=ignore -e "$ROOT"

# ---------------------------------------------------------------- 5. check
# From / and without PETSC_DIR, so it proves the .pth and the editable install work.
(cd / && env -u PETSC_DIR "$VPY" - "$ROOT" <<'PY'
import sys, os
import numpy, scipy, yaml, h5py, mpi4py, matplotlib
import petsc4py
petsc4py.init([])
from petsc4py import PETSc
import mps_petsc
root = os.path.realpath(sys.argv[1])
pkg = os.path.realpath(os.path.dirname(mps_petsc.__file__))
if not pkg.startswith(root + os.sep):
    sys.exit("setup.sh: error: mps_petsc imports from %s, not from %s" % (pkg, root))
if not numpy.__file__.startswith("/usr/lib/python3/dist-packages/"):
    print("setup.sh: warning: numpy comes from %s, not Debian's" % numpy.__file__)
v = ".".join(map(str, PETSc.Sys.getVersion()))
hypre = "yes" if PETSc.Sys.hasExternalPackage("hypre") else "no"
print("setup.sh: ok: PETSc %s (petsc4py %s), hypre: %s, mpi4py %s, h5py %s, numpy %s"
      % (v, petsc4py.__version__, hypre, mpi4py.__version__, h5py.__version__,
         numpy.__version__))
PY
)

setup_hash > "$STAMP"

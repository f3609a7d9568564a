#!/usr/bin/env bash
# Installs the peers of the work-precision benchmark outside the project's environment:
#   PySPH 1.0b2 from PyPI in its own venv at $PEERS_HOME/pysph (default ~/.cache/mps_petsc_peers),
#   OpenFOAM v1912 from Debian's `openfoam` package (apt; needs root).
# Idempotent: what already works is left as it is. Prints the two paths it settled.
#   usage: run_scripts/peers/install.sh
set -euo pipefail
home=${PEERS_HOME:-${XDG_CACHE_HOME:-$HOME/.cache}/mps_petsc_peers}
venv=$home/pysph
mkdir -p "$home"

if ! command -v interFoam >/dev/null; then
  echo "installing OpenFOAM (Debian package openfoam) ..." >&2
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q openfoam >/dev/null
fi

if ! "$venv/bin/python" -c "import pysph" 2>/dev/null; then
  echo "installing PySPH 1.0b2 into $venv (builds its Cython extensions: a few minutes) ..." >&2
  # Debian's /usr/bin/python3 without the system packages: PySPH needs numpy < 2 and
  # Cython < 3, which must not touch the project's environment.
  /usr/bin/python3 -m venv "$venv"
  "$venv/bin/pip" install -q "numpy<2" "cython<3" mako setuptools wheel cyarray compyle pytools
  src=$(mktemp -d)
  "$venv/bin/pip" download -q --no-deps --no-build-isolation --no-binary pysph -d "$src" "pysph==1.0b2"
  tar xzf "$src"/pysph-1.0b2.tar.gz -C "$src"
  # The GPU neighbour search modules read PyArrayObject->data, which the numpy
  # "no deprecated API" macro hides; they are not used on the CPU but are built anyway.
  sed -i '/define_macros=NPY_NO_DEPRECATED_API/d' "$src"/pysph-1.0b2/pysph/base/*gpu*.pyx "$src"/pysph-1.0b2/pysph/base/*gpu*.pxd
  "$venv/bin/pip" install -q --no-build-isolation "$src/pysph-1.0b2"
  rm -rf "$src"
fi
echo "pysph: $venv/bin/python ($("$venv/bin/python" -c 'import pysph; print(pysph.__version__)'))"
echo "interFoam: $(command -v interFoam) (OpenFOAM $(dpkg-query -W -f='${Version}' openfoam 2>/dev/null || echo '?'))"

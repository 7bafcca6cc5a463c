#!/usr/bin/env bash
# Builds fmusim, the Modelica Association's reference FMI importer (modelica/Reference-FMUs,
# BSD-2-Clause), into .tools/bin/fmusim for tests/python/test_importers.py (marker fmusim).
#
# fmusim left the Reference-FMUs repository in commit 7b3fc08 ("Remove fmusim and FMI 1.0
# FMUs"); its last version is that commit's parent, FMUSIM_COMMIT below. Upstream builds it
# with CMake against libxml2, zlib/minizip and SUNDIALS CVODE 7 that its scripts download
# from github.com; here it is compiled directly with the C compiler against the
# distribution's libraries instead (Debian/Ubuntu: libxml2-dev, zlib1g-dev, libminizip-dev,
# libsundials-dev; installed when missing). Debian 12's SUNDIALS is 6.4, whose
# SUNContext_Create takes a `void *` communicator where 7's takes SUN_COMM_NULL: that name is
# defined as NULL on the command line (fmusim's CVODE is only used for Model Exchange, which
# this FMU does not offer).
#
#   tools/build_fmusim.sh [REFERENCE_FMUS_GIT_DIR]
# Without the argument it clones https://github.com/modelica/Reference-FMUs (network).
set -euo pipefail
cd "$(dirname "$0")/.."
FMUSIM_COMMIT=c8d4e6d90fa14be49d7622badf30e38eebea5e0a
out=$PWD/.tools/bin/fmusim
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

missing=()
for p in libxml2-dev zlib1g-dev libminizip-dev libsundials-dev; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  sudo=; [ "$(id -u)" = 0 ] || sudo=sudo
  $sudo apt-get update -qq && $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

git_dir=${1:-}
if [ -z "$git_dir" ]; then
  git clone -q --filter=blob:none --no-checkout https://github.com/modelica/Reference-FMUs "$work/ref"
  git_dir=$work/ref/.git
fi
mkdir -p "$work/src"
git --git-dir="$git_dir" archive "$FMUSIM_COMMIT" fmusim include src | tar -x -C "$work/src"

cd "$work/src/fmusim"
sources=(../src/FMI.c ../src/FMI1.c ../src/FMI2.c ../src/FMI3.c csv.c FMIUtil.c FMIEuler.c FMICVode.c
  FMIModelDescription.c FMIRecorder.c FMIZip.c FMISimulation.c FMIStaticInput.c
  FMI1CSSimulation.c FMI1MESimulation.c FMI2CSSimulation.c FMI2MESimulation.c
  FMI3CSSimulation.c FMI3MESimulation.c fmusim.c miniunzip.c
  ../src/structured_variable_name.yy.c ../src/structured_variable_name.tab.c)
mkdir -p "$(dirname "$out")"
${CC:-cc} -O2 -w -o "$out" "${sources[@]}" -I. -I../include -I/usr/include/libxml2 -I/usr/include/minizip \
  -DSUN_COMM_NULL=NULL "-DFMUSIM_VERSION=\"${FMUSIM_COMMIT:0:7}\"" \
  -lxml2 -lminizip -lz -lsundials_cvode -lsundials_nvecserial -lsundials_sunmatrixdense \
  -lsundials_sunlinsoldense -ldl -lm
echo "built $out (Reference-FMUs $FMUSIM_COMMIT)"

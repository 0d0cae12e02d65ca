#!/usr/bin/env bash
# Build tf2_msgs into a virtual environment of ROS 2 Jazzy PyPI wheels: `make venv` runs it.
#
#   tools/build_tf2_msgs.sh VENV
#
# The PyPI wheels have geometry_msgs and the rest of common_interfaces but not tf2_msgs, which
# the hardware nodes need for /tf. This builds it from its message definition (only
# TFMessage: `geometry_msgs/TransformStamped[] transforms`, in tools/tf2_msgs/) with colcon
# and the rosidl generators from the same wheels, and copies the result into VENV's prefix
# (lib/, its site-packages, share/, include/). The generated type hash is Jazzy's, so the
# messages interoperate with a stock ROS install. Nothing is done when tf2_msgs already
# imports (an earlier run, or a sourced ROS install). Takes about 10-30 s.
#
# Needs: requirements.txt installed in VENV (ros-jazzy-ament-cmake, -rosidl-default-generators,
# -python-cmake-module, colcon-common-extensions, ...), cmake, a C/C++ compiler and the
# Python headers. The build runs in a temporary directory, removed on success and kept (and
# named) on failure; nothing is written into the source tree.
set -euo pipefail

if [ $# -ne 1 ]; then
    echo "usage: $0 VENV" >&2
    exit 2
fi
venv=$(cd "$1" && pwd)
python=$venv/bin/python
package_dir=$(cd "$(dirname "$0")/tf2_msgs" && pwd)

if "$python" -c 'import tf2_msgs.msg' 2>/dev/null; then
    echo "tf2_msgs: importable in $venv, nothing to build"
    exit 0
fi

for tool in cmake cc c++; do
    command -v "$tool" >/dev/null || { echo "tf2_msgs: needs $tool on PATH" >&2; exit 1; }
done
[ -x "$venv/bin/colcon" ] || {
    echo "tf2_msgs: $venv/bin/colcon missing; install requirements.txt first" >&2; exit 1; }
python_include=$("$python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
numpy_include=$("$python" -c 'import numpy; print(numpy.get_include())')
[ -f "$python_include/Python.h" ] || {
    echo "tf2_msgs: no Python.h in $python_include (install the Python headers)" >&2; exit 1; }

# The wheels were built under /opt/python/cp3XX-cp3XX/; their exported CMake targets for the
# Python type support still name that interpreter's include directory and numpy's. Point them
# at this environment's own (idempotent: a rewritten file no longer matches).
for export_file in "$venv"/share/*/cmake/*__rosidl_generator_pyExport.cmake; do
    if grep -q '/opt/python/' "$export_file"; then
        sed -i -E \
            -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/include/python3\.[0-9]+#$python_include#g" \
            -e "s#/opt/python/cp3[0-9]+-cp3[0-9]+/lib/python3\.[0-9]+/site-packages/numpy/_core/include#$numpy_include#g" \
            "$export_file"
    fi
done

work=$(mktemp -d "${TMPDIR:-/tmp}/tf2_msgs-build.XXXXXX")
trap 'echo "tf2_msgs: build failed; its files are in $work" >&2' ERR
mkdir -p "$work/src"
cp -r "$package_dir" "$work/src/tf2_msgs"

echo "tf2_msgs: building in $work"
(
    cd "$work"
    # Only the wheels in VENV: no sourced ROS install may leak into this build.
    export AMENT_PREFIX_PATH=$venv CMAKE_PREFIX_PATH=$venv PATH=$venv/bin:$PATH
    "$venv/bin/colcon" --log-base log build --merge-install \
        --base-paths src --build-base build --install-base install \
        --cmake-args -DPython3_EXECUTABLE="$python" -DBUILD_TESTING=OFF
)

# Into the environment's prefix: its lib/ is on the loader path whenever the venv's Python
# runs (the wheels' ros_wheels_bootstrapper sets LD_LIBRARY_PATH), share/ holds the ament
# index entry and the message definition, the Python package goes to site-packages.
install=$work/install
site_packages=$("$python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
built_site_packages=$(find "$install/lib" -maxdepth 3 -type d -name site-packages)
cp -a "$built_site_packages"/. "$site_packages"/
find "$install/lib" -maxdepth 1 -name 'libtf2_msgs__*.so*' -exec cp -a {} "$venv/lib/" \;
cp -a "$install/share"/. "$venv/share"/
cp -a "$install/include"/. "$venv/include"/

"$python" -c 'from tf2_msgs.msg import TFMessage; TFMessage()'
trap - ERR
rm -rf "$work"
echo "tf2_msgs: installed into $venv"

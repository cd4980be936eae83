#!/bin/sh
# Expose the Debian ROS 1 Python packages (and only them) to the project's venv.
#
# Why: rospy & co. come from apt (python3-rospy ...), i.e. /usr/lib/python3/dist-packages, but
# adding that whole directory to the venv would shadow its numpy/torch/opencv with Debian's.
# So we symlink just the ROS modules into site-packages/_ros/ and add one .pth line.
# Idempotent; never fails the build: without root/apt it prints why and exits 0 (tests skip).
#
# usage: tools/ros_venv.sh [VENV]   (default .venv)
set -u
VENV=${1:-.venv}
SYS=/usr/lib/python3/dist-packages
APT_PKGS="python3-rospy python3-std-msgs python3-rosmaster python3-sensor-msgs"
MODULES="rospy rosgraph roslib rospkg genpy genmsg std_msgs sensor_msgs geometry_msgs \
rosgraph_msgs roscpp rosmaster catkin catkin_pkg defusedxml distro"

PY="$VENV/bin/python"
if [ ! -x "$PY" ]; then echo "ros_venv: skipped: no venv at $VENV"; exit 0; fi

if [ ! -d "$SYS/rospy" ] || ! command -v rosmaster >/dev/null 2>&1; then
    if [ "$(id -u)" != 0 ]; then echo "ros_venv: skipped: ROS not installed and not root (apt-get install $APT_PKGS)"; exit 0; fi
    if ! command -v apt-get >/dev/null 2>&1; then echo "ros_venv: skipped: ROS not installed and no apt-get"; exit 0; fi
    echo "ros_venv: installing $APT_PKGS"
    # a fresh machine may have no package lists yet: update once and retry
    if ! DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $APT_PKGS >/dev/null 2>&1; then
        apt-get update -q >/dev/null 2>&1
        if ! DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $APT_PKGS >/dev/null; then
            echo "ros_venv: skipped: apt-get install $APT_PKGS failed"; exit 0
        fi
    fi
fi

SITE=$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
DEST="$SITE/_ros"
if ! mkdir -p "$DEST" 2>/dev/null || [ ! -w "$DEST" ] || [ ! -w "$SITE" ]; then
    echo "ros_venv: skipped: $SITE is not writable"; exit 0
fi
for m in $MODULES; do
    src="$SYS/$m"; [ -e "$src" ] || src="$SYS/$m.py"
    [ -e "$src" ] || continue
    # a module the venv already has (e.g. its own distro) wins; don't link a second copy
    if [ ! -L "$DEST/$(basename "$src")" ] && "$PY" -c "import $m" >/dev/null 2>&1; then continue; fi
    ln -sfn "$src" "$DEST/$(basename "$src")"
done
echo "$DEST" > "$SITE/_ros.pth"
if "$PY" -c "import rospy, rosgraph, std_msgs.msg" >/dev/null 2>&1; then
    echo "ros_venv: ROS 1 modules linked into $DEST"
else
    echo "ros_venv: warning: rospy still does not import in $VENV"
fi

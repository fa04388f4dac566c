#!/bin/sh
# Entry point of the comanip image.
#   <service>            run that comanip service with /config/<service>.toml
#                        (sim, ur_bridge, sensor_io, safety, controller)
#   composed [ur_bridge] the composed deployment: the sim (or ur_bridge) with sensor_io, safety
#                        and the controller in one process, each with its /config/<service>.toml
#   <command> [args...]  run any other command, e.g. `comanip calibrate ...` or `sh`
# `exec` makes the service the process that receives Docker's SIGTERM (behind tini, with
# compose's `init: true`), so it stops cleanly: the bridge calls speedStop on its way out.
set -eu

if [ "$#" -eq 0 ]; then
    echo "usage: <sim|ur_bridge|sensor_io|safety|controller|composed> | <command> [args...]" >&2
    exit 64
fi

case "$1" in
    sim | ur_bridge | sensor_io | safety | controller)
        service="$1"
        shift
        exec python -m "comanip.services.$service" --config "/config/$service.toml" "$@"
        ;;
    composed)
        shift
        robot=sim
        if [ "${1:-}" = ur_bridge ]; then
            robot=ur_bridge
            shift
        fi
        exec python -m comanip.services.composed --robot "$robot" \
            --config "/config/$robot.toml" --sensor-io /config/sensor_io.toml \
            --safety /config/safety.toml --controller /config/controller.toml "$@"
        ;;
    *)
        exec "$@"
        ;;
esac

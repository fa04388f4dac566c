# comanip in containers: the Zenoh router and the services, all services from one image.
#
#   docker compose --profile sim up            # router + sim + sensor_io + safety + controller
#   docker compose --profile real up           # router + ur_bridge + sensor_io + safety + controller
#   docker compose --profile composed up       # router + the composed deployment (one process:
#                                              # sim with sensor_io, safety, controller inside)
#   docker compose --profile composed-real up  # the same with ur_bridge (the real arm) inside
#   docker compose --profile ursim up -d       # URSim (e-Series), to try ur_bridge without an arm
#   COMANIP_UR_BRIDGE_HOST=ursim docker compose --profile real up   # ur_bridge -> URSim
#
# sensor_io, safety and controller are the same three services in both profiles (one
# definition, profiles [sim, real]): swapping the sim for the real arm changes only which
# robot-side service runs, as `comanip up` / `comanip up --real` do.
#
# Settings: ./config (or $COMANIP_CONFIG_DIR) is mounted read-only at /config, and each
# service reads /config/<service>.toml; environment variables COMANIP_<SERVICE>_<FIELD>
# (nested fields joined by "__") override it. Here only the Zenoh endpoint is set that way:
# inside a container 127.0.0.1 is the container itself, so every service connects to the
# router by its compose name, tcp/zenohd:7447.
#
# Restart policies (docs/running.md, "Containers"): nothing that can put motion back on the arm
# restarts by itself. A fault is latched, and motion resumes only after someone has looked.
#   zenohd, sensor_io, safety, controller: "no"
#   ur_bridge: on-failure (it never moves until a fresh command arrives, and no command comes
#              from a controller that is not running; the controller never restarts itself)
#   sim: on-failure (nothing physical moves)
# `restart: always` and `unless-stopped` are never used (tests/test_deployment.py checks it).
#
# A peer that dies never takes the robot side with it: no depends_on has `restart: true`, so
# a controller that dies or is started again leaves sim / ur_bridge running; the robot side
# brings the arm to rest, keeps publishing its state and holds its latch until `comanip reset`.
# The robot side depends on the three others only so that compose stops it FIRST (compose
# stops dependents before what they depend on): on Ctrl-C or `docker compose stop` the arm
# comes to rest (ur_bridge's speedStop on its way out) before its controller goes.

name: comanip

# What every comanip service shares: the image, its build, the read-only settings, the router.
x-comanip-service: &comanip-service
  image: comanip:latest
  build:
    context: .
  init: true   # tini as PID 1: forwards SIGTERM to the service, reaps children
  volumes:
    # The settings folder: ./config, or the lab's copy for the real arm
    # (COMANIP_CONFIG_DIR=./config-lab, docs/real-robot.md); the same for every service.
    - ${COMANIP_CONFIG_DIR:-./config}:/config:ro
    # Latched faults (<service>.faults.json) survive a restart of the container: a fault holds
    # until `comanip reset`, whatever restarts (docs/faults.md).
    - comanip-state:/state
  depends_on:
    zenohd:
      condition: service_started

services:
  zenohd:
    image: eclipse/zenoh:1.10.2   # the same Zenoh as the Python wheel (eclipse-zenoh==1.10.2)
    profiles: [sim, real, composed, composed-real]
    command: ["-c", "/etc/zenoh/zenohd.json5"]
    volumes:
      - ./config/zenohd.json5:/etc/zenoh/zenohd.json5:ro
    ports:
      # For host tools (comanip calibrate/status, comanip up --router none): loopback only.
      - "127.0.0.1:7447:7447"
    # "no": a router that comes back by itself would reconnect the controller to the bridge and
    # put motion back on the arm with nobody deciding it; when it dies the bridge stops the arm.
    restart: "no"

  sim:
    <<: *comanip-service
    profiles: [sim]
    command: ["sim"]
    depends_on: &robot-side-depends
      zenohd:
        condition: service_started
      sensor_io:
        condition: service_started
      safety:
        condition: service_started
      controller:
        condition: service_started
    environment:
      COMANIP_SIM_ZENOH__CONNECT: '["tcp/zenohd:7447"]'
      COMANIP_SIM_FAULT_FILE: /state/sim.faults.json
    # on-failure: only a simulated arm moves; a sim that crashed starts again from its scenario.
    restart: "on-failure:3"

  ur_bridge:
    <<: *comanip-service
    profiles: [real]
    command: ["ur_bridge"]
    depends_on: *robot-side-depends
    environment:
      COMANIP_UR_BRIDGE_ZENOH__CONNECT: '["tcp/zenohd:7447"]'
      COMANIP_UR_BRIDGE_FAULT_FILE: /state/ur_bridge.faults.json
      # No value: taken from the shell when set there (e.g. "ursim", or the arm's address),
      # else config/ur_bridge.toml's host applies.
      COMANIP_UR_BRIDGE_HOST:
    # on-failure: a restarted bridge publishes the arm's state but never moves it before a fresh
    # command (older commands are dropped), and the RTDE watchdog has stopped the arm meanwhile;
    # a protective or emergency stop still needs the pendant. Bounded, so a wrong host or remote
    # control left off ends in a stopped container with its log, not in a loop.
    restart: "on-failure:3"

  sensor_io:
    <<: *comanip-service
    profiles: [sim, real]
    command: ["sensor_io"]
    environment:
      COMANIP_SENSOR_IO_ZENOH__CONNECT: '["tcp/zenohd:7447"]'
      COMANIP_SENSOR_IO_FAULT_FILE: /state/sensor_io.faults.json
    # "no": wrenches flowing again would let the controller resume motion (force control and
    # hand guiding) by itself; a dead sensor_io makes the controller hold still.
    restart: "no"

  safety:
    <<: *comanip-service
    profiles: [sim, real]
    command: ["safety"]
    environment:
      COMANIP_SAFETY_ZENOH__CONNECT: '["tcp/zenohd:7447"]'
      COMANIP_SAFETY_FAULT_FILE: /state/safety.faults.json
    # "no": W and ẏ_r flowing again would let the controller resume motion by itself; a dead
    # safety makes the controller hold still.
    restart: "no"

  controller:
    <<: *comanip-service
    profiles: [sim, real]
    command: ["controller"]
    environment:
      COMANIP_CONTROLLER_ZENOH__CONNECT: '["tcp/zenohd:7447"]'
      COMANIP_CONTROLLER_FAULT_FILE: /state/controller.faults.json
    # "no": a controller that restarts sends motion again by itself. It is started again only
    # by a person who has seen why it stopped.
    restart: "no"

  composed:
    # The composed deployment (docs/deployment.md): the sim, sensor_io, safety and the
    # controller in one process, one loop, every key still published for observers. Each reads
    # its own /config/<service>.toml, as in the sim profile.
    <<: *comanip-service
    profiles: [composed]
    command: ["composed"]
    # The loop thread at SCHED_FIFO (SYS_NICE) with its memory locked (IPC_LOCK, and no
    # memlock limit); without them it says so once in its log and runs at normal priority.
    cap_add: [SYS_NICE, IPC_LOCK]
    ulimits:
      memlock: -1
      rtprio: 99
    environment:
      COMANIP_SIM_ZENOH__CONNECT: '["tcp/zenohd:7447"]'
      COMANIP_SIM_FAULT_FILE: /state/sim.faults.json
      COMANIP_SENSOR_IO_FAULT_FILE: /state/sensor_io.faults.json
      COMANIP_SAFETY_FAULT_FILE: /state/safety.faults.json
      COMANIP_CONTROLLER_FAULT_FILE: /state/controller.faults.json
    # "no": it holds the controller, and a controller that restarts sends motion again by
    # itself; it is started again only by a person who has seen why it stopped.
    restart: "no"

  composed_real:
    # The composed deployment on the real arm: ur_bridge with sensor_io, safety and the
    # controller in one process; each period's command answers that period's state.
    <<: *comanip-service
    profiles: [composed-real]
    command: ["composed", "ur_bridge"]
    cap_add: [SYS_NICE, IPC_LOCK]
    ulimits:
      memlock: -1
      rtprio: 99
    environment:
      COMANIP_UR_BRIDGE_ZENOH__CONNECT: '["tcp/zenohd:7447"]'
      COMANIP_UR_BRIDGE_FAULT_FILE: /state/ur_bridge.faults.json
      COMANIP_UR_BRIDGE_HOST:
      COMANIP_SENSOR_IO_FAULT_FILE: /state/sensor_io.faults.json
      COMANIP_SAFETY_FAULT_FILE: /state/safety.faults.json
      COMANIP_CONTROLLER_FAULT_FILE: /state/controller.faults.json
    # "no": it holds the controller and the bridge; a restart would send motion again by
    # itself. It is started again only by a person who has seen why it stopped.
    restart: "no"

  ursim:
    # Universal Robots' simulator (PolyScope 5, e-Series), to try ur_bridge on a lab PC:
    # PolyScope in a browser at http://localhost:6080/vnc.html (VNC also on 5900).
    image: universalrobots/ursim_e-series:5.21.0
    profiles: [ursim]
    environment:
      ROBOT_MODEL: UR5   # the UR5e in the e-Series image
    ports:
      # Loopback only: URSim runs any script sent to it.
      - "127.0.0.1:29999:29999"               # dashboard server (ur_rtde's remote-control check)
      - "127.0.0.1:30001-30004:30001-30004"   # primary, secondary, real-time, RTDE
      - "127.0.0.1:5900:5900"                 # VNC
      - "127.0.0.1:6080:6080"                 # noVNC (browser)
    # "no": started and stopped by hand, like the arm it stands for.
    restart: "no"

volumes:
  comanip-state:   # latched faults, one file per service

# The paper's lab experiment (section IV-B): three Crazyflies under OptiTrack
# motion capture, FFPSO-LIN, in a 3.9 m x 1.8 m x 2.5 m flight area. They take
# off to 1 m and search for two goals 2 m apart at that height.
# Flight day (docs/real-flight.md has the whole checklist):
#   flysafe mocap bridge --system optitrack --host <mocap PC> --bodies cf1,cf2,cf3   # on the mocap PC (listens on 7447)
#   flysafe validate examples/lab-crazyflie.yaml      # a dry run of everything that needs no hardware
#   flysafe preflight examples/lab-crazyflie.yaml     # radios, firmware, estimators, batteries, mocap
#   flysafe run examples/lab-crazyflie.yaml --tui     # l lands every vehicle in any phase, e twice stops the motors

name: lab-crazyflie           # mission name; fills {name} in the log path
seed: 1                       # seeds the algorithm's random draws

arena:                        # the flight area, world ENU metres: the mocap frame, Z up, origin at the arena's corner
  min_m: [0.0, 0.0, 0.0]      # lowest corner (the mocap origin on the floor)
  max_m: [3.9, 1.8, 2.5]      # highest corner: 3.9 m x 1.8 m, 2.5 m tall

vehicles:                     # where each Crazyflie starts is read from motion capture
  - id: cf1                   # unique name, used in the UI and the flight log
    driver: crazyflie         # the Crazyflie (CRTP) driver, through cflib (docs/crazyflie.md)
    address: radio://0/80/2M/E7E7E7E701   # radio://<dongle>/<channel>/<data rate>/<address>: dongle 0 carries up to ~3 vehicles
    mocap_body: cf1           # rigid-body name in OptiTrack (Motive's asset name)
    battery_cells: 1          # a Crazyflie's 1S LiPo (overrides safety.battery.cells)
    options:                  # the Crazyflie driver's options (docs/crazyflie.md lists them all)
      estimator: kalman       # stabilizer.estimator: the Kalman filter fuses the mocap poses
      reset_estimator: true   # kalman.resetEstimation after connecting: start from the first mocap pose, not from drift
      external_pose: pose     # forward mocap position and orientation (extpose); position: position only
      external_pose_rate_hz: 50   # at most this many poses a second per vehicle over the radio
      parameters:             # firmware parameters set after connecting (group.name: value)
        locSrv.extPosStdDev: 0.005   # standard deviation of a mocap position, metres (the firmware's default 0.01 is for lower-grade systems)
        locSrv.extQuatStdDev: 0.008  # standard deviation of a mocap orientation, radians (Bitcraze's mocap examples use 8e-3)
  - id: cf2
    driver: crazyflie
    address: radio://0/80/2M/E7E7E7E702
    mocap_body: cf2
    battery_cells: 1
    options:
      estimator: kalman
      reset_estimator: true
      external_pose: pose
      external_pose_rate_hz: 50
      parameters:
        locSrv.extPosStdDev: 0.005
        locSrv.extQuatStdDev: 0.008
  - id: cf3
    driver: crazyflie
    address: radio://0/80/2M/E7E7E7E703
    mocap_body: cf3
    battery_cells: 1
    options:
      estimator: kalman
      reset_estimator: true
      external_pose: pose
      external_pose_rate_hz: 50
      parameters:
        locSrv.extPosStdDev: 0.005
        locSrv.extQuatStdDev: 0.008

goals:                        # the targets of the search
  positions_m:                # two goals 2 m apart along x, at the take-off height
    - [0.95, 0.9, 1.0]
    - [2.95, 0.9, 1.0]
  detection_radius_m: 0.25    # found when a Crazyflie comes this close

algorithm:                    # which swarm algorithm steers the vehicles
  name: ffpso-lin             # the algorithm flown in the paper's lab runs (equations 3-6)
  preset: lab                 # omega 0.6 (slower swarm), theta1-3 1.0, safety distance S 0.5 m

loop:                         # the centralised control loop
  rate_hz: 10.0               # one algorithm step every 0.1 s
  max_steps: 900              # 90 s: about one Crazyflie 2.0 battery

takeoff:                      # before the search: every Crazyflie arms and climbs
  height_m: 1.0               # the paper's take-off height
  duration_s: 2.0             # time allowed for the climb

preflight:                    # checks before anything arms (flysafe preflight, and the first phase of flysafe run)
  enabled: true               # false skips them (never on flight day)
  telemetry_timeout_s: 5.0    # wait this long for each Crazyflie's first full state
  min_link_quality: 0.8       # a radio link below this fails (cflib's quality from the Crazyradio's retries)
  max_mocap_disagreement_m: 0.05   # the Crazyflie's own estimate and its mocap pose must agree this closely (poses forwarded?)

pose_source: mocap            # positions come from the motion-capture hub, not the vehicles

mocap:                        # the motion-capture link (docs/mocap.md)
  prefix: flysafe/mocap       # Zenoh key prefix the bridge publishes under (<prefix>/<body>)
  zenoh:                      # how the GCS joins the Zenoh network
    mode: peer                # a peer that connects to the bridge
    listen: []                # the GCS listens on nothing (the bridge listens)
    connect: ["tcp/127.0.0.1:7447"]   # the bridge's endpoint; bridge on the mocap PC: its address, e.g. tcp/10.0.0.2:7447
    multicast_scouting: false # no multicast discovery: only the endpoint above
  forward_to_vehicles: true   # send every accepted pose to its Crazyflie's estimator (extpose over the radio)
  max_speed_mps: 3.0          # a pose implying a faster move is a glitch and is dropped
  jump_tolerance_m: 0.1       # jumps up to this are accepted whatever the speed (mocap noise)
  first_pose_timeout_s: 10.0  # every body must be seen within this after start

safety:                       # the safety supervisor
  geofence_margin_m: 0.2      # keep 0.2 m from the walls, floor and ceiling of the area
  breach_action: return       # a vehicle outside the geofence flies back in (hold | return | land)
  return_speed_mps: 0.3       # speed of that return
  max_speed_mps: 0.5          # indoors and close together: slower than the simulation's 1.0
  max_accel_mps2: 2.0         # gentler setpoint changes than the simulation's 4.0
  floor_m: 0.3                # never lower than 0.3 m during the search
  ceiling_m: null             # null: the arena top less the margin
  separation_m: null          # null: the algorithm's safety distance (0.5 m)
  downdraft:                  # the paper's motor-thrust distance: no Crazyflie in the column below another
    enabled: true             # false switches the rule off
    vertical_m: 1.0           # depth of the exclusion column (the paper's 1.0 m)
    radius_m: 0.3             # horizontal radius of the column
  pose_timeout_s: 0.5         # mocap pose older than this: the vehicle holds
  pose_loss_land_s: 2.0       # no mocap pose for this long: the vehicle lands
  battery:                    # thresholds for a 1S LiPo (pm.vbat and pm.batteryLevel), volts per cell and charge fraction
    enabled: true             # false ignores the batteries (never on flight day)
    cells: 1                  # cells in series (Crazyflie: 1)
    takeoff_v_per_cell: 3.8   # preflight refuses to arm below this (a fresh pack reads 4.1-4.2 V)
    takeoff_fraction: 0.6     # or below 60 % charge
    low_v_per_cell: 3.4       # the vehicle leaves the search and lands (the hover load sags ~0.2 V)
    low_fraction: 0.25        # or below 25 % charge
    critical_v_per_cell: 3.2  # it lands at once, in any phase (the firmware's own pm.lowVoltage is 3.2 V)
    critical_fraction: 0.1    # or below 10 % charge
  link:                       # radio link health
    degraded_quality: 0.5     # a link quality below this ...
    degraded_for_s: 1.0       # ... for this long is degraded
    degraded_action: hold     # and the vehicle holds where it is (none | hold | land)

log:                          # the flight log
  enabled: true               # write an MCAP flight log (see docs/flight-log.md)
  path: logs/{name}-{time}.mcap   # {name}: mission name, {time}: UTC start time

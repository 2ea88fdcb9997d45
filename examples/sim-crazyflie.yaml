# The paper's lab experiment (section IV-B) flown over CRTP: three SITL
# Crazyflies speak CRTP over UDP on 127.0.0.1, through cflib's udp:// driver,
# as a Crazyflie's firmware does over the radio, and the GCS flies them as it
# would real ones.
# Run it with two commands, in two terminals:
#   flysafe sim crazyflie --count 3                  # the vehicles: firmware 2026.08 (Ctrl-C stops them, prints the collision count)
#   flysafe run examples/sim-crazyflie.yaml          # the mission, in real time
# For real Crazyflies see lab-crazyflie.yaml: radio:// addresses and mocap poses.

name: sim-crazyflie           # mission name; fills {name} in the log path
seed: 1                       # seeds the algorithm's random draws (the vehicles start where the SITL puts them)

arena:                        # the flight area, world ENU metres (x east, y north, z up)
  min_m: [0.0, 0.0, 0.0]      # lowest corner
  max_m: [3.9, 1.8, 2.5]      # highest corner: the paper's 3.9 m x 1.8 m lab, 2.5 m tall

vehicles:                     # SITL Crazyflie i listens on 127.0.0.1:19850+i (the ports cflib's scan probes)
  - id: cf1                   # unique name, used in the UI and the flight log
    driver: crazyflie         # the Crazyflie driver (cflib; docs/crazyflie.md lists its options)
    address: udp://127.0.0.1:19850   # a cflib URI: udp:// for the SITL, radio:// for real ones
  - id: cf2
    driver: crazyflie
    address: udp://127.0.0.1:19851
  - id: cf3
    driver: crazyflie
    address: udp://127.0.0.1:19852

goals:                        # the targets of the search
  positions_m:                # two goals 2 m apart along x, at the take-off height
    - [0.95, 0.9, 1.0]
    - [2.95, 0.9, 1.0]
  detection_radius_m: 0.25    # found when a Crazyflie comes this close

algorithm:                    # which swarm algorithm steers the vehicles
  name: ffpso-lin             # the algorithm of the paper's lab runs (equations 3-6)
  preset: lab                 # omega 0.6 (a slower swarm), theta1-3 1.0, safety distance S 0.5 m

loop:                         # the centralised control loop (the driver streams setpoints at 20 Hz on its own)
  rate_hz: 10.0               # one algorithm step every 0.1 s
  max_steps: 900              # 90 s: about one Crazyflie 2.0 battery

takeoff:                      # before the search: every Crazyflie arms and climbs (high-level commander)
  height_m: 1.0               # the paper's take-off height
  duration_s: 2.0             # time allowed for the climb

pose_source: telemetry        # positions come from the Crazyflies' own state estimates (stateEstimate.x/y/z)

safety:                       # the safety supervisor, as for the real lab flights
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
  pose_timeout_s: 0.5         # a pose older than this: the vehicle holds
  pose_loss_land_s: 2.0       # no fresh pose for this long: the vehicle lands
  battery:                    # thresholds for the SITL's 1S LiPo (pm.vbat, pm.batteryLevel), as for the real ones
    enabled: true             # false ignores the batteries
    cells: 1                  # cells in series (Crazyflie: 1)
    takeoff_v_per_cell: 3.8   # preflight refuses to arm below this (try: flysafe sim crazyflie --battery 0.3)
    takeoff_fraction: 0.6     # or below 60 % charge
    low_v_per_cell: 3.4       # the vehicle leaves the search and lands
    low_fraction: 0.25        # or below 25 % charge
    critical_v_per_cell: 3.2  # it lands at once, in any phase
    critical_fraction: 0.1    # or below 10 % charge
  link:                       # link health (try: flysafe sim crazyflie --downlink-loss 0.6)
    degraded_quality: 0.5     # a link quality below this ...
    degraded_for_s: 1.0       # ... for this long is degraded
    degraded_action: hold     # and the vehicle holds where it is (none | hold | land)

log:                          # the flight log
  enabled: true               # write an MCAP flight log (see docs/flight-log.md)
  path: logs/{name}-{time}.mcap   # {name}: mission name, {time}: UTC start time

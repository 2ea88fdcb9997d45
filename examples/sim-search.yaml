# The paper's simulation study (section IV-A): five simulated multirotors
# search a 10 m x 10 m x 5 m arena for two goals, one after the other.
# Run it with:  flysafe run examples/sim-search.yaml --fast

name: sim-search              # mission name; fills {name} in the log path
seed: 1                       # seeds every random draw (start positions, algorithm): same seed, same flight

arena:                        # the flight volume, an axis-aligned box, world ENU metres (x east, y north, z up)
  min_m: [0.0, 0.0, 0.0]      # lowest corner
  max_m: [10.0, 10.0, 5.0]    # highest corner: 10 m x 10 m, 5 m tall

vehicles:                     # one entry per vehicle; no initial_position_m, so the mission
                              # places them at random (from the seed) on the arena floor, spaced apart
  - {id: sim1, driver: sim}   # id: unique name; driver: sim = the in-process simulator
  - {id: sim2, driver: sim}
  - {id: sim3, driver: sim}
  - {id: sim4, driver: sim}
  - {id: sim5, driver: sim}

goals:                        # the targets of the search
  positions_m:                # searched in order; the second appears once the first is found
    - [3.0, 5.0, 2.5]
    - [7.0, 5.0, 2.5]
  detection_radius_m: 0.25    # a goal counts as found when any vehicle comes this close

algorithm:                    # which swarm algorithm steers the vehicles
  name: ffpso-grav            # pso | pso-ca | ffpso-lin | ffpso-grav (equations 3-4, 6-7)
  preset: simulation          # the paper's simulation hyperparameters: omega 1, theta1-3 1, S 0.4 m, p 1.5

loop:                         # the centralised control loop
  rate_hz: 10.0               # control loop rate: one algorithm step every 0.1 s
  max_steps: 1200             # the paper's iteration limit; the mission stops here if goals remain

takeoff:                      # before the search: every vehicle arms and climbs
  height_m: 1.0               # every vehicle climbs to this height before the search starts
  duration_s: 2.0             # time allowed for the climb

pose_source: telemetry        # positions come from the vehicles' own telemetry (the simulator's truth)

safety:                       # the safety supervisor; these are the defaults, written out
  geofence_margin_m: 0.2      # the geofence is the arena shrunk by this margin
  breach_action: return       # a vehicle outside the geofence: hold | return | land
  return_speed_mps: 0.3       # speed of the return into the geofence
  max_speed_mps: 1.0          # no setpoint is faster than this
  max_accel_mps2: 4.0         # setpoints change no faster than this
  floor_m: 0.3                # no vehicle is sent below this height during the search
  ceiling_m: null             # null: the arena top (less the margin) is the ceiling
  separation_m: null          # null: the algorithm's safety distance S (0.4 m here)
  downdraft:                  # the paper's motor-thrust distance: no vehicle flies in the column below another
    enabled: true             # false switches the downdraft rule off
    vertical_m: 1.0           # depth of the exclusion column below each vehicle
    radius_m: 0.3             # horizontal radius of that column
  guard:                      # separation guard: no pair closes faster than it can still brake
    enabled: true             # false leaves separation to the algorithm alone
    distance_m: null          # null: half the separation distance; the gap it keeps
    decel_mps2: null          # null: max_accel_mps2; the pair's braking deceleration
    response_s: null          # null: one loop period + 0.2 s; how long a setpoint takes to act
  pose_timeout_s: 0.5         # a pose older than this is stale: the vehicle holds
  pose_loss_land_s: 2.0       # no fresh pose for this long: the vehicle lands
  obstacle_margin_m: 0.15     # with obstacles (none here): each is kept out of by radius_m plus this

log:                          # the flight log
  enabled: true               # write an MCAP flight log (see docs/flight-log.md)
  path: logs/{name}-{time}.mcap   # {name}: mission name, {time}: UTC start time as 20240131T142501Z

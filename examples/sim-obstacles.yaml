# The two-goal search of examples/sim-search.yaml around two pillars and a no-fly box.
# FFPSO's obstacle field steers the swarm around them; the supervisor's obstacle rule keeps
# every vehicle out of each obstacle grown by its radius_m plus safety.obstacle_margin_m.
# Run it with:  flysafe run examples/sim-obstacles.yaml --fast

name: sim-obstacles           # mission name; fills {name} in the log path
seed: 1                       # seeds every random draw: same seed, same flight

arena:                        # the flight volume, an axis-aligned box, world ENU metres (x east, y north, z up)
  min_m: [0.0, 0.0, 0.0]      # lowest corner
  max_m: [10.0, 10.0, 5.0]    # highest corner: 10 m x 10 m, 5 m tall

obstacles:                    # volumes no vehicle may enter: boxes and vertical cylinders (docs/mission-file.md)
  - name: pillar-west         # optional name, used in messages, the map and the Foxglove scene
    cylinder: {center_m: [3.0, 3.2], radius_m: 0.4, z_min_m: 0.0, z_max_m: 5.0}   # axis (x, y), radius, bottom and top
  - name: pillar-centre       # between the two goals
    cylinder: {center_m: [5.0, 5.0], radius_m: 0.5, z_min_m: 0.0, z_max_m: 5.0}
  - name: no-fly-box          # a no-fly volume from the floor to the ceiling
    box: {min_m: [4.0, 7.0, 0.0], max_m: [6.5, 8.5, 5.0]}   # lowest and highest corner

vehicles:                     # without initial_position_m a simulated vehicle starts at random, outside the obstacles
  - {id: sim1, driver: sim, initial_position_m: [1.5, 1.5, 0.0]}   # id, driver (sim = the in-process simulator), start on the floor
  - {id: sim2, driver: sim, initial_position_m: [8.5, 2.0, 0.0]}
  - {id: sim3, driver: sim, initial_position_m: [5.0, 1.2, 0.0]}
  - {id: sim4, driver: sim, initial_position_m: [2.0, 8.5, 0.0]}
  - {id: sim5, driver: sim, initial_position_m: [8.0, 8.0, 0.0]}

goals:                        # the targets of the search
  positions_m:                # searched in order; the second appears once the first is found
    - [3.0, 5.0, 2.5]
    - [7.0, 5.0, 2.5]
  detection_radius_m: 0.25    # a goal counts as found when any vehicle comes this close

algorithm:                    # which swarm algorithm steers the vehicles
  name: ffpso-grav            # FFPSO-LIN and FFPSO-GRAV add the obstacle field to equation 3; PSO and PSO-CA do not
  preset: simulation          # the paper's simulation hyperparameters: omega 1, theta1-3 1, S 0.4 m, p 1.5

loop:                         # the centralised control loop
  rate_hz: 10.0               # one algorithm step every 0.1 s
  max_steps: 1200             # the paper's iteration limit

takeoff:                      # before the search: every vehicle arms and climbs straight up
  height_m: 1.0               # the climb must not pass through an obstacle (flysafe validate checks)
  duration_s: 2.0             # time allowed for the climb

safety:                       # the safety supervisor (the other settings keep their defaults)
  obstacle_margin_m: 0.15     # each obstacle is kept out of by the vehicle's radius_m plus this

sim:                          # the in-process simulator
  pose_noise_m: 0.01          # 1 cm of telemetry noise, as a real vehicle reports its position

log:                          # the flight log
  enabled: false              # no MCAP log for this example (flysafe run --log PATH writes one)

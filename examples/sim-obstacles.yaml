# The two-goal search of examples/sim-search.yaml around two pillars and a no-fly box.
# The swarm's obstacle field steers it around them; the supervisor's obstacle rule
# keeps every vehicle out of each obstacle grown by its radius and safety.obstacle_margin_m.
# Run it with:  flysafe run examples/sim-obstacles.yaml --fast

name: sim-obstacles
seed: 1

arena:
  min_m: [0.0, 0.0, 0.0]
  max_m: [10.0, 10.0, 5.0]

obstacles:                    # boxes and vertical cylinders no vehicle may enter (see docs/mission-file.md)
  - name: pillar-west         # between the starts and the first goal
    cylinder: {center_m: [3.0, 3.2], radius_m: 0.4, z_min_m: 0.0, z_max_m: 5.0}
  - name: pillar-centre       # between the two goals
    cylinder: {center_m: [5.0, 5.0], radius_m: 0.5, z_min_m: 0.0, z_max_m: 5.0}
  - name: no-fly-box          # a no-fly volume from the floor to the ceiling
    box: {min_m: [4.0, 7.0, 0.0], max_m: [6.5, 8.5, 5.0]}

vehicles:                     # with obstacles, every simulated vehicle is given its start
  - {id: sim1, driver: sim, initial_position_m: [1.5, 1.5, 0.0]}
  - {id: sim2, driver: sim, initial_position_m: [8.5, 2.0, 0.0]}
  - {id: sim3, driver: sim, initial_position_m: [5.0, 1.2, 0.0]}
  - {id: sim4, driver: sim, initial_position_m: [2.0, 8.5, 0.0]}
  - {id: sim5, driver: sim, initial_position_m: [8.0, 8.0, 0.0]}

goals:
  positions_m:
    - [3.0, 5.0, 2.5]
    - [7.0, 5.0, 2.5]
  detection_radius_m: 0.25

algorithm:
  name: ffpso-grav            # FFPSO-LIN and FFPSO-GRAV add the obstacle field to equation 3
  preset: simulation

loop:
  rate_hz: 10.0
  max_steps: 1200

takeoff:
  height_m: 1.0
  duration_s: 2.0

safety:
  obstacle_margin_m: 0.15     # each obstacle is kept out of by the vehicle's radius_m plus this

log:
  enabled: false

sim:
  pose_noise_m: 0.01          # 1 cm of telemetry noise: the algorithm sees positions as a real vehicle reports them

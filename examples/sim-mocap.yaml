# The paper's two-goal search flown on motion-capture poses that cross Zenoh
# between processes: the GCS publishes the simulator's true poses, a separate
# simulated mocap system (python -m mocap.simulated, started by the mission)
# adds noise, latency and dropouts and publishes them back as mocap poses,
# and the mission flies on those.
# Run it with:  flysafe run examples/sim-mocap.yaml      (real time: Zenoh poses arrive in real time)
# Watch the poses meanwhile:  flysafe mocap echo

name: sim-mocap               # mission name; fills {name} in the log path
seed: 1                       # seeds the algorithm, the start positions and the simulated mocap

arena:                        # the paper's 10 m x 10 m x 5 m simulation arena, world ENU metres
  min_m: [0.0, 0.0, 0.0]      # lowest corner
  max_m: [10.0, 10.0, 5.0]    # highest corner

vehicles:                     # five simulated vehicles, each tracked as a rigid body
  - id: sim1                  # unique name, used in the UI and the flight log
    driver: sim               # the built-in simulator
    mocap_body: cf1           # the rigid-body name the mocap system reports (default: the id)
  - id: sim2
    driver: sim
    mocap_body: cf2
  - id: sim3
    driver: sim
    mocap_body: cf3
  - id: sim4
    driver: sim
    mocap_body: cf4
  - id: sim5
    driver: sim
    mocap_body: cf5

goals:                        # the targets of the search
  positions_m: [[3.0, 5.0, 2.5], [7.0, 5.0, 2.5]]   # searched in order; the second once the first is found
  detection_radius_m: 0.25    # found when any vehicle comes this close

algorithm:                    # which swarm algorithm steers the vehicles
  name: ffpso-grav            # pso | pso-ca | ffpso-lin | ffpso-grav
  preset: simulation          # the paper's simulation hyperparameters

loop:                         # the centralised control loop
  rate_hz: 10.0               # one algorithm step every 0.1 s
  max_steps: 1200             # the paper's iteration limit

takeoff:                      # before the search: every vehicle arms and climbs
  height_m: 1.0               # climb to this height
  duration_s: 2.0             # time allowed for the climb

pose_source: mocap            # positions come from the mocap hub, not from the vehicles' telemetry

mocap:                        # motion capture over Zenoh (docs/mocap.md)
  prefix: flysafe/mocap       # poses arrive under <prefix>/<body>
  zenoh:                      # a peer on loopback, multicast scouting off
    mode: peer                # peer | client
    # no listen / connect: the GCS connects to the mocap endpoint tcp/127.0.0.1:7447, where the
    # simulated mocap process listens as a bridge would (so `flysafe mocap echo` shows its poses)
  forward_to_vehicles: true   # every accepted pose also goes to the vehicle's estimator (send_external_pose)
  max_speed_mps: 5.0          # a pose that moved faster than this since the last one is rejected as a jump
  jump_tolerance_m: 0.1       # plus this much, for noise
  first_pose_timeout_s: 10.0  # nothing is armed until every vehicle has a pose
  simulate:                   # the simulated mocap system
    enabled: true             # simulate one (false: a real bridge publishes the poses)
    spawn: true               # start it as a separate process (false: run `flysafe mocap sim` yourself)
    rate_hz: 100.0            # camera frame rate
    noise_m: 0.002            # Gaussian position noise, standard deviation
    latency_ms: 8.0           # from the cameras' exposure to the pose on the network
    dropout: 0.01             # share of frames lost per body

safety:                       # the supervisor's defaults, but for the pose timeouts below
  pose_timeout_s: 0.5         # a vehicle whose pose is older than this is held in place
  pose_loss_land_s: 2.0       # ... and landed when the pose has not come back after this long

sim:                          # the simulator
  pose_noise_m: 0.0           # no noise of its own: the noise comes from the simulated mocap system

log:                          # the flight log
  path: "logs/{name}-{time}.mcap"   # {name}: mission name, {time}: UTC start time

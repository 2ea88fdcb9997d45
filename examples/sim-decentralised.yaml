# Decentralised FFPSO: every vehicle runs its own agent process (a model of its
# companion computer); the agents hear each other's positions and bests over
# Zenoh (peers on 127.0.0.1), keep their own view of the global best by gossip,
# and each computes its own velocity. The GCS still runs the safety supervisor.
# Run it with:  flysafe run examples/sim-decentralised.yaml --fast
# See docs/decentralised.md.

name: sim-decentralised       # mission name
seed: 3                       # seeds every random draw (start positions, the agents' draws and injected losses)

arena:                        # the flight volume, world ENU metres
  min_m: [0.0, 0.0, 0.0]      # lowest corner
  max_m: [6.0, 6.0, 3.0]      # highest corner: 6 m x 6 m, 3 m tall

vehicles:                     # one agent process per vehicle
  - {id: sim1, driver: sim}   # id: unique name (also the agent's Zenoh key); driver: sim = the in-process simulator
  - {id: sim2, driver: sim}   # placed at random on the floor (no initial_position_m)
  - {id: sim3, driver: sim}   # (another vehicle)
  - {id: sim4, driver: sim}   # (another vehicle)

goals:                        # the targets of the search
  positions_m:                # searched in order; the second appears once the first is found
    - [2.0, 3.0, 1.5]
    - [4.5, 3.0, 1.5]
  detection_radius_m: 0.25    # a goal counts as found when any vehicle comes this close

algorithm:                    # which swarm algorithm steers the vehicles, and where it runs
  name: ffpso-grav            # pso | pso-ca | ffpso-lin | ffpso-grav
  preset: simulation          # the paper's simulation hyperparameters
  mode: decentralised         # centralised (default) | decentralised
  decentralised:              # the agents' network (docs/decentralised.md)
    comm_radius_m: null       # null: every agent hears every other; a number: only within that range
    loss: 0.0                 # probability that one message on one link is lost
    latency_ms: 0.0           # a message is usable this long after it was sent (mission clock)
    partitions: []            # groups of vehicle ids that cannot hear the others, e.g. [[sim1, sim2]]
    staleness_s: 1.0          # a neighbour's data older than this is not used
    reply_timeout_s: 2.0      # how long the GCS waits each tick for the agents' setpoints (wall clock)
    lost_after_ticks: 3       # ticks without a setpoint before an agent counts as lost (its vehicle lands)
    gcs_timeout_s: 5.0        # an agent that hears no tick for this long lands its vehicle and ends
    start_timeout_s: 30.0     # how long the agents may take to start and connect
    router: null              # a Zenoh router endpoint for agents on several hosts; null: peers on 127.0.0.1

loop:                         # the GCS's tick loop (each tick, every agent steps once)
  rate_hz: 10.0               # one algorithm step every 0.1 s
  max_steps: 1200             # the mission stops here if goals remain

takeoff:                      # before the search: every vehicle arms and climbs
  height_m: 1.0               # climb to this height
  duration_s: 2.0             # time allowed for the climb

log:                          # the flight log
  enabled: false              # true writes an MCAP flight log (docs/flight-log.md)

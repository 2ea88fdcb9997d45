# Spares and graceful degradation: three simulated multirotors search for two
# goals while two spares wait on the ground. Two of the searchers start with
# part-used batteries; when one runs low it leaves the search and lands, and
# the next spare arms, takes off (supervised) and joins the search in its
# place, keeping the swarm's best. Two hand-overs happen in this mission.
# Run it with:  flysafe run examples/sim-spares.yaml --fast

name: sim-spares              # mission name; fills {name} in the log path
seed: 1                       # seeds every random draw (start positions, algorithm): same seed, same flight

arena:                        # the flight volume, an axis-aligned box, world ENU metres (x east, y north, z up)
  min_m: [0.0, 0.0, 0.0]      # lowest corner
  max_m: [10.0, 10.0, 5.0]    # highest corner: 10 m x 10 m, 5 m tall

vehicles:                     # active vehicles search from the start; spares wait on the ground, launched in this order
  - id: sim1                  # unique name, used in the UI and the flight log
    driver: sim               # the in-process simulator
    options:                  # simulator options (docs/mission-file.md)
      battery_fraction: 0.55  # starts with 55 % charge: the first to run low
  - id: sim2                  # the second searcher
    driver: sim               # simulated too
    options:                  # simulator options
      battery_fraction: 0.6   # 60 %: runs low after sim1
  - {id: sim3, driver: sim}   # a full battery: searches to the end
  - {id: spare1, driver: sim, role: spare}   # role spare: preflighted with the others, stays disarmed until needed
  - {id: spare2, driver: sim, role: spare}   # the second spare, launched after spare1

goals:                        # the targets of the search
  positions_m:                # searched in order; the second appears once the first is found
    - [3.0, 5.0, 2.5]
    - [7.0, 5.0, 2.5]
  detection_radius_m: 0.25    # a goal counts as found when any vehicle comes this close

algorithm:                    # which swarm algorithm steers the vehicles
  name: ffpso-grav            # pso | pso-ca | ffpso-lin | ffpso-grav
  preset: simulation          # the paper's simulation hyperparameters

loop:                         # the centralised control loop
  rate_hz: 10.0               # one algorithm step every 0.1 s
  max_steps: 1200             # the mission stops here if goals remain

takeoff:                      # before the search the active vehicles (and later each spare) arm and climb
  height_m: 1.0               # climb to this height above the floor
  duration_s: 2.0             # time allowed for the climb

sim:                          # the in-process simulator
  battery_capacity_s: 200.0   # hover endurance of a full battery (short, so batteries run low in this mission)

safety:                       # the safety supervisor (the defaults elsewhere)
  battery:                    # judged by the charge fraction alone here
    takeoff_v_per_cell: null  # null: no voltage check before arming
    takeoff_fraction: 0.5     # preflight refuses to arm a vehicle below 50 %
    low_v_per_cell: null      # null: no low-voltage check
    low_fraction: 0.45        # below 45 % for low_for_s: the vehicle leaves the search and lands; a spare replaces it
    low_for_s: 2.0            # how long the charge must stay below low_fraction
    critical_v_per_cell: null # null: no critical-voltage check
    critical_fraction: 0.3    # below 30 %: it lands at once

log:                          # the flight log (every hand-over is an event in it)
  enabled: true               # write an MCAP flight log (see docs/flight-log.md)
  path: logs/{name}-{time}.mcap   # {name}: mission name, {time}: UTC start time

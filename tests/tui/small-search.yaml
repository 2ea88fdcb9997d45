# A small, quick mission for the console's tests: three simulated vehicles, one goal
# just above where the first one climbs to, found in the first steps of the search.
name: console-test
seed: 3
arena:
  min_m: [0.0, 0.0, 0.0]
  max_m: [6.0, 6.0, 3.0]
vehicles:
  - {id: sim1, driver: sim, initial_position_m: [2.0, 2.0, 0.0]}
  - {id: sim2, driver: sim, initial_position_m: [3.0, 2.0, 0.0]}
  - {id: sim3, driver: sim, initial_position_m: [2.0, 3.0, 0.0]}
goals:
  positions_m:
    - [2.3, 2.2, 1.0]
  detection_radius_m: 0.3
loop:
  rate_hz: 10.0
  max_steps: 300
takeoff:
  height_m: 1.0
  duration_s: 1.0
log:
  enabled: false

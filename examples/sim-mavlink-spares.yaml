# Spares over MAVLink: three PX4 SITL vehicles search for two goals while two
# spares wait on the ground, all speaking MAVLink 2 over UDP on 127.0.0.1. Two
# searchers start with part-used batteries; each in turn runs low, leaves the
# search and lands, and the next spare arms, takes off (in Offboard, supervised)
# and joins the search in its place. Run it with two commands, in two terminals:
#   flysafe sim mavlink --count 5 --battery 0.52,0.56,1,1,1 --battery-capacity-s 150   # the vehicles
#   flysafe run examples/sim-mavlink-spares.yaml                                       # the mission, in real time

name: sim-mavlink-spares      # mission name; fills {name} in the log path
seed: 1                       # seeds the algorithm's random draws (the vehicles start where the SITL puts them)

arena:                        # the flight volume, an axis-aligned box, world ENU metres (x east, y north, z up)
  min_m: [0.0, 0.0, 0.0]      # lowest corner
  max_m: [10.0, 10.0, 5.0]    # highest corner: 10 m x 10 m, 5 m tall (the paper's simulation arena)

vehicles:                     # PX4 SITL instance i binds 127.0.0.1:14580+i and sends to 127.0.0.1:14540+i
  - id: mav1                  # unique name, used in the UI and the flight log
    driver: mavlink           # the MAVLink driver (PX4 or ArduPilot, found from the heartbeat)
    address: udpin:127.0.0.1:14540   # a pymavlink connection string: listen where instance 0 sends
    options:                  # MAVLink driver options (docs/mavlink.md lists them all)
      system_id: 1            # the vehicle's MAVLink system id (PX4 SITL: instance + 1)
  - id: mav2
    driver: mavlink
    address: udpin:127.0.0.1:14541
    options:
      system_id: 2
  - id: mav3
    driver: mavlink
    address: udpin:127.0.0.1:14542
    options:
      system_id: 3
  - id: mav4
    driver: mavlink
    address: udpin:127.0.0.1:14543
    role: spare               # waits disarmed on the ground; replaces the first vehicle to leave the search
    options:
      system_id: 4
  - id: mav5
    driver: mavlink
    address: udpin:127.0.0.1:14544
    role: spare               # the second spare
    options:
      system_id: 5

goals:                        # the targets of the search
  positions_m:                # searched in order; the second appears once the first is found
    - [3.0, 5.0, 2.5]
    - [7.0, 5.0, 2.5]
  detection_radius_m: 0.25    # a goal counts as found when any vehicle comes this close

algorithm:                    # which swarm algorithm steers the vehicles
  name: ffpso-grav            # pso | pso-ca | ffpso-lin | ffpso-grav (equations 3-4, 6-7)
  preset: simulation          # the paper's simulation hyperparameters: omega 1, theta1-3 1, S 0.4 m, p 1.5

loop:                         # the centralised control loop (the drivers stream setpoints at 20 Hz on their own)
  rate_hz: 10.0               # one algorithm step every 0.1 s
  max_steps: 1200             # the paper's iteration limit; the mission stops here if goals remain

takeoff:                      # before the search the active vehicles (later each spare) arm and climb (PX4: in Offboard)
  height_m: 1.0               # climb to this height above where each vehicle stands
  duration_s: 2.0             # time allowed for the climb

pose_source: telemetry        # positions come from the vehicles' LOCAL_POSITION_NED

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
  pose_timeout_s: 0.5         # a pose older than this is stale: the vehicle holds
  pose_loss_land_s: 2.0       # no fresh pose for this long: the vehicle lands
  battery:                    # judged by the charge (BATTERY_STATUS battery_remaining) alone here
    takeoff_v_per_cell: null  # null: no voltage check before arming
    takeoff_fraction: 0.5     # preflight refuses to arm a vehicle below 50 %
    low_v_per_cell: null      # null: no low-voltage check
    low_fraction: 0.45        # below 45 % for low_for_s: the vehicle leaves the search and lands; a spare replaces it
    low_for_s: 2.0            # how long the charge must stay below low_fraction
    critical_v_per_cell: null # null: no critical-voltage check
    critical_fraction: 0.3    # below 30 %: it lands at once

log:                          # the flight log; each link's MAVLink traffic goes to a .tlog beside it
  enabled: true               # write an MCAP flight log (see docs/flight-log.md)
  path: logs/{name}-{time}.mcap   # {name}: mission name, {time}: UTC start time as 20240131T142501Z

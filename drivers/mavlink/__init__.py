"""The MAVLink driver: PX4 and ArduPilot multirotors over pymavlink, MAVLink 2.

``drivers.mavlink.driver:MavlinkDriver`` is the ``mavlink`` driver kind. The
modules below it: :mod:`~drivers.mavlink.frames` (the one place ENU and NED
meet), :mod:`~drivers.mavlink.link` (connections, shared by vehicles on one
link), :mod:`~drivers.mavlink.commands` (COMMAND_ACK, retries),
:mod:`~drivers.mavlink.flavours` (PX4 / ArduPilot modes),
:mod:`~drivers.mavlink.health` (packet loss and link quality),
:mod:`~drivers.mavlink.readiness` (firmware and estimator checks),
:mod:`~drivers.mavlink.options` (the mission file's ``options``).
"""
